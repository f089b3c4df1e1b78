//! How `request` prints an exchange: the acknowledgement, telemetry, result, burn, plan, a
//! scan's grid and a feasibility map, as text or (`--json`) as one JSON document.

use std::io::Write;

use anyhow::Result;
use lunar_proto as proto;
use lunar_targeting::bus::client::Exchange;

pub fn print_exchange(request: &proto::TargetRequest, ex: &Exchange, json: bool) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if json {
        let v = serde_json::json!({
            "request": request,
            "ack": ex.ack,
            "telemetry": ex.telemetry,
            "result": ex.result,
            "burn": ex.burn,
            "plan": ex.plan,
            "progress": ex.progress,
            "grid": ex.grid,
            "map_progress": ex.map_progress,
            "map": ex.map,
            "signatures": ex.signatures,
            "verified": ex.verified.as_ref().map(|v| match v {
                Ok(n) => serde_json::json!({ "ok": n }),
                Err(e) => serde_json::json!({ "error": e }),
            }),
            "rejected_before_an_id_could_be_read": ex.unread_rejection,
        });
        writeln!(out, "{}", serde_json::to_string_pretty(&v)?)?;
        return Ok(());
    }
    if let Some(e) = &ex.unread_rejection {
        writeln!(out, "rejected before an id could be read: {} {}", e.code, e.message)?;
    }
    if let Some(ack) = &ex.ack {
        let field = ack.field.as_deref().map(|f| format!(" [{f}]")).unwrap_or_default();
        if ack.status == proto::AckStatus::Accepted {
            writeln!(out, "ack     {}: Accepted", ack.request_id)?;
        } else {
            writeln!(out, "ack     {}: {:?}{field} {}", ack.request_id, ack.status, ack.message)?;
        }
    }
    if let Some(r) = &ex.result {
        writeln!(
            out,
            "result  {:?}: {} ({} iterations, {} propagations)",
            r.state, r.message, r.iterations, r.propagations
        )?;
        if let Some(p) = &r.perilune {
            writeln!(
                out,
                "perilune  epoch {:.3} s TDB  r_p {:.3} km  latitude {:.4}°  inclination {:.4}°",
                p.epoch_tdb_s, p.radius_km, p.latitude_deg, p.inclination_deg
            )?;
        }
    }
    let duplicate = ex.ack.as_ref().is_some_and(|a| a.status == proto::AckStatus::Duplicate);
    if ex.plan.is_none() && duplicate && ex.succeeded() {
        writeln!(out, "burns   (published once, for the first request with this id; a DUPLICATE never repeats them)")?;
    }
    if let Some(b) = &ex.burn {
        let norm = b.dv_icrf_km_s.iter().map(|x| x * x).sum::<f64>().sqrt();
        // Below the printed precision a component is shown as 0, not as "-0.000000".
        let shown = |v: [f64; 3]| v.map(|x| if x.abs() < 5e-7 { 0.0 } else { x });
        let ([i0, i1, i2], [v0, v1, v2]) = (shown(b.dv_icrf_km_s), shown(b.dv_vnc_km_s));
        writeln!(
            out,
            "burn    {}: ignition {:.3} s TDB  |ΔV| {norm:.6} km/s  ICRF [{i0:.6}, {i1:.6}, {i2:.6}]  VNC [{v0:.6}, {v1:.6}, {v2:.6}]",
            b.vehicle, b.ignition_epoch_tdb_s,
        )?;
    }
    // A one-burn plan repeats the burn line above.
    if let Some(p) = ex.plan.as_ref().filter(|p| ex.burn.is_none() || p.burns.len() > 1) {
        print_plan(&mut out, p)?;
    }
    match &ex.verified {
        Some(Ok(n)) => writeln!(out, "signed  {n} messages verified (Ed25519, the daemon's key)")?,
        Some(Err(e)) => writeln!(out, "signed  NOT VERIFIED: {e}: do not execute these burns")?,
        None => {}
    }
    if let Some(g) = &ex.grid {
        print_grid(&mut out, g)?;
    }
    if let Some(m) = &ex.map {
        print_map(&mut out, m)?;
    }
    Ok(())
}

/// A decided map cell in a few words; its TLI impulse is the CRTBP rotating-frame reading.
pub fn map_cell_text(c: &proto::MapCell) -> String {
    match c {
        proto::MapCell::Reached { tli_impulse_rotating_km_s, round_trip_s, flyby_flight_path_deg, .. } => format!(
            "TLI impulse {:.3} m/s (rotating frame), round trip {:.3} d, flyby flight-path angle {:.3}°",
            tli_impulse_rotating_km_s * 1e3,
            round_trip_s / 86_400.0,
            flyby_flight_path_deg
        ),
        proto::MapCell::NotReached => "not reached".into(),
        proto::MapCell::Canceled => "canceled".into(),
    }
}

/// The map as a table: a row per latitude, a column per azimuth, the TLI impulse in m/s
/// (rotating-frame reading; "." not reached, "-" canceled).
fn print_map(out: &mut impl Write, m: &proto::FeasibilityGrid) -> Result<()> {
    let (lats, azs) = (m.latitudes.values_deg(), m.azimuths.values_deg());
    writeln!(
        out,
        "map     TLI impulse m/s (rotating-frame reading) at a {} km flyby, a row per latitude, a column per azimuth (. not reached, - canceled)",
        m.flyby_altitude_km
    )?;
    write!(out, "{:>8}", "φ \\ θ")?;
    for z in &azs {
        write!(out, " {z:>7}")?;
    }
    writeln!(out)?;
    for (i, lat) in lats.iter().enumerate() {
        write!(out, "{lat:>8}")?;
        for j in 0..azs.len() {
            let cell = match m.cells.get(i * azs.len() + j) {
                Some(proto::MapCell::Reached { tli_impulse_rotating_km_s, .. }) => {
                    format!("{:.1}", tli_impulse_rotating_km_s * 1e3)
                }
                Some(proto::MapCell::NotReached) => ".".into(),
                Some(proto::MapCell::Canceled) | None => "-".into(),
            };
            write!(out, " {cell:>7}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}

/// The grid as a table: a row per inclination, a column per node longitude, Σ|ΔV| in m/s
/// ("x" failed, "-" canceled), then the failure reasons.
fn print_grid(out: &mut impl Write, g: &proto::ScanGrid) -> Result<()> {
    let (nodes, incs) = (g.node_longitudes.values_deg(), g.inclinations.values_deg());
    writeln!(out, "grid    Σ|ΔV| m/s, a row per inclination, a column per node longitude (x failed, - canceled)")?;
    write!(out, "{:>8}", "i \\ Ω")?;
    for n in &nodes {
        write!(out, " {n:>7}")?;
    }
    writeln!(out)?;
    for (j, i) in incs.iter().enumerate() {
        write!(out, "{i:>8}")?;
        for k in 0..nodes.len() {
            let cell = match g.cells.get(k * incs.len() + j) {
                Some(proto::CellOutcome::Solved { total_dv_km_s }) => format!("{:.1}", total_dv_km_s * 1e3),
                Some(proto::CellOutcome::Failed { .. }) => "x".into(),
                Some(proto::CellOutcome::Canceled) | None => "-".into(),
            };
            write!(out, " {cell:>7}")?;
        }
        writeln!(out)?;
    }
    for (k, r) in g.reasons.iter().enumerate() {
        writeln!(out, "  reason {k}: {r}")?;
    }
    Ok(())
}

fn print_plan(out: &mut impl Write, p: &proto::BurnPlan) -> Result<()> {
    let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let total_km_s: f64 = p.burns.iter().map(|b| norm(&b.dv_km_s)).sum();
    writeln!(
        out,
        "plan    {}: {} of {} burns, Σ|ΔV| {:.3} m/s",
        p.vehicle,
        p.burns.len(),
        p.burn_count,
        total_km_s * 1e3
    )?;
    for b in &p.burns {
        let epoch = b.epoch_tdb_s.map_or("no calendar (CRTBP)".to_string(), |t| format!("{t:.3} s TDB"));
        let from_tli = b.time_from_tli_s.map_or("-".to_string(), |t| format!("{:.4} d", t / 86_400.0));
        let d = &b.dv_km_s;
        writeln!(
            out,
            "  {} {:<6} {epoch}  TLI + {from_tli}  |ΔV| {:8.3} m/s  {:?} [{:.6}, {:.6}, {:.6}] km/s",
            b.index,
            b.label,
            norm(d) * 1e3,
            b.frame,
            d[0],
            d[1],
            d[2]
        )?;
        if let Some(f) = &b.finite {
            let proto::Steering::Linear {
                right_ascension_rad,
                declination_rad,
                right_ascension_rate_rad_s,
                declination_rate_rad_s,
            } = f.steering;
            writeln!(
                out,
                "           finite: start {:.3} s TDB, {:.2} s at {:.0} N, Isp {:.1} s; α {:.4}° + {:.3e}°/s, β {:.4}° + {:.3e}°/s; mass {:.1} → {:.1} kg",
                f.start_epoch_tdb_s,
                f.duration_s,
                f.thrust_n,
                f.specific_impulse_s,
                right_ascension_rad.to_degrees(),
                right_ascension_rate_rad_s.to_degrees(),
                declination_rad.to_degrees(),
                declination_rate_rad_s.to_degrees(),
                f.mass_before_kg,
                f.mass_after_kg
            )?;
        }
    }
    Ok(())
}
