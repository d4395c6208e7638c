"""Summaries of a sweep's rows: metric quantiles per controller, threshold shares, failure maps."""

from __future__ import annotations

import math
import operator
import re
from typing import Any

import numpy as np

from ftsmc import _core
from ftsmc._errors import SpecSyntaxError, parameter_error, unknown_name, unreadable_file, wrong_type
from ftsmc.simulation import metric_names, parameters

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


def metric_units() -> dict[str, str]:
    """Each metric's unit, as the engine states it."""
    return {m["name"]: m["unit"] for m in _core.metrics()}


def column_unit(name: str) -> str:
    """The unit of a metric or parameter column ('' when it has none or is not one)."""
    units = metric_units()
    if name in units:
        return units[name]
    for p in parameters():
        if p["name"] == name:
            return str(p["unit"])
    return ""


def with_unit(name: str) -> str:
    """``"rms_e1_post (m)"``; the bare name when the column has no unit."""
    unit = column_unit(name)
    return f"{name} ({unit})" if unit and unit != "1" else name


def share_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Clopper–Pearson (exact) interval of a share of ``k`` in ``n`` (NaN, NaN for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


def check_metrics(metrics: list[str] | None) -> list[str]:
    """The metrics asked for (every metric for None), each checked by name."""
    if metrics is None:
        return metric_names()
    for name in metrics:
        if name not in metric_names():
            raise unknown_name("metrics", name, metric_names(), "metric")
    return list(metrics)


def check_by(df: Any, by: str | None) -> None:
    if by is not None and by not in df.columns:
        raise unknown_name("by", by, [c for c in df.columns if c not in metric_names()], "column")


def _groups(df: Any, by: str | None) -> list[tuple[str, Any]]:
    """(label, rows) per controller, and per level (or bin) of ``by`` within each controller."""
    out = []
    for controller, group in df.groupby("controller", sort=False):
        if by is None or by == "controller":
            out.append((str(controller), group))
            continue
        idx, centres, edges = _cells(df[by].to_numpy(dtype=float))
        idx = idx[df.index.get_indexer(group.index)]
        for cell in range(centres.size):
            sel = group[idx == cell]
            if len(sel):
                where = (
                    f"{by} = {centres[cell]:g}"
                    if edges is None
                    else f"{by} in [{edges[cell]:g}, {edges[cell + 1]:g}{']' if cell == centres.size - 1 else ')'}"
                )
                out.append((f"{controller}, {where}", sel))
    return out


def _meets(group: Any, threshold: tuple[str, str, float]) -> np.ndarray:
    name, op, value = threshold
    return _OPS[op](group[name].to_numpy(dtype=float), value) & (group["status"] == "completed").to_numpy()


def summary_data(
    df: Any,
    thresholds: list[tuple[str, str, float]],
    metrics: list[str] | None = None,
    by: str | None = None,
) -> list[dict[str, Any]]:
    """Per group: its runs, status counts, each metric's quantiles (completed runs) and each threshold's share with
    its Clopper–Pearson 95 % interval. What :func:`summary_text` prints and the HTML report shows."""
    metrics = check_metrics(metrics)
    check_by(df, by)
    units = metric_units()
    out = []
    for label, group in _groups(df, by):
        done = (group["status"] == "completed").to_numpy()
        rows = []
        for name in metrics:
            x = group[name].to_numpy(dtype=float)[done]
            x = x[np.isfinite(x)]
            qs = [float(q) for q in np.quantile(x, QUANTILES)] if x.size else [math.nan] * len(QUANTILES)
            rows.append({"metric": name, "unit": units[name], "n": int(x.size), "quantiles": qs})
        shares = []
        for t in thresholds:
            ok = _meets(group, t)
            k, n = int(ok.sum()), len(group)
            lo, hi = share_interval(k, n)
            shares.append(
                {
                    "threshold": f"{t[0]} {t[1]} {t[2]:g} {units[t[0]]}",
                    "k": k,
                    "n": n,
                    "share": k / n,
                    "low": lo,
                    "high": hi,
                }
            )
        out.append(
            {
                "label": label,
                "runs": len(group),
                "status": {str(k): int(v) for k, v in group["status"].value_counts().items()},
                "metrics": rows,
                "shares": shares,
            }
        )
    return out


def worst_rows(
    df: Any, thresholds: list[tuple[str, str, float]], metric: str | None = None, n: int = 5
) -> tuple[str, Any]:
    """The ``n`` worst rows: runs that did not complete first, then by the first threshold's metric (or ``metric``,
    or rms_e1_post) from its failing side. Returns (how they were ranked, the rows)."""
    if thresholds:
        name, op, _ = thresholds[0]
        largest_worst = op in ("<", "<=")
    else:
        name, largest_worst = metric or "rms_e1_post", True
    key = df[name].to_numpy(dtype=float)
    key = np.where(np.isfinite(key), key if largest_worst else -key, -np.inf)  # unmeasured last
    failed = (df["status"] != "completed").to_numpy()
    order = np.lexsort((-key, ~failed))[:n]
    how = f"runs that did not complete first, then by {'largest' if largest_worst else 'smallest'} {with_unit(name)}"
    return how, df.iloc[order]


def rerun_command(results: str, index: int) -> str:
    """The command that reruns row ``index`` of the sweep in ``results``."""
    import shlex

    return f"ftsmc rerun {shlex.quote(str(results))} {int(index)} --png run_{int(index)}.png"


def _fmt(x: float) -> str:
    return f"{x:12.4g}"


def summary_text(
    df: Any,
    thresholds: list[tuple[str, str, float]],
    metrics: list[str] | None = None,
    by: str | None = None,
    results: str | None = None,
    worst: int = 5,
) -> str:
    """Quantiles of the metrics per controller (and per level of ``by``), with units; the share of runs meeting each
    threshold with its Clopper–Pearson 95 % interval; the worst rows, each with the command that reruns it."""
    data = summary_data(df, thresholds, metrics, by)
    lines = [f"{len(df)} runs; status: " + ", ".join(f"{k} {v}" for k, v in df["status"].value_counts().items())]
    header = "metric".ljust(20) + "unit".ljust(8) + "".join(f"q{int(q * 100):02d}".rjust(12) for q in QUANTILES)
    for g in data:
        lines += ["", f"controller {g['label']} ({g['runs']} runs)", header]
        for m in g["metrics"]:
            lines.append(m["metric"].ljust(20) + m["unit"].ljust(8) + "".join(_fmt(q) for q in m["quantiles"]))
        for s in g["shares"]:
            lines.append(
                f"share with {s['threshold']} (completed runs): {s['share']:.4f} ({s['k']} of {s['n']}; "
                f"95 % Clopper-Pearson interval [{s['low']:.4f}, {s['high']:.4f}])"
            )
    if worst > 0 and len(df):
        how, rows = worst_rows(df, thresholds, metrics[0] if metrics else None, worst)
        lines += ["", f"worst {len(rows)} rows ({how}):"]
        for _, row in rows.iterrows():
            name = thresholds[0][0] if thresholds else (metrics or ["rms_e1_post"])[0]
            lines.append(
                f"  index {int(row['index'])}: {row['controller']}, {row['status']}, {name} = {row[name]:.4g} {column_unit(name)}"
            )
            if results is not None:
                lines.append(f"    {rerun_command(results, int(row['index']))}")
    return "\n".join(lines)


def _cells(values: np.ndarray, bins: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Cell of each value, the cells' centres, and their edges (None when each distinct value is its own cell)."""
    finite = values[np.isfinite(values)]
    levels = np.unique(finite)
    if levels.size <= max(bins, 10):
        return np.searchsorted(levels, values), levels, None
    edges = np.linspace(finite.min(), finite.max(), bins + 1)
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
    return idx, 0.5 * (edges[1:] + edges[:-1]), edges


def _mesh_edges(centres: np.ndarray, edges: np.ndarray | None) -> np.ndarray:
    if edges is not None:
        return edges
    if centres.size == 1:
        return np.array([centres[0] - 0.5, centres[0] + 0.5])
    mid = 0.5 * (centres[1:] + centres[:-1])
    return np.concatenate([[2 * centres[0] - mid[0]], mid, [2 * centres[-1] - mid[-1]]])


def map_grids(
    df: Any, x: str, y: str, metric: str, threshold: tuple[str, str, float] | None = None, bins: int = 8
) -> dict[str, Any]:
    """The 2-D binned grids of a failure map: per controller, the count per cell, the median of ``metric`` over the
    completed runs in it, and (with ``threshold``) the share meeting it. Both axes are binned over all rows, so every
    controller's panel has the same cells."""
    ix, xs, xe = _cells(df[x].to_numpy(dtype=float), bins)
    iy, ys, ye = _cells(df[y].to_numpy(dtype=float), bins)
    out: dict[str, Any] = {"x_edges": _mesh_edges(xs, xe), "y_edges": _mesh_edges(ys, ye), "panels": {}}
    for controller in dict.fromkeys(df["controller"]):
        sel_c = (df["controller"] == controller).to_numpy()
        g = df[sel_c]
        gx, gy = ix[sel_c], iy[sel_c]
        count = np.zeros((ys.size, xs.size), dtype=int)
        median = np.full((ys.size, xs.size), np.nan)
        share = np.full((ys.size, xs.size), np.nan)
        vals = g[metric].to_numpy(dtype=float)
        ok = (g["status"] == "completed").to_numpy()
        meets = _meets(g, threshold) if threshold is not None else None
        for cx in range(xs.size):
            for cy in range(ys.size):
                sel = (gx == cx) & (gy == cy)
                count[cy, cx] = int(sel.sum())
                if not sel.any():
                    continue
                v = vals[sel & ok]
                v = v[np.isfinite(v)]
                if v.size:
                    median[cy, cx] = np.median(v)
                if meets is not None:
                    share[cy, cx] = meets[sel].mean()
        out["panels"][str(controller)] = {"count": count, "median": median, "share": share}
    return out


def failure_map(
    df: Any,
    x: str,
    y: str,
    metric: str,
    path: str,
    threshold: tuple[str, str, float] | None = None,
    thresholds: list[tuple[str, str, float]] | None = None,
    bins: int = 8,
) -> str:
    """Write :func:`map_figure` to ``path`` (PNG); returns ``path``."""
    import matplotlib.pyplot as plt

    fig = map_figure(df, x, y, metric, threshold, thresholds, bins)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def map_figure(
    df: Any,
    x: str,
    y: str,
    metric: str,
    threshold: tuple[str, str, float] | None = None,
    thresholds: list[tuple[str, str, float]] | None = None,
    bins: int = 8,
) -> Any:
    """Draw ``metric`` over axes ``x``, ``y`` binned into a 2-D grid, one panel per controller, the run count in each
    cell. With a threshold on ``metric`` (``threshold``, or the one in ``thresholds`` naming it) a first row shows the
    share meeting it, on the fixed scale 0–1 with its 50 % contour; a row below shows the median of ``metric`` on one
    scale shared by every panel. One colour bar per row, with units. Returns the figure."""
    for name in (x, y):
        if name not in df.columns:
            raise unknown_name("map", name, list(df.columns), "column")
    if metric not in metric_names():
        raise unknown_name("map", metric, metric_names(), "metric")
    if threshold is None and thresholds:
        threshold = next((t for t in thresholds if t[0] == metric), None)
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI chooses Agg)
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    grids = map_grids(df, x, y, metric, threshold, bins)
    controllers = list(grids["panels"])
    kinds = (["share"] if threshold is not None else []) + ["median"]
    fig, axes = plt.subplots(
        len(kinds),
        len(controllers),
        figsize=(4.6 * len(controllers) + 1.4, 4.0 * len(kinds)),
        constrained_layout=True,
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    units = metric_units()
    xe, ye = grids["x_edges"], grids["y_edges"]
    xc, yc = 0.5 * (xe[1:] + xe[:-1]), 0.5 * (ye[1:] + ye[:-1])
    for row, kind in zip(axes, kinds, strict=True):
        if kind == "share":
            norm, cmap = Normalize(0.0, 1.0), plt.get_cmap("RdYlBu")
            assert threshold is not None
            label = f"share of runs with {threshold[0]} {threshold[1]} {threshold[2]:g} {units[threshold[0]]}"
        else:
            finite = np.concatenate([p["median"][np.isfinite(p["median"])] for p in grids["panels"].values()])
            lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            if hi <= lo:
                lo, hi = lo - 0.5 * abs(lo or 1.0), hi + 0.5 * abs(hi or 1.0)
            norm, cmap = Normalize(lo, hi), plt.get_cmap("viridis")
            label = f"median {metric} ({units[metric]}), completed runs"
        for ax, controller in zip(row, controllers, strict=True):
            p = grids["panels"][controller]
            grid = p[kind]
            ax.pcolormesh(xe, ye, np.ma.masked_invalid(grid), norm=norm, cmap=cmap, shading="flat")
            if kind == "share" and grid.shape[0] > 1 and grid.shape[1] > 1:
                g = np.nan_to_num(grid, nan=-1.0)
                if np.nanmin(grid) < 0.5 < np.nanmax(grid):
                    ax.contour(xc, yc, g, levels=[0.5], colors="k", linewidths=1.5)
            for cy in range(yc.size):
                for cx in range(xc.size):
                    n = p["count"][cy, cx]
                    rgb = cmap(norm(grid[cy, cx]))[:3] if np.isfinite(grid[cy, cx]) else (1.0, 1.0, 1.0)
                    colour = "k" if 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] > 0.5 else "w"
                    ax.text(xc[cx], yc[cy], str(n), ha="center", va="center", fontsize=7, color=colour)
            ax.set_title(f"{controller} ({int(p['count'].sum())} runs)" + (" — share" if kind == "share" else ""))
            ax.set_xlabel(with_unit(x))
            ax.set_ylabel(with_unit(y))
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=list(row), label=label)
    fig.suptitle("numbers: runs per cell" + ("; black line: 50 % contour" if threshold is not None else ""), fontsize=9)
    return fig
