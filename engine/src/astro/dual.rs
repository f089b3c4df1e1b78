//! Forward-mode dual numbers: exact first derivatives of closed-form expressions.
//!
//! Used where a hand-derived Jacobian would be long and easy to get wrong: the J3/J4 zonal
//! gravity gradient (three seeds, one per position component) and the time derivative of the
//! analytic Moon/Sun series (one seed). A test checks every use against finite differences.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A value with `D` partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const D: usize> {
    pub value: f64,
    pub partials: [f64; D],
}

impl<const D: usize> Dual<D> {
    pub fn constant(value: f64) -> Self {
        Self { value, partials: [0.0; D] }
    }

    /// The `index`-th independent variable.
    pub fn variable(value: f64, index: usize) -> Self {
        let mut partials = [0.0; D];
        partials[index] = 1.0;
        Self { value, partials }
    }

    fn chain(self, value: f64, derivative: f64) -> Self {
        let mut partials = self.partials;
        for p in partials.iter_mut() {
            *p *= derivative;
        }
        Self { value, partials }
    }

    pub fn sin(self) -> Self {
        self.chain(self.value.sin(), self.value.cos())
    }
    pub fn cos(self) -> Self {
        self.chain(self.value.cos(), -self.value.sin())
    }
    pub fn sqrt(self) -> Self {
        let s = self.value.sqrt();
        self.chain(s, 0.5 / s)
    }
    pub fn powi(self, n: i32) -> Self {
        self.chain(self.value.powi(n), n as f64 * self.value.powi(n - 1))
    }
    pub fn scale(self, k: f64) -> Self {
        self.chain(self.value * k, k)
    }
}

impl<const D: usize> Add for Dual<D> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        let mut partials = self.partials;
        for (p, q) in partials.iter_mut().zip(o.partials) {
            *p += q;
        }
        Self { value: self.value + o.value, partials }
    }
}

impl<const D: usize> Sub for Dual<D> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        self + (-o)
    }
}

impl<const D: usize> Neg for Dual<D> {
    type Output = Self;
    fn neg(self) -> Self {
        self.chain(-self.value, -1.0)
    }
}

impl<const D: usize> Mul for Dual<D> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut partials = [0.0; D];
        for (i, p) in partials.iter_mut().enumerate() {
            *p = self.partials[i] * o.value + self.value * o.partials[i];
        }
        Self { value: self.value * o.value, partials }
    }
}

impl<const D: usize> Div for Dual<D> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.value;
        let mut partials = [0.0; D];
        for (i, p) in partials.iter_mut().enumerate() {
            *p = (self.partials[i] - self.value * inv * o.partials[i]) * inv;
        }
        Self { value: self.value * inv, partials }
    }
}

impl<const D: usize> Add<f64> for Dual<D> {
    type Output = Self;
    fn add(self, k: f64) -> Self {
        Self { value: self.value + k, partials: self.partials }
    }
}

impl<const D: usize> Mul<f64> for Dual<D> {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        self.scale(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_of_a_composite_matches_finite_difference() {
        let f = |x: Dual<1>| (x.sin() * x.powi(3) + x.sqrt()) / (x.cos() + 2.0);
        let x0 = 0.7;
        let d = f(Dual::variable(x0, 0));
        let h = 1e-6;
        let fd = (f(Dual::constant(x0 + h)).value - f(Dual::constant(x0 - h)).value) / (2.0 * h);
        assert!((d.partials[0] - fd).abs() < 1e-8, "{} vs {}", d.partials[0], fd);
    }
}
