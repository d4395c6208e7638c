"""Summaries of a sweep's rows: metric quantiles per controller, threshold shares, failure maps."""

from __future__ import annotations

import math
import operator
import re
from typing import Any

import numpy as np

from ftsmc._errors import SpecSyntaxError, parameter_error, unknown_name, unreadable_file, wrong_type
from ftsmc.simulation import metric_names

QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
_OPS = {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt}


def parse_threshold(text: str) -> tuple[str, str, float]:
    """``"max_abs_e1_post<=0.001"`` → ``("max_abs_e1_post", "<=", 0.001)``."""
    if not isinstance(text, str):
        raise wrong_type("threshold", text, "a str METRIC<=VALUE")
    m = re.fullmatch(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*(<=|>=|<|>)\s*([^\s]+)\s*", text)
    if not m:
        raise _syntax(text, "METRIC<=VALUE (or <, >=, >), e.g. max_abs_e1_post<=0.001")
    name, op, value = m.groups()
    if name not in metric_names():
        raise unknown_name("threshold", name, metric_names(), "metric")
    try:
        number = float(value)
    except ValueError:
        raise _syntax(text, f"a number after {op!r}, e.g. {name}{op}0.001") from None
    if math.isnan(number):
        raise parameter_error("threshold", text, "a threshold that is not NaN (no value meets a NaN threshold)")
    return name, op, number


def _syntax(text: str, allowed: str) -> SpecSyntaxError:
    return SpecSyntaxError(
        f"parameter `threshold`: cannot parse {text!r}: expected {allowed}",
        parameter="threshold",
        value=text,
        allowed=allowed,
    )


def read_rows(path: str) -> Any:
    """A sweep's rows as a DataFrame: its Parquet file, or an unfinished sweep's verified chunks with a warning.

    It reads as :func:`ftsmc.read_sweep` does (and warns as it does of another
    sweep's unfinished chunks beside a finished file); errors name ``results``.
    """
    from ftsmc.store import check_path, parts_dir, read

    where = check_path(path, "results")
    if not where.exists() and not where.is_symlink() and not parts_dir(where).exists():
        raise unreadable_file(
            "results", path, f"no such file, and no folder of an unfinished sweep {parts_dir(where).name!r}"
        )
    return read(path, name="results")


def summary_text(df: Any, thresholds: list[tuple[str, str, float]]) -> str:
    """Quantiles of every metric per controller, and the share of runs meeting each threshold."""
    lines = [f"{len(df)} runs; status: " + ", ".join(f"{k} {v}" for k, v in df["status"].value_counts().items())]
    header = "metric".ljust(20) + "".join(f"q{int(q * 100):02d}".rjust(12) for q in QUANTILES)
    for controller, group in df.groupby("controller", sort=False):
        lines += ["", f"controller {controller} ({len(group)} runs)", header]
        for name in metric_names():
            x = group[name].to_numpy(dtype=float)
            x = x[np.isfinite(x)]
            qs = np.quantile(x, QUANTILES) if x.size else [math.nan] * len(QUANTILES)
            lines.append(name.ljust(20) + "".join(f"{q:12.4g}" for q in qs))
        for name, op, value in thresholds:
            ok = _OPS[op](group[name].to_numpy(dtype=float), value) & (group["status"] == "completed").to_numpy()
            lines.append(
                f"share with {name} {op} {value:g} (completed runs): {ok.mean():.4f} ({int(ok.sum())} of {len(group)})"
            )
    return "\n".join(lines)


def _cells(values: np.ndarray, bins: int = 20) -> tuple[np.ndarray, np.ndarray]:
    levels = np.unique(values)
    if levels.size <= 50:
        return np.searchsorted(levels, values), levels
    edges = np.linspace(values.min(), values.max(), bins + 1)
    return np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1), 0.5 * (edges[1:] + edges[:-1])


def failure_map(
    df: Any, x: str, y: str, metric: str, path: str, threshold: tuple[str, str, float] | None = None
) -> None:
    """Draw ``metric`` (its median per cell, or the share meeting ``threshold``) over axes ``x``, ``y``, one panel per controller."""
    for name in (x, y):
        if name not in df.columns:
            raise unknown_name("map", name, list(df.columns), "column")
    if metric not in metric_names():
        raise unknown_name("map", metric, metric_names(), "metric")
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI chooses Agg)

    controllers = list(dict.fromkeys(df["controller"]))
    fig, axes = plt.subplots(
        1, len(controllers), figsize=(5.5 * len(controllers), 4.5), constrained_layout=True, squeeze=False
    )
    for ax, controller in zip(axes[0], controllers, strict=True):
        g = df[df["controller"] == controller]
        ix, xs = _cells(g[x].to_numpy(dtype=float))
        iy, ys = _cells(g[y].to_numpy(dtype=float))
        grid = np.full((ys.size, xs.size), np.nan)
        vals = g[metric].to_numpy(dtype=float)
        ok = (g["status"] == "completed").to_numpy()
        for cx in range(xs.size):
            for cy in range(ys.size):
                sel = (ix == cx) & (iy == cy)
                if not sel.any():
                    continue
                if threshold is None:
                    v = vals[sel & ok]
                    grid[cy, cx] = np.median(v) if v.size else np.nan
                else:
                    grid[cy, cx] = np.mean(
                        _OPS[threshold[1]](g[threshold[0]].to_numpy(dtype=float)[sel], threshold[2]) & ok[sel]
                    )
        im = ax.pcolormesh(xs, ys, grid, shading="nearest", cmap="viridis")
        fig.colorbar(
            im,
            ax=ax,
            label=(
                f"median {metric}" if threshold is None else f"share {threshold[0]} {threshold[1]} {threshold[2]:g}"
            ),
        )
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(controller)
    fig.savefig(path, dpi=110)
    plt.close(fig)
