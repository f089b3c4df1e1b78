use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, solve};
use lunar_targeting::target::tli::*;
use nalgebra::DVector;

fn main() {
    let de = KernelSet::embedded_de421();
    let predictor = Predictor::new(EphemerisGravity::earth_moon_sun(de.clone()));
    let epoch = EpochTdb::parse(&std::env::args().nth(1).unwrap_or("2000-01-11T12:00:00 TDB".into())).unwrap();
    let orbit = CoplanarParkingOrbit::new(epoch, 300.0, de.as_ref()).unwrap();
    println!("hohmann {:.4}", orbit.hohmann_dv_km_s());
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None };
    let mut prob = SeedTliProblem::new(&predictor, orbit, targets.clone(), SeedVariables::DvGamma).unwrap();
    for g in (100..150).step_by(2) {
        let x = DVector::from_vec(vec![3.1034, (g as f64).to_radians()]);
        match prob.predict(&x) {
            Ok(p) => println!(
                "γ {g}: rp {:.1} lat {:.3} inc {:.3} tof {:.3} d",
                p.radius_km,
                p.latitude_deg,
                p.inclination_deg,
                p.time_of_flight_s / 86400.0
            ),
            Err(e) => println!("γ {g}: {e}"),
        }
    }
    for method in CorrectorMethod::ALL {
        for start in [[3.1034f64, 124.4], [3.1158, 136.9]] {
            prob.propagations.set(0);
            let x0 = DVector::from_vec(vec![start[0], start[1].to_radians()]);
            let opts = CorrectorOptions {
                method,
                fd_step: if method == CorrectorMethod::Broyden { 1e-3 } else { 1e-6 },
                ..Default::default()
            };
            let tol = targets.tolerances(&prob.scaling);
            let r = solve(&mut prob, &x0, &tol, &opts, None, &mut |_| {});
            match r {
                Ok(r) => {
                    let p = prob.predict(&r.x).unwrap();
                    println!(
                        "{:>20} from {start:?}: {:?} it {} ev {} → ΔV {:.5} γ {:.3}° rp {:.4} lat {:.5} inc {:.3}",
                        method.name(),
                        r.termination,
                        r.iterations,
                        r.function_evaluations,
                        r.x[0],
                        r.x[1].to_degrees(),
                        p.radius_km,
                        p.latitude_deg,
                        p.inclination_deg
                    )
                }
                Err(e) => println!("{e}"),
            }
        }
    }
}
