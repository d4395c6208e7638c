//! The reference trajectory and its closed-form derivatives (docs/model.md "Reference").

use crate::lanes::Real;
use crate::math::{cos, sin};

/// The reference at one time: position and its first three derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample<T = f64> {
    /// `x1d` (m).
    pub x1d: T,
    /// `x2d = ẋ1d` (m/s).
    pub x2d: T,
    /// `ẋ2d` (m/s²), used by ê2 (eq. 8).
    pub x2d_dot: T,
    /// `ẍ2d` (m/s³), used by the FTSMC's u̇ (eq. 8).
    pub x2d_ddot: T,
}

/// A reference trajectory with derivatives up to the third, in closed form.
pub trait Reference<T: Real> {
    /// The reference and its derivatives at `t`.
    fn sample(&self, t: f64) -> ReferenceSample<T>;

    /// The same, given `(sin ωt, cos ωt)` of the reference's frequency already computed
    /// on a shared time grid ([`crate::grid::TimeGrid`]); a reference that is not a
    /// sinusoid ignores them.
    fn sample_with(&self, t: f64, _sin_cos: (f64, f64)) -> ReferenceSample<T> {
        self.sample(t)
    }
}

/// `x1d = A_r·sin(ω_r·t)`, the paper's reference (0.02 m, 1 rad/s). A batch shares ω_r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid<T = f64> {
    /// Amplitude A_r (m).
    pub amp: T,
    /// Angular frequency ω_r (rad/s).
    pub omega: f64,
}

impl<T: Real> Reference<T> for Sinusoid<T> {
    #[inline(always)]
    fn sample(&self, t: f64) -> ReferenceSample<T> {
        self.sample_with(t, (sin(self.omega * t), cos(self.omega * t)))
    }

    #[inline(always)]
    fn sample_with(&self, _t: f64, (sin_wt, cos_wt): (f64, f64)) -> ReferenceSample<T> {
        let (s, c) = (T::splat(sin_wt), T::splat(cos_wt));
        let w = T::splat(self.omega);
        ReferenceSample {
            x1d: self.amp * s,
            x2d: self.amp * w * c,
            x2d_dot: -(self.amp * w * w) * s,
            x2d_ddot: -(self.amp * w * w * w) * c,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_central_differences() {
        let r = Sinusoid { amp: 0.02, omega: 1.3 };
        let d = 1e-5;
        for &t in &[0.0, 0.7, 3.1, 20.0] {
            let (a, b, c): (ReferenceSample, ReferenceSample, ReferenceSample) = (r.sample(t - d), r.sample(t), r.sample(t + d));
            // Central difference error ~ d²/6·|f'''| ≤ 1e-11 here, round-off ~ 1e-17/d.
            assert!(((c.x1d - a.x1d) / (2.0 * d) - b.x2d).abs() < 1e-9);
            assert!(((c.x2d - a.x2d) / (2.0 * d) - b.x2d_dot).abs() < 1e-9);
            assert!(((c.x2d_dot - a.x2d_dot) / (2.0 * d) - b.x2d_ddot).abs() < 1e-9);
        }
    }
}
