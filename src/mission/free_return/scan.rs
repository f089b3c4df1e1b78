//! Sweeps over many free returns, each continued from a solved neighbour: a symmetric family
//! over flyby altitude (Figs. 3.11–3.12), out of the plane when asked, and the latitude–azimuth
//! feasibility map of general free returns at one altitude (Figs. 3.16–3.18). They return data;
//! drawing and files are the caller's.

use super::general::{GeneralSteps, continue_general_to, general_start};
use super::symmetric::{altitude_family, continue_out_of_plane, planar_free_return};
use super::{CrtbpModel, EntryTarget, FlybyGeometry, FreeReturn, FreeReturnError, FreeReturnType, Passage, Symmetry};
use crate::solve::{CorrectorOptions, SolveControl};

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
    /// `cells[i][j]` at (`latitudes_deg[i]`, `azimuths_deg[j]`); `None` where none was reached.
    pub cells: Vec<Vec<Option<FreeReturn>>>,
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

/// The feasibility map of general free returns at `altitude_km` (circumlunar, flyby
/// flight-path angle free). Rows go outward from the equator, each started at θ = 270° (the
/// planar posigrade azimuth) and swept outward both ways, every cell continued from its
/// neighbour. A cell that cannot be reached ends its direction: the feasible set is taken to be
/// connected along rows and columns through θ = 270°, φ = 0, so islands beyond a gap are not
/// found. `cells_done(n)` counts cells as they are decided (reached, or skipped with their row).
#[allow(clippy::too_many_arguments)]
pub fn feasibility_map(
    model: &CrtbpModel,
    altitude_km: f64,
    latitudes_deg: &[f64],
    azimuths_deg: &[f64],
    tli: &EntryTarget,
    eei: &EntryTarget,
    corrector: &CorrectorOptions,
    mut cells_done: impl FnMut(usize),
) -> Result<FeasibilityMap, FreeReturnError> {
    let steps = GeneralSteps::default();
    let at = |lat: f64, az: f64| FlybyGeometry {
        altitude_km,
        latitude_deg: lat,
        azimuth_deg: az,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let start = general_start(model, tli, eei, corrector, &mut SolveControl::default())?;
    let centre =
        continue_general_to(model, &start, &at(0.0, 270.0), tli, eei, steps, corrector, &mut SolveControl::default())?;
    let (lats, azs) = (latitudes_deg, azimuths_deg);
    let mut cells: Vec<Vec<Option<FreeReturn>>> = vec![vec![None; azs.len()]; lats.len()];
    let split = lats.iter().position(|&l| l >= 0.0).unwrap_or(lats.len());
    for rows in [(split..lats.len()).collect::<Vec<_>>(), (0..split).rev().collect()] {
        let mut row_start = centre.clone();
        for i in rows {
            match continue_general_to(
                model,
                &row_start,
                &at(lats[i], 270.0),
                tli,
                eei,
                steps,
                corrector,
                &mut SolveControl::default(),
            ) {
                Ok(fr) => row_start = fr,
                Err(_) => {
                    cells_done(azs.len());
                    break;
                }
            }
            let split_az = azs.iter().position(|&z| z >= 270.0).unwrap_or(azs.len());
            for cols in [(split_az..azs.len()).collect::<Vec<_>>(), (0..split_az).rev().collect()] {
                let mut from = row_start.clone();
                for j in cols {
                    cells_done(1);
                    match continue_general_to(
                        model,
                        &from,
                        &at(lats[i], azs[j]),
                        tli,
                        eei,
                        steps,
                        corrector,
                        &mut SolveControl::default(),
                    ) {
                        Ok(fr) => {
                            cells[i][j] = Some(fr.clone());
                            from = fr;
                        }
                        Err(_) => break,
                    }
                }
            }
        }
    }
    Ok(FeasibilityMap { altitude_km, latitudes_deg: lats.to_vec(), azimuths_deg: azs.to_vec(), cells })
}
