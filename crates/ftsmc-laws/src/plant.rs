//! The mass–spring plant (docs/model.md "Plant"; eqs. 1, 17–19).

use crate::friction::FrictionLaw;
use crate::lanes::{per_lane, Real};
use crate::math::sin;
use crate::params::Params;

/// The plant as truth: masses, spring, friction, mass step and disturbance force.
///
/// `T` is `f64` for one run or a lane type for a batch ([`crate::lanes`]); the
/// disturbance's angular frequency is shared by a batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant<T, F> {
    /// `m_c + m_s/3` (eq. 18), kg.
    pub mass0: T,
    /// Mass added at `t_m`, kg.
    pub dm: T,
    /// `1/(m_c + m_s/3)`, 1/kg.
    pub inv_mass0: T,
    /// `1/(m_c + m_s/3 + Δm)`, 1/kg.
    pub inv_mass1: T,
    /// Time of the mass step, s.
    pub t_m: T,
    /// Spring stiffness, N/m.
    pub k: T,
    /// Gravity, m/s².
    pub g: T,
    /// Disturbance amplitude, N.
    pub d_amp: T,
    /// Disturbance angular frequency, rad/s.
    pub d_omega: f64,
    /// Disturbance start time, s.
    pub d_on: T,
    /// The friction law.
    pub friction: F,
}

impl<F> Plant<f64, F> {
    /// The plant of `p` with the friction law `friction`.
    pub fn new(p: &Params, friction: F) -> Self {
        Plant::from_params(core::slice::from_ref(p), friction)
    }
}

impl<T: Real, F> Plant<T, F> {
    /// The plants of a batch of runs, lane by lane (they share `d_omega`).
    pub fn from_params(ps: &[Params], friction: F) -> Self {
        Plant {
            mass0: per_lane(ps, |p| p.mass0()),
            dm: per_lane(ps, |p| p.dm),
            inv_mass0: per_lane(ps, |p| 1.0 / p.mass0()),
            inv_mass1: per_lane(ps, |p| 1.0 / (p.mass0() + p.dm)),
            t_m: per_lane(ps, |p| p.t_m),
            k: per_lane(ps, |p| p.k),
            g: per_lane(ps, |p| p.g),
            d_amp: per_lane(ps, |p| p.d_amp),
            d_omega: ps[0].d_omega,
            d_on: per_lane(ps, |p| p.d_on),
            friction,
        }
    }
}

impl<T: Real, F: FrictionLaw<T>> Plant<T, F> {
    /// `F_d(t) = A_d·sin(ω_d·t)·[t ≥ t_d]`, N, given `sin(ω_d·t)`.
    #[inline(always)]
    pub fn disturbance(&self, t: f64, sin_wt: f64) -> T {
        T::select(T::splat(t).ge(self.d_on), self.d_amp * T::splat(sin_wt), T::splat(0.0))
    }

    /// `ẋ2 = (F_a + F_f)/m` with `F_a = −k·x1 − k·u + F_d(t)` (computed as `(F_a + F_f)·(1/m)`).
    #[inline(always)]
    pub fn acceleration(&self, t: f64, x1: T, x2: T, u: T) -> T {
        self.acceleration_with(t, sin(self.d_omega * t), x1, x2, u)
    }

    /// [`Plant::acceleration`] given `sin(ω_d·t)` from a shared time grid.
    #[inline(always)]
    pub fn acceleration_with(&self, t: f64, sin_wt: f64, x1: T, x2: T, u: T) -> T {
        self.dynamics_with(t, sin_wt, x1, x2, u).0
    }

    /// The acceleration of [`Plant::acceleration_with`], and 1 where static friction holds
    /// the mass stuck ([`FrictionLaw::holds`]), else 0.
    #[inline(always)]
    pub fn dynamics_with(&self, t: f64, sin_wt: f64, x1: T, x2: T, u: T) -> (T, T) {
        let after_step = T::splat(t).ge(self.t_m);
        let m = T::select(after_step, self.mass0 + self.dm, self.mass0);
        let f_applied = -self.k * x1 - self.k * u + self.disturbance(t, sin_wt);
        // Multiply by 1/m (computed once per run) rather than divide: within 1 ulp of the quotient.
        let accel = (f_applied + self.friction.force(x2, f_applied, m, self.g)) * T::select(after_step, self.inv_mass1, self.inv_mass0);
        (accel, self.friction.holds(x2, f_applied, m, self.g))
    }
}
