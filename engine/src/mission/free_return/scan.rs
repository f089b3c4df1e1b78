//! Sweeps over many free returns, each continued from a solved neighbour: a symmetric family
//! over flyby altitude (Figs. 3.11–3.12), out of the plane when asked, and the latitude–azimuth
//! feasibility map of general free returns at one altitude (Figs. 3.16–3.18). They return data;
//! drawing and files are the caller's.

use super::general::{GeneralSteps, continue_general_to, general_start};
use super::symmetric::{altitude_family, continue_out_of_plane, planar_free_return};
use super::{CrtbpModel, EntryTarget, FlybyGeometry, FreeReturn, FreeReturnError, FreeReturnType, Passage, Symmetry};
use crate::solve::{CorrectorOptions, SolveControl};
use std::sync::atomic::{AtomicBool, Ordering};

/// A family over flyby altitude and where it ended early, if it did.
#[derive(Debug)]
pub struct Family {
    pub members: Vec<FreeReturn>,
    /// Why the family stops before the last altitude (the members up to there are solved).
    pub stopped: Option<FreeReturnError>,
}

/// Type `fr_type` at each of `altitudes_km` (ascending), `angle_deg` out of the plane
/// (azimuth for type 1, latitude for type 2; ignored for type 0). In the plane each member is
/// continued from the last; out of it, each planar member is continued out to the angle, which
/// keeps every member on its own branch. `member` sees each solved member (for progress).
pub fn out_of_plane_family(
    model: &CrtbpModel,
    fr_type: FreeReturnType,
    altitudes_km: &[f64],
    angle_deg: f64,
    eei: &EntryTarget,
    corrector: &CorrectorOptions,
    mut member: impl FnMut(&FreeReturn),
) -> Result<Family, FreeReturnError> {
    let Some(&first_altitude) = altitudes_km.first() else {
        return Ok(Family { members: Vec::new(), stopped: None });
    };
    let planar =
        planar_free_return(model, fr_type, first_altitude, eei, corrector, &mut SolveControl::default(), |_| {})?;
    if angle_deg == 0.0 || fr_type.symmetry == Symmetry::Planar {
        let first = continue_out_of_plane(
            model,
            fr_type,
            &planar,
            angle_deg,
            eei,
            corrector,
            &mut SolveControl::default(),
            |_| {},
        )?;
        let (members, stopped) =
            altitude_family(model, fr_type, &first, altitudes_km, eei, corrector, |_, fr| member(fr));
        return Ok(Family { members, stopped });
    }
    let (planars, mut stopped) =
        altitude_family(model, fr_type.planar(), &planar, altitudes_km, eei, corrector, |_, _| {});
    let mut members = Vec::with_capacity(planars.len());
    for p in planars {
        match continue_out_of_plane(model, fr_type, &p, angle_deg, eei, corrector, &mut SolveControl::default(), |_| {})
        {
            Ok(fr) => {
                member(&fr);
                members.push(fr);
            }
            Err(e) => {
                stopped = Some(e);
                break;
            }
        }
    }
    Ok(Family { members, stopped })
}

/// General free returns over a latitude × azimuth grid at one flyby altitude.
#[derive(Clone, Debug)]
pub struct FeasibilityMap {
    pub altitude_km: f64,
    pub latitudes_deg: Vec<f64>,
    pub azimuths_deg: Vec<f64>,
    /// `cells[i][j]` at (`latitudes_deg[i]`, `azimuths_deg[j]`); `None` where none was reached
    /// (or, when `canceled`, where the sweep had not decided yet).
    pub cells: Vec<Vec<Option<FreeReturn>>>,
    /// The cancel flag stopped the sweep; the cells decided before it are the ones told.
    pub canceled: bool,
}

impl FeasibilityMap {
    pub fn feasible_count(&self) -> usize {
        self.cells.iter().flatten().filter(|c| c.is_some()).count()
    }

    /// One quantity per cell, for plotting.
    pub fn map(&self, f: impl Fn(&FreeReturn) -> f64) -> Vec<Vec<Option<f64>>> {
        self.cells.iter().map(|row| row.iter().map(|c| c.as_ref().map(&f)).collect()).collect()
    }
}

/// A decided cell of a feasibility map: (latitude index, azimuth index) and its free return,
/// `None` where none is reached.
pub type MapCellDecided<'a> = (usize, usize, Option<&'a FreeReturn>);

/// The feasibility map of general free returns at `altitude_km` (circumlunar, flyby
/// flight-path angle free). Rows go outward from the equator, each started at θ = 270° (the
/// planar posigrade azimuth) and swept outward both ways, every cell continued from its
/// neighbour. A cell that cannot be reached ends its direction: the feasible set is taken to be
/// connected along rows and columns through θ = 270°, φ = 0, so islands beyond a gap are not
/// found. `on_cell` sees every cell exactly once, as it is decided: reached, not reached, or
/// beyond a gap in its row or column (told not reached at the gap), in the sweep's order.
///
/// `cancel` is looked at before every continuation and every cell told (so `on_cell` may raise
/// it): once raised, the sweep stops, no further cell is told, and the map comes back with
/// `canceled` set.
#[allow(clippy::too_many_arguments)]
pub fn feasibility_map(
    model: &CrtbpModel,
    altitude_km: f64,
    latitudes_deg: &[f64],
    azimuths_deg: &[f64],
    tli: &EntryTarget,
    eei: &EntryTarget,
    corrector: &CorrectorOptions,
    cancel: Option<&AtomicBool>,
    mut on_cell: impl FnMut(MapCellDecided<'_>),
) -> Result<FeasibilityMap, FreeReturnError> {
    let steps = GeneralSteps::default();
    let at = |lat: f64, az: f64| FlybyGeometry {
        altitude_km,
        latitude_deg: lat,
        azimuth_deg: az,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let (lats, azs) = (latitudes_deg, azimuths_deg);
    let mut map = FeasibilityMap {
        altitude_km,
        latitudes_deg: lats.to_vec(),
        azimuths_deg: azs.to_vec(),
        cells: vec![vec![None; azs.len()]; lats.len()],
        canceled: false,
    };
    let canceled = || cancel.is_some_and(|c| c.load(Ordering::Acquire));
    let control = || SolveControl { cancel, report: None };
    let reach = |from: &FreeReturn, lat: f64, az: f64| {
        continue_general_to(model, from, &at(lat, az), tli, eei, steps, corrector, &mut control())
    };
    // Tells a cell unless the sweep is canceled; false once it is.
    let mut tell = |cell: MapCellDecided<'_>| {
        if canceled() {
            return false;
        }
        on_cell(cell);
        true
    };
    let stopped = |mut map: FeasibilityMap| {
        map.canceled = true;
        Ok(map)
    };
    let start = match general_start(model, tli, eei, corrector, &mut control()) {
        Err(_) if canceled() => return stopped(map),
        start => start?,
    };
    let centre = match reach(&start, 0.0, 270.0) {
        Err(_) if canceled() => return stopped(map),
        centre => centre?,
    };
    let split = lats.iter().position(|&l| l >= 0.0).unwrap_or(lats.len());
    for rows in [(split..lats.len()).collect::<Vec<_>>(), (0..split).rev().collect()] {
        let mut row_start = centre.clone();
        for (n, &i) in rows.iter().enumerate() {
            match reach(&row_start, lats[i], 270.0) {
                Ok(fr) => row_start = fr,
                Err(_) if canceled() => return stopped(map),
                Err(_) => {
                    // This row's start is unreachable, and so is every row beyond it.
                    for &k in &rows[n..] {
                        for j in 0..azs.len() {
                            if !tell((k, j, None)) {
                                return stopped(map);
                            }
                        }
                    }
                    break;
                }
            }
            let split_az = azs.iter().position(|&z| z >= 270.0).unwrap_or(azs.len());
            for cols in [(split_az..azs.len()).collect::<Vec<_>>(), (0..split_az).rev().collect()] {
                let mut from = row_start.clone();
                for (m, &j) in cols.iter().enumerate() {
                    if canceled() {
                        return stopped(map);
                    }
                    match reach(&from, lats[i], azs[j]) {
                        Ok(fr) => {
                            if !tell((i, j, Some(&fr))) {
                                return stopped(map);
                            }
                            map.cells[i][j] = Some(fr.clone());
                            from = fr;
                        }
                        Err(_) if canceled() => return stopped(map),
                        Err(_) => {
                            for &k in &cols[m..] {
                                if !tell((i, k, None)) {
                                    return stopped(map);
                                }
                            }
                            break;
                        }
                    }
                }
            }
        }
    }
    Ok(map)
}
