"""An independent, plain-Python implementation of docs/model.md, written from the
spec rather than from the Rust code, to hold the engine against.

It uses Python's ``math`` module (the platform's libm), not the engine's
``libm`` crate, so agreement is to round-off, not bit for bit.
"""

from __future__ import annotations

import math

import numpy as np


def sgn(x: float) -> float:
    return (x > 0) - (x < 0)


def sig(x: float, p: float) -> float:
    return sgn(x) * abs(x) ** p


def switch(x: float, phi: float) -> float:
    """sat(x/φ) for a boundary layer φ > 0, sgn(x) without one."""
    return max(-1.0, min(1.0, x / phi)) if phi > 0 else sgn(x)


def simulate(p: dict, controller: str, noise: np.ndarray | None) -> dict[str, np.ndarray]:
    """Simulate docs/model.md's closed loop in continuous mode; ``p`` is the full parameter dict."""
    assert p["mode"] == "continuous"
    h = p["h"]
    n_steps = math.ceil(p["t_end"] / h * (1 - 1e-12))
    m0 = p["m_c"] + p["m_s"] / 3

    def plant_accel(t, x1, x2, u):
        m = m0 + (p["dm"] if t >= p["t_m"] else 0.0)
        fd = p["d_amp"] * math.sin(p["d_omega"] * t) if t >= p["d_on"] else 0.0
        fa = -p["k"] * x1 - p["k"] * u + fd
        if p["friction"] == "sign" or abs(x2) > p["v_tol"]:
            ff = -p["mu_k"] * m * p["g"] * sgn(x2)
        else:
            lim = p["mu_s"] * m * p["g"]
            ff = -min(max(fa, -lim), lim)
        return (fa + ff) / m

    def ref(t):
        A, w = p["r_amp"], p["r_omega"]
        return (A * math.sin(w * t), A * w * math.cos(w * t), -A * w**2 * math.sin(w * t), -A * w**3 * math.cos(w * t))

    a = p["k_hat"] / p["m_hat"]

    def f(t, y, n):
        x1, x2, z = y
        x1d, x2d, x2d_dot, x2d_ddot = ref(t)
        x1m, x2m = x1 + n[0], x2 + n[1]
        e1, e2 = x1m - x1d, x2m - x2d
        if controller == "pid":
            u = p["kp"] * e1 + p["kd"] * e2 + p["ki"] * z
            acc = plant_accel(t, x1, x2, u)
            return (x2, acc, e1), u, math.nan, math.nan
        f_hat = -a * x1m - p["mu_hat"] * p["g"] * sgn(x2m)
        if controller == "smc":  # u = [f̂ − ẋ2d + λ·e2 + K·sat(s/φ)]/a, s = e2 + λ·e1
            s = e2 + p["smc_lam"] * e1
            u = (f_hat - x2d_dot + p["smc_lam"] * e2 + p["smc_k"] * switch(s, p["smc_phi"])) / a
            return (x2, plant_accel(t, x1, x2, u), 0.0), u, s, math.nan
        if controller == "ntsmc":  # u = [f̂ − ẋ2d + (β/ρ)·sig(e2, 2−ρ) + K·sat(s/φ)]/a, s = e1 + sig(e2, ρ)/β
            beta, rho = p["ntsmc_beta"], p["ntsmc_rho"]
            s = e1 + sig(e2, rho) / beta
            u = (f_hat - x2d_dot + beta / rho * sig(e2, 2 - rho) + p["ntsmc_k"] * switch(s, p["ntsmc_phi"])) / a
            return (x2, plant_accel(t, x1, x2, u), 0.0), u, s, math.nan
        if controller == "sta":  # u = [f̂ − ẋ2d + λ·e2 + k1·sig(s, ½) + w]/a, ẇ = k2·sgn(s)
            s = e2 + p["sta_lam"] * e1
            u = (f_hat - x2d_dot + p["sta_lam"] * e2 + p["sta_k1"] * sig(s, 0.5) + z) / a
            return (x2, plant_accel(t, x1, x2, u), p["sta_k2"] * sgn(s)), u, s, math.nan
        assert controller == "ftsmc", controller
        u = z
        acc = plant_accel(t, x1, x2, u)
        e2_hat = f_hat - x2d_dot - a * u
        f_dot = -a * x2m
        s = p["c1"] * e1 + p["c2"] * e2
        s_dot_model = p["c1"] * e2 + p["c2"] * e2_hat
        s_dot = p["c1"] * e2 + p["c2"] * (acc - x2d_dot) if p["accel"] == "plant" else s_dot_model
        sigma = s_dot + p["lam"] * s + p["mu"] * sig(s, p["eta"])
        phi = p["lam"] + p["mu"] * p["eta"] * max(abs(s), p["s_min"]) ** (p["eta"] - 1)
        big_s = s_dot_model if p["phi_sdot"] == "model" else s_dot
        u_dot = (
            p["m_hat"]
            / (p["k_hat"] * p["c2"])
            * (
                p["c1"] * e2_hat
                + p["c2"] * (f_dot - x2d_ddot)
                + p["kappa"] * sig(sigma, p["eta"])
                + p["gamma"] * sigma
                + p["chi"] * switch(sigma, p["chi_phi"])
                + big_s * phi
            )
        )
        return (x2, acc, u_dot), u, s, sigma

    y = (p["x1_0"], p["x2_0"], 0.0)
    out = {k: [] for k in ("t", "x1", "x2", "u", "s", "sigma")}
    for i in range(n_steps + 1):
        t = i * h
        k = math.floor(t / p["noise_period"] + 1e-9)
        n = (0.0, 0.0) if noise is None else (float(noise[k, 0]), float(noise[k, 1]))
        k1, u, s, sigma = f(t, y, n)
        for key, v in zip(out, (t, y[0], y[1], u, s, sigma), strict=True):
            out[key].append(v)
        if i == n_steps:
            break
        y2 = tuple(yi + h / 2 * ki for yi, ki in zip(y, k1, strict=True))
        k2 = f(t + h / 2, y2, n)[0]
        y3 = tuple(yi + 3 * h / 4 * ki for yi, ki in zip(y, k2, strict=True))
        k3 = f(t + 3 * h / 4, y3, n)[0]
        y = tuple(yi + h * (2 / 9 * a1 + 1 / 3 * a2 + 4 / 9 * a3) for yi, a1, a2, a3 in zip(y, k1, k2, k3, strict=True))
    return {k: np.array(v) for k, v in out.items()}


def rhs_function(p: dict, controller: str):
    """The closed loop's right-hand side F(t, y) without noise, for adaptive solvers (benches)."""
    a = p["k_hat"] / p["m_hat"]
    m0 = p["m_c"] + p["m_s"] / 3

    def f(t, y):
        x1, x2, z = y
        A, w = p["r_amp"], p["r_omega"]
        x1d, x2d, x2d_dot, x2d_ddot = (
            A * math.sin(w * t),
            A * w * math.cos(w * t),
            -A * w**2 * math.sin(w * t),
            -A * w**3 * math.cos(w * t),
        )
        e1, e2 = x1 - x1d, x2 - x2d
        m = m0 + (p["dm"] if t >= p["t_m"] else 0.0)
        fd = p["d_amp"] * math.sin(p["d_omega"] * t) if t >= p["d_on"] else 0.0
        u = z if controller == "ftsmc" else p["kp"] * e1 + p["kd"] * e2 + p["ki"] * z
        fa = -p["k"] * x1 - p["k"] * u + fd
        if abs(x2) > p["v_tol"]:
            ff = -p["mu_k"] * m * p["g"] * sgn(x2)
        else:
            lim = p["mu_s"] * m * p["g"]
            ff = -min(max(fa, -lim), lim)
        acc = (fa + ff) / m
        if controller == "pid":
            return (x2, acc, e1), u
        f_hat = -a * x1 - p["mu_hat"] * p["g"] * sgn(x2)
        e2_hat = f_hat - x2d_dot - a * u
        s = p["c1"] * e1 + p["c2"] * e2
        sdm = p["c1"] * e2 + p["c2"] * e2_hat
        sd = p["c1"] * e2 + p["c2"] * (acc - x2d_dot)
        sigma = sd + p["lam"] * s + p["mu"] * sig(s, p["eta"])
        phi = p["lam"] + p["mu"] * p["eta"] * max(abs(s), p["s_min"]) ** (p["eta"] - 1)
        u_dot = (
            p["m_hat"]
            / (p["k_hat"] * p["c2"])
            * (
                p["c1"] * e2_hat
                + p["c2"] * (-a * x2 - x2d_ddot)
                + p["kappa"] * sig(sigma, p["eta"])
                + p["gamma"] * sigma
                + p["chi"] * switch(sigma, p["chi_phi"])
                + sdm * phi
            )
        )
        return (x2, acc, u_dot), u

    return f
