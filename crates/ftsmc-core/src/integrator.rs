//! Fixed-step Bogacki–Shampine RK3 (Simulink's ode3; MODEL.md "Integration").
//!
//! Tableau (Bogacki & Shampine 1989, the 3rd-order solution of their 3(2) pair):
//!
//! ```text
//! k1 = F(t, y);  k2 = F(t + h/2, y + h/2·k1);  k3 = F(t + 3h/4, y + 3h/4·k2)
//! y ← y + h·(2/9·k1 + 1/3·k2 + 4/9·k3)
//! ```
//!
//! Generic over the state dimension; the state is an `SVector`, which is `Copy`,
//! so a step allocates nothing.

use nalgebra::SVector;

/// A right-hand side `ẏ = F(t, y)` of dimension `N`.
pub trait OdeSystem<const N: usize> {
    /// `F(t, y)`.
    fn rhs(&mut self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
}

/// Weights `b` of the Bogacki–Shampine third-order solution.
pub const B: [f64; 3] = [2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0];
/// Nodes `c` of the three stages.
pub const C: [f64; 3] = [0.0, 0.5, 0.75];

/// One BS3 step from `(t, y)` of size `h`, given `k1 = F(t, y)` already evaluated
/// (the closed loop evaluates it anyway to record its outputs).
#[inline]
pub fn bs3_step_with_k1<S: OdeSystem<N>, const N: usize>(
    sys: &mut S,
    t: f64,
    y: &SVector<f64, N>,
    h: f64,
    k1: &SVector<f64, N>,
) -> SVector<f64, N> {
    let k2 = sys.rhs(t + C[1] * h, &(y + k1 * (C[1] * h)));
    let k3 = sys.rhs(t + C[2] * h, &(y + k2 * (C[2] * h)));
    y + (k1 * B[0] + k2 * B[1] + k3 * B[2]) * h
}

/// One BS3 step from `(t, y)` of size `h`.
#[inline]
pub fn bs3_step<S: OdeSystem<N>, const N: usize>(sys: &mut S, t: f64, y: &SVector<f64, N>, h: f64) -> SVector<f64, N> {
    let k1 = sys.rhs(t, y);
    bs3_step_with_k1(sys, t, y, h, &k1)
}

/// Integrate from `(t0, y0)` over `n` steps of size `h`; step i starts at `t0 + i·h`.
pub fn bs3_integrate<S: OdeSystem<N>, const N: usize>(
    sys: &mut S,
    t0: f64,
    y0: SVector<f64, N>,
    h: f64,
    n: usize,
) -> SVector<f64, N> {
    let mut y = y0;
    for i in 0..n {
        y = bs3_step(sys, t0 + i as f64 * h, &y, h);
    }
    y
}
