//! Robustness of the decoders of every inbound message type, deterministically:
//! - every single-byte mutation of a valid request (all positions × all 256 values);
//! - 200 000 seeded random payloads per type.
//!
//! None may panic. Whatever decodes must re-encode to the same bytes (the encoding is
//! canonical, so a recorded payload and its decoded value carry the same information), and its
//! validation must return, whatever it says.

use lunar_proto::*;

fn check<T: serde::Serialize + serde::de::DeserializeOwned>(bytes: &[u8]) -> bool {
    match decode::<T>(bytes) {
        Ok(v) => {
            assert_eq!(encode(&v).unwrap(), bytes, "decoded value must re-encode to the same bytes: {bytes:02x?}");
            true
        }
        Err(_) => false,
    }
}

fn valid_request() -> Vec<u8> {
    encode(&TargetRequestMsg::V1(TargetRequest {
        header: Header { proto_version: PROTO_VERSION, sequence: 1, stamp_ns: -5, source: "s".into() },
        request_id: "r1".into(),
        vehicle: "v".into(),
        deadline_ns: Some(10),
        spec: TargetSpec::Tli(TliSpec {
            departure: TliDeparture::Coplanar { epoch_tdb_s: 864000.0, parking_altitude_km: 300.0 },
            targets: PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None },
            model: GravityModel::PointMass,
            corrector: Corrector::Dogleg,
            branch: Some(FlybyBranch::BackSide),
        }),
    }))
    .unwrap()
}

#[test]
fn every_single_byte_mutation_of_a_request_is_handled() {
    let valid = valid_request();
    let (mut decoded, mut total) = (0, 0);
    for i in 0..valid.len() {
        for value in 0..=255u8 {
            let mut bytes = valid.clone();
            bytes[i] = value;
            total += 1;
            if check::<TargetRequestMsg>(&bytes) {
                decoded += 1;
                if let Ok(TargetRequestMsg::V1(r)) = decode::<TargetRequestMsg>(&bytes) {
                    let _ = r.validate();
                }
            }
        }
    }
    eprintln!("{total} mutations, {decoded} still decode");
    assert!(decoded > 0 && decoded < total);
}

#[test]
fn seeded_random_payloads_never_panic() {
    let mut state = 0x5eed_u64;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut decoded = 0;
    for _ in 0..200_000 {
        let len = (next() % 160) as usize;
        // Start with the v1 tag most of the time, so the bodies are exercised too.
        let mut bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        if !bytes.is_empty() && next() % 4 != 0 {
            bytes[0] = 0;
        }
        decoded += check::<NavStateMsg>(&bytes) as usize;
        decoded += check::<TargetRequestMsg>(&bytes) as usize;
        decoded += check::<CancelRequestMsg>(&bytes) as usize;
        decoded += check::<ClockTickMsg>(&bytes) as usize;
    }
    eprintln!("800000 decodes of random payloads, {decoded} succeeded");
}
