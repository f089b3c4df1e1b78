//! One step of each Runge–Kutta method: DOP853 and DOPRI5 with their error estimates and
//! continuous extensions (DOP853's computed lazily), the fixed-step methods, and Hairer's
//! starting step. The loop that drives them, the events and the options live in `integrator`.

use super::integrator::{DenseStep, IntegrationError, IntegrationStats, IntegratorOptions, Method, OdeSystem};
use super::tableau::{FixedTableau, dop853, dopri5};
use nalgebra::SVector;

pub(super) struct StepAttempt<const N: usize> {
    pub(super) y_new: SVector<f64, N>,
    pub(super) f_new: SVector<f64, N>,
    pub(super) err: f64,
    pub(super) dense: PendingDense<N>,
}

/// Dense output of an accepted step. DOP853's needs three more stages; they are computed only
/// when something reads the dense output (an event crossing or a trajectory recorder), which
/// saves 3 of 15 evaluations per step otherwise.
pub(super) enum PendingDense<const N: usize> {
    Ready(DenseStep<N>),
    /// The stages live in the integrator's workspace until the next step overwrites them.
    Dop853 {
        t: f64,
        h: f64,
        y: SVector<f64, N>,
    },
}

impl<const N: usize> PendingDense<N> {
    pub(super) fn resolve(
        &mut self,
        system: &mut dyn OdeSystem<N>,
        y_new: &SVector<f64, N>,
        k: &mut [SVector<f64, N>; 16],
        stats: &mut IntegrationStats,
    ) -> Result<DenseStep<N>, IntegrationError> {
        let dense = match self {
            PendingDense::Ready(d) => return Ok(*d),
            PendingDense::Dop853 { t, h, y } => dop853_dense(system, *t, y, y_new, *h, k, stats)?,
        };
        *self = PendingDense::Ready(dense);
        Ok(dense)
    }
}

/// How many leading components the error norm covers.
#[inline]
pub(super) fn controlled(o: &IntegratorOptions, n: usize) -> usize {
    o.error_control_components.map_or(n, |m| m.clamp(1, n))
}

#[inline]
pub(super) fn scale<const N: usize>(
    y: &SVector<f64, N>,
    y_new: &SVector<f64, N>,
    i: usize,
    o: &IntegratorOptions,
) -> f64 {
    o.absolute_tolerance + o.relative_tolerance * y[i].abs().max(y_new[i].abs())
}

/// Hairer's starting step (Solving ODEs I, §II.4), over the error-controlled components only:
/// with `error_control_components = Some(6)` a propagation carrying an STM or tangents then
/// takes exactly the steps of the bare 6-state one.
pub(super) fn initial_step<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    t: f64,
    y: &SVector<f64, N>,
    f: &SVector<f64, N>,
    direction: f64,
    o: &IntegratorOptions,
    stats: &mut IntegrationStats,
) -> Result<f64, IntegrationError> {
    let order = if o.method == Method::Dop853 { 8.0 } else { 5.0 };
    let m = controlled(o, N);
    let (mut d0, mut d1) = (0.0, 0.0);
    for i in 0..m {
        let sk = o.absolute_tolerance + o.relative_tolerance * y[i].abs();
        d0 += (y[i] / sk).powi(2);
        d1 += (f[i] / sk).powi(2);
    }
    let (d0, d1) = ((d0 / m as f64).sqrt(), (d1 / m as f64).sqrt());
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
    h0 = h0.min(o.max_step_s);
    let y1 = y + f * (h0 * direction);
    let f1 = system.derivative(t + h0 * direction, &y1)?;
    stats.function_evaluations += 1;
    let mut d2 = 0.0;
    for i in 0..m {
        let sk = o.absolute_tolerance + o.relative_tolerance * y[i].abs();
        d2 += ((f1[i] - f[i]) / sk).powi(2);
    }
    let d2 = (d2 / m as f64).sqrt() / h0;
    let h1 = if d1.max(d2) <= 1e-15 { (h0 * 1e-3).max(1e-6) } else { (0.01 / d1.max(d2)).powf(1.0 / order) };
    Ok((100.0 * h0).min(h1).min(o.max_step_s) * direction)
}

pub(super) fn step_dop853<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    t: f64,
    y: &SVector<f64, N>,
    f: &SVector<f64, N>,
    h: f64,
    o: &IntegratorOptions,
    k: &mut [SVector<f64, N>; 16],
    stats: &mut IntegrationStats,
) -> Result<StepAttempt<N>, IntegrationError> {
    k[0] = *f;
    for i in 1..12 {
        let mut acc = SVector::<f64, N>::zeros();
        for (j, kj) in k.iter().enumerate().take(i) {
            let a = dop853::A[i][j];
            if a != 0.0 {
                acc += kj * a;
            }
        }
        k[i] = system.derivative(t + dop853::C[i] * h, &(y + acc * h))?;
    }
    stats.function_evaluations += 11;
    let mut incr = SVector::<f64, N>::zeros();
    for (j, kj) in k.iter().enumerate().take(12) {
        if dop853::B[j] != 0.0 {
            incr += kj * dop853::B[j];
        }
    }
    let y_new = y + incr * h;
    // Error: Hairer's combination of the 5th- and 3rd-order estimates.
    let (mut err5, mut err3) = (0.0, 0.0);
    let m = controlled(o, N);
    for i in 0..m {
        let mut e5 = 0.0;
        for (j, kj) in k.iter().enumerate().take(12) {
            e5 += dop853::ER[j] * kj[i];
        }
        let e3 = incr[i] - dop853::BHH[0] * k[0][i] - dop853::BHH[1] * k[8][i] - dop853::BHH[2] * k[11][i];
        let sk = scale(y, &y_new, i, o);
        err5 += (e5 / sk).powi(2);
        err3 += (e3 / sk).powi(2);
    }
    let mut deno = err5 + 0.01 * err3;
    if deno <= 0.0 {
        deno = 1.0;
    }
    let err = h.abs() * err5 * (1.0 / (m as f64 * deno)).sqrt();
    if err > 1.0 {
        // Rejected: neither the new slope nor the dense stages are needed.
        let dense = PendingDense::Ready(DenseStep { t_start_s: t, h_s: h, order7: true, r: [SVector::zeros(); 8] });
        return Ok(StepAttempt { y_new, f_new: SVector::zeros(), err, dense });
    }
    let f_new = system.derivative(t + h, &y_new)?;
    stats.function_evaluations += 1;
    k[12] = f_new;
    Ok(StepAttempt { y_new, f_new, err, dense: PendingDense::Dop853 { t, h, y: *y } })
}

/// DOP853's 7th-order continuous extension (stages 14–16 and the d coefficients).
pub(super) fn dop853_dense<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    t: f64,
    y: &SVector<f64, N>,
    y_new: &SVector<f64, N>,
    h: f64,
    k: &mut [SVector<f64, N>; 16],
    stats: &mut IntegrationStats,
) -> Result<DenseStep<N>, IntegrationError> {
    for i in 13..16 {
        let mut acc = SVector::<f64, N>::zeros();
        for (j, kj) in k.iter().enumerate().take(i) {
            let a = dop853::A[i][j];
            if a != 0.0 {
                acc += kj * a;
            }
        }
        k[i] = system.derivative(t + dop853::C[i] * h, &(y + acc * h))?;
    }
    stats.function_evaluations += 3;
    let mut r = hermite_terms(y, y_new, &k[0], &k[12], h);
    for (row, d) in dop853::D.iter().enumerate() {
        let mut acc = SVector::<f64, N>::zeros();
        for (j, kj) in k.iter().enumerate() {
            if d[j] != 0.0 {
                acc += kj * d[j];
            }
        }
        r[4 + row] = acc * h;
    }
    Ok(DenseStep { t_start_s: t, h_s: h, order7: true, r })
}

pub(super) fn step_dopri5<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    t: f64,
    y: &SVector<f64, N>,
    f: &SVector<f64, N>,
    h: f64,
    o: &IntegratorOptions,
    stats: &mut IntegrationStats,
) -> Result<StepAttempt<N>, IntegrationError> {
    let mut k = [SVector::<f64, N>::zeros(); 7];
    k[0] = *f;
    for i in 1..7 {
        let mut acc = SVector::<f64, N>::zeros();
        for (j, kj) in k.iter().enumerate().take(i) {
            let a = dopri5::A[i][j];
            if a != 0.0 {
                acc += kj * a;
            }
        }
        let yi = y + acc * h;
        k[i] = system.derivative(t + dopri5::C[i] * h, &yi)?;
    }
    stats.function_evaluations += 6;
    let mut incr = SVector::<f64, N>::zeros();
    for (j, kj) in k.iter().enumerate().take(6) {
        incr += kj * dopri5::A[6][j];
    }
    let y_new = y + incr * h;
    let f_new = k[6];
    let mut err = 0.0;
    let m = controlled(o, N);
    for i in 0..m {
        let mut e = 0.0;
        for (j, kj) in k.iter().enumerate() {
            e += dopri5::E[j] * kj[i];
        }
        err += (h * e / scale(y, &y_new, i, o)).powi(2);
    }
    let err = (err / m as f64).sqrt();
    let mut r = hermite_terms(y, &y_new, f, &f_new, h);
    let mut acc = SVector::<f64, N>::zeros();
    for (j, kj) in k.iter().enumerate() {
        if dopri5::D[j] != 0.0 {
            acc += kj * dopri5::D[j];
        }
    }
    r[4] = acc * h;
    Ok(StepAttempt {
        y_new,
        f_new,
        err,
        dense: PendingDense::Ready(DenseStep { t_start_s: t, h_s: h, order7: false, r }),
    })
}

pub(super) fn step_fixed<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    tab: &FixedTableau,
    t: f64,
    y: &SVector<f64, N>,
    f: &SVector<f64, N>,
    h: f64,
    stats: &mut IntegrationStats,
) -> Result<StepAttempt<N>, IntegrationError> {
    let mut k = [SVector::<f64, N>::zeros(); 6];
    k[0] = *f;
    for i in 1..tab.c.len() {
        let mut acc = SVector::<f64, N>::zeros();
        for (j, a) in tab.a[i].iter().enumerate() {
            if *a != 0.0 {
                acc += k[j] * *a;
            }
        }
        k[i] = system.derivative(t + tab.c[i] * h, &(y + acc * h))?;
        stats.function_evaluations += 1;
    }
    let mut incr = SVector::<f64, N>::zeros();
    for (j, b) in tab.b.iter().enumerate() {
        incr += k[j] * *b;
    }
    let y_new = y + incr * h;
    let f_new = system.derivative(t + h, &y_new)?;
    stats.function_evaluations += 1;
    // Cubic Hermite dense output from the end values and slopes.
    let r = hermite_terms(y, &y_new, f, &f_new, h);
    Ok(StepAttempt {
        y_new,
        f_new,
        err: 0.0,
        dense: PendingDense::Ready(DenseStep { t_start_s: t, h_s: h, order7: false, r }),
    })
}

/// The first four terms of every dense output here: the cubic Hermite interpolant through
/// (y, h f) and (y_new, h f_new), in Hairer's nested form.
pub(super) fn hermite_terms<const N: usize>(
    y: &SVector<f64, N>,
    y_new: &SVector<f64, N>,
    f: &SVector<f64, N>,
    f_new: &SVector<f64, N>,
    h: f64,
) -> [SVector<f64, N>; 8] {
    let ydiff = y_new - y;
    let bspl = f * h - ydiff;
    let mut r = [SVector::<f64, N>::zeros(); 8];
    r[0] = *y;
    r[1] = ydiff;
    r[2] = bspl;
    r[3] = ydiff - f_new * h - bspl;
    r
}
