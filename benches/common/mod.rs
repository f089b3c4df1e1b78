//! What the daemon benchmarks share: a mid-course request that costs one propagation.

use lunar_proto as proto;
use lunar_targeting::SolveControl;
use lunar_targeting::service::engine::Engine;

pub fn header() -> proto::Header {
    proto::Header { proto_version: 1, sequence: 0, stamp_ns: 0, source: "bench".into() }
}

/// The seed-000 nominal TLI, flown: its post-burn state and achieved perilune.
pub fn on_target_midcourse(engine: &Engine) -> (proto::NavState, proto::TargetSpec) {
    let tli = proto::TargetRequest {
        header: header(),
        request_id: "setup".into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::Tli(proto::TliSpec {
            departure: proto::TliDeparture::Coplanar { epoch_tdb_s: 864_000.0, parking_altitude_km: 300.0 },
            targets: proto::PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None },
            model: proto::GravityModel::PointMass,
            corrector: proto::Corrector::Dogleg,
            branch: None,
        }),
    };
    let sol = engine.solve(&tli, None, &mut SolveControl::default()).expect("nominal TLI");
    let perilune = sol.perilune.expect("a TLI answer has a perilune");
    let burn = sol.command.as_ref().expect("a TLI commands its burn");
    let post = burn.post_burn_state();
    let nav = proto::NavState {
        header: header(),
        vehicle: "sc1".into(),
        epoch_tdb_s: burn.ignition_epoch.tdb_seconds(),
        frame: proto::StateFrame::IcrfEarth,
        position_km: post.position_km.into(),
        velocity_km_s: post.velocity_km_s.into(),
    };
    let spec = proto::TargetSpec::Midcourse(proto::MidcourseSpec {
        targets: proto::PeriluneTargets {
            radius_km: Some(perilune.radius_km),
            latitude_deg: Some(perilune.latitude_deg),
            inclination_deg: None,
        },
        model: proto::GravityModel::PointMass,
        corrector: proto::Corrector::Dogleg,
    });
    (nav, spec)
}
