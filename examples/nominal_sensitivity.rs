//! How seed-000's nominal solution moves with the assumptions it does not state.
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::{AnalyticMoonSun, KernelSet};
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::mission::tli::*;
use lunar_targeting::solve::{CorrectorOptions, SolveControl, solve};
use nalgebra::DVector;
use std::sync::Arc;

fn run(label: &str, predictor: &Predictor, epoch: &str, earth_radius: f64, moon_radius: f64) {
    let eph = predictor.ephemeris();
    let mut orbit = CoplanarParkingOrbit::new(EpochTdb::parse(epoch).unwrap(), 300.0, eph).unwrap();
    orbit.earth_radius_km = earth_radius;
    let targets =
        PeriluneTargets { radius_km: Some(1.5 * moon_radius), latitude_deg: Some(3.0), inclination_deg: None };
    let mut prob = SeedTliProblem::new(predictor, orbit, targets.clone(), SeedVariables::DvGamma).unwrap();
    for start in [[3.1034f64, 124.4], [3.1158, 136.9]] {
        let x0 = DVector::from_vec(vec![start[0], start[1].to_radians()]);
        let tol = targets.tolerances(&prob.scaling);
        match solve(&mut prob, &x0, &tol, &CorrectorOptions::default(), &mut SolveControl::default()) {
            Ok(r) if r.converged() => {
                let (_, p) = prob.evaluated_at(&r.x).unwrap();
                println!(
                    "{label:<40} ΔV {:.4} γ {:.2}° inc {:.2}° tof {:.3} d",
                    r.x[0],
                    r.x[1].to_degrees(),
                    p.inclination_deg,
                    p.time_of_flight_s / 86400.0
                )
            }
            Ok(r) => println!("{label:<40} {:?}", r.termination),
            Err(e) => println!("{label:<40} {e}"),
        }
    }
}

fn main() {
    let de = KernelSet::embedded_de421();
    let p = Predictor::new(EphemerisGravity::earth_moon_sun(de.clone()));
    run("baseline (TDB, Re 6378.1363, RM 1737)", &p, "2000-01-11T12:00:00 TDB", 6378.1363, 1737.0);
    run("epoch 12:00 UTC", &p, "2000-01-11T12:00:00 UTC", 6378.1363, 1737.0);
    run("Re = 6371.01 (mean)", &p, "2000-01-11T12:00:00 TDB", 6371.01, 1737.0);
    run("RM = 1737.4", &p, "2000-01-11T12:00:00 TDB", 6378.1363, 1737.4);
    let mut nosun = EphemerisGravity::earth_moon_sun(de.clone());
    nosun.include_sun = false;
    run("no Sun", &Predictor::new(nosun), "2000-01-11T12:00:00 TDB", 6378.1363, 1737.0);
    let mut loose = Predictor::new(EphemerisGravity::earth_moon_sun(de.clone()));
    loose.integrator.relative_tolerance = 1e-8;
    loose.integrator.absolute_tolerance = 1e-8;
    loose.integrator.method = lunar_targeting::propagate::Method::Dopri5;
    run("ode45-like: DOPRI5 tol 1e-8", &loose, "2000-01-11T12:00:00 TDB", 6378.1363, 1737.0);
    run(
        "analytic ephemeris",
        &Predictor::new(EphemerisGravity::earth_moon_sun(Arc::new(AnalyticMoonSun))),
        "2000-01-11T12:00:00 TDB",
        6378.1363,
        1737.0,
    );
    run("epoch 2000-01-11 00:00 TDB", &p, "2000-01-11T00:00:00 TDB", 6378.1363, 1737.0);
}
