"""Every error path: bad input raises ParameterError (a ValueError) naming the parameter."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ftsmc

SPECS = {p["name"]: p for p in ftsmc.parameters()}
REALS = [n for n, p in SPECS.items() if p["kind"] == "real"]
CHOICES = [n for n, p in SPECS.items() if p["kind"] == "choice"]


def in_range(kind: str, x: float) -> bool:
    if not math.isfinite(x):
        return False
    return {
        "finite": True,
        "positive": x > 0,
        "nonnegative": x >= 0,
        "nonzero": x != 0,
        "open_unit": 0 < x < 1,
        "one_to_two": 1 < x < 2,
    }[kind]


def check_error(exc_info, name):
    err = exc_info.value
    assert isinstance(err, ValueError)
    assert err.parameter == name
    assert name in str(err)
    assert err.allowed


NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
#: Values outside each range kind (drawn only from outside: no example can pass without the check).
OUT_OF_RANGE = {
    "finite": NON_FINITE,
    "positive": st.one_of(
        NON_FINITE, st.floats(max_value=0.0, allow_infinity=False), st.sampled_from([0.0, -0.0, -5e-324])
    ),
    "nonnegative": st.one_of(
        NON_FINITE, st.floats(max_value=-5e-324, allow_infinity=False), st.sampled_from([-5e-324, -1e308])
    ),
    "nonzero": st.one_of(NON_FINITE, st.sampled_from([0.0, -0.0])),
    "open_unit": st.one_of(
        NON_FINITE,
        st.floats(max_value=0.0, allow_infinity=False),
        st.floats(min_value=1.0, allow_infinity=False),
        st.sampled_from([0.0, -0.0, 1.0, 1e308, -5e-324]),
    ),
    "one_to_two": st.one_of(
        NON_FINITE,
        st.floats(max_value=1.0, allow_infinity=False),
        st.floats(min_value=2.0, allow_infinity=False),
        st.sampled_from([1.0, 2.0, 0.0, -1.0, 1e308]),
    ),
}


def test_every_range_kind_has_out_of_range_values():
    assert {SPECS[n]["range"] for n in REALS} <= set(OUT_OF_RANGE)


@settings(max_examples=300, deadline=None)
@given(data=st.data(), name=st.sampled_from(REALS))
def test_out_of_range_values_are_refused_with_their_name(data, name):
    kind = SPECS[name]["range"]
    value = data.draw(OUT_OF_RANGE[kind], label="value")
    assert not in_range(kind, value)
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.resolve_params("nominal", **{name: value})
    check_error(info, name)
    assert info.value.allowed == SPECS[name]["allowed"]


@pytest.mark.parametrize("name", REALS)
@pytest.mark.parametrize("value", ["fast", None, [1.0], True])
def test_wrong_types_for_numbers(name, value):
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(**{name: value})
    check_error(info, name)


@pytest.mark.parametrize("name", CHOICES)
@pytest.mark.parametrize("value", ["nonsense", 1.0, ""])
def test_bad_choices(name, value):
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(**{name: value})
    check_error(info, name)


def test_unknown_names_runs_and_controllers():
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(chii=3)
    check_error(info, "chii")
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate("noisy_masses")
    check_error(info, "run")
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate("nominal", "lqr")
    check_error(info, "controller")
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(3)
    check_error(info, "run")


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, "1", True, None])
def test_bad_seeds(seed):
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate("noisy", seed=seed)
    check_error(info, "seed")


def test_cross_parameter_checks():
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(dm=-2.0)
    check_error(info, "dm")
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(mode="sampled", control_period=0.015)
    check_error(info, "control_period")
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate(h=1e-9, t_end=1e3)
    check_error(info, "h")
    # Found by the bad-input campaign: these allocated without bound (the process was OOM-killed).
    with pytest.raises(ftsmc.ParameterError, match="at most 1e8 noise samples") as info:
        ftsmc.simulate("noisy", noise_period=5e-324)
    check_error(info, "noise_period")
    with pytest.raises(ftsmc.ParameterError, match="h <= t_end") as info:
        ftsmc.simulate("noisy", h=1e300)
    check_error(info, "h")


@pytest.mark.parametrize(
    "noise, fragment",
    [
        (np.zeros((10, 2)), "rows"),
        (np.zeros((4001, 3)), "(samples, 2)"),
        (np.zeros(4001), "(samples, 2)"),
        (np.full((4001, 2), np.nan), "not finite"),
        ([["a", "b"]], "float"),
    ],
)
def test_bad_noise_arrays(noise, fragment):
    with pytest.raises(ftsmc.ParameterError) as info:
        ftsmc.simulate("noisy", noise=noise)
    check_error(info, "noise")
    assert fragment in str(info.value) or fragment in info.value.allowed


def test_noise_rows_needed_are_reported():
    assert ftsmc.noise_samples("noisy") == 4001
    assert ftsmc.noise_samples("noisy", t_end=1.0, noise_period=0.02) == 51
    with pytest.raises(ftsmc.ParameterError, match="4001"):
        ftsmc.simulate("noisy", noise=np.zeros((4000, 2)))
