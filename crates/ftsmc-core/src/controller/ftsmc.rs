//! The fast terminal sliding mode controller of Theorem 1 (eqs. 6–8), as pinned
//! by MODEL.md "FTSMC".

use super::{ControlLaw, ControlRates, Measurement};
use crate::math::{pow, sgn, sig};
use crate::params::{AccelSource, Params, PhiSdot};

/// FTSMC gains, the controller's nominal model and the two readings of eqs. 7–8.
///
/// Its state is `u` itself (u(0) = 0), driven by u̇ of eq. 8.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ftsmc {
    /// Surface gain on e1 (eq. 6).
    pub c1: f64,
    /// Surface gain on e2 (eq. 6), ≠ 0.
    pub c2: f64,
    /// λ (eq. 7).
    pub lam: f64,
    /// μ, the terminal gain of eq. 7.
    pub mu: f64,
    /// η, 0 < η < 1 (eqs. 7–8).
    pub eta: f64,
    /// κ (eq. 8).
    pub kappa: f64,
    /// γ (eq. 8).
    pub gamma: f64,
    /// χ (eqs. 8–9).
    pub chi: f64,
    /// Clamp of |s| in Φ.
    pub s_min: f64,
    /// `s_min^(η−1)`, Φ's power while |s| < s_min.
    pub s_min_pow: f64,
    /// `a = k̂/m̂`.
    pub a: f64,
    /// `μ̂·g`.
    pub mu_hat_g: f64,
    /// `m̂/(k̂·c2)`, the factor of eq. 8.
    pub gain: f64,
    /// Where σ's acceleration comes from.
    pub accel: AccelSource,
    /// Which ṡ multiplies Φ.
    pub phi_sdot: PhiSdot,
}

/// Every intermediate quantity of the FTSMC at one instant (MODEL.md "FTSMC").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FtsmcTerms {
    /// `f̂ = −a·x1m − μ̂·g·sgn(x2m)`.
    pub f_hat: f64,
    /// `ê2 = f̂ − ẋ2d − a·u`.
    pub e2_hat: f64,
    /// `s = c1·e1 + c2·e2` (eq. 6).
    pub s: f64,
    /// `ŝ' = c1·e2 + c2·ê2`.
    pub s_dot_model: f64,
    /// `ṡ = c1·e2 + c2·(A − ẋ2d)`.
    pub s_dot: f64,
    /// `σ = ṡ + λ·s + μ·sig(s, η)` (eq. 7).
    pub sigma: f64,
    /// `Φ = λ + μ·η·max(|s|, s_min)^(η−1)`.
    pub phi: f64,
    /// `u̇` (eq. 8).
    pub u_dot: f64,
}

impl Ftsmc {
    /// The FTSMC of `p`'s gains, nominal model (`m_hat`, `k_hat`, `mu_hat`, `g`) and readings.
    pub fn new(p: &Params) -> Self {
        Ftsmc {
            c1: p.c1,
            c2: p.c2,
            lam: p.lam,
            mu: p.mu,
            eta: p.eta,
            kappa: p.kappa,
            gamma: p.gamma,
            chi: p.chi,
            s_min: p.s_min,
            s_min_pow: pow(p.s_min, p.eta - 1.0),
            a: p.k_hat / p.m_hat,
            mu_hat_g: p.mu_hat * p.g,
            gain: p.m_hat / (p.k_hat * p.c2),
            accel: p.accel,
            phi_sdot: p.phi_sdot,
        }
    }

    /// All terms of the law at output `u` with measurement `m` and true acceleration `true_accel`.
    #[inline]
    pub fn terms(&self, u: f64, m: &Measurement, true_accel: f64) -> FtsmcTerms {
        let r = &m.reference;
        let f_hat = -self.a * m.x1m - self.mu_hat_g * sgn(m.x2m);
        let e2_hat = f_hat - r.x2d_dot - self.a * u;
        let f_dot = -self.a * m.x2m;
        let s = self.c1 * m.e1 + self.c2 * m.e2;
        let s_dot_model = self.c1 * m.e2 + self.c2 * e2_hat;
        let s_dot = match self.accel {
            AccelSource::Plant => self.c1 * m.e2 + self.c2 * (true_accel - r.x2d_dot),
            AccelSource::Model => s_dot_model,
        };
        // |s|^η serves both sig(s, η) and, divided by |s|, Φ's |s|^(η−1): one pow instead of two.
        let abs_s = s.abs();
        let s_pow = pow(abs_s, self.eta);
        let sigma = s_dot + self.lam * s + self.mu * (sgn(s) * s_pow);
        // max(|s|, s_min)^(η−1), NaN kept (a NaN s falls to the division).
        let phi_pow = if abs_s < self.s_min { self.s_min_pow } else { s_pow / abs_s };
        let phi = self.lam + self.mu * self.eta * phi_pow;
        let s_phi = match self.phi_sdot {
            PhiSdot::Model => s_dot_model,
            PhiSdot::Sigma => s_dot,
        };
        let u_dot = self.gain
            * (self.c1 * e2_hat
                + self.c2 * (f_dot - r.x2d_ddot)
                + self.kappa * sig(sigma, self.eta)
                + self.gamma * sigma
                + self.chi * sgn(sigma)
                + s_phi * phi);
        FtsmcTerms { f_hat, e2_hat, s, s_dot_model, s_dot, sigma, phi, u_dot }
    }
}

impl ControlLaw for Ftsmc {
    #[inline]
    fn output(&self, z: f64, _m: &Measurement) -> f64 {
        z
    }

    #[inline]
    fn rates(&self, _z: f64, u: f64, m: &Measurement, true_accel: f64) -> ControlRates {
        let t = self.terms(u, m, true_accel);
        ControlRates { z_dot: t.u_dot, s: t.s, sigma: t.sigma }
    }
}
