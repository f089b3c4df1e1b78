//! A feasibility-map request (`TargetSpec::FeasibilityMap`): general free returns over a flyby
//! latitude × azimuth grid in the CRTBP (seed-001 Figs. 3.16–3.18), the CLI's `free-return
//! map`. The sweep continues every cell from its neighbour, so it runs on one thread, and tells
//! each cell as it decides it; the worker publishes each as a `MapProgress` and raises the cancel
//! flag by its stop rule between two, so a replay stops after the same cell.

use std::sync::atomic::AtomicBool;

use lunar_proto as proto;

use super::engine::{Answer, Engine, JobError};
use crate::mission::free_return::scan::feasibility_map;
use crate::mission::free_return::symmetric::default_corrector;
use crate::mission::free_return::{CrtbpModel, EntryTarget, FreeReturn};
use crate::solve::Termination;

/// A decided cell as the progress stream tells it.
#[derive(Clone, Debug, PartialEq)]
pub struct MapCellReport {
    pub cell_index: usize,
    pub cell_count: usize,
    pub latitude_deg: f64,
    pub azimuth_deg: f64,
    /// `Reached` or `NotReached`.
    pub cell: proto::MapCell,
}

/// A feasibility map as the worker publishes it (without header and id).
#[derive(Clone, Debug, PartialEq)]
pub struct MapAnswer {
    pub flyby_altitude_km: f64,
    pub latitudes: proto::GridAxis,
    pub azimuths: proto::GridAxis,
    /// Latitude-major.
    pub cells: Vec<proto::MapCell>,
}

impl MapAnswer {
    /// A map that never started (canceled while queued): every cell Canceled.
    pub fn canceled(spec: &proto::FeasibilityMapSpec) -> Self {
        let cells = (spec.latitudes.count as usize) * (spec.azimuths.count as usize);
        Self {
            flyby_altitude_km: spec.flyby_altitude_km,
            latitudes: spec.latitudes.clone(),
            azimuths: spec.azimuths.clone(),
            cells: vec![proto::MapCell::Canceled; cells],
        }
    }
}

/// What the wire says of a reached cell: its TLI impulse (rotating-frame reading, as the CLI's
/// map), round trip, solved flyby flight-path angle and inertial EEI speed.
fn reached(model: &CrtbpModel, fr: &FreeReturn) -> proto::MapCell {
    proto::MapCell::Reached {
        tli_impulse_rotating_km_s: fr.tli_impulse_km_s(model),
        round_trip_s: fr.round_trip_s(),
        flyby_flight_path_deg: fr.geometry.flight_path_deg,
        eei_speed_inertial_km_s: fr.eei.inertial_speed_km_s,
    }
}

fn entry(e: &proto::EntrySpec) -> EntryTarget {
    EntryTarget { altitude_km: e.altitude_km, flight_path_deg: e.flight_path_angle_deg }
}

impl Engine {
    /// Sweeps the map of `spec`, telling each decided cell to `on_cell` (which may raise
    /// `cancel`). Canceled, the cells told are kept and the rest are `Canceled`; the map always
    /// comes back with every cell, so a CANCELED result is followed by its grid too.
    pub fn feasibility_map(
        &self,
        spec: &proto::FeasibilityMapSpec,
        cancel: &AtomicBool,
        on_cell: &mut dyn FnMut(&MapCellReport),
    ) -> Result<Answer, JobError> {
        let model = self.targeter().crtbp();
        let (lats, azs) = (spec.latitudes.values_deg(), spec.azimuths.values_deg());
        let cell_count = lats.len() * azs.len();
        let mut answer = MapAnswer::canceled(spec);
        let mut work = (0, 0);
        let map = feasibility_map(
            model,
            spec.flyby_altitude_km,
            &lats,
            &azs,
            &entry(&spec.tli),
            &entry(&spec.eei),
            &default_corrector(),
            Some(cancel),
            |(i, j, fr)| {
                let cell = fr.map_or(proto::MapCell::NotReached, |fr| reached(model, fr));
                if let Some(fr) = fr {
                    work = (work.0 + fr.iterations, work.1 + fr.propagations);
                }
                let cell_index = i * azs.len() + j;
                answer.cells[cell_index] = cell.clone();
                on_cell(&MapCellReport { cell_index, cell_count, latitude_deg: lats[i], azimuth_deg: azs[j], cell });
            },
        )?;
        let count = |pick: fn(&proto::MapCell) -> bool| answer.cells.iter().filter(|c| pick(c)).count();
        let reached_cells = count(|c| matches!(c, proto::MapCell::Reached { .. }));
        let not_reached = count(|c| *c == proto::MapCell::NotReached);
        let note = format!(
            "CRTBP feasibility map {} × {} at a {:.1} km flyby (TLI {:.1} km at {:.2}°, EEI {:.1} km at {:.2}°): {reached_cells} \
             reached, {not_reached} not reached, {} not decided{}; iterations and propagations are the reached cells' final \
             corrector calls",
            lats.len(),
            azs.len(),
            spec.flyby_altitude_km,
            spec.tli.altitude_km,
            spec.tli.flight_path_angle_deg,
            spec.eei.altitude_km,
            spec.eei.flight_path_angle_deg,
            cell_count - reached_cells - not_reached,
            impulse_range(&answer.cells),
        );
        Ok(Answer {
            converged: !map.canceled,
            termination: if map.canceled { Termination::Canceled } else { Termination::Converged },
            iterations: work.0,
            propagations: work.1,
            notes: vec![note],
            perilune: None,
            command: None,
            plan: Vec::new(),
            grid: None,
            map: Some(answer),
        })
    }
}

/// "; TLI impulse … to … m/s (rotating-frame reading)" over the reached cells.
fn impulse_range(cells: &[proto::MapCell]) -> String {
    let impulses = cells.iter().filter_map(|c| match c {
        proto::MapCell::Reached { tli_impulse_rotating_km_s, .. } => Some(*tli_impulse_rotating_km_s),
        _ => None,
    });
    let (lo, hi) = impulses.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
    if lo.is_finite() {
        format!("; TLI impulse {:.3} to {:.3} m/s (rotating-frame reading)", lo * 1e3, hi * 1e3)
    } else {
        String::new()
    }
}
