use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, solve};
use lunar_targeting::target::tli::*;
use nalgebra::DVector;
fn main() {
    let de = KernelSet::embedded_de421();
    let p = Predictor::new(EphemerisGravity::earth_moon_sun(de.clone()));
    let orbit =
        CoplanarParkingOrbit::new(EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap(), 300.0, de.as_ref()).unwrap();
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None };
    let mut problem = SeedTliProblem::new(&p, orbit, targets.clone(), SeedVariables::DvGamma).unwrap();
    let tol = targets.tolerances(&problem.scaling);
    let s1: f64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let x0 = DVector::from_vec(vec![3.104093 * (1.0 + 0.001 * s1), 125.8484f64.to_radians() * (1.0 + 0.001 * s1)]);
    let step: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0.01);
    let opts = CorrectorOptions { method: CorrectorMethod::Broyden, fd_step: step, ..Default::default() };
    let r = solve(&mut problem, &x0, &tol, &opts, None, &mut |it| println!("{it:?}")).unwrap();
    println!("{:?} {:?}", r.termination, r.x);
}
