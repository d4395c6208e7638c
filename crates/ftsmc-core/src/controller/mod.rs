//! The control laws, behind one trait: the FTSMC of Theorem 1 and the paper's PID.
//!
//! Each law has one scalar state `z`, integrated with the plant (the FTSMC's
//! `u` itself, eq. 8; the PID's `∫e1 dt`).

pub mod ftsmc;
pub mod pid;

pub use ftsmc::Ftsmc;
pub use pid::Pid;

use crate::reference::ReferenceSample;

/// What the controller sees at one instant: measured states, the reference and
/// the measured tracking errors of eq. 3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// `x1m = x1 + n1` (m).
    pub x1m: f64,
    /// `x2m = x2 + n2` (m/s).
    pub x2m: f64,
    /// `e1 = x1m − x1d` (m).
    pub e1: f64,
    /// `e2 = x2m − x2d` (m/s).
    pub e2: f64,
    /// The reference and its derivatives.
    pub reference: ReferenceSample,
}

impl Measurement {
    /// The measurement of `(x1, x2)` with noise `n` against `reference`.
    #[inline]
    pub fn new(x1: f64, x2: f64, n: [f64; 2], reference: ReferenceSample) -> Self {
        let (x1m, x2m) = (x1 + n[0], x2 + n[1]);
        Measurement { x1m, x2m, e1: x1m - reference.x1d, e2: x2m - reference.x2d, reference }
    }
}

/// The controller state's rate and the sliding variables at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlRates {
    /// `ż`: the FTSMC's u̇ (eq. 8) or the PID's e1.
    pub z_dot: f64,
    /// Sliding surface `s` (eq. 6); NaN for a law without one.
    pub s: f64,
    /// Fast terminal manifold `σ` (eq. 7); NaN for a law without one.
    pub sigma: f64,
}

/// A control law with one state `z` integrated with the plant.
pub trait ControlLaw {
    /// The control output `u` (m) from the state and the measurement.
    fn output(&self, z: f64, m: &Measurement) -> f64;

    /// The state's rate and sliding variables, given the output `u` it produced
    /// and the plant's true acceleration `true_accel` under that `u`.
    fn rates(&self, z: f64, u: f64, m: &Measurement, true_accel: f64) -> ControlRates;
}
