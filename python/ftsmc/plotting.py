"""Plots of runs, in the layout of the paper's figures. matplotlib is imported here only."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ftsmc.simulation import SimulationResult

COLORS = {"ftsmc": "tab:blue", "pid": "tab:orange", "smc": "tab:green", "ntsmc": "tab:purple", "sta": "tab:brown"}
LABELS = {"ftsmc": "FTSMC", "pid": "PID", "smc": "SMC", "ntsmc": "NTSMC", "sta": "STA"}


def _pyplot() -> Any:
    import matplotlib.pyplot as plt

    return plt


def plot_result(result: SimulationResult, axes: Any = None) -> Any:
    """Position, velocity, control output and sliding variables of one run (2×2 panels)."""
    plt = _pyplot()
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True, constrained_layout=True)
    else:
        fig = axes.flat[0].figure
    ax = axes.flat
    c = COLORS.get(result.controller, None)
    ax[0].plot(result.t, result.x1d, "k--", lw=1, label="reference")
    ax[0].plot(result.t, result.x1, color=c, lw=1, label=LABELS.get(result.controller, result.controller))
    ax[0].set_ylabel("position x1 (m)")
    ax[0].legend(loc="upper right")
    ax[1].plot(result.t, result.x2, color=c, lw=1)
    ax[1].set_ylabel("velocity x2 (m/s)")
    ax[2].plot(result.t, result.u, color=c, lw=1)
    ax[2].set_ylabel("control output u (m)")
    if result.controller == "ftsmc":
        ax[3].plot(result.t, result.sigma, color="tab:green", lw=1, label="σ (eq. 7)")
        ax[3].plot(result.t, result.s, color="tab:red", lw=1, label="s (eq. 6)")
        ax[3].legend(loc="upper right")
    ax[3].set_ylabel("sliding variables")
    for a in ax[2:]:
        a.set_xlabel("time (s)")
    fig.suptitle(f"{result.run} run, {LABELS.get(result.controller, result.controller)}")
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
                bottom.plot(r.t, r.sigma, color="tab:green", lw=0.9, label="σ (eq. 7)")
                bottom.plot(r.t, r.s, color="tab:red", lw=0.9, label="s (eq. 6)")
    if which == "states":
        top.set_ylabel("(a) position x1 (m)")
        bottom.set_ylabel("(b) velocity x2 (m/s)")
    else:
        top.set_ylabel("(a) control output u (m)")
        bottom.set_ylabel("(b) sliding variables (FTSMC)")
    top.legend(loc="upper right")
    bottom.legend(loc="upper right")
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
