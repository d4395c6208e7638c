"""Time four implementations of the same 10,000-run closed-loop workload, in one process.

    python benches/compare_peers.py [--runs 10000] [--threads 2] [--repeats 3]

The workload: the `noisy_mass` run of docs/model.md (noise, 5 N disturbance and +1.5 kg
from 20 s, Karnopp friction, 40 s at h = 0.01 s, continuous mode) for half the runs
under the FTSMC and half under the PID, with the cart mass m_c drawn uniformly from
[0.6, 1.2] kg. Each implementation computes RMS e1 over the run; their results
on a noise-free subset are checked against ftsmc before timing.

- ftsmc: `ftsmc.sweep` (Rust, rayon, `threads` threads);
- numba: `@njit(parallel=True)` with `prange` over runs, scalar state, no
  allocation per step, math.pow/sin/cos (what a skilled user writes);
- numpy: one array per state variable across all runs, stepped together;
- scipy: `solve_ivp(method="RK23")` (Bogacki–Shampine, adaptive, max_step = h) on a
  small subset, per run; its runs/s is extrapolated from the subset.

Prints runs/s (median of `repeats` timings, with min and max) and ratios to ftsmc.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

import ftsmc

P = ftsmc.resolve_params("noisy_mass")
H, N_STEPS = P["h"], round(P["t_end"] / P["h"])


def spec(runs: int, noise: bool = True) -> dict:
    return {
        "run": "noisy_mass",
        "controllers": ["ftsmc", "pid"],
        "samples": runs // 2,
        "seed": 1,
        "set": {} if noise else {"noise_amp": 0.0},
        "axes": [{"name": "m_c", "uniform": [0.6, 1.2]}],
    }


# ---------------------------------------------------------------- numba peer
NUMBA_SOURCE = r"""
from numba import njit, prange
import math
import numpy as np

@njit
def sgn(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)

@njit
def rhs(t, x1, x2, z, n1, n2, m0, ftsmc):
    A, w = p["r_amp"], p["r_omega"]
    st, ct = math.sin(w * t), math.cos(w * t)
    x1d, x2d, x2d_dot, x2d_ddot = A * st, A * w * ct, -A * w * w * st, -A * w * w * w * ct
    x1m, x2m = x1 + n1, x2 + n2
    e1, e2 = x1m - x1d, x2m - x2d
    m = m0 + (p["dm"] if t >= p["t_m"] else 0.0)
    fd = p["d_amp"] * math.sin(p["d_omega"] * t) if t >= p["d_on"] else 0.0
    if ftsmc:
        u = z
    else:
        u = p["kp"] * e1 + p["kd"] * e2 + p["ki"] * z
    fa = -p["k"] * x1 - p["k"] * u + fd
    if abs(x2) > p["v_tol"]:
        ff = -p["mu_k"] * m * p["g"] * sgn(x2)
    else:
        lim = p["mu_s"] * m * p["g"]
        ff = -min(max(fa, -lim), lim)
    acc = (fa + ff) / m
    if not ftsmc:
        return x2, acc, e1
    a = p["k_hat"] / p["m_hat"]
    f_hat = -a * x1m - p["mu_hat"] * p["g"] * sgn(x2m)
    e2_hat = f_hat - x2d_dot - a * u
    f_dot = -a * x2m
    s = p["c1"] * e1 + p["c2"] * e2
    sdm = p["c1"] * e2 + p["c2"] * e2_hat
    sd = p["c1"] * e2 + p["c2"] * (acc - x2d_dot)
    eta = p["eta"]
    sigma = sd + p["lam"] * s + p["mu"] * sgn(s) * math.pow(abs(s), eta)
    phi = p["lam"] + p["mu"] * eta * math.pow(max(abs(s), p["s_min"]), eta - 1.0)
    udot = p["m_hat"] / (p["k_hat"] * p["c2"]) * (
        p["c1"] * e2_hat + p["c2"] * (f_dot - x2d_ddot) + p["kappa"] * sgn(sigma) * math.pow(abs(sigma), eta)
        + p["gamma"] * sigma + p["chi"] * sgn(sigma) + sdm * phi
    )
    return x2, acc, udot

@njit(parallel=True)
def run_all(m_c, is_ftsmc, noise_scale, seed):
    n = m_c.size
    out = np.empty(n)
    for r in prange(n):
        np.random.seed(seed + r)
        m0 = m_c[r] + p["m_s"] / 3.0
        f = is_ftsmc[r]
        x1 = 0.0
        x2 = 0.0
        z = 0.0
        ise = 0.0
        prev = 0.0
        for i in range(N_STEPS + 1):
            t = i * H
            n1 = noise_scale * np.random.standard_normal()
            n2 = noise_scale * np.random.standard_normal()
            d1 = rhs(t, x1, x2, z, n1, n2, m0, f)
            e = x1 - p["r_amp"] * math.sin(p["r_omega"] * t)
            if i > 0:
                ise += 0.5 * (prev * prev + e * e) * H
            prev = e
            if i == N_STEPS:
                break
            d2 = rhs(t + 0.5 * H, x1 + 0.5 * H * d1[0], x2 + 0.5 * H * d1[1], z + 0.5 * H * d1[2], n1, n2, m0, f)
            d3 = rhs(t + 0.75 * H, x1 + 0.75 * H * d2[0], x2 + 0.75 * H * d2[1], z + 0.75 * H * d2[2], n1, n2, m0, f)
            x1 += H * (2.0 / 9.0 * d1[0] + 1.0 / 3.0 * d2[0] + 4.0 / 9.0 * d3[0])
            x2 += H * (2.0 / 9.0 * d1[1] + 1.0 / 3.0 * d2[1] + 4.0 / 9.0 * d3[1])
            z += H * (2.0 / 9.0 * d1[2] + 1.0 / 3.0 * d2[2] + 4.0 / 9.0 * d3[2])
        out[r] = math.sqrt(ise / (N_STEPS * H))
    return out
"""


def make_numba():
    """The numba peer, with the parameters as module-level float constants (numba folds them)."""
    import re

    source = re.sub(r'p\["(\w+)"\]', lambda m: f"P_{m.group(1)}", NUMBA_SOURCE)
    namespace = {f"P_{k}": float(v) for k, v in P.items() if not isinstance(v, str)}
    namespace.update(H=H, N_STEPS=N_STEPS)
    exec(compile(source, "numba_peer", "exec"), namespace)
    return namespace["run_all"]


# ---------------------------------------------------------------- numpy peer
def numpy_run(m_c: np.ndarray, is_ftsmc: np.ndarray, noise_scale: float, seed: int) -> np.ndarray:
    p = P
    rng = np.random.default_rng(seed)
    R = m_c.size
    m0 = m_c + p["m_s"] / 3.0
    a = p["k_hat"] / p["m_hat"]
    eta = p["eta"]

    def rhs(t, x1, x2, z, n1, n2):
        A, w = p["r_amp"], p["r_omega"]
        st, ct = math.sin(w * t), math.cos(w * t)
        x1m, x2m = x1 + n1, x2 + n2
        e1, e2 = x1m - A * st, x2m - A * w * ct
        m = m0 + (p["dm"] if t >= p["t_m"] else 0.0)
        fd = p["d_amp"] * math.sin(p["d_omega"] * t) if t >= p["d_on"] else 0.0
        u = np.where(is_ftsmc, z, p["kp"] * e1 + p["kd"] * e2 + p["ki"] * z)
        fa = -p["k"] * x1 - p["k"] * u + fd
        lim = p["mu_s"] * m * p["g"]
        ff = np.where(np.abs(x2) > p["v_tol"], -p["mu_k"] * m * p["g"] * np.sign(x2), -np.clip(fa, -lim, lim))
        acc = (fa + ff) / m
        f_hat = -a * x1m - p["mu_hat"] * p["g"] * np.sign(x2m)
        e2_hat = f_hat + A * w * w * st - a * u
        s = p["c1"] * e1 + p["c2"] * e2
        sdm = p["c1"] * e2 + p["c2"] * e2_hat
        sd = p["c1"] * e2 + p["c2"] * (acc + A * w * w * st)
        sigma = sd + p["lam"] * s + p["mu"] * np.sign(s) * np.abs(s) ** eta
        phi = p["lam"] + p["mu"] * eta * np.maximum(np.abs(s), p["s_min"]) ** (eta - 1.0)
        udot = (
            p["m_hat"]
            / (p["k_hat"] * p["c2"])
            * (
                p["c1"] * e2_hat
                + p["c2"] * (-a * x2m + A * w**3 * ct)
                + p["kappa"] * np.sign(sigma) * np.abs(sigma) ** eta
                + p["gamma"] * sigma
                + p["chi"] * np.sign(sigma)
                + sdm * phi
            )
        )
        return x2, acc, np.where(is_ftsmc, udot, e1)

    x1, x2, z = np.zeros(R), np.zeros(R), np.zeros(R)
    ise, prev = np.zeros(R), np.zeros(R)
    for i in range(N_STEPS + 1):
        t = i * H
        n1, n2 = noise_scale * rng.standard_normal(R), noise_scale * rng.standard_normal(R)
        d1 = rhs(t, x1, x2, z, n1, n2)
        e = x1 - p["r_amp"] * math.sin(p["r_omega"] * t)
        if i > 0:
            ise += 0.5 * (prev * prev + e * e) * H
        prev = e
        if i == N_STEPS:
            break
        d2 = rhs(t + 0.5 * H, x1 + 0.5 * H * d1[0], x2 + 0.5 * H * d1[1], z + 0.5 * H * d1[2], n1, n2)
        d3 = rhs(t + 0.75 * H, x1 + 0.75 * H * d2[0], x2 + 0.75 * H * d2[1], z + 0.75 * H * d2[2], n1, n2)
        x1 = x1 + H * (2 / 9 * d1[0] + 1 / 3 * d2[0] + 4 / 9 * d3[0])
        x2 = x2 + H * (2 / 9 * d1[1] + 1 / 3 * d2[1] + 4 / 9 * d3[1])
        z = z + H * (2 / 9 * d1[2] + 1 / 3 * d2[2] + 4 / 9 * d3[2])
    return np.sqrt(ise / (N_STEPS * H))


# ---------------------------------------------------------------- scipy peer
def scipy_run(m_c: float, ftsmc_law: bool) -> float:
    """One noise-free run with solve_ivp(RK23); the control state integrated with the plant."""
    from scipy.integrate import solve_ivp

    p = dict(P, m_c=float(m_c), noise_amp=0.0)
    rhs = reference_model_rhs(p, "ftsmc" if ftsmc_law else "pid")  # tests/reference_model.py

    def f(t, y):
        (dx1, dx2, dz), _ = rhs(float(t), [float(v) for v in y])
        return [dx1, dx2, dz]

    sol = solve_ivp(f, (0.0, p["t_end"]), [0.0, 0.0, 0.0], method="RK23", max_step=H, t_eval=np.arange(N_STEPS + 1) * H)
    e = sol.y[0] - p["r_amp"] * np.sin(p["r_omega"] * sol.t)
    return float(np.sqrt(np.trapezoid(e * e, sol.t) / p["t_end"]))


def reference_model_rhs(p: dict, controller: str):
    import reference_model

    return reference_model.rhs_function(p, controller)


def timed(fn, repeats: int) -> tuple[float, float, float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scipy-runs", type=int, default=4)
    args = ap.parse_args()
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    import numba

    numba.set_num_threads(args.threads)
    runs = args.runs
    df = ftsmc.sweep(spec(runs), threads=args.threads)
    m_c = df["m_c"].to_numpy()
    is_ftsmc = (df["controller"] == "ftsmc").to_numpy()
    scale = P["noise_amp"] * math.sqrt(P["noise_var"])

    # Check the peers compute the same model: noise-free subset against ftsmc.
    check = ftsmc.sweep(spec(8, noise=False), threads=1)
    mc, isf = check["m_c"].to_numpy(), (check["controller"] == "ftsmc").to_numpy()
    numba_run = make_numba()
    for name, got in [("numba", numba_run(mc, isf, 0.0, 0)), ("numpy", numpy_run(mc, isf, 0.0, 0))]:
        np.testing.assert_allclose(got, check["rms_e1"].to_numpy(), rtol=1e-6, err_msg=name)
    sc = [scipy_run(mc[i], bool(isf[i])) for i in range(2)]
    print(
        f"check: numba and numpy agree with ftsmc on 8 noise-free runs (rtol 1e-6); scipy RK23 adaptive RMS e1 {sc} vs ftsmc {list(check['rms_e1'][:2])}"
    )

    # ftsmc and numba alternate, repeat by repeat, so drift in the machine's speed hits both alike.
    numba_run(m_c[:16], is_ftsmc[:16], scale, 1)  # compile outside the timing
    pairs = {"ftsmc": [], "numba": []}
    for _ in range(args.repeats):
        for name, fn in (
            ("ftsmc", lambda: ftsmc.sweep(spec(runs), threads=args.threads, progress=False)),
            ("numba", lambda: numba_run(m_c, is_ftsmc, scale, 1)),
        ):
            t0 = time.perf_counter()
            fn()
            pairs[name].append(time.perf_counter() - t0)
    results = {name: (statistics.median(ts), min(ts), max(ts), None) for name, ts in pairs.items()}
    ratios = sorted(b / a for a, b in zip(pairs["ftsmc"], pairs["numba"], strict=True))
    results["numpy"] = timed(lambda: numpy_run(m_c, is_ftsmc, scale, 1), 1)
    k = args.scipy_runs
    med, lo, hi, _ = timed(lambda: [scipy_run(m_c[i], bool(is_ftsmc[i])) for i in range(k)], 1)
    results["scipy"] = (med * runs / k, lo * runs / k, hi * runs / k, None)

    print(f"\n{runs} runs of 40 s (4,000 BS3 steps), {args.threads} threads; runs/s as median (min..max) over repeats")
    base = runs / results["ftsmc"][0]
    for name, (med, lo, hi, _) in results.items():
        rate = runs / med
        print(
            f"{name:>6}: {rate:12,.0f} runs/s  ({runs / hi:,.0f} .. {runs / lo:,.0f})   ftsmc/{name} = {base / rate:6.2f}"
        )
    if k:
        print(f"(scipy: {k} runs timed, extrapolated to {runs})")
    print(
        f"ftsmc/numba per alternating pair: median {statistics.median(ratios):.2f} (min {ratios[0]:.2f}, max {ratios[-1]:.2f})"
    )


if __name__ == "__main__":
    main()
