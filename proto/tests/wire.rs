//! Wire tests: golden bytes (a test fails if any encoding changes), round trips, and every
//! rejection the decoder and the validator make.
//!
//! `UPDATE_GOLDEN=1 cargo test -p lunar-proto` rewrites the fixtures after a deliberate change
//! (which for v1 must never happen: add a V2 variant instead).

use lunar_proto::keys::Keys;
use lunar_proto::*;
use std::path::PathBuf;

fn header() -> Header {
    Header { proto_version: PROTO_VERSION, sequence: 7, stamp_ns: 1_234_567_890, source: "rig-1".into() }
}

fn targets() -> PeriluneTargets {
    PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None }
}

fn tli_request() -> TargetRequestMsg {
    TargetRequestMsg::V1(TargetRequest {
        header: header(),
        request_id: "req-0001".into(),
        vehicle: "orion".into(),
        deadline_ns: Some(5_000_000_000),
        spec: TargetSpec::Tli(TliSpec {
            departure: TliDeparture::Coplanar { epoch_tdb_s: 864000.0, parking_altitude_km: 300.0 },
            targets: targets(),
            model: GravityModel::PointMass,
            corrector: Corrector::Dogleg,
            branch: None,
        }),
    })
}

/// An LOI plan of two burns, the second one finite.
fn burn_plan() -> BurnPlanMsg {
    let impulse = |index: u32, label: &str, finite| PlannedBurn {
        index,
        label: label.into(),
        epoch_tdb_s: Some(789_100_000.0 + f64::from(index) * 3600.0),
        time_from_tli_s: Some(400_000.0 + f64::from(index) * 3600.0),
        frame: BurnFrame::IcrfMoon,
        position_km: [1837.4, 0.0, 0.0],
        velocity_km_s: [0.0, 2.3, 0.1],
        dv_km_s: [0.0, -0.6, 0.0],
        dv_vnc_km_s: [-0.6, 0.0, 0.0],
        finite,
    };
    BurnPlanMsg::V1(BurnPlan {
        header: header(),
        request_id: "req-0004".into(),
        vehicle: "orion".into(),
        burn_count: 2,
        burns: vec![
            impulse(0, "LOI-0", None),
            impulse(
                1,
                "LOI-1",
                Some(FiniteBurnPlan {
                    start_epoch_tdb_s: 789_103_500.0,
                    duration_s: 200.0,
                    thrust_n: 35_000.0,
                    specific_impulse_s: 320.0,
                    steering: Steering::Linear {
                        right_ascension_rad: -1.5,
                        declination_rad: 0.02,
                        right_ascension_rate_rad_s: 1e-3,
                        declination_rate_rad_s: -1e-5,
                    },
                    mass_before_kg: 24_000.0,
                    mass_after_kg: 21_769.4,
                }),
            ),
        ],
    })
}

/// A 2 × 2 grid: solved, failed, solved, canceled.
fn scan_grid() -> ScanGridMsg {
    ScanGridMsg::V1(ScanGrid {
        header: header(),
        request_id: "req-0005".into(),
        node_longitudes: GridAxis { first_deg: 215.0, step_deg: 10.0, count: 2 },
        inclinations: GridAxis { first_deg: 110.0, step_deg: 10.0, count: 2 },
        cells: vec![
            CellOutcome::Solved { total_dv_km_s: 1.2061 },
            CellOutcome::Failed { reason_index: 0 },
            CellOutcome::Solved { total_dv_km_s: 1.1998 },
            CellOutcome::Canceled,
        ],
        reasons: vec!["the NLP did not converge".into()],
    })
}

/// One canonical instance of every message, by fixture name.
fn canonical() -> Vec<(&'static str, Vec<u8>)> {
    let h = header();
    vec![
        (
            "nav_state",
            encode(&NavStateMsg::V1(NavState {
                header: h.clone(),
                vehicle: "orion".into(),
                epoch_tdb_s: 864000.0,
                frame: StateFrame::IcrfEarth,
                position_km: [-5251.455741, -3987.131257, -1059.481657],
                velocity_km_s: [4.735773159, -5.579852126, -2.47488978],
            }))
            .unwrap(),
        ),
        ("target_request_tli", encode(&tli_request()).unwrap()),
        (
            "target_request_midcourse",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0002".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::Midcourse(MidcourseSpec {
                    targets: targets(),
                    model: GravityModel::PointMassJ2J4,
                    corrector: Corrector::GaussNewton,
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_free_return",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0003".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::FreeReturn(FreeReturnSpec {
                    flyby_epoch_tdb_s: 788_932_800.0,
                    flyby: FlybySpec { altitude_km: 15000.0, latitude_deg: 50.0, azimuth_deg: 280.0 },
                    tli: EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
                    eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_loi",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0004".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::Loi(LoiSpec {
                    llo: LloSpec { altitude_km: 100.0, node_longitude_deg: 225.0, inclination_deg: 120.0 },
                    model: LoiModel::De421 {
                        free_return_epoch_tdb_s: 788_932_869.183_929_3,
                        earth_j2: true,
                        solar_radiation_pressure: false,
                    },
                    finite_burns: Some(FiniteBurnSpec {
                        thrust_n: 35_000.0,
                        specific_impulse_s: 320.0,
                        delivered_mass_kg: 20_000.0,
                    }),
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_scan",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0005".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::Scan(ScanSpec {
                    llo_altitude_km: 100.0,
                    node_longitudes: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 36 },
                    inclinations: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 19 },
                    free_return: ScanFreeReturn::General,
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_crtbp_free_return",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0006".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::CrtbpFreeReturn(CrtbpFreeReturnSpec {
                    flyby: CrtbpFlyby::Symmetric {
                        free_return_type: "1Ai".into(),
                        altitude_km: 100.0,
                        out_of_plane_deg: 20.0,
                    },
                    eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_de421_scan",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0007".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::De421Scan(De421ScanSpec {
                    llo_altitude_km: 100.0,
                    node_longitudes: GridAxis { first_deg: 220.0, step_deg: 5.0, count: 3 },
                    inclinations: GridAxis { first_deg: 115.0, step_deg: 5.0, count: 3 },
                    free_return_epoch_tdb_s: 788_932_869.183_929_3,
                    earth_j2: true,
                    solar_radiation_pressure: true,
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_steered_loi",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0008".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::SteeredLoi(SteeredLoiSpec {
                    llo: LloSpec { altitude_km: 100.0, node_longitude_deg: 130.0, inclination_deg: 90.0 },
                    free_return_epoch_tdb_s: 788_932_869.183_929_3,
                    earth_j2: false,
                    solar_radiation_pressure: true,
                    engine: FiniteBurnSpec {
                        thrust_n: 35_000.0,
                        specific_impulse_s: 320.0,
                        delivered_mass_kg: 20_000.0,
                    },
                    lunar_burns: LunarBurnCount::One,
                }),
            }))
            .unwrap(),
        ),
        (
            "target_request_feasibility_map",
            encode(&TargetRequestMsg::V1(TargetRequest {
                header: h.clone(),
                request_id: "req-0009".into(),
                vehicle: "orion".into(),
                deadline_ns: None,
                spec: TargetSpec::FeasibilityMap(FeasibilityMapSpec {
                    flyby_altitude_km: 100.0,
                    latitudes: GridAxis { first_deg: -15.0, step_deg: 5.0, count: 7 },
                    azimuths: GridAxis { first_deg: 250.0, step_deg: 5.0, count: 9 },
                    tli: EntrySpec { altitude_km: 185.0, flight_path_angle_deg: 0.0 },
                    eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
                }),
            }))
            .unwrap(),
        ),
        (
            "map_progress",
            encode(&MapProgressMsg::V1(MapProgress {
                header: h.clone(),
                request_id: "req-0009".into(),
                cell_index: 31,
                cell_count: 63,
                latitude_deg: 0.0,
                azimuth_deg: 270.0,
                cell: MapCell::Reached {
                    tli_impulse_rotating_km_s: 3.1432,
                    round_trip_s: 518_400.0,
                    flyby_flight_path_deg: 0.25,
                    eei_speed_inertial_km_s: 11.0,
                },
            }))
            .unwrap(),
        ),
        (
            "feasibility_grid",
            encode(&FeasibilityGridMsg::V1(FeasibilityGrid {
                header: h.clone(),
                request_id: "req-0009".into(),
                flyby_altitude_km: 100.0,
                latitudes: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 1 },
                azimuths: GridAxis { first_deg: 260.0, step_deg: 10.0, count: 3 },
                cells: vec![
                    MapCell::NotReached,
                    MapCell::Reached {
                        tli_impulse_rotating_km_s: 3.1432,
                        round_trip_s: 518_400.0,
                        flyby_flight_path_deg: 0.25,
                        eei_speed_inertial_km_s: 11.0,
                    },
                    MapCell::Canceled,
                ],
            }))
            .unwrap(),
        ),
        (
            "scan_progress",
            encode(&ScanProgressMsg::V1(ScanProgress {
                header: h.clone(),
                request_id: "req-0005".into(),
                cell_index: 12,
                cell_count: 684,
                node_longitude_deg: 0.0,
                inclination_deg: 120.0,
                total_dv_km_s: Some(1.0123),
                failure: None,
            }))
            .unwrap(),
        ),
        ("scan_grid", encode(&scan_grid()).unwrap()),
        (
            "cancel_request",
            encode(&CancelRequestMsg::V1(CancelRequest { header: h.clone(), request_id: "req-0001".into() })).unwrap(),
        ),
        (
            "request_ack",
            encode(&RequestAckMsg::V1(RequestAck {
                header: h.clone(),
                request_id: "req-0001".into(),
                status: AckStatus::ValidationError,
                field: Some("spec.targets.latitude_deg".into()),
                message: "95 is not in [-90, 90]".into(),
            }))
            .unwrap(),
        ),
        (
            "convergence_telemetry",
            encode(&ConvergenceTelemetryMsg::V1(ConvergenceTelemetry {
                header: h.clone(),
                request_id: "req-0001".into(),
                iteration: 3,
                residual_norm: 0.07616,
                tolerance_ratio: 85700.0,
                step_norm: 0.0134,
                function_evaluations: 10,
                jacobian_evaluations: 4,
            }))
            .unwrap(),
        ),
        (
            "targeting_result",
            encode(&TargetingResultMsg::V1(TargetingResult {
                header: h.clone(),
                request_id: "req-0001".into(),
                state: GoalState::Succeeded,
                message: "converged".into(),
                iterations: 13,
                propagations: 103,
                perilune: Some(Perilune {
                    epoch_tdb_s: 1187281.17,
                    radius_km: 2605.5,
                    latitude_deg: 3.0,
                    inclination_deg: 6.9806,
                    position_me_km: [1.0, 2.0, 3.0],
                }),
            }))
            .unwrap(),
        ),
        (
            "burn_command",
            encode(&BurnCommandMsg::V1(BurnCommand {
                header: h.clone(),
                request_id: "req-0001".into(),
                vehicle: "orion".into(),
                ignition_epoch_tdb_s: 864000.0,
                dv_icrf_km_s: [1.902761496, -2.241899563, -0.994373003],
                dv_vnc_km_s: [3.104092884, 0.0, 0.0],
            }))
            .unwrap(),
        ),
        ("burn_plan", encode(&burn_plan()).unwrap()),
        (
            "burn_signature",
            encode(&BurnSignatureMsg::V1(BurnSignature {
                header: h.clone(),
                request_id: "req-0001".into(),
                vehicle: "orion".into(),
                signed_key: "lunar/v1/guidance/burn/orion".into(),
                public_key: (0u8..32).collect(),
                signature: (0u8..64).map(|b| b.wrapping_mul(3)).collect(),
            }))
            .unwrap(),
        ),
        (
            "housekeeping",
            encode(&HousekeepingMsg::V1(Housekeeping {
                header: h.clone(),
                lifecycle: Lifecycle::Running,
                commands_accepted: 10,
                commands_rejected: 2,
                jobs_queued: 1,
                jobs_active: 2,
                jobs_done: 8,
                jobs_failed: 1,
                recorder_drops: 0,
            }))
            .unwrap(),
        ),
        (
            "event",
            encode(&EventMsg::V1(Event {
                header: h.clone(),
                severity: Severity::Warning,
                code: "QUEUE_FULL".into(),
                message: "request req-9 rejected: BUSY".into(),
            }))
            .unwrap(),
        ),
        ("clock_tick", encode(&ClockTickMsg::V1(ClockTick { header: h, sim_time_ns: 864_000_000_000_000 })).unwrap()),
    ]
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn golden_bytes_never_change() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let update = std::env::var("UPDATE_GOLDEN").is_ok();
    for (name, bytes) in canonical() {
        let path = dir.join(format!("{name}.hex"));
        if update {
            std::fs::write(&path, hex(&bytes) + "\n").unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("missing fixture {}", path.display()));
        assert_eq!(hex(&bytes), expected.trim(), "encoding of {name} changed");
    }
}

/// The first byte is the envelope's version tag (0 = v1); the header follows.
#[test]
fn payloads_start_with_the_version_tag_and_round_trip() {
    let bytes = encode(&tli_request()).unwrap();
    assert_eq!(bytes[0], 0, "v1 tag");
    assert_eq!(&bytes[1..3], &[1, 7], "proto_version 1, sequence 7 (varints)");
    let back: TargetRequestMsg = decode(&bytes).unwrap();
    assert_eq!(back, tli_request());
    let TargetRequestMsg::V1(r) = back;
    r.validate().unwrap();
}

#[test]
fn decoder_rejects_undecodable_trailing_oversize_and_unknown_versions() {
    let bytes = encode(&tli_request()).unwrap();
    assert!(matches!(decode::<TargetRequestMsg>(&bytes[..bytes.len() - 3]), Err(DecodeError::Malformed(_))));
    assert!(matches!(decode::<TargetRequestMsg>(&[0xff, 0xff, 0xff]), Err(DecodeError::Malformed(_))));
    let mut trailing = bytes.clone();
    trailing.extend_from_slice(&[1, 2]);
    assert_eq!(decode::<TargetRequestMsg>(&trailing), Err(DecodeError::TrailingBytes { trailing: 2 }));
    let big = vec![0u8; MAX_MESSAGE_BYTES + 1];
    assert_eq!(decode::<TargetRequestMsg>(&big), Err(DecodeError::TooLarge { bytes: MAX_MESSAGE_BYTES + 1 }));
    // An overlong varint (found by the fuzzer): header.sequence = 7 spelled 87 00.
    let TargetRequestMsg::V1(r) = tli_request();
    let mut overlong = bytes.clone();
    assert_eq!(overlong[2], r.header.sequence as u8);
    overlong.splice(2..3, [0x87, 0x00]);
    assert_eq!(decode::<TargetRequestMsg>(&overlong), Err(DecodeError::NonCanonical));
    let mut v2 = bytes;
    v2[0] = 1; // a version this build does not know
    assert!(matches!(decode::<TargetRequestMsg>(&v2), Err(DecodeError::Malformed(_))));
}

#[test]
fn validation_names_the_field() {
    let TargetRequestMsg::V1(mut r) = tli_request();
    r.spec = TargetSpec::Tli(TliSpec {
        departure: TliDeparture::Coplanar { epoch_tdb_s: f64::NAN, parking_altitude_km: 300.0 },
        targets: targets(),
        model: GravityModel::PointMass,
        corrector: Corrector::Dogleg,
        branch: None,
    });
    assert_eq!(r.validate().unwrap_err().field, "spec.departure.epoch_tdb_s");
    let TargetRequestMsg::V1(mut r) = tli_request();
    r.spec = TargetSpec::Midcourse(MidcourseSpec {
        targets: PeriluneTargets { radius_km: None, latitude_deg: Some(95.0), inclination_deg: None },
        model: GravityModel::PointMass,
        corrector: Corrector::Dogleg,
    });
    assert_eq!(r.validate().unwrap_err().field, "spec.targets.latitude_deg");
    // Perilune radius between the Moon's surface and its sphere of influence.
    for rp in [1000.0, 70_000.0] {
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::Midcourse(MidcourseSpec {
            targets: PeriluneTargets { radius_km: Some(rp), latitude_deg: None, inclination_deg: None },
            model: GravityModel::PointMass,
            corrector: Corrector::Dogleg,
        });
        assert_eq!(r.validate().unwrap_err().field, "spec.targets.radius_km");
    }
    let TargetRequestMsg::V1(mut r) = tli_request();
    r.request_id = "a/b".into();
    assert_eq!(r.validate().unwrap_err().field, "request_id");
    let TargetRequestMsg::V1(mut r) = tli_request();
    r.header.proto_version = 2;
    assert_eq!(r.validate().unwrap_err().field, "header.proto_version");
    let nav = NavState {
        header: header(),
        vehicle: "orion".into(),
        epoch_tdb_s: 0.0,
        frame: StateFrame::IcrfEarth,
        position_km: [1.0, f64::INFINITY, 0.0],
        velocity_km_s: [0.0; 3],
    };
    assert_eq!(nav.validate().unwrap_err().field, "position_km[1]");
}

/// An LOI request and a burn plan: ranges checked field by field, and a plan that does not
/// hold the burns it counts (or numbers them out of order) is refused.
#[test]
fn loi_specs_and_burn_plans_are_validated_by_field() {
    let loi = |f: &dyn Fn(&mut LoiSpec)| {
        let mut spec = LoiSpec {
            llo: LloSpec { altitude_km: 100.0, node_longitude_deg: 225.0, inclination_deg: 120.0 },
            model: LoiModel::Crtbp,
            finite_burns: None,
        };
        f(&mut spec);
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::Loi(spec);
        r.validate().map_err(|e| e.field)
    };
    assert_eq!(loi(&|_| ()), Ok(()));
    assert_eq!(loi(&|s| s.llo.altitude_km = 50.0), Err("spec.llo.altitude_km".into()));
    assert_eq!(loi(&|s| s.llo.node_longitude_deg = 360.0), Err("spec.llo.node_longitude_deg".into()));
    assert_eq!(loi(&|s| s.llo.inclination_deg = -1.0), Err("spec.llo.inclination_deg".into()));
    let finite = FiniteBurnSpec { thrust_n: 35_000.0, specific_impulse_s: 320.0, delivered_mass_kg: 20_000.0 };
    assert_eq!(loi(&|s| s.finite_burns = Some(finite.clone())), Err("spec.finite_burns".into()));
    let de421 = LoiModel::De421 { free_return_epoch_tdb_s: f64::NAN, earth_j2: false, solar_radiation_pressure: false };
    assert_eq!(loi(&|s| s.model = de421.clone()), Err("spec.model.free_return_epoch_tdb_s".into()));
    let de421 = LoiModel::De421 { free_return_epoch_tdb_s: 7.9e8, earth_j2: false, solar_radiation_pressure: false };
    let no_mass = FiniteBurnSpec { delivered_mass_kg: 0.0, ..finite.clone() };
    assert_eq!(
        loi(&|s| {
            s.model = de421.clone();
            s.finite_burns = Some(no_mass.clone());
        }),
        Err("spec.finite_burns.delivered_mass_kg".into())
    );

    // The steered LOI shares the LLO's checks; its engine is named `spec.engine`.
    let steered = |f: &dyn Fn(&mut SteeredLoiSpec)| {
        let mut spec = SteeredLoiSpec {
            llo: LloSpec { altitude_km: 100.0, node_longitude_deg: 130.0, inclination_deg: 90.0 },
            free_return_epoch_tdb_s: 7.9e8,
            earth_j2: false,
            solar_radiation_pressure: false,
            engine: finite.clone(),
            lunar_burns: LunarBurnCount::Three,
        };
        f(&mut spec);
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::SteeredLoi(spec);
        r.validate().map_err(|e| e.field)
    };
    assert_eq!(steered(&|_| ()), Ok(()));
    assert_eq!(steered(&|s| s.llo.inclination_deg = 180.5), Err("spec.llo.inclination_deg".into()));
    assert_eq!(steered(&|s| s.free_return_epoch_tdb_s = f64::INFINITY), Err("spec.free_return_epoch_tdb_s".into()));
    assert_eq!(steered(&|s| s.engine.thrust_n = -1.0), Err("spec.engine.thrust_n".into()));
    assert_eq!(steered(&|s| s.engine.specific_impulse_s = f64::NAN), Err("spec.engine.specific_impulse_s".into()));

    let BurnPlanMsg::V1(plan) = burn_plan();
    plan.validate().unwrap();
    let mut short = plan.clone();
    short.burns.pop();
    assert_eq!(short.validate().unwrap_err().field, "burn_count");
    let mut swapped = plan.clone();
    swapped.burns.swap(0, 1);
    assert_eq!(swapped.validate().unwrap_err().field, "burns[0].index");
    let mut bad = plan;
    bad.burns[1].dv_km_s[2] = f64::NAN;
    assert_eq!(bad.validate().unwrap_err().field, "burns[1].dv_km_s[2]");
}

/// Scan requests: axes inside their ranges, positive steps, at most 1024 cells; a grid holds
/// one outcome per cell and a reason for every failure.
#[test]
fn scan_specs_and_grids_are_validated_by_field() {
    let scan = |f: &dyn Fn(&mut ScanSpec)| {
        let mut spec = ScanSpec {
            llo_altitude_km: 100.0,
            node_longitudes: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 36 },
            inclinations: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 19 },
            free_return: ScanFreeReturn::Fixed,
        };
        f(&mut spec);
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::Scan(spec);
        r.validate().map_err(|e| e.field)
    };
    assert_eq!(scan(&|_| ()), Ok(()));
    assert_eq!(scan(&|s| s.node_longitudes.count = 37), Err("spec.node_longitudes.first_deg".into()));
    assert_eq!(scan(&|s| s.inclinations.step_deg = 0.0), Err("spec.inclinations.step_deg".into()));
    assert_eq!(scan(&|s| s.inclinations.count = 0), Err("spec.inclinations.count".into()));
    assert_eq!(
        scan(&|s| {
            s.node_longitudes = GridAxis { first_deg: 0.0, step_deg: 1.0, count: 360 };
            s.inclinations = GridAxis { first_deg: 0.0, step_deg: 1.0, count: 3 };
        }),
        Err("spec.inclinations.count".into())
    );
    assert_eq!(scan(&|s| s.llo_altitude_km = 99.0), Err("spec.llo_altitude_km".into()));
    // A DE421 scan's grid is checked as a CRTBP scan's, and its epoch must be a number.
    let de421 = |f: &dyn Fn(&mut De421ScanSpec)| {
        let mut spec = De421ScanSpec {
            llo_altitude_km: 100.0,
            node_longitudes: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 36 },
            inclinations: GridAxis { first_deg: 90.0, step_deg: 10.0, count: 10 },
            free_return_epoch_tdb_s: 788_932_869.0,
            earth_j2: false,
            solar_radiation_pressure: false,
        };
        f(&mut spec);
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::De421Scan(spec);
        r.validate().map_err(|e| e.field)
    };
    assert_eq!(de421(&|_| ()), Ok(()));
    assert_eq!(de421(&|s| s.free_return_epoch_tdb_s = f64::NAN), Err("spec.free_return_epoch_tdb_s".into()));
    assert_eq!(de421(&|s| s.inclinations.first_deg = 181.0), Err("spec.inclinations.first_deg".into()));
    assert_eq!(de421(&|s| s.llo_altitude_km = 6000.0), Err("spec.llo_altitude_km".into()));

    let ScanGridMsg::V1(grid) = scan_grid();
    grid.validate().unwrap();
    let mut short = grid.clone();
    short.cells.pop();
    assert_eq!(short.validate().unwrap_err().field, "cells");
    let mut orphan = grid;
    orphan.reasons.clear();
    assert_eq!(orphan.validate().unwrap_err().field, "cells[1].reason_index");

    // The largest grid a valid request can produce fits one message: 1024 solved cells and 16
    // reasons of 200 bytes.
    let ScanGridMsg::V1(mut largest) = scan_grid();
    largest.node_longitudes.count = 32;
    largest.inclinations.count = MAX_SCAN_CELLS / 32;
    largest.cells = vec![CellOutcome::Solved { total_dv_km_s: 1.0 }; MAX_SCAN_CELLS as usize];
    largest.reasons = vec!["é".repeat(MAX_SCAN_REASON_BYTES / 2); MAX_SCAN_REASONS];
    largest.validate().unwrap();
    let bytes = encode(&ScanGridMsg::V1(largest)).expect("the largest grid encodes");
    assert!(bytes.len() < MAX_MESSAGE_BYTES, "{} bytes", bytes.len());
}

/// CRTBP free returns: a Table 3.1 type, no out-of-plane angle for type 0, the flyby and Earth
/// ends in range, each named by its path.
/// Feasibility maps: latitudes within ±90°, azimuths within [0°, 360°], at most 1024 cells,
/// the Earth ends' ranges; progress tells only decided cells, a grid one cell per (φ, θ).
#[test]
fn feasibility_maps_are_validated_by_field() {
    let map = |f: &dyn Fn(&mut FeasibilityMapSpec)| {
        let mut spec = FeasibilityMapSpec {
            flyby_altitude_km: 100.0,
            latitudes: GridAxis { first_deg: -15.0, step_deg: 5.0, count: 7 },
            azimuths: GridAxis { first_deg: 250.0, step_deg: 5.0, count: 9 },
            tli: EntrySpec { altitude_km: 185.0, flight_path_angle_deg: 0.0 },
            eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        };
        f(&mut spec);
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::FeasibilityMap(spec);
        r.validate().map_err(|e| e.field)
    };
    assert_eq!(map(&|_| ()), Ok(()));
    assert_eq!(map(&|s| s.flyby_altitude_km = -1.0), Err("spec.flyby_altitude_km".into()));
    assert_eq!(map(&|s| s.latitudes.count = 40), Err("spec.latitudes.first_deg".into()));
    assert_eq!(map(&|s| s.azimuths.step_deg = 0.0), Err("spec.azimuths.step_deg".into()));
    assert_eq!(map(&|s| s.azimuths.count = 0), Err("spec.azimuths.count".into()));
    assert_eq!(
        map(&|s| {
            s.latitudes = GridAxis { first_deg: -90.0, step_deg: 0.1, count: 1801 };
            s.azimuths = GridAxis { first_deg: 0.0, step_deg: 1.0, count: 2 };
        }),
        Err("spec.azimuths.count".into())
    );
    assert_eq!(map(&|s| s.eei.flight_path_angle_deg = 90.0), Err("spec.eei.flight_path_angle_deg".into()));
    assert_eq!(map(&|s| s.tli.altitude_km = f64::NAN), Err("spec.tli.altitude_km".into()));

    let MapProgressMsg::V1(p) = decode(&encode(&canonical_map_progress()).unwrap()).unwrap();
    p.validate().unwrap();
    let mut undecided = p.clone();
    undecided.cell = MapCell::Canceled;
    assert_eq!(undecided.validate().unwrap_err().field, "cell");
    let mut bad = p;
    bad.cell = MapCell::Reached {
        tli_impulse_rotating_km_s: f64::NAN,
        round_trip_s: 1.0,
        flyby_flight_path_deg: 0.0,
        eei_speed_inertial_km_s: 11.0,
    };
    assert_eq!(bad.validate().unwrap_err().field, "cell.tli_impulse_rotating_km_s");
    let grid = FeasibilityGrid {
        header: header(),
        request_id: "req-0009".into(),
        flyby_altitude_km: 100.0,
        latitudes: GridAxis { first_deg: 0.0, step_deg: 10.0, count: 1 },
        azimuths: GridAxis { first_deg: 260.0, step_deg: 10.0, count: 2 },
        cells: vec![MapCell::NotReached, MapCell::Canceled],
    };
    grid.validate().unwrap();
    let mut short = grid;
    short.cells.pop();
    assert_eq!(short.validate().unwrap_err().field, "cells");
}

fn canonical_map_progress() -> MapProgressMsg {
    MapProgressMsg::V1(MapProgress {
        header: header(),
        request_id: "req-0009".into(),
        cell_index: 3,
        cell_count: 63,
        latitude_deg: 0.0,
        azimuth_deg: 265.0,
        cell: MapCell::NotReached,
    })
}

#[test]
fn crtbp_free_returns_are_validated_by_field() {
    let check = |flyby: CrtbpFlyby| {
        let TargetRequestMsg::V1(mut r) = tli_request();
        r.spec = TargetSpec::CrtbpFreeReturn(CrtbpFreeReturnSpec {
            flyby,
            eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        });
        r.validate().map_err(|e| e.field)
    };
    let symmetric = |t: &str, h: f64, a: f64| CrtbpFlyby::Symmetric {
        free_return_type: t.into(),
        altitude_km: h,
        out_of_plane_deg: a,
    };
    assert_eq!(check(symmetric("0Ai", 100.0, 0.0)), Ok(()));
    assert_eq!(check(symmetric("3Ai", 100.0, 0.0)), Err("spec.flyby.free_return_type".into()));
    assert_eq!(check(symmetric("0Bi", 100.0, 5.0)), Err("spec.flyby.out_of_plane_deg".into()));
    assert_eq!(check(symmetric("2Bii", -1.0, 5.0)), Err("spec.flyby.altitude_km".into()));
    let general = |lat: f64, fpa: f64| CrtbpFlyby::General {
        flyby: FlybySpec { altitude_km: 15_000.0, latitude_deg: lat, azimuth_deg: 280.0 },
        tli: EntrySpec { altitude_km: 350.0, flight_path_angle_deg: fpa },
    };
    assert_eq!(check(general(50.0, 0.0)), Ok(()));
    assert_eq!(check(general(95.0, 0.0)), Err("spec.flyby.flyby.latitude_deg".into()));
    assert_eq!(check(general(50.0, 90.0)), Err("spec.flyby.tli.flight_path_angle_deg".into()));
    assert!(
        !TargetSpec::CrtbpFreeReturn(CrtbpFreeReturnSpec {
            flyby: symmetric("0Ai", 100.0, 0.0),
            eei: EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        })
        .answers_with_burn_command()
    );
}

#[test]
fn key_expressions() {
    let k = Keys::new("lunar", None).unwrap();
    assert_eq!(k.nav_state("orion"), "lunar/v1/nav/state/orion");
    assert_eq!(k.request(), "lunar/v1/targeting/request");
    assert_eq!(k.ack("req-1"), "lunar/v1/targeting/ack/req-1");
    assert_eq!(k.burn("orion"), "lunar/v1/guidance/burn/orion");
    assert_eq!(k.plan("orion"), "lunar/v1/guidance/plan/orion");
    assert_eq!(k.progress("req-1"), "lunar/v1/targeting/progress/req-1");
    assert_eq!(k.grid("req-1"), "lunar/v1/targeting/grid/req-1");
    assert_eq!(k.map_progress("req-1"), "lunar/v1/targeting/map_progress/req-1");
    assert_eq!(k.map("req-1"), "lunar/v1/targeting/map/req-1");
    assert_eq!(k.housekeeping("t1"), "lunar/v1/targeting/t1/hk");
    let n = Keys::new("lunar", Some("rig7/test-42")).unwrap();
    assert_eq!(n.clock(), "rig7/test-42/lunar/v1/clock");
    assert!(Keys::new("lun*ar", None).is_err());
    assert!(Keys::new("lunar", Some("a//b")).is_err());
}

/// Issue 16: an owner's requests, cancels and answers sit under keys with its identity as a
/// chunk, so that a router's ACL can give each identity its own key space.
#[test]
fn owned_key_expressions() {
    use lunar_proto::keys::exchange_id;
    let k = Keys::new("lunar", None).unwrap();
    assert_eq!(k.request_of(Some("alice")), "lunar/v1/targeting/request/alice");
    assert_eq!(k.cancel_of(Some("alice")), "lunar/v1/targeting/cancel/alice");
    assert_eq!(k.request_of(None), k.request());
    assert_eq!(k.request_all(), "lunar/v1/targeting/request/**");
    let x = exchange_id(Some("alice"), "req-1");
    assert_eq!(k.ack(&x), "lunar/v1/targeting/ack/alice/req-1");
    assert_eq!(k.result(&x), "lunar/v1/targeting/result/alice/req-1");
    assert_eq!(k.ack(&exchange_id(None, "req-1")), k.ack("req-1"));
    assert_eq!(k.owner_of(&k.request_of(Some("alice"))).unwrap(), Some("alice"));
    assert_eq!(k.owner_of(&k.cancel_of(Some("bob"))).unwrap(), Some("bob"));
    assert_eq!(k.owner_of(&k.request()).unwrap(), None);
    for bad in ["lunar/v1/targeting/request/a/b", "lunar/v1/targeting/requestx", "lunar/v1/clock"] {
        assert_eq!(k.owner_of(bad).unwrap_err().field, "key", "{bad}");
    }
}
