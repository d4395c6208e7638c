//! The finite-time bounds of Lemma 1 as used by Theorem 1 (eqs. 4–5, 16).

/// Upper bound on the time σ takes to reach 0 from `sigma0` with no perturbation (eqs. 5, 16):
/// `t_σ = 1/(α(1−η̄))·ln((α·V0^(1−η̄) + β)/β)` with `V0 = σ0²/2`, `α = 2γ`,
/// `β = 2^η̄·κ`, `η̄ = (η+1)/2`. The χ·sgn(σ) term only makes it faster.
pub fn t_sigma(sigma0: f64, gamma: f64, kappa: f64, eta: f64) -> f64 {
    let eta_bar = 0.5 * (eta + 1.0);
    let alpha = 2.0 * gamma;
    let beta = libm::pow(2.0, eta_bar) * kappa;
    let v0 = 0.5 * sigma0 * sigma0;
    lemma1_time(v0, alpha, beta, eta_bar)
}

/// Upper bound on the time s takes to reach 0 on σ = 0, where `ṡ = −λs − μ·sig(s, η)`:
/// `t_s = 1/(λ(1−η))·ln((λ|s0|^(1−η) + μ)/μ)` (Lemma 1 with V = |s|).
pub fn t_s(s0: f64, lam: f64, mu: f64, eta: f64) -> f64 {
    lemma1_time(s0.abs(), lam, mu, eta)
}

/// Lemma 1 (eq. 5) with `t0 = 0`: the time by which `V̇ ≤ −αV − βV^η` drives `V(0) = v0` to 0.
pub fn lemma1_time(v0: f64, alpha: f64, beta: f64, eta: f64) -> f64 {
    1.0 / (alpha * (1.0 - eta)) * ((alpha * libm::pow(v0, 1.0 - eta) + beta) / beta).ln()
}

/// The discretisation band of σ under a fixed step `h`: the positive root of
/// `ε = 2h·(χ + κ·ε^η + γ·ε)`.
///
/// With the exact model, `σ̇ = −κ·sig(σ, η) − γσ − χ·sgn(σ)` (eqs. 12–16), so
/// one step moves σ by at most `h·sup|σ̇|` over the band, and a step that
/// crosses zero lands within that distance of it; the factor 2 leaves room for
/// the RK3 stages evaluated on the other side of the switch. Returns +inf when
/// `2hγ ≥ 1` (the linear part alone leaves the band unbounded).
pub fn sigma_band(h: f64, chi: f64, kappa: f64, gamma: f64, eta: f64) -> f64 {
    let g = |e: f64| e - 2.0 * h * (chi + kappa * libm::pow(e, eta) + gamma * e);
    if 2.0 * h * gamma >= 1.0 {
        return f64::INFINITY;
    }
    let mut hi = 2.0 * h * (chi + kappa + gamma) + 1e-300;
    while g(hi) <= 0.0 {
        hi *= 2.0;
    }
    let mut lo = 0.0_f64;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        // g < 0 just above 0 (κ·ε^η dominates ε), so the bracket keeps the positive root.
        if g(mid) <= 0.0 && mid > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    hi
}

/// The band of s that a σ held within `sigma_band` allows: outside
/// `|s| > (2ε/μ)^(1/η)`, `ṡ·sgn(s) ≤ −λ|s| − (μ/2)|s|^η`, so s reaches it within
/// [`t_s`] computed with μ/2.
pub fn s_band(sigma_band: f64, mu: f64, eta: f64) -> f64 {
    libm::pow(2.0 * sigma_band / mu, 1.0 / eta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lemma1_bound_is_the_exact_time_of_the_comparison_equation() {
        // V̇ = −αV − βV^η has the closed-form solution whose zero is eq. 5: integrate it finely and compare.
        let (alpha, beta, eta, v0) = (3.0, 2.0, 0.6, 5.0);
        let t_bound = lemma1_time(v0, alpha, beta, eta);
        // With W = V^(1−η): Ẇ = −(1−η)(αW + β), linear, W(t) = (W0 + β/α)e^{−(1−η)αt} − β/α.
        let w0 = libm::pow(v0, 1.0 - eta);
        let w = |t: f64| (w0 + beta / alpha) * (-(1.0 - eta) * alpha * t).exp() - beta / alpha;
        assert!(w(t_bound).abs() < 1e-12);
        assert!(w(0.99 * t_bound) > 0.0);
        assert!(t_sigma(0.0, 5.5, 2.5, 0.6) == 0.0);
    }

    #[test]
    fn sigma_band_is_the_fixed_point() {
        for &(h, chi, kappa, gamma, eta) in &[(0.01, 2.0, 2.5, 5.5, 0.6), (0.01, 0.0, 2.5, 5.5, 0.6), (0.002, 5.0, 0.5, 1.0, 0.9)] {
            let e: f64 = sigma_band(h, chi, kappa, gamma, eta);
            let rhs = 2.0 * h * (chi + kappa * e.powf(eta) + gamma * e);
            assert!(e > 0.0 && (e - rhs).abs() <= 1e-12 * e, "{e} vs {rhs}");
        }
        assert!(sigma_band(0.1, 1.0, 1.0, 5.0, 0.6).is_infinite());
    }
}
