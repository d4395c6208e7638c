//! The paper's comparison PID, `u = k_p·e1 + k_d·e2 + k_i·∫e1 dt` ("Simulation results").

use super::{ControlLaw, ControlRates, Measurement};
use crate::params::Params;

/// PID on the measured errors; its state is `∫e1 dt`, starting at 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    /// Proportional gain k_p.
    pub kp: f64,
    /// Integral gain k_i (1/s).
    pub ki: f64,
    /// Derivative gain k_d (s).
    pub kd: f64,
}

impl Pid {
    /// The PID of `p`'s `kp`, `ki`, `kd`.
    pub fn new(p: &Params) -> Self {
        Pid { kp: p.kp, ki: p.ki, kd: p.kd }
    }
}

impl ControlLaw for Pid {
    #[inline]
    fn output(&self, z: f64, m: &Measurement) -> f64 {
        self.kp * m.e1 + self.kd * m.e2 + self.ki * z
    }

    #[inline]
    fn rates(&self, _z: f64, _u: f64, m: &Measurement, _true_accel: f64) -> ControlRates {
        ControlRates { z_dot: m.e1, s: f64::NAN, sigma: f64::NAN }
    }
}
