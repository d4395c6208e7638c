"""The Python API: result object, metrics, seeds, theory helpers, divergence."""

import math

import numpy as np
import pytest

import ftsmc


def test_result_arrays_and_metrics():
    r = ftsmc.simulate("noisy", "ftsmc", seed=3)
    assert r.status == "completed" and r.ok and r.t_diverged is None
    n = round(40 / 0.01) + 1
    for name in ("t", "x1", "x2", "u", "x1d", "x2d", "e1", "s", "sigma", "accel"):
        a = getattr(r, name)
        assert a.dtype == np.float64 and a.shape == (n,), name
    assert r.noise.shape == (n, 2)
    np.testing.assert_allclose(r.t, np.arange(n) * 0.01, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.e1, r.x1 - r.x1d)
    np.testing.assert_allclose(r.x1d, 0.02 * np.sin(r.t), rtol=0, atol=1e-15)
    assert set(r.metrics) == set(ftsmc.metric_names())
    # Metrics are accumulated in the run; they agree with the arrays to round-off.
    dt = np.diff(r.t)
    ise = np.sum(0.5 * (r.e1[:-1] ** 2 + r.e1[1:] ** 2) * dt)
    assert r.metrics["ise"] == pytest.approx(ise, rel=1e-12)
    assert r.metrics["rms_e1"] == pytest.approx(math.sqrt(ise / 40), rel=1e-12)
    assert r.metrics["u_total_variation"] == pytest.approx(np.abs(np.diff(r.u)).sum(), rel=1e-12)
    assert r.metrics["max_abs_e1_post"] == np.abs(r.e1[r.t >= 20]).max()
    assert r.metrics["iae_pre"] + r.metrics["iae_post"] == pytest.approx(r.metrics["iae"], rel=1e-12)
    assert r.params["noise_amp"] == 0.001 and r.params["dm"] == 0.0


def test_pid_has_no_sliding_variables():
    r = ftsmc.simulate("nominal", "pid")
    assert np.isnan(r.s).all() and np.isnan(r.sigma).all()
    assert math.isnan(r.metrics["sigma_settle"])
    assert r.noise.shape == (0, 2)


def test_seed_reproducible_and_distinct():
    a, b, c = (ftsmc.simulate("noisy", "ftsmc", seed=s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.x1, b.x1)
    assert not np.array_equal(a.noise, c.noise)
    # The noise is a·√v·N(0,1) per channel: sample std ≈ 0.001·√0.2.
    assert np.std(a.noise, axis=0) == pytest.approx([0.001 * math.sqrt(0.2)] * 2, rel=0.1)
    assert abs(np.corrcoef(a.noise.T)[0, 1]) < 0.1


def test_paper_runs_differ_as_the_table_says():
    p = {run: ftsmc.resolve_params(run) for run in ftsmc.PAPER_RUNS}
    assert p["nominal"]["noise_amp"] == 0 and p["noisy"]["noise_amp"] == 0.001
    assert p["noisy_mass"]["dm"] == 1.5 and p["noisy"]["dm"] == 0
    assert p["experiment"]["d_amp"] == 0 and p["experiment"]["dm"] == 1.5
    assert p["nominal"]["m_hat"] == pytest.approx(0.85 + 0.26 / 3)


def test_controller_model_does_not_follow_the_plant():
    assert ftsmc.resolve_params(m_c=2.0)["m_hat"] == pytest.approx(0.85 + 0.26 / 3)
    assert ftsmc.resolve_params(k=300.0)["k_hat"] == 177.0


def test_sampled_mode_holds_u_over_the_control_period():
    r = ftsmc.simulate("nominal", "pid", mode="sampled", control_period=0.03)
    du = np.diff(r.u)
    held = np.ones(du.size, bool)
    held[2::3] = False  # u changes only at t = 0.03, 0.06, ...
    assert np.all(du[held] == 0) and np.all(du[~held] != 0)


def test_halving_h_changes_a_smooth_run_at_third_order():
    # PID, no noise, no friction, no disturbance: a smooth closed loop, BS3 global error ∝ h³,
    # so the max difference between runs at h and h/2 on the common grid shrinks 8-fold per halving.
    kw = dict(mu_s=0.0, mu_k=0.0, d_amp=0.0, t_end=5.0)
    hs = (0.01, 0.005, 0.0025)
    x = [ftsmc.simulate("nominal", "pid", h=h, **kw).x1[:: 2**i] for i, h in enumerate(hs)]
    ratio = np.abs(x[0] - x[1]).max() / np.abs(x[1] - x[2]).max()
    assert ratio == pytest.approx(8, rel=0.15)


def test_lemma1_bounds():
    eta, gamma, kappa, sigma0 = 0.6, 5.5, 2.5, -0.3
    eb = (eta + 1) / 2
    a, b, v0 = 2 * gamma, 2**eb * kappa, sigma0**2 / 2
    expected = 1 / (a * (1 - eb)) * math.log((a * v0 ** (1 - eb) + b) / b)
    assert ftsmc.t_sigma(sigma0, gamma, kappa, eta) == pytest.approx(expected, rel=1e-14)
    assert ftsmc.t_s(0.01, 10, 1.5, 0.6) == pytest.approx(
        1 / (10 * 0.4) * math.log((10 * 0.01**0.4 + 1.5) / 1.5), rel=1e-14
    )
    r = ftsmc.simulate("nominal", "ftsmc")
    bounds = ftsmc.finite_time_bounds(r)
    assert bounds["sigma0"] == r.sigma[0] and bounds["t_sigma"] > 0
    with pytest.raises(ftsmc.ParameterError, match="eta"):
        ftsmc.t_sigma(0.1, 1, 1, 1.0)
    with pytest.raises(ftsmc.ParameterError, match="gamma"):
        ftsmc.t_sigma(0.1, -1, 1, 0.5)


def test_chi_requirement_along_a_run():
    quiet = ftsmc.chi_requirement(
        ftsmc.simulate("nominal", "ftsmc", **{"mu_s": 0.0, "mu_k": 0.0, "mu_hat": 0.0, "d_amp": 0.0})
    )
    # Frictionless, undisturbed, exact stiffness and nominal mass: nothing to reject.
    assert quiet.max_required < 1e-6 and quiet.satisfied
    disturbed = ftsmc.chi_requirement(ftsmc.simulate("nominal", "ftsmc", mu_s=0.0, mu_k=0.0, mu_hat=0.0))
    # The 5 N disturbance on m̂ needs about (c1 + c2Φ)·5/m̂ ≥ 5.3 > χ = 2 after 20 s.
    assert not disturbed.satisfied and disturbed.first_violation >= 20.0
    assert disturbed.max_required > 5.0
    with pytest.raises(ftsmc.ParameterError, match="result"):
        ftsmc.chi_requirement(ftsmc.simulate("nominal", "pid"))


@pytest.mark.parametrize("controller, gains", [("pid", {"kp": -1e4}), ("ftsmc", {"c2": -0.05})])
def test_divergent_run_ends_with_finite_arrays(controller, gains):
    r = ftsmc.simulate("nominal", controller, **gains)
    assert r.status == "diverged" and not r.ok
    assert 0 < r.t_diverged < 40
    assert 1 < r.t.size < 4001 and r.t[-1] < r.t_diverged
    for name in ftsmc.CSV_COLUMNS:
        a = getattr(r, name)
        if controller == "pid" and name in ("s", "sigma"):
            assert np.isnan(a).all(), name  # the PID has no sliding variables
        else:
            assert np.isfinite(a).all(), name  # finite up to the last sample kept: a NaN fails here
    assert r.metrics["finite"] == 0.0
    assert r.message.startswith("diverged at t = ")


def test_to_pandas_and_plot():
    pd = pytest.importorskip("pandas")
    r = ftsmc.simulate("noisy", "ftsmc")
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns[:8]) == list(ftsmc.CSV_COLUMNS) and len(df) == r.t.size
    fig = r.plot()
    assert len(fig.axes) == 4
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_parameters_lists_the_vocabulary():
    names = {p["name"] for p in ftsmc.parameters()}
    model_md = "m_c m_s k g mu_s mu_k v_tol friction dm t_m d_amp d_omega d_on r_amp r_omega noise_amp noise_var noise_period c1 c2 lam mu eta kappa gamma chi s_min m_hat k_hat mu_hat kp ki kd accel phi_sdot h t_end mode control_period"
    assert set(model_md.split()) <= names
    for p in ftsmc.parameters():
        assert p["unit"] and p["doc"] and p["allowed"]


def test_a_run_past_x1_max_ends_as_diverged():
    # An unstable PID drives x1 past the bound long before it overflows.
    r = ftsmc.simulate("nominal", "pid", kp=-2.0, x1_max=0.05)
    assert r.status == "diverged" and np.abs(r.x1).max() <= 0.05
    assert np.isfinite(r.x1).all()  # it ended on the bound, not on a non-finite state: the message says both
    assert "x1_max = 0.05 m" in r.message and "finite" in r.message
    assert r.t_diverged == pytest.approx(r.t[-1] + r.params["h"])  # the step after the last kept sample
    ok = ftsmc.simulate("nominal", "pid", x1_max=0.05)
    assert ok.status == "completed"


def test_step_too_large_for_the_gains_warns_with_the_largest_stable_h():
    p = ftsmc.resolve_params("nominal", h=0.05)
    rate = abs(p["c1"] / p["c2"]) + p["lam"] + p["mu"] * p["eta"] * p["s_min"] ** (p["eta"] - 1)
    with pytest.warns(RuntimeWarning, match="largest stable h") as record:
        ftsmc.simulate("nominal", "ftsmc", h=0.05)
    message = str(record[0].message)
    assert f"{2.5 / rate:.3g}" in message and "c1/c2" in message and "s_min" in message
    assert record[0].filename == __file__  # points at the caller
    # The paper's step is inside the region: no warning (filterwarnings = error would fail the test).
    ftsmc.simulate("nominal", "ftsmc")
    ftsmc.simulate("nominal", "pid", h=0.05)  # the check is the FTSMC's
