"""An explicit ``noise=`` array: real floating data only, everything else refused as a wrong type."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import ftsmc

KW = {"t_end": 0.1}  # a short run: the check is the point
ROWS = ftsmc.noise_samples("noisy", **KW)


def zeros(dtype):
    return np.zeros((ROWS, 2), dtype=dtype)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64, ">f8"])
def test_real_floating_arrays_are_used_as_given(dtype):
    noise = np.full((ROWS, 2), 1e-3, dtype=dtype)
    r = ftsmc.simulate("noisy", "pid", noise=noise, **KW)
    np.testing.assert_array_equal(r.noise, noise.astype(np.float64))


@pytest.mark.parametrize("row", [[0.001, -0.002], [0, 1], (0.5, 2)])
def test_lists_of_python_numbers_are_accepted(row):
    r = ftsmc.simulate("noisy", "pid", noise=[row] * ROWS, **KW)
    np.testing.assert_array_equal(r.noise, np.array([row] * ROWS, dtype=np.float64))


@pytest.mark.parametrize(
    "noise, got",
    [
        (zeros(np.complex128) + 1e-3j, "complex128"),  # the imaginary part would be dropped
        (np.ma.masked_array(zeros(np.float64), mask=True), "masked"),  # the mask would be ignored
        (zeros(bool), "bool"),
        (zeros(np.int64), "int64"),
        (zeros("U3"), "<U3"),
        (zeros(object), "object"),
        ([[True, False]] * ROWS, "bool"),
        ([[1.0, 1 + 2j]] * ROWS, "complex"),
        ([["0.1", "0.2"]] * ROWS, "str"),
        ([[0.1, None]] * ROWS, "NoneType"),
        ("0.1, 0.2", "str"),
        (b"\x00" * 16, "bytes"),
        (3.0, "float"),
        ({"n1": [0.0], "n2": [0.0]}, "dict"),
    ],
)
def test_other_arrays_are_refused_as_a_wrong_type(noise, got):
    with pytest.raises(ftsmc.WrongTypeError) as info:
        ftsmc.simulate("noisy", "pid", noise=noise, **KW)
    assert info.value.parameter == "noise" and "`noise`" in str(info.value)
    assert got in str(info.value)
    assert "float" in info.value.allowed
    assert isinstance(info.value, TypeError) and isinstance(info.value, ftsmc.ParameterError)


REFUSED_DTYPES = st.one_of(
    hnp.complex_number_dtypes(),
    hnp.boolean_dtypes(),
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.unicode_string_dtypes(),
    hnp.byte_string_dtypes(),
    hnp.datetime64_dtypes(),
    hnp.timedelta64_dtypes(),
)


@settings(max_examples=60, deadline=None)
@given(noise=hnp.arrays(REFUSED_DTYPES, (ROWS, 2)))
def test_no_non_floating_dtype_gets_through(noise):
    with pytest.raises(ftsmc.WrongTypeError) as info:
        ftsmc.simulate("noisy", "pid", noise=noise, **KW)
    assert info.value.parameter == "noise"


@settings(max_examples=60, deadline=None)
@given(
    noise=hnp.arrays(
        st.sampled_from([np.float16, np.float32, np.float64]),
        (ROWS, 2),
        elements=st.floats(-(2.0**-10), 2.0**-10, width=16),
    )
)
def test_every_floating_dtype_is_used_exactly(noise):
    r = ftsmc.simulate("noisy", "pid", noise=noise, **KW)
    assert r.ok
    np.testing.assert_array_equal(r.noise, noise.astype(np.float64))
