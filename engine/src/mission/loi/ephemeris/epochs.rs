//! Epoch variation (seed-001 §6.1.6.1): the optimum at a run of free-return epochs, each
//! started from the CRTBP optimum and from its neighbours' optima.

use super::{
    EphemerisGoal, EphemerisLoi, EphemerisLoiModel, ExtraForces, optimize_ephemeris_loi, optimize_ephemeris_loi_from,
};
use crate::astro::EpochTdb;
use crate::astro::ephemeris::Ephemeris;
use crate::mission::free_return::CrtbpModel;
use crate::mission::loi::{LoiSolveOptions, OptimalLoi};
use crate::solve::SolveControl;
use serde::Serialize;
use std::sync::Arc;

/// One epoch of an [`epoch_sweep`]: the optimum, or why there is none, and the start it came
/// from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweptEpoch {
    pub free_return_epoch_tdb_s: f64,
    pub outcome: Result<EphemerisLoi, String>,
    /// True when a neighbouring epoch's optimum (the previous, or in the pass back the next)
    /// was the better start; false: the CRTBP optimum.
    pub from_previous_epoch: bool,
}

/// Epoch variation (§6.1.6.1): the optimum at each free-return epoch of `epochs`, in order,
/// each started both from the CRTBP optimum (dilated to that epoch) and from the previous
/// epoch's optimum (a continuation), the cheaper kept; then a pass back from the last epoch,
/// each one started again from the next one's optimum and replaced when that is cheaper. The
/// continuations are what carry a good free return across epochs where the direct start falls
/// into another family (near lunar apogee: 1300 m/s instead of 950).
#[allow(clippy::too_many_arguments)]
pub fn epoch_sweep(
    ephemeris: Arc<dyn Ephemeris>,
    forces: ExtraForces,
    crtbp: &CrtbpModel,
    crtbp_optimum: &OptimalLoi,
    epochs: &[EpochTdb],
    goal: EphemerisGoal,
    options: &LoiSolveOptions,
    control: &mut SolveControl<'_>,
) -> Vec<SweptEpoch> {
    let mut swept: Vec<SweptEpoch> = Vec::with_capacity(epochs.len());
    let mut previous: Option<(EphemerisLoiModel, EphemerisLoi)> = None;
    for &epoch in epochs {
        let model = match EphemerisLoiModel::new(ephemeris.clone(), epoch, forces) {
            Ok(m) => m,
            Err(e) => {
                swept.push(SweptEpoch {
                    free_return_epoch_tdb_s: epoch.tdb_seconds(),
                    outcome: Err(e.to_string()),
                    from_previous_epoch: false,
                });
                continue;
            }
        };
        let direct = optimize_ephemeris_loi(&model, crtbp, crtbp_optimum, goal, options, control);
        let continued =
            previous.as_ref().map(|(m, p)| optimize_ephemeris_loi_from(&model, m, p, &p.llo, goal, options, control));
        let (outcome, from_previous_epoch) = match (direct, continued) {
            (Ok(d), Some(Ok(c))) if c.total_dv_km_s < d.total_dv_km_s => (Ok(c), true),
            (Ok(d), _) => (Ok(d), false),
            (Err(_), Some(Ok(c))) => (Ok(c), true),
            (Err(e), _) => (Err(e.to_string()), false),
        };
        if let Ok(o) = &outcome {
            previous = Some((model, o.clone()));
        }
        swept.push(SweptEpoch { free_return_epoch_tdb_s: epoch.tdb_seconds(), outcome, from_previous_epoch });
        if control.is_canceled() {
            return swept;
        }
    }
    for i in (0..swept.len().saturating_sub(1)).rev() {
        let (Ok(next), Some(&epoch)) = (&swept[i + 1].outcome, epochs.get(i)) else { continue };
        let next_epoch = EpochTdb::from_tdb_seconds(swept[i + 1].free_return_epoch_tdb_s);
        let (Ok(model), Ok(Ok(next_model))) = (
            EphemerisLoiModel::new(ephemeris.clone(), epoch, forces),
            next_epoch.map(|e| EphemerisLoiModel::new(ephemeris.clone(), e, forces)),
        ) else {
            continue;
        };
        let here = swept[i].outcome.as_ref().map(|o| o.total_dv_km_s).ok();
        let next = next.clone();
        if let Ok(o) = optimize_ephemeris_loi_from(&model, &next_model, &next, &next.llo, goal, options, control) {
            if here.is_none_or(|h| o.total_dv_km_s < h - 1e-6) {
                swept[i].outcome = Ok(o);
                swept[i].from_previous_epoch = true;
            }
        }
        if control.is_canceled() {
            break;
        }
    }
    swept
}
