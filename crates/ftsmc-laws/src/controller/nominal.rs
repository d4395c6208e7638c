//! The nominal model every sliding-mode law sees (docs/model.md "The controller family"):
//! `ẋ2 = f̂(x) − a·u + Δ` with `a = k̂/m̂` and `f̂ = −a·x1m − μ̂·g·sgn(x2m)`, where Δ lumps
//! the model's mismatch, the friction's error and the disturbance (m/s²).

use crate::lanes::{per_lane, Real};
use crate::params::Params;

use super::Measurement;

/// The controller's nominal model: `m̂`, `k̂`, `μ̂` and the plant's `g` (docs/model.md "FTSMC").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalModel<T = f64> {
    /// `a = k̂/m̂` (1/s² per m of u).
    pub a: T,
    /// `μ̂·g` (m/s²).
    pub mu_hat_g: T,
}

impl<T: Real> NominalModel<T> {
    /// Each run's nominal model, lane by lane.
    pub fn from_params(ps: &[Params]) -> Self {
        NominalModel { a: per_lane(ps, |p| p.k_hat / p.m_hat), mu_hat_g: per_lane(ps, |p| p.mu_hat * p.g) }
    }

    /// `f̂ = −a·x1m − μ̂·g·sgn(x2m)`: the acceleration the model expects at `u = 0`.
    #[inline(always)]
    pub fn f_hat(&self, m: &Measurement<T>) -> T {
        -self.a * m.x1m - self.mu_hat_g * m.x2m.sgn()
    }

    /// The output `u` that makes the model's acceleration `f̂ − a·u` equal `accel`:
    /// `u = (f̂ − accel)/a`, the equivalent control of a law that asks for `accel`.
    #[inline(always)]
    pub fn output_for(&self, f_hat: T, accel: T) -> T {
        (f_hat - accel) / self.a
    }
}
