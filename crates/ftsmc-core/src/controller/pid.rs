//! The paper's comparison PID, `u = k_p·e1 + k_d·e2 + k_i·∫e1 dt` ("Simulation results").

use super::{ControlLaw, ControlRates, Measurement};
use crate::lanes::Real;

/// PID on the measured errors; its state is `∫e1 dt`, starting at 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid<T = f64> {
    /// Proportional gain k_p.
    pub kp: T,
    /// Integral gain k_i (1/s).
    pub ki: T,
    /// Derivative gain k_d (s).
    pub kd: T,
}

impl<T: Real> ControlLaw<T> for Pid<T> {
    #[inline(always)]
    fn output(&self, z: T, m: &Measurement<T>) -> T {
        self.kp * m.e1 + self.kd * m.e2 + self.ki * z
    }

    #[inline(always)]
    fn rates(&self, _z: T, _u: T, m: &Measurement<T>, _true_accel: T) -> ControlRates<T> {
        ControlRates { z_dot: m.e1, s: T::splat(f64::NAN), sigma: T::splat(f64::NAN) }
    }
}
