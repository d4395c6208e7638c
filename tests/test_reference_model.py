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
#: The laws whose output is not Lipschitz in the measurement (NTSMC's sig(e2, 2 − ρ), STA's
#: sig(s, ½)): near e2 = 0 or s = 0 they amplify a last-bit difference without bound, so the
#: contracting-loop argument above does not hold for them. For them the engine is held to
#: the loop's own measured sensitivity instead: how far the engine's trajectory moves when
#: every noise sample is moved by PERTURBATION (about 100 times the round-off of the
#: signals, ~1e-17), a bound derived from the run, not chosen to pass.
NON_LIPSCHITZ = ("ntsmc", "sta")
PERTURBATION = 1e-15


def round_off_sensitivity(result, controller: str) -> dict[str, float]:
    """max |Δ| of each signal when every noise sample of ``result``'s run moves by ±PERTURBATION."""
    n = ftsmc.noise_samples(result.run, **result.params)
    base = result.noise if result.noise.size else np.zeros((n, 2))
    rng = np.random.default_rng(0)
    moved = base + PERTURBATION * rng.choice([-1.0, 1.0], size=base.shape)
    # Not the first sample: at t = 0 the noise-free runs measure x2 = 0 exactly, where sgn(x2m)
    # in f̂ jumps; a perturbation there would measure that jump, not the round-off.
    moved[0] = base[0]
    a = ftsmc.simulate(result.run, controller, noise=base, **result.params)
    b = ftsmc.simulate(result.run, controller, noise=moved, **result.params)
    return {
        name: float(np.nanmax(np.abs(getattr(a, name) - getattr(b, name)), initial=0.0))
        for name in ("x1", "x2", "u", "s")
    }


@pytest.mark.parametrize("run", ftsmc.PAPER_RUNS)
@pytest.mark.parametrize("controller", ftsmc.CONTROLLERS)
def test_engine_matches_independent_implementation(run, controller):
    result = ftsmc.simulate(run, controller, seed=11)
    noise = result.noise if result.noise.size else None
    ref = reference_model.simulate(result.params, controller, noise)
    sensitivity = round_off_sensitivity(result, controller) if controller in NON_LIPSCHITZ else {}
    for name in ("t", "x1", "x2", "u", "s", "sigma"):
        ours, theirs = getattr(result, name), ref[name]
        assert ours.shape == theirs.shape
        # NaN only where a law has no such variable (the PID's s and σ): equal_nan may not hide a NaN elsewhere.
        no_variable = (controller == "pid" and name in ("s", "sigma")) or (
            controller in ("smc", "ntsmc", "sta") and name == "sigma"
        )
        assert (np.isnan(ours).all() and np.isnan(theirs).all()) if no_variable else np.isfinite(ours).all(), name
        scale = np.nanmax(np.abs(theirs)) if np.isfinite(theirs).any() else 1.0
        atol = max(RTOL * scale, sensitivity.get(name, 0.0))
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=atol, equal_nan=True, err_msg=name)


@pytest.mark.parametrize("controller", ["ftsmc", "smc", "ntsmc"])
def test_boundary_layers_match_the_independent_implementation(controller):
    layer = {"ftsmc": {"chi": 20.0, "chi_phi": 0.1}, "smc": {"smc_phi": 0.2}, "ntsmc": {"ntsmc_phi": 0.01}}[controller]
    result = ftsmc.simulate("noisy", controller, seed=3, **layer)
    ref = reference_model.simulate(result.params, controller, result.noise)
    for name in ("x1", "u", "s"):
        theirs = ref[name]
        np.testing.assert_allclose(
            getattr(result, name), theirs, rtol=0, atol=RTOL * np.abs(theirs).max(), err_msg=name
        )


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
