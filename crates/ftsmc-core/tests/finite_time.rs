//! Theorem 1 on the exact, frictionless, unperturbed plant, over gains and plants
//! in their valid ranges: σ enters its discretisation band no later than t_σ + h;
//! s then reaches its band by t_σ + h + t_s; after that e1 decays at the rate c1/c2.
//! χ ≥ 0.5 and η ≥ 0.5: see tests/test_finite_time.py for why the band needs them.

use ftsmc_core::params::{PaperRun, Params};
use ftsmc_core::theory::{s_band, sigma_band, t_s, t_sigma};
use ftsmc_core::ControllerKind;
use ftsmc_core::{simulate, NoiseInput, Status};
use proptest::prelude::*;

/// The nominal run with the controller's model made exact and every perturbation off.
#[allow(clippy::too_many_arguments)]
fn exact_plant(m_c: f64, m_s: f64, k: f64, gains: [f64; 8], h: f64, x0: [f64; 2]) -> Params {
    let mut p = PaperRun::Nominal.params();
    let [c1, c2, lam, mu, eta, kappa, gamma, chi] = gains;
    (p.m_c, p.m_s, p.k) = (m_c, m_s, k);
    (p.m_hat, p.k_hat) = (m_c + m_s / 3.0, k);
    (p.mu_s, p.mu_k, p.mu_hat, p.d_amp, p.dm, p.noise_amp) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    (p.c1, p.c2, p.lam, p.mu, p.eta, p.kappa, p.gamma, p.chi) = (c1, c2, lam, mu, eta, kappa, gamma, chi);
    (p.h, p.t_end, p.x1_0, p.x2_0) = (h, 8.0, x0[0], x0[1]);
    p
}

/// The largest rate of the u-dynamics (c1/c2 + λ + γ + μη·s_min^(η−1)) times h: kept inside
/// explicit RK3's real stability interval (≈ 2.5) with margin.
fn stable(p: &Params) -> bool {
    p.h * (p.c1 / p.c2 + p.lam + p.gamma + p.mu * p.eta * p.s_min.powf(p.eta - 1.0)) <= 2.0
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn sliding_is_reached_in_finite_time(
        m_c in 0.3..3.0f64, m_s in 0.0..1.0f64, k in 50.0..400.0f64,
        c1 in 0.2..3.0f64, c2 in 0.02..0.2f64, lam in 1.0..20.0f64, mu in 0.2..3.0f64,
        eta in 0.5..0.95f64, kappa in 0.5..5.0f64, gamma in 1.0..10.0f64, chi in 0.5..5.0f64,
        h in prop::sample::select(vec![0.01, 0.005, 0.002]),
        x1_0 in -0.05..0.05f64, x2_0 in -0.2..0.2f64,
    ) {
        let p = exact_plant(m_c, m_s, k, [c1, c2, lam, mu, eta, kappa, gamma, chi], h, [x1_0, x2_0]);
        prop_assume!(stable(&p));
        // The e1 envelope below needs the grid to resolve the e1 dynamics (see test_finite_time.py).
        prop_assume!(h * c1 / c2 <= 0.5);
        let sim = simulate(&p, ControllerKind::Ftsmc, NoiseInput::Seeded { seed: 0, run: 0 }).unwrap();
        prop_assert_eq!(sim.status, Status::Completed);
        let tr = &sim.trajectory;

        // σ enters its band by t_σ + h.
        let bound_sigma = t_sigma(tr.sigma[0], gamma, kappa, eta);
        let eps = sigma_band(h, chi, kappa, gamma, eta);
        let entry = tr.t.iter().zip(&tr.sigma).find(|(_, s)| s.abs() <= eps).map(|(t, _)| *t);
        prop_assert!(entry.is_some_and(|t| t <= bound_sigma + h + 1e-12),
            "σ entered its band {eps:.3e} at {entry:?}, after t_σ + h = {}", bound_sigma + h);

        // s reaches its band by t1 = t_σ + h + t_s(s0; λ, μ/2), s0 = max|s| up to t_σ + h.
        let t_entry_bound = bound_sigma + h;
        let s0 = tr.t.iter().zip(&tr.s).filter(|(t, _)| **t <= t_entry_bound + 1e-12).map(|(_, s)| s.abs()).fold(0.0, f64::max);
        let t1 = t_entry_bound + t_s(s0, lam, mu / 2.0, eta);
        prop_assume!(t1 < p.t_end - 1.0);
        let sb = s_band(eps, mu, eta);
        let i1 = tr.t.iter().position(|t| *t >= t1).unwrap();
        for i in i1..tr.t.len() {
            prop_assert!(tr.s[i].abs() <= sb, "t = {}: |s| = {:.3e} > band {sb:.3e} (t1 = {t1})", tr.t[i], tr.s[i].abs());
        }

        // After t1, c1·e1 + c2·ė1 = s: e1 decays at the rate c1/c2 down to the floor sup|s|/c1.
        let rate = c1 / c2;
        let e_start = tr.e1[i1].abs();
        // Between samples s moves by at most h/2·sup|ṡ|, and ṡ = σ − λs − μ·sig(s, η) is at most ε + λ·sb + μ·sb^η there.
        let s_sup = tr.s[i1..].iter().fold(0.0_f64, |m, s| m.max(s.abs())) + h / 2.0 * (eps + lam * sb + mu * sb.powf(eta));
        for i in i1..tr.t.len() {
            let envelope = e_start * (-rate * (tr.t[i] - tr.t[i1])).exp() + s_sup / c1;
            // 1e-9 m: the integrator's own error over the horizon, far below any band here.
            prop_assert!(tr.e1[i].abs() <= envelope + 1e-9, "t = {}: |e1| = {:.3e} > {envelope:.3e}", tr.t[i], tr.e1[i].abs());
        }
    }
}
