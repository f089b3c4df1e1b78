//! The burn plan: what a solution commands, in the wire's terms ([`proto::PlannedBurn`]). One
//! burn for a TLI, a mid-course or a free return; LOI-0 … LOI-3 for an LOI, impulsive or with
//! each impulse replaced by its finite burn.

use lunar_proto as proto;
use nalgebra::{SVector, Vector3};

use crate::astro::StateVector;
use crate::astro::frames::icrf_to_vnc;
use crate::mission::burn::{ImpulsiveBurn, Steering};
use crate::mission::free_return::CrtbpModel;
use crate::mission::loi::ephemeris::{EphemerisLoi, FiniteLoi, SteeredLoi};
use crate::mission::loi::{LoiError, OptimalLoi, fly_forward};

/// An impulse from the Earth-centred ICRF state before it: the TLI ("TLI", at 0 from the TLI)
/// or a mid-course ("TCM", no TLI known).
pub fn earth_impulse(label: &str, burn: &ImpulsiveBurn, time_from_tli_s: Option<f64>) -> proto::PlannedBurn {
    proto::PlannedBurn {
        index: 0,
        label: label.into(),
        epoch_tdb_s: Some(burn.ignition_epoch.tdb_seconds()),
        time_from_tli_s,
        frame: proto::BurnFrame::IcrfEarth,
        position_km: burn.pre_burn_state.position_km.into(),
        velocity_km_s: burn.pre_burn_state.velocity_km_s.into(),
        dv_km_s: burn.dv_icrf_km_s.into(),
        dv_vnc_km_s: burn.dv_vnc_km_s.into(),
        finite: None,
    }
}

/// A DE421 LOI: Moon-centred ICRF states and ΔV, epochs, times from the TLI of its free
/// return; with `finite`, each impulse's finite burn (matched by label).
pub fn ephemeris_loi(loi: &EphemerisLoi, finite: Option<&FiniteLoi>) -> Vec<proto::PlannedBurn> {
    let tli_epoch_s = loi.tli.epoch_tdb_s;
    loi.burns
        .iter()
        .zip(0u32..)
        .map(|(b, index)| {
            let before = six(&b.state_before);
            let conversion = finite.and_then(|f| f.burns.iter().find(|c| c.burn.label == b.label));
            proto::PlannedBurn {
                index,
                label: b.label.into(),
                epoch_tdb_s: Some(b.epoch_tdb_s),
                time_from_tli_s: Some(b.epoch_tdb_s - tli_epoch_s),
                frame: proto::BurnFrame::IcrfMoon,
                position_km: before.position_km.into(),
                velocity_km_s: before.velocity_km_s.into(),
                dv_km_s: b.dv_km_s.into(),
                dv_vnc_km_s: (icrf_to_vnc(&before) * b.dv_km_s).into(),
                finite: conversion.map(|c| finite_plan(&c.burn)),
            }
        })
        .collect()
}

/// A steered finite-burn LOI: every burn finite from the start, so each is given at its start
/// (epoch and Moon-centred ICRF state there) with the thrust's own ΔV, ∫ (T/m) û dt, as the
/// impulse that stands in for it.
pub fn steered_loi(loi: &SteeredLoi) -> Vec<proto::PlannedBurn> {
    let tli_epoch_s = loi.tli.epoch_tdb_s;
    loi.burns
        .iter()
        .zip(&loi.burn_start_states)
        .zip(0u32..)
        .map(|((b, start), index)| {
            let before = six(start);
            let dv_km_s = b.thrust_dv_km_s();
            let start_epoch_tdb_s = b.start_epoch.tdb_seconds();
            proto::PlannedBurn {
                index,
                label: b.label.clone(),
                epoch_tdb_s: Some(start_epoch_tdb_s),
                time_from_tli_s: Some(start_epoch_tdb_s - tli_epoch_s),
                frame: proto::BurnFrame::IcrfMoon,
                position_km: before.position_km.into(),
                velocity_km_s: before.velocity_km_s.into(),
                dv_km_s: dv_km_s.into(),
                dv_vnc_km_s: (icrf_to_vnc(&before) * dv_km_s).into(),
                finite: Some(finite_plan(b)),
            }
        })
        .collect()
}

/// A CRTBP LOI: no calendar, so times from the TLI and no epoch; states and ΔV Moon-centred
/// in the rotating axes, the states flown forward from the TLI through every burn (the
/// optimum's own recheck flight).
pub fn crtbp_loi(model: &CrtbpModel, loi: &OptimalLoi) -> Result<Vec<proto::PlannedBurn>, LoiError> {
    let flight = fly_forward(model, &loi.tli_state, &loi.plan, None)?;
    let moon: Vector3<f64> = model.crtbp.moon_position_km();
    let tli_to_llo_epoch_s = loi.tli_to_llo_epoch_s;
    Ok(loi
        .plan
        .burns
        .iter()
        .zip(&flight.pre_burn_states)
        .zip(0u32..)
        .map(|((b, pre), index)| {
            let barycentric = six(pre);
            let before = StateVector::new(barycentric.position_km - moon, barycentric.velocity_km_s);
            proto::PlannedBurn {
                index,
                label: b.label.into(),
                epoch_tdb_s: None,
                time_from_tli_s: Some(tli_to_llo_epoch_s + b.time_from_llo_epoch_s),
                frame: proto::BurnFrame::CrtbpRotatingMoon,
                position_km: before.position_km.into(),
                velocity_km_s: before.velocity_km_s.into(),
                dv_km_s: b.dv_km_s.into(),
                dv_vnc_km_s: (icrf_to_vnc(&before) * b.dv_km_s).into(),
                finite: None,
            }
        })
        .collect())
}

/// A CRTBP free return's TLI: from the circular parking orbit through the TLI point (circular
/// speed along the local horizontal in the plane of the TLI state) to the TLI state, Earth-centred
/// in the rotating axes, velocities as the rotating frame reads them (the seed's convention for
/// the CRTBP impulse, §3.6: with a 0° TLI flight-path angle |ΔV| is
/// [`crate::mission::free_return::FreeReturn::tli_impulse_km_s`]). No calendar, no epoch.
pub fn crtbp_tli(model: &CrtbpModel, fr: &crate::mission::free_return::FreeReturn) -> proto::PlannedBurn {
    use crate::mission::free_return::flyby::FreeReturnModel;
    let r = fr.tli.state.position_km - model.crtbp.earth_position_km();
    let v_after = fr.tli.state.velocity_km_s;
    let horizontal = r.cross(&v_after).cross(&r).normalize();
    let before = StateVector::new(r, horizontal * (model.earth_gm_km3_s2() / r.norm()).sqrt());
    let dv = v_after - before.velocity_km_s;
    proto::PlannedBurn {
        index: 0,
        label: "TLI".into(),
        epoch_tdb_s: None,
        time_from_tli_s: Some(0.0),
        frame: proto::BurnFrame::CrtbpRotatingEarth,
        position_km: before.position_km.into(),
        velocity_km_s: before.velocity_km_s.into(),
        dv_km_s: dv.into(),
        dv_vnc_km_s: (icrf_to_vnc(&before) * dv).into(),
        finite: None,
    }
}

fn finite_plan(b: &crate::mission::burn::FiniteBurn) -> proto::FiniteBurnPlan {
    let Steering::Linear { right_ascension_rad, declination_rad, right_ascension_rate_rad_s, declination_rate_rad_s } =
        b.steering;
    proto::FiniteBurnPlan {
        start_epoch_tdb_s: b.start_epoch.tdb_seconds(),
        duration_s: b.duration_s,
        thrust_n: b.engine.thrust_n,
        specific_impulse_s: b.engine.specific_impulse_s,
        steering: proto::Steering::Linear {
            right_ascension_rad,
            declination_rad,
            right_ascension_rate_rad_s,
            declination_rate_rad_s,
        },
        mass_before_kg: b.mass_before_kg,
        mass_after_kg: b.mass_after_kg,
    }
}

fn six(x: &SVector<f64, 6>) -> StateVector {
    StateVector::from_slice(x.as_slice())
}
