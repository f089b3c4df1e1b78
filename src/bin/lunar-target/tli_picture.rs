//! `--plot FILE.svg` for `tli|midcourse`: the coast from the burn to perilune, flown
//! again in the targeter's own model, drawn by `picture::ephemeris::coast_panels`.

use std::path::Path;

use anyhow::{Context, Result};
use lunar_targeting::mission::tli::{Predictor, TliSolution};
use lunar_targeting::propagate::propagate_state_recorded;
use nalgebra::Vector3;

use lunar_targeting::picture::ephemeris::{Coast, coast_panels, sample_coast};

pub fn write_picture(path: &Path, predictor: &Predictor, sol: &TliSolution, what: &str) -> Result<()> {
    let t0 = sol.burn.ignition_epoch.tdb_seconds();
    let t_p = sol.perilune.epoch.tdb_seconds();
    let y0 = sol.burn.post_burn_state().to_vector6();
    let (_, traj) = propagate_state_recorded(&predictor.dynamics, t0, &y0, t_p, &predictor.integrator, &mut [])
        .context("flying the coast again for the picture")?;
    let coast = Coast {
        what: what.to_string(),
        samples: sample_coast(t0, t_p, |t| traj.at(t).map(|y| Vector3::new(y[0], y[1], y[2]))),
        dv_km_s: sol.burn.dv_icrf_km_s.norm(),
        perilune_radius_km: sol.perilune.radius_km,
        perilune_latitude_deg: sol.perilune.latitude_deg,
    };
    let svg = coast_panels(predictor.ephemeris(), &coast)?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}
