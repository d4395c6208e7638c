"""Plots of runs, in the layout of the paper's figures. matplotlib is imported here only."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ftsmc.simulation import SimulationResult

COLORS = {"ftsmc": "tab:blue", "pid": "tab:orange", "smc": "tab:green", "ntsmc": "tab:purple", "sta": "tab:brown"}
LABELS = {"ftsmc": "FTSMC", "pid": "PID", "smc": "SMC", "ntsmc": "NTSMC", "sta": "STA"}


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def _legend_outside(ax: Any) -> None:
    """A legend right of the axes, outside them: a legend over the traces would hide data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8)


def _add_line(ax: Any, x: Any, y: Any, label: str, **kw: Any) -> None:
    """Plot, labelling the line only if no line on ``ax`` has that label yet (overlays add no duplicate entries)."""
    taken = {line.get_label() for line in ax.get_lines()}
    ax.plot(x, y, label=label if label not in taken else "_nolegend_", **kw)


def plot_result(result: SimulationResult, axes: Any = None, *, ax: Any = None) -> Any:
    """Position, velocity, control output and sliding variables of one run (2×2 panels); returns the figure.

    ``ax`` (or ``axes``): four axes to draw into, as a 2×2 array or a list, as python-control's plots take. Calling
    it again with the same axes overlays another run: the reference is drawn once, each legend names each line once,
    and the title lists every run drawn.
    """
    plt = _pyplot()
    target = ax if ax is not None else axes
    if target is None:
        fig, target = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    a = list(np.asarray(target, dtype=object).flat)
    if len(a) != 4:
        from ftsmc._errors import parameter_error

        raise parameter_error("ax", f"{len(a)} axes", "four matplotlib axes (a 2×2 array or a list of four)")
    fig = a[0].figure
    name = LABELS.get(result.controller, result.controller)
    c = COLORS.get(result.controller, None)
    _add_line(a[0], result.t, result.x1d, "reference", color="k", ls="--", lw=1)
    _add_line(a[0], result.t, result.x1, name, color=c, lw=1)
    a[0].set_ylabel("position x1 (m)")
    _add_line(a[1], result.t, result.x2, name, color=c, lw=1)
    a[1].set_ylabel("velocity x2 (m/s)")
    _add_line(a[2], result.t, result.u, name, color=c, lw=1)
    a[2].set_ylabel("control output u (m)")
    if np.isfinite(result.sigma).any():
        _add_line(a[3], result.t, result.sigma, f"σ (eq. 7, m/s²), {name}", lw=1)
    if np.isfinite(result.s).any():
        _add_line(a[3], result.t, result.s, f"s (eq. 6, m/s), {name}", lw=1)
    a[3].set_ylabel("sliding variables s (m/s), σ (m/s²)")
    for axis in a[2:]:
        axis.set_xlabel("time (s)")
    for axis in a:
        if axis.get_legend_handles_labels()[0]:
            _legend_outside(axis)
    title = fig._suptitle.get_text() if fig._suptitle is not None else ""
    mine = f"{result.run} run, {name}"
    if not title:
        fig.suptitle(mine)
    elif name not in title:
        fig.suptitle(f"{title}, {name}")
    return fig


def paper_figure(results: Sequence[SimulationResult], which: str, number: int, title: str) -> Any:
    """One of the paper's figures with every controller overlaid.

    ``which="states"`` draws (a) position with the reference and (b) velocity
    (figs. 2, 4, 6, 9); ``which="control"`` draws (a) the controllers' outputs
    and (b) the FTSMC's sliding variables (figs. 3, 5, 7, 10).
    """
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    if which == "states":
        top.plot(results[0].t, results[0].x1d, "k--", lw=1.2, label="reference")
    for r in results:
        kw = dict(color=COLORS.get(r.controller), lw=0.9, label=LABELS.get(r.controller, r.controller))
        if which == "states":
            top.plot(r.t, r.x1, **kw)
            bottom.plot(r.t, r.x2, **kw)
        else:
            top.plot(r.t, r.u, **kw)
            if r.controller == "ftsmc":
                bottom.plot(r.t, r.sigma, color="tab:green", lw=0.9, label="σ (eq. 7, m/s²)")
                bottom.plot(r.t, r.s, color="tab:red", lw=0.9, label="s (eq. 6, m/s)")
    if which == "states":
        top.set_ylabel("(a) position x1 (m)")
        bottom.set_ylabel("(b) velocity x2 (m/s)")
    else:
        top.set_ylabel("(a) control output u (m)")
        bottom.set_ylabel("(b) FTSMC's s (m/s), σ (m/s²)")
    _legend_outside(top)
    if bottom.get_legend_handles_labels()[0]:
        _legend_outside(bottom)
    bottom.set_xlabel("time (s)")
    fig.suptitle(f"Fig. {number} counterpart: {title}")
    return fig


def family_figure(results: Sequence[SimulationResult], title: str) -> Any:
    """Every law of the family on one run: (a) the true tracking error e1 (mm) and (b) the
    control output u (m), each on one scale shared by all laws."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    for r in results:
        kw = dict(color=COLORS.get(r.controller), lw=0.8, label=LABELS.get(r.controller, r.controller))
        top.plot(r.t, 1e3 * r.e1, **kw)
        bottom.plot(r.t, r.u, **kw)
    top.set_ylabel("(a) tracking error e1 (mm)")
    bottom.set_ylabel("(b) control output u (m)")
    bottom.set_xlabel("time (s)")
    # Outside the axes: a legend over the traces would hide data.
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.suptitle(title)
    return fig
