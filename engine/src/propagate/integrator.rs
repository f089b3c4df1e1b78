//! Explicit Runge–Kutta integration with error control, dense output and event location.
//!
//! One loop serves every method: adaptive DOP853 and DOPRI5 (Hairer's step-size control and
//! starting step), and the fixed-step RK1–RK5. After every accepted step the event functions
//! are evaluated; a sign change in the requested direction is located on the step's dense
//! output (Illinois method) to `event_time_tolerance_s`. Integration may run backward
//! (`t_final < t_start`). Nothing here reads a clock or allocates per step.

use super::step::{StepAttempt, initial_step, step_dop853, step_dopri5, step_fixed};
use super::tableau::{self, FixedTableau};
use crate::astro::forces::DynamicsError;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// y' = f(t, y).
pub trait OdeSystem<const N: usize> {
    fn derivative(&mut self, t: f64, y: &SVector<f64, N>) -> Result<SVector<f64, N>, DynamicsError>;
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Dormand–Prince 8(5,3), adaptive, 7th-order dense output.
    Dop853,
    /// Dormand–Prince 5(4), adaptive, 4th-order dense output (MATLAB's ode45).
    Dopri5,
    /// Fixed-step RK of order 1–5 (MATLAB's ode1–ode5), cubic Hermite dense output.
    Rk1,
    Rk2,
    Rk3,
    Rk4,
    Rk5,
}

impl Method {
    pub fn is_adaptive(self) -> bool {
        matches!(self, Method::Dop853 | Method::Dopri5)
    }
    pub fn name(self) -> &'static str {
        match self {
            Method::Dop853 => "dop853",
            Method::Dopri5 => "dopri5",
            Method::Rk1 => "rk1",
            Method::Rk2 => "rk2",
            Method::Rk3 => "rk3",
            Method::Rk4 => "rk4",
            Method::Rk5 => "rk5",
        }
    }
    fn fixed_tableau(self) -> Option<&'static FixedTableau> {
        match self {
            Method::Rk1 => Some(&tableau::RK1),
            Method::Rk2 => Some(&tableau::RK2),
            Method::Rk3 => Some(&tableau::RK3),
            Method::Rk4 => Some(&tableau::RK4),
            Method::Rk5 => Some(&tableau::RK5),
            _ => None,
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "dop853" => Method::Dop853,
            "dopri5" | "ode45" | "rk45" => Method::Dopri5,
            "rk1" | "ode1" | "euler" => Method::Rk1,
            "rk2" | "ode2" | "heun" => Method::Rk2,
            "rk3" | "ode3" => Method::Rk3,
            "rk4" | "ode4" => Method::Rk4,
            "rk5" | "ode5" => Method::Rk5,
            other => return Err(format!("unknown integrator {other:?} (dop853, dopri5, rk1..rk5)")),
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntegratorOptions {
    pub method: Method,
    pub relative_tolerance: f64,
    pub absolute_tolerance: f64,
    /// Step of the fixed-step methods (s); the last step is shortened to land on t_final.
    pub fixed_step_s: f64,
    /// First trial step of the adaptive methods; `None` = Hairer's estimate.
    pub initial_step_s: Option<f64>,
    pub max_step_s: f64,
    pub max_steps: usize,
    pub event_time_tolerance_s: f64,
    /// Error control on the first `m` components only (e.g. 6: the state, not its STM);
    /// `None` controls them all.
    pub error_control_components: Option<usize>,
}

impl Default for IntegratorOptions {
    fn default() -> Self {
        Self {
            method: Method::Dop853,
            relative_tolerance: 1e-12,
            absolute_tolerance: 1e-12,
            fixed_step_s: 60.0,
            initial_step_s: None,
            max_step_s: f64::INFINITY,
            max_steps: 1_000_000,
            event_time_tolerance_s: 1e-7,
            error_control_components: None,
        }
    }
}

impl IntegratorOptions {
    pub fn adaptive(method: Method, tolerance: f64) -> Self {
        Self { method, relative_tolerance: tolerance, absolute_tolerance: tolerance, ..Self::default() }
    }
    pub fn fixed(method: Method, step_s: f64) -> Self {
        Self { method, fixed_step_s: step_s, ..Self::default() }
    }
}

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IntegrationError {
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    #[error("invalid integrator option: {0}")]
    InvalidOption(String),
    #[error("initial state or time is not finite")]
    NonFiniteInput,
    #[error("step size underflow at t = {t_s} s (h = {h_s} s): the problem is too stiff or singular here")]
    StepSizeUnderflow { t_s: f64, h_s: f64 },
    #[error("more than {max_steps} steps before reaching t = {t_final_s} s (stopped at t = {t_s} s)")]
    TooManySteps { max_steps: usize, t_s: f64, t_final_s: f64 },
}

/// Work done by one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IntegrationStats {
    pub accepted_steps: u64,
    pub rejected_steps: u64,
    pub function_evaluations: u64,
}

/// Which way an event function must cross zero, in increasing time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Crossing {
    Rising,
    Falling,
    Either,
}

/// g(t, state): an event is a zero of g crossed in `direction`. Only the first six components
/// (position, velocity) are shown to event functions.
pub trait EventFunction {
    fn name(&self) -> &str;
    fn value(&mut self, t: f64, state: &SVector<f64, 6>) -> Result<f64, DynamicsError>;
    fn direction(&self) -> Crossing;
    /// Stop the integration at this event.
    fn terminal(&self) -> bool;
    /// Whether a located zero counts (e.g. a perilune only far from the Earth). Rejected zeros
    /// are skipped without a trace.
    fn accept(&mut self, _t: f64, _state: &SVector<f64, 6>) -> Result<bool, DynamicsError> {
        Ok(true)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct EventOccurrence<const N: usize> {
    /// Index into the event list given to the integrator.
    pub event_index: usize,
    pub name: String,
    pub t_s: f64,
    pub y: SVector<f64, N>,
}

/// Dense output of one accepted step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseStep<const N: usize> {
    pub t_start_s: f64,
    pub h_s: f64,
    pub(super) order7: bool,
    pub(super) r: [SVector<f64, N>; 8],
}

impl<const N: usize> DenseStep<N> {
    pub fn t_end_s(&self) -> f64 {
        self.t_start_s + self.h_s
    }

    /// State at `t` inside the step.
    pub fn at(&self, t: f64) -> SVector<f64, N> {
        let s = (t - self.t_start_s) / self.h_s;
        let s1 = 1.0 - s;
        let r = &self.r;
        if self.order7 {
            r[0] + (r[1] + (r[2] + (r[3] + (r[4] + (r[5] + (r[6] + r[7] * s) * s1) * s) * s1) * s) * s1) * s
        } else {
            r[0] + (r[1] + (r[2] + (r[3] + r[4] * s1) * s) * s1) * s
        }
    }
}

/// Result of one integration.
#[derive(Clone, Debug)]
pub struct Solution<const N: usize> {
    pub t_s: f64,
    pub y: SVector<f64, N>,
    pub stats: IntegrationStats,
    pub events: Vec<EventOccurrence<N>>,
    /// The index of the terminal event that stopped the integration, if one did.
    pub stopped_by_event: Option<usize>,
}

fn head6<const N: usize>(y: &SVector<f64, N>) -> SVector<f64, 6> {
    SVector::<f64, 6>::from_fn(|i, _| y[i])
}

/// Integrates from (t0, y0) toward t_final, stopping early at a terminal event. `on_step` sees
/// every accepted step's dense output (to record a trajectory).
pub fn integrate<const N: usize>(
    system: &mut dyn OdeSystem<N>,
    t0: f64,
    y0: &SVector<f64, N>,
    t_final: f64,
    options: &IntegratorOptions,
    events: &mut [&mut dyn EventFunction],
    mut on_step: Option<&mut dyn FnMut(&DenseStep<N>)>,
) -> Result<Solution<N>, IntegrationError> {
    assert!(N >= 6, "event functions read position and velocity");
    if !t0.is_finite() || !t_final.is_finite() || y0.iter().any(|v| !v.is_finite()) {
        return Err(IntegrationError::NonFiniteInput);
    }
    validate(options)?;
    let mut stats = IntegrationStats::default();
    let mut found: Vec<EventOccurrence<N>> = Vec::new();
    let direction = if t_final >= t0 { 1.0 } else { -1.0 };
    let mut t = t0;
    let mut y = *y0;
    let mut f = system.derivative(t, &y)?;
    stats.function_evaluations += 1;
    let head = head6(&y);
    let mut g_prev: Vec<f64> = Vec::with_capacity(events.len());
    for e in events.iter_mut() {
        g_prev.push(e.value(t, &head)?);
    }
    if t == t_final {
        return Ok(Solution { t_s: t, y, stats, events: found, stopped_by_event: None });
    }

    let adaptive = options.method.is_adaptive();
    let (mut h, fixed_steps) = if adaptive {
        let h = match options.initial_step_s {
            Some(h) => h.abs().min(options.max_step_s) * direction,
            None => initial_step(system, t, &y, &f, direction, options, &mut stats)?,
        };
        (h, 0u64)
    } else {
        let n = ((t_final - t0).abs() / options.fixed_step_s).ceil().max(1.0);
        ((t_final - t0) / n, n as u64)
    };
    let mut err_old: f64 = 1e-4;
    // DOP853 stages, reused every step (and read by the lazy dense output).
    let mut work = [SVector::<f64, N>::zeros(); 16];
    let mut rejected_last = false;
    let mut steps: u64 = 0;
    // Event values at the end of the step, swapped with `g_prev` (no allocation per step).
    let mut g_new_all: Vec<f64> = Vec::with_capacity(events.len());

    loop {
        if steps as usize >= options.max_steps {
            return Err(IntegrationError::TooManySteps { max_steps: options.max_steps, t_s: t, t_final_s: t_final });
        }
        let last_fixed = !adaptive && steps + 1 == fixed_steps;
        if adaptive {
            if (t + h - t_final) * direction > 0.0 {
                h = t_final - t;
            }
            if h.abs() <= 16.0 * f64::EPSILON * t.abs().max(1.0) {
                return Err(IntegrationError::StepSizeUnderflow { t_s: t, h_s: h });
            }
        }
        let attempt = match options.method {
            Method::Dop853 => step_dop853(system, t, &y, &f, h, options, &mut work, &mut stats)?,
            Method::Dopri5 => step_dopri5(system, t, &y, &f, h, options, &mut stats)?,
            m => step_fixed(system, m.fixed_tableau().expect("fixed method"), t, &y, &f, h, &mut stats)?,
        };
        let StepAttempt { y_new, f_new, err, mut dense } = attempt;
        if adaptive && err > 1.0 {
            stats.rejected_steps += 1;
            let (alpha, _) = controller(options.method);
            let fac = (0.9 * err.powf(-alpha)).max(step_ratio_bounds(options.method).0);
            h *= fac;
            rejected_last = true;
            continue;
        }
        // Accepted.
        steps += 1;
        stats.accepted_steps += 1;
        let t_new = if last_fixed || (adaptive && t + h == t_final) { t_final } else { t + h };
        if let Some(cb) = on_step.as_deref_mut() {
            cb(&dense.resolve(system, &y_new, &mut work, &mut stats)?);
        }
        // Events on this step, earliest first.
        let head_new = head6(&y_new);
        let mut terminal_hit: Option<(f64, usize)> = None;
        let mut hits: Vec<(f64, usize)> = Vec::new();
        g_new_all.clear();
        for (i, e) in events.iter_mut().enumerate() {
            let g_new = e.value(t_new, &head_new)?;
            g_new_all.push(g_new);
            let (g_early, g_late) = if direction > 0.0 { (g_prev[i], g_new) } else { (g_new, g_prev[i]) };
            let crossed = match e.direction() {
                Crossing::Rising => g_early < 0.0 && g_late >= 0.0,
                Crossing::Falling => g_early > 0.0 && g_late <= 0.0,
                Crossing::Either => (g_early < 0.0 && g_late >= 0.0) || (g_early > 0.0 && g_late <= 0.0),
            };
            if crossed {
                let d = dense.resolve(system, &y_new, &mut work, &mut stats)?;
                let t_event = locate(&mut **e, &d, t, t_new, g_prev[i], g_new, options.event_time_tolerance_s)?;
                if e.accept(t_event, &head6(&d.at(t_event)))? {
                    hits.push((t_event, i));
                }
            }
        }
        hits.sort_by(|a, b| ((a.0 - t) * direction).total_cmp(&((b.0 - t) * direction)).then(a.1.cmp(&b.1)));
        let dense = if hits.is_empty() { None } else { Some(dense.resolve(system, &y_new, &mut work, &mut stats)?) };
        for &(t_event, i) in &hits {
            let dense = dense.as_ref().expect("dense output resolved for hits");
            if let Some((t_stop, _)) = terminal_hit {
                if (t_event - t_stop) * direction > 0.0 {
                    break;
                }
            }
            found.push(EventOccurrence {
                event_index: i,
                name: events[i].name().to_string(),
                t_s: t_event,
                y: dense.at(t_event),
            });
            if events[i].terminal() && terminal_hit.is_none() {
                terminal_hit = Some((t_event, i));
            }
        }
        if let Some((t_event, i)) = terminal_hit {
            let y_event = dense.as_ref().expect("dense output resolved for hits").at(t_event);
            return Ok(Solution { t_s: t_event, y: y_event, stats, events: found, stopped_by_event: Some(i) });
        }
        std::mem::swap(&mut g_prev, &mut g_new_all);
        t = t_new;
        y = y_new;
        f = f_new;
        if t == t_final {
            return Ok(Solution { t_s: t, y, stats, events: found, stopped_by_event: None });
        }
        if adaptive {
            let (alpha, beta) = controller(options.method);
            let (fac_min, fac_max) = step_ratio_bounds(options.method);
            let mut fac = if err == 0.0 { fac_max } else { 0.9 * err.powf(-alpha) * err_old.powf(beta) };
            fac = fac.clamp(fac_min, if rejected_last { 1.0 } else { fac_max });
            err_old = err.max(1e-4);
            rejected_last = false;
            h = (h * fac).abs().min(options.max_step_s) * direction;
        }
    }
}

/// (α, β) of the PI step-size controller. Hairer uses β = 0.04 for DOPRI5 and β = 0 for
/// DOP853; β = 0.04 for DOP853 too halves the rejected steps on translunar coasts (33 → 15).
fn controller(method: Method) -> (f64, f64) {
    match method {
        Method::Dop853 => (1.0 / 8.0 - 0.04 * 0.2, 0.04),
        _ => (0.2 - 0.04 * 0.75, 0.04),
    }
}

/// Bounds on the step-size ratio (Hairer's fac1, fac2): DOP853 0.333–6, DOPRI5 0.2–10.
fn step_ratio_bounds(method: Method) -> (f64, f64) {
    match method {
        Method::Dop853 => (0.333, 6.0),
        _ => (0.2, 10.0),
    }
}

fn validate(o: &IntegratorOptions) -> Result<(), IntegrationError> {
    let bad = |m: &str| Err(IntegrationError::InvalidOption(m.to_string()));
    if o.method.is_adaptive() {
        if !(o.relative_tolerance > 0.0 && o.relative_tolerance.is_finite()) {
            return bad("relative tolerance must be positive");
        }
        if !(o.absolute_tolerance > 0.0 && o.absolute_tolerance.is_finite()) {
            return bad("absolute tolerance must be positive");
        }
        if !(o.max_step_s > 0.0) {
            return bad("max step must be positive");
        }
    } else if !(o.fixed_step_s > 0.0 && o.fixed_step_s.is_finite()) {
        return bad("fixed step must be positive");
    }
    if o.max_steps == 0 {
        return bad("max steps must be at least 1");
    }
    if !(o.event_time_tolerance_s > 0.0) {
        return bad("event time tolerance must be positive");
    }
    Ok(())
}

/// Root of an event function inside one step, by the Illinois variant of regula falsi.
fn locate<const N: usize>(
    event: &mut dyn EventFunction,
    dense: &DenseStep<N>,
    t_a: f64,
    t_b: f64,
    g_a: f64,
    g_b: f64,
    tolerance_s: f64,
) -> Result<f64, IntegrationError> {
    if g_b == 0.0 {
        return Ok(t_b);
    }
    let (mut a, mut b, mut fa, mut fb) = (t_a, t_b, g_a, g_b);
    let mut side = 0i8;
    for _ in 0..200 {
        if (b - a).abs() <= tolerance_s {
            break;
        }
        let mut c = (a * fb - b * fa) / (fb - fa);
        // Keep c strictly inside; fall back to bisection when the secant misbehaves.
        if !c.is_finite() || (c - a) * (c - b) >= 0.0 {
            c = 0.5 * (a + b);
        }
        let fc = event.value(c, &head6(&dense.at(c)))?;
        if fc == 0.0 {
            return Ok(c);
        }
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    // The zero lies in [a, b]; report the end on the far side of the crossing so the event is
    // never placed before g has actually changed sign.
    Ok(b)
}
