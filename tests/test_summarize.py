"""`ftsmc summarize`'s inputs: each bad one raises the error of its kind."""

import pandas as pd
import pytest

import ftsmc
from ftsmc.summarize import failure_map, parse_threshold, read_rows


def test_a_threshold_parses():
    assert parse_threshold(" max_abs_e1_post <= 1e-3 ") == ("max_abs_e1_post", "<=", 0.001)
    assert parse_threshold("rms_e1>0") == ("rms_e1", ">", 0.0)


@pytest.mark.parametrize(
    "text", ["max_abs_e1_post", "max_abs_e1_post=0.1", "<=0.1", "rms_e1 <= 1 2", "rms_e1<=x", "rms_e1<=0.1s"]
)
def test_a_malformed_threshold_is_a_syntax_error(text):
    with pytest.raises(ftsmc.SpecSyntaxError) as info:
        parse_threshold(text)
    assert info.value.parameter == "threshold" and repr(text) in str(info.value)
    assert "out of range" not in str(info.value)


def test_an_unknown_metric_is_an_unknown_name_with_a_suggestion():
    with pytest.raises(ftsmc.UnknownNameError) as info:
        parse_threshold("max_abs_e1_pst<=0.1")
    assert info.value.parameter == "threshold"
    assert info.value.suggestions and info.value.suggestions[0] == "max_abs_e1_post"
    assert "did you mean `max_abs_e1_post`" in str(info.value)


def test_a_nan_threshold_is_refused():
    with pytest.raises(ftsmc.OutOfRangeError, match="threshold"):
        parse_threshold("rms_e1<=nan")


def test_a_missing_results_file_is_unreadable(tmp_path):
    with pytest.raises(ftsmc.UnreadableFileError) as info:
        read_rows(tmp_path / "missing.parquet")
    assert info.value.parameter == "results" and "no such file" in str(info.value)
    assert isinstance(info.value, OSError)


def test_map_names_unknown_columns_and_metrics(tmp_path):
    df = pd.DataFrame({"controller": ["pid"], "status": ["completed"], "m_c": [1.0], "mu_s": [0.2], "rms_e1": [0.1]})
    with pytest.raises(ftsmc.UnknownNameError) as info:
        failure_map(df, "m_cc", "mu_s", "rms_e1", str(tmp_path / "m.png"))
    assert info.value.parameter == "map" and "m_c" in info.value.suggestions
    with pytest.raises(ftsmc.UnknownNameError) as info:
        failure_map(df, "m_c", "mu_s", "rms_e2", str(tmp_path / "m.png"))
    assert "rms_e1" in info.value.suggestions
