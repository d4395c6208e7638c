"""The engine against an independent implementation of docs/model.md, on all four runs."""

import numpy as np
import pytest
import reference_model

import ftsmc

# Both implementations evaluate the same formulas; they differ in the order of a few
# floating-point operations and in libm (musl's vs the platform's), i.e. by a few ulp
# per evaluation. Over 4,000 steps of a contracting closed loop such differences stay
# within ~1e4 ulp of the signal's scale: 1e-12 relative. We allow 1e-9 relative,
# still six orders below the integrator's own error at h = 0.01 (O(h³) ≈ 1e-6).
RTOL = 1e-9


@pytest.mark.parametrize("run", ftsmc.PAPER_RUNS)
@pytest.mark.parametrize("controller", ftsmc.CONTROLLERS)
def test_engine_matches_independent_implementation(run, controller):
    result = ftsmc.simulate(run, controller, seed=11)
    noise = result.noise if result.noise.size else None
    ref = reference_model.simulate(result.params, controller, noise)
    for name in ("t", "x1", "x2", "u", "s", "sigma"):
        ours, theirs = getattr(result, name), ref[name]
        assert ours.shape == theirs.shape
        # NaN only where a law has no such variable (the PID's s and σ): equal_nan may not hide a NaN elsewhere.
        no_variable = controller == "pid" and name in ("s", "sigma")
        assert (np.isnan(ours).all() and np.isnan(theirs).all()) if no_variable else np.isfinite(ours).all(), name
        scale = np.nanmax(np.abs(theirs)) if np.isfinite(theirs).any() else 1.0
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=RTOL * scale, equal_nan=True, err_msg=name)


def test_given_noise_reproduces_the_seeded_run_bit_for_bit():
    seeded = ftsmc.simulate("noisy_mass", "ftsmc", seed=5)
    given = ftsmc.simulate("noisy_mass", "ftsmc", noise=seeded.noise)
    for name in ftsmc.CSV_COLUMNS:
        np.testing.assert_array_equal(getattr(seeded, name), getattr(given, name))
    assert seeded.metrics == given.metrics


def test_an_explicit_noise_array_is_used_as_given():
    n = ftsmc.noise_samples("noisy")
    noise = np.zeros((n, 2))
    noise[:, 0] = 1e-3  # a constant position offset
    result = ftsmc.simulate("noisy", "pid", noise=noise)
    ref = reference_model.simulate(result.params, "pid", noise)
    np.testing.assert_allclose(result.x1, ref["x1"], rtol=0, atol=RTOL * np.abs(ref["x1"]).max())
    np.testing.assert_array_equal(result.noise, noise)
