//! Friction laws of the plant (MODEL.md "Plant"; eqs. 17 and 19).

use crate::lanes::Real;

/// A friction law: the friction force given the velocity and every other force.
pub trait FrictionLaw<T: Real> {
    /// Friction force `F_f` (N) on a mass `m` moving at `x2` (m/s) under the
    /// other forces `f_applied` (N), with gravity `g`.
    fn force(&self, x2: T, f_applied: T, m: T, g: T) -> T;
}

/// Karnopp stick–slip (MODEL.md default; eq. 19 read physically).
///
/// Sliding (|x2| > v_tol): `F_f = −μ_k·m·g·sgn(x2)`. Stuck: the friction
/// cancels the applied force up to the static limit,
/// `F_f = −clamp(F_a, −μ_s·m·g, +μ_s·m·g)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Karnopp<T = f64> {
    /// Static coefficient μ_s.
    pub mu_s: T,
    /// Kinetic coefficient μ_k.
    pub mu_k: T,
    /// Stick band on |x2| (m/s).
    pub v_tol: T,
}

impl<T: Real> FrictionLaw<T> for Karnopp<T> {
    #[inline(always)]
    fn force(&self, x2: T, f_applied: T, m: T, g: T) -> T {
        let sliding = -self.mu_k * m * g * x2.sgn();
        let limit = self.mu_s * m * g;
        // Written out rather than a clamp of min/max: a NaN force stays NaN.
        let held = T::select(f_applied.gt(limit), limit, T::select(f_applied.lt(-limit), -limit, f_applied));
        T::select(x2.abs().gt(self.v_tol), sliding, -held)
    }
}

/// Coulomb friction with the kinetic coefficient always, `F_f = −μ_k·m·g·sgn(x2)` (eq. 17 literally).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignFriction<T = f64> {
    /// Kinetic coefficient μ_k.
    pub mu_k: T,
}

impl<T: Real> FrictionLaw<T> for SignFriction<T> {
    #[inline(always)]
    fn force(&self, x2: T, _f_applied: T, m: T, g: T) -> T {
        -self.mu_k * m * g * x2.sgn()
    }
}
