//! The control laws, behind one trait: the FTSMC of Theorem 1 and the paper's PID.
//!
//! Each law has one scalar state `z`, integrated with the plant (the FTSMC's
//! `u` itself, eq. 8; the PID's `∫e1 dt`).

pub mod ftsmc;
pub mod pid;

pub use ftsmc::Ftsmc;
pub use pid::Pid;

use crate::lanes::Real;
use crate::reference::ReferenceSample;

/// What the controller sees at one instant: measured states, the reference and
/// the measured tracking errors of eq. 3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<T = f64> {
    /// `x1m = x1 + n1` (m).
    pub x1m: T,
    /// `x2m = x2 + n2` (m/s).
    pub x2m: T,
    /// `e1 = x1m − x1d` (m).
    pub e1: T,
    /// `e2 = x2m − x2d` (m/s).
    pub e2: T,
    /// The reference and its derivatives.
    pub reference: ReferenceSample<T>,
}

impl<T: Real> Measurement<T> {
    /// The measurement of `(x1, x2)` with noise `n` against `reference`.
    #[inline(always)]
    pub fn new(x1: T, x2: T, n: [T; 2], reference: ReferenceSample<T>) -> Self {
        let (x1m, x2m) = (x1 + n[0], x2 + n[1]);
        Measurement { x1m, x2m, e1: x1m - reference.x1d, e2: x2m - reference.x2d, reference }
    }
}

/// The controller state's rate and the sliding variables at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlRates<T = f64> {
    /// `ż`: the FTSMC's u̇ (eq. 8) or the PID's e1.
    pub z_dot: T,
    /// Sliding surface `s` (eq. 6); NaN for a law without one.
    pub s: T,
    /// Fast terminal manifold `σ` (eq. 7); NaN for a law without one.
    pub sigma: T,
}

/// A control law with one state `z` integrated with the plant.
pub trait ControlLaw<T: Real> {
    /// The control output `u` (m) from the state and the measurement.
    fn output(&self, z: T, m: &Measurement<T>) -> T;

    /// The state's rate and sliding variables, given the output `u` it produced
    /// and the plant's true acceleration `true_accel` under that `u`.
    fn rates(&self, z: T, u: T, m: &Measurement<T>, true_accel: T) -> ControlRates<T>;
}
