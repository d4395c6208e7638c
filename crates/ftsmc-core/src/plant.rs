//! The mass–spring plant (MODEL.md "Plant"; eqs. 1, 17–19).

use crate::friction::FrictionLaw;
use crate::math::sin;
use crate::params::Params;

/// The plant as truth: masses, spring, friction, mass step and disturbance force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant<F> {
    /// `m_c + m_s/3` (eq. 18), kg.
    pub mass0: f64,
    /// Mass added at `t_m`, kg.
    pub dm: f64,
    /// Time of the mass step, s.
    pub t_m: f64,
    /// Spring stiffness, N/m.
    pub k: f64,
    /// Gravity, m/s².
    pub g: f64,
    /// Disturbance amplitude, N.
    pub d_amp: f64,
    /// Disturbance angular frequency, rad/s.
    pub d_omega: f64,
    /// Disturbance start time, s.
    pub d_on: f64,
    /// The friction law.
    pub friction: F,
}

impl<F: FrictionLaw> Plant<F> {
    /// The plant of `p` with the friction law `friction`.
    pub fn new(p: &Params, friction: F) -> Self {
        Plant {
            mass0: p.mass0(),
            dm: p.dm,
            t_m: p.t_m,
            k: p.k,
            g: p.g,
            d_amp: p.d_amp,
            d_omega: p.d_omega,
            d_on: p.d_on,
            friction,
        }
    }

    /// `m(t) = m_c + m_s/3 + Δm·[t ≥ t_m]`.
    #[inline]
    pub fn mass(&self, t: f64) -> f64 {
        if t >= self.t_m {
            self.mass0 + self.dm
        } else {
            self.mass0
        }
    }

    /// `F_d(t) = A_d·sin(ω_d·t)·[t ≥ t_d]`, N.
    #[inline]
    pub fn disturbance(&self, t: f64) -> f64 {
        if t >= self.d_on {
            self.d_amp * sin(self.d_omega * t)
        } else {
            0.0
        }
    }

    /// `ẋ2 = (F_a + F_f)/m` with `F_a = −k·x1 − k·u + F_d(t)`.
    #[inline]
    pub fn acceleration(&self, t: f64, x1: f64, x2: f64, u: f64) -> f64 {
        let m = self.mass(t);
        let f_applied = -self.k * x1 - self.k * u + self.disturbance(t);
        (f_applied + self.friction.force(x2, f_applied, m, self.g)) / m
    }
}
