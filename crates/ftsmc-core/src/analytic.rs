//! Problems with closed-form solutions, shared by the integrator's tests and benches.

use nalgebra::SVector;

use crate::integrator::OdeSystem;

/// The harmonic oscillator `ÿ = −ω²y`: `y = (cos ωt, −ω sin ωt)` from `(1, 0)`.
#[derive(Debug, Clone, Copy)]
pub struct HarmonicOscillator {
    /// Angular frequency ω.
    pub omega: f64,
}

impl HarmonicOscillator {
    /// The exact state at `t` from `(1, 0)` at 0.
    pub fn exact(&self, t: f64) -> SVector<f64, 2> {
        SVector::<f64, 2>::new((self.omega * t).cos(), -self.omega * (self.omega * t).sin())
    }
}

impl OdeSystem<2> for HarmonicOscillator {
    fn rhs(&mut self, _t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(y[1], -self.omega * self.omega * y[0])
    }
}

/// A non-autonomous scalar problem, `ẏ = −2t·y²`: `y = 1/(1 + t²)` from `y(0) = 1`.
#[derive(Debug, Clone, Copy)]
pub struct RationalDecay;

impl RationalDecay {
    /// The exact solution at `t`.
    pub fn exact(&self, t: f64) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(1.0 / (1.0 + t * t))
    }
}

impl OdeSystem<1> for RationalDecay {
    fn rhs(&mut self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(-2.0 * t * y[0] * y[0])
    }
}
