//! Friction laws of the plant (MODEL.md "Plant"; eqs. 17 and 19).

use crate::math::sgn;

/// A friction law: the friction force given the velocity and every other force.
pub trait FrictionLaw {
    /// Friction force `F_f` (N) on a mass `m` moving at `x2` (m/s) under the
    /// other forces `f_applied` (N), with gravity `g`.
    fn force(&self, x2: f64, f_applied: f64, m: f64, g: f64) -> f64;
}

/// Karnopp stick–slip (MODEL.md default; eq. 19 read physically).
///
/// Sliding (|x2| > v_tol): `F_f = −μ_k·m·g·sgn(x2)`. Stuck: the friction
/// cancels the applied force up to the static limit,
/// `F_f = −clamp(F_a, −μ_s·m·g, +μ_s·m·g)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Karnopp {
    /// Static coefficient μ_s.
    pub mu_s: f64,
    /// Kinetic coefficient μ_k.
    pub mu_k: f64,
    /// Stick band on |x2| (m/s).
    pub v_tol: f64,
}

impl FrictionLaw for Karnopp {
    #[inline]
    fn force(&self, x2: f64, f_applied: f64, m: f64, g: f64) -> f64 {
        if x2.abs() > self.v_tol {
            -self.mu_k * m * g * sgn(x2)
        } else {
            let limit = self.mu_s * m * g;
            // Written out rather than f64::clamp: a NaN force stays NaN, and no panic.
            let held = if f_applied > limit {
                limit
            } else if f_applied < -limit {
                -limit
            } else {
                f_applied
            };
            -held
        }
    }
}

/// Coulomb friction with the kinetic coefficient always, `F_f = −μ_k·m·g·sgn(x2)` (eq. 17 literally).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignFriction {
    /// Kinetic coefficient μ_k.
    pub mu_k: f64,
}

impl FrictionLaw for SignFriction {
    #[inline]
    fn force(&self, x2: f64, _f_applied: f64, m: f64, g: f64) -> f64 {
        -self.mu_k * m * g * sgn(x2)
    }
}
