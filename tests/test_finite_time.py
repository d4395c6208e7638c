"""Theorem 1 on the exact, frictionless, unperturbed plant (hypothesis over gains and plants).

σ enters its discretisation band no later than t_σ + h; s then reaches its band
by t_σ + h + t_s (t_s with μ/2, the margin a σ inside its band leaves); after that
e1 decays at the rate c1/c2 down to the floor sup|s|/c1.

χ is drawn from [0.5, 5]: with χ → 0 the reaching relies on κ·|σ|^η alone, and
near s = 0 the s_min clamp's mismatch μη·ṡ·(|s|^(η−1) − s_min^(η−1)), which
sigma_band does not count, can outweigh it (hypothesis found such cases).
η is drawn from [0.5, 0.95]: below 1/2 that mismatch grows like |s|^(2η−1).
"""

import numpy as np
from conftest import exact_plant
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import ftsmc


@settings(max_examples=int(__import__("os").environ.get("FTSMC_FT_EXAMPLES", "60")), deadline=None)
@given(
    m_c=st.floats(0.3, 3.0),
    m_s=st.floats(0.0, 1.0),
    k=st.floats(50.0, 400.0),
    c1=st.floats(0.2, 3.0),
    c2=st.floats(0.02, 0.2),
    lam=st.floats(1.0, 20.0),
    mu=st.floats(0.2, 3.0),
    eta=st.floats(0.5, 0.95),
    kappa=st.floats(0.5, 5.0),
    gamma=st.floats(1.0, 10.0),
    chi=st.floats(0.5, 5.0),
    h=st.sampled_from([0.01, 0.005, 0.002]),
    x1_0=st.floats(-0.05, 0.05),
    x2_0=st.floats(-0.2, 0.2),
)
def test_finite_time_convergence(m_c, m_s, k, c1, c2, lam, mu, eta, kappa, gamma, chi, h, x1_0, x2_0):
    # Keep h·(largest u-dynamics rate) inside explicit RK3's stability interval (≈ 2.5) with margin.
    assume(h * (c1 / c2 + lam + gamma + mu * eta * 1e-4 ** (eta - 1)) <= 2.0)
    # The e1 envelope uses sup|s| over the samples; it bounds the continuous s only
    # while the grid resolves the e1 dynamics (h·c1/c2 ≤ 1/2; hypothesis found
    # grid-scale chattering of s at h·c1/c2 = 1.28).
    assume(h * c1 / c2 <= 0.5)
    r = ftsmc.simulate(
        "nominal", "ftsmc", **exact_plant(m_c, m_s, k, c1, c2, lam, mu, eta, kappa, gamma, chi, h, x1_0, x2_0)
    )
    assert r.ok

    t_sig = ftsmc.t_sigma(r.sigma[0], gamma, kappa, eta)
    eps = ftsmc.sigma_band(h, chi, kappa, gamma, eta)
    inside = np.abs(r.sigma) <= eps
    assert inside.any() and r.t[np.argmax(inside)] <= t_sig + h + 1e-12

    t_entry = t_sig + h
    s0 = np.abs(r.s[r.t <= t_entry + 1e-12]).max()
    t1 = t_entry + ftsmc.t_s(s0, lam, mu / 2, eta)
    assume(t1 < r.t[-1] - 1.0)
    sb = ftsmc.s_band(eps, mu, eta)
    after = r.t >= t1
    assert np.all(np.abs(r.s[after]) <= sb)

    # c1·e1 + c2·ė1 = s: variation of constants bounds e1 by its decaying start plus sup|s|/c1.
    i1 = np.argmax(after)
    # Between samples s moves by at most h/2·sup|ṡ|, and ṡ = σ − λs − μ·sig(s, η) is at most ε + λ·sb + μ·sb^η there.
    s_sup = np.abs(r.s[after]).max() + h / 2 * (eps + lam * sb + mu * sb**eta)
    envelope = abs(r.e1[i1]) * np.exp(-(c1 / c2) * (r.t[after] - r.t[i1])) + s_sup / c1
    assert np.all(np.abs(r.e1[after]) <= envelope + 1e-9)
