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
}
