//! The layout of the LOI's multiple-shooting NLP, shared by the CRTBP problem
//! ([`super::problem`]) and the DE421 one (`ephemeris::problem`): which variable and which row
//! sits where, the solver's units, and the cost with its gradient. Nothing here knows a model.

use nalgebra::{DMatrix, SVector, Vector3};

pub(in crate::mission::loi) type State = SVector<f64, 6>;

// The solver's units (10⁴ s, 10³ km, 0.1 km/s): one unit of velocity is one of length per unit
// of time, so the equations keep their form.
pub(in crate::mission::loi) const TIME_UNIT_S: f64 = 1.0e4;
pub(in crate::mission::loi) const LENGTH_UNIT_KM: f64 = 1.0e3;
pub(in crate::mission::loi) const SPEED_UNIT_KM_S: f64 = LENGTH_UNIT_KM / TIME_UNIT_S;
/// |Δv| is smoothed as √(|Δv|² + ε²) so that the cost has a gradient at a zero burn (LOI-0
/// starts at zero); ε = 1 mm/s moves the cost by at most 4 mm/s.
pub(in crate::mission::loi) const DV_SMOOTHING_KM_S: f64 = 1.0e-6;
pub(in crate::mission::loi) const DAY_S: f64 = 86_400.0;

// Variables: t_R, t₀…t₃, Δv₀…Δv₃, x₁⁻ (Moon-centred position, velocity), x₂⁻; with a flyby,
// then h, φ, v (3), t_TLI, t_EEI (Eq. 5.139's free-return parameters).
pub(in crate::mission::loi) const T_R: usize = 0;
pub(in crate::mission::loi) const fn t_index(k: usize) -> usize {
    1 + k
}
pub(in crate::mission::loi) const fn dv_index(k: usize) -> usize {
    5 + 3 * k
}
pub(in crate::mission::loi) const NODE1: usize = 17;
pub(in crate::mission::loi) const NODE2: usize = 23;
pub(in crate::mission::loi) const LOI_VARIABLES: usize = 29;
pub(in crate::mission::loi) const H: usize = 29;
pub(in crate::mission::loi) const PHI: usize = 30;
pub(in crate::mission::loi) const V_FLYBY: usize = 31;
pub(in crate::mission::loi) const T_TLI: usize = 34;
pub(in crate::mission::loi) const T_EEI: usize = 35;
pub(in crate::mission::loi) const FLYBY_VARIABLES: usize = 36;

// Rows: E₁, E₂, E₃ (6 each), Eq. 5.68's inequalities in Table 5.2's order; with a flyby, then
// h_TLI, γ_TLI, the round trip, h_EEI, γ_EEI (Eq. 5.141, the ranges as row bounds).
pub(in crate::mission::loi) const INEQUALITY_ROW: usize = 18;
pub(in crate::mission::loi) const PERILUNE_ROW: usize = 24;
pub(in crate::mission::loi) const LOI_ROWS: usize = 25;
pub(in crate::mission::loi) const TLI_ALTITUDE_ROW: usize = 25;
pub(in crate::mission::loi) const TLI_FLIGHT_PATH_ROW: usize = 26;
pub(in crate::mission::loi) const ROUND_TRIP_ROW: usize = 27;
pub(in crate::mission::loi) const EEI_ALTITUDE_ROW: usize = 28;
pub(in crate::mission::loi) const EEI_FLIGHT_PATH_ROW: usize = 29;
/// TLI to the LLO epoch, (t_R − t_TLI) − t₀ (free unless a limit is given).
pub(in crate::mission::loi) const TLI_TO_LLO_ROW: usize = 30;
pub(in crate::mission::loi) const FLYBY_ROWS: usize = 31;

/// h_FR ≥ h_MIN (Eq. 6.4): the DE421 problem's extra row, after the flyby rows.
pub(in crate::mission::loi) const FLYBY_PERIAPSIS_ROW: usize = FLYBY_ROWS;

/// The unit of variable j in the layout (10⁴ s, 10³ km, 0.1 km/s, radians), the CRTBP's and
/// the DE421 problem's alike.
pub(in crate::mission::loi) fn layout_variable_scale(j: usize) -> f64 {
    match j {
        0..=4 | T_TLI | T_EEI => TIME_UNIT_S,
        NODE1..LOI_VARIABLES if (j - NODE1) % 6 < 3 => LENGTH_UNIT_KM,
        H => LENGTH_UNIT_KM,
        PHI => 1.0,
        _ => SPEED_UNIT_KM_S,
    }
}

/// The unit of row i in the layout.
pub(in crate::mission::loi) fn layout_row_scale(i: usize) -> f64 {
    match i {
        0..=17 if i % 6 < 3 => LENGTH_UNIT_KM,
        0..=17 => SPEED_UNIT_KM_S,
        PERILUNE_ROW | TLI_ALTITUDE_ROW | EEI_ALTITUDE_ROW | FLYBY_PERIAPSIS_ROW => LENGTH_UNIT_KM,
        TLI_FLIGHT_PATH_ROW | EEI_FLIGHT_PATH_ROW => 1.0,
        _ => TIME_UNIT_S,
    }
}

/// Writes the LOI block of the layout (t_R, t₀…t₃, Δv₀…Δv₃, the two nodes) in physical units.
pub(in crate::mission::loi) fn pack_loi_block(
    x: &mut [f64],
    t_r_s: f64,
    times_s: &[f64; 4],
    dv_km_s: &[Vector3<f64>; 4],
    nodes: [&State; 2],
) {
    x[T_R] = t_r_s;
    for k in 0..4 {
        x[t_index(k)] = times_s[k];
        for i in 0..3 {
            x[dv_index(k) + i] = dv_km_s[k][i];
        }
    }
    for i in 0..6 {
        x[NODE1 + i] = nodes[0][i];
        x[NODE2 + i] = nodes[1][i];
    }
}

/// J = Σ √(|Δvᵢ|² + ε²) (Eq. 5.65 smoothed), in the solver's units.
pub(in crate::mission::loi) fn smoothed_cost(dv_km_s: &[Vector3<f64>; 4]) -> f64 {
    dv_km_s.iter().map(|dv| (dv.norm_squared() + DV_SMOOTHING_KM_S.powi(2)).sqrt()).sum::<f64>() / SPEED_UNIT_KM_S
}

/// ∇J and the Jacobian in the solver's units: `d` is ∂c/∂x in physical units, scaled by each
/// variable's and row's unit.
pub(in crate::mission::loi) fn scaled_derivatives(
    dv_km_s: &[Vector3<f64>; 4],
    d: &DMatrix<f64>,
    variable_scale: impl Fn(usize) -> f64,
    row_scale: impl Fn(usize) -> f64,
    g: &mut [f64],
    jac: &mut [f64],
) {
    let (m, n) = d.shape();
    for i in 0..m {
        for j in 0..n {
            jac[i * n + j] = d[(i, j)] * variable_scale(j) / row_scale(i);
        }
    }
    g.fill(0.0);
    for (k, dv) in dv_km_s.iter().enumerate() {
        let norm = (dv.norm_squared() + DV_SMOOTHING_KM_S.powi(2)).sqrt();
        for i in 0..3 {
            g[dv_index(k) + i] = dv[i] / norm * variable_scale(dv_index(k) + i) / SPEED_UNIT_KM_S;
        }
    }
}
