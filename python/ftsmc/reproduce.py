"""``ftsmc reproduce``: the paper's simulations and experiment, its claims
tested against the defaults of docs/model.md, and how much the verdicts move
when the fixed step and the choices the paper left open change.

The numbers travel as data (:class:`Comparison`, :class:`FiniteTime`); they are
formatted only when the report is written.
"""

from __future__ import annotations

import csv
import functools
import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ftsmc import _core
from ftsmc.simulation import (
    CONTROLLERS,
    PAPER_FIGURES,
    PAPER_RUNS,
    SimulationResult,
    format_metric,
    metric_names,
    resolve_params,
    simulate,
)
from ftsmc.theory import chi_requirement, t_sigma

#: Where the model, its defaults and the readings chosen are specified (in the repository).
MODEL_DOC = "docs/model.md"

RUN_TITLES = {
    "nominal": "no noise, 5 N disturbance from 20 s",
    "noisy": "measurement noise, disturbance from 20 s",
    "noisy_mass": "noise, disturbance and +1.5 kg from 20 s",
    "experiment": "the rig: noise, +1.5 kg at 20 s, no disturbance",
}

_DEFAULTS = resolve_params("nominal")


def _fraction(x: float) -> str:
    """``x`` as a small fraction when it is one exactly (0.6 → "3/5"), else ``%g``."""
    f = Fraction(x).limit_denominator(20)
    return f"{f.numerator}/{f.denominator}" if f.denominator > 1 and float(f) == x else f"{x:g}"


#: The variants of the sensitivity study: a label, why, and the overrides.
VARIANTS: list[tuple[str, str, dict[str, Any]]] = [
    ("defaults", f"{MODEL_DOC}'s defaults", {}),
    ("h/2", f"step halved: h = {_DEFAULTS['h'] / 2:g} s", {"h": _DEFAULTS["h"] / 2}),
    ("accel=model", "σ's ṡ from the nominal model instead of the plant's acceleration", {"accel": "model"}),
    ("phi_sdot=sigma", "Φ multiplied by the ṡ that σ uses", {"phi_sdot": "sigma"}),
    ("eta=5/7", f"assumed η = 5/7 instead of {_fraction(_DEFAULTS['eta'])}", {"eta": 5 / 7}),
    ("eta=1/3", "assumed η = 1/3", {"eta": 1 / 3}),
    ("s_min=1e-3", "Φ clamp s_min = 1e-3", {"s_min": 1e-3}),
    ("s_min=1e-6", "Φ clamp s_min = 1e-6", {"s_min": 1e-6}),
    ("chi=10", "larger switching gain χ = 10", {"chi": 10.0}),
    ("sampled", "controller sampled every 10 ms, u held (the rig's reading)", {"mode": "sampled"}),
    ("friction=sign", "eq. 17 literally: kinetic friction always", {"friction": "sign"}),
]

Runs = dict[tuple[str, str], SimulationResult]


@dataclass(frozen=True)
class Comparison:
    """The numbers of a claim that the FTSMC's metric is below the PID's on one run."""

    ftsmc: float
    pid: float
    #: Share of the claim's window the winner's cart spent stuck under static friction (NaN when unknown).
    stuck: float = math.nan

    @property
    def winner_stuck(self) -> bool:
        """The winner sat stuck for most of the window: its verdict may hold vacuously."""
        return bool(self.stuck > STUCK_LIMIT)

    @property
    def ratio(self) -> float:
        """FTSMC / PID (NaN when the PID's is 0)."""
        return self.ftsmc / self.pid if self.pid else math.nan

    @property
    def holds(self) -> bool:
        return bool(self.ftsmc < self.pid)

    def evidence(self) -> str:
        text = f"FTSMC {format_metric(self.ftsmc)}, PID {format_metric(self.pid)} (ratio {format_metric(self.ratio)})"
        if self.winner_stuck:
            winner = "FTSMC" if self.holds else "PID"
            text += f"; ⚠ {winner}'s cart is stuck {100 * self.stuck:.0f} % of the window, so this holds vacuously"
        return text

    def cell(self) -> str:
        """The number beside the verdict in the sensitivity table: the ratio."""
        return format_metric(self.ratio)


@dataclass(frozen=True)
class FiniteTime:
    """The numbers of Theorem 1's claim: Lemma 1's bound and when σ enters and stays in its band."""

    t_sigma: float
    entry: float
    settle: float
    h: float

    @property
    def holds(self) -> bool:
        return bool(self.entry <= self.t_sigma + self.h and self.settle <= self.t_sigma + self.h)

    def evidence(self) -> str:
        return (
            f"t_σ = {format_metric(self.t_sigma)} s; σ first in band at {format_metric(self.entry)} s; "
            f"stays in band from {format_metric(self.settle)} s"
        )

    def cell(self) -> str:
        """The number beside the verdict in the sensitivity table: when σ stays in its band."""
        return f"{format_metric(self.settle)} s"


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, the numbers that test it, and the verdict."""

    key: str
    source: str
    statement: str
    test: str
    numbers: Comparison | FiniteTime

    @property
    def holds(self) -> bool:
        return self.numbers.holds

    @property
    def evidence(self) -> str:
        """The numbers, formatted for the report."""
        return self.numbers.evidence()


#: A claim's winner stuck (static friction holding) for more than this share of the window is flagged.
STUCK_LIMIT = 0.5

#: The paper's comparison: its FTSMC against its PID (the family has its own section).
PAPER_CONTROLLERS = ("ftsmc", "pid")


def run_all(overrides: dict[str, Any], seed: int) -> Runs:
    """The four paper runs under both controllers with ``overrides``."""
    return {(run, c): simulate(run, c, seed=seed, **overrides) for run in PAPER_RUNS for c in PAPER_CONTROLLERS}


def evaluate_claims(runs: Runs) -> list[Claim]:
    """Each claim of the paper, tested on ``runs``."""
    claims = []

    def window(run: str) -> str:
        p = runs[(run, "ftsmc")].params
        return f"[{p['t_event']:g}, {p['t_end']:g}] s"

    def compare(key: str, source: str, statement: str, run: str, metric: str, what: str) -> None:
        f, p = runs[(run, "ftsmc")].metrics, runs[(run, "pid")].metrics
        winner = f if f[metric] < p[metric] else p
        stuck = winner["stuck_share_pre" if metric.endswith("_pre") else "stuck_share_post"]
        numbers = Comparison(f[metric], p[metric], float(stuck))
        claims.append(Claim(key, source, statement, f"`{run}` run: {what} (`{metric}`) of FTSMC < PID", numbers))

    compare(
        "tracking",
        "Fig. 2",
        "FTSMC tracks better than PID under the disturbance",
        "nominal",
        "rms_e1_post",
        f"RMS of e1 over {window('nominal')}",
    )
    compare("effort", "Fig. 3", "FTSMC uses less control effort", "nominal", "u_l2", "∫u² dt")
    compare(
        "noise",
        "Fig. 5",
        "FTSMC's output oscillates less under noise",
        "noisy",
        "u_total_variation",
        "total variation Σ|Δu|",
    )
    compare(
        "mass",
        "Fig. 6",
        "FTSMC is robust to the +1.5 kg",
        "noisy_mass",
        "rms_e1_post",
        f"RMS of e1 over {window('noisy_mass')}",
    )
    nominal = runs[("nominal", "ftsmc")]
    prm = nominal.params
    numbers = FiniteTime(
        t_sigma=t_sigma(float(nominal.sigma[0]), prm["gamma"], prm["kappa"], prm["eta"]),
        entry=nominal.metrics["sigma_entry"],
        settle=nominal.metrics["sigma_settle_pre"],
        h=prm["h"],
    )
    claims.append(
        Claim(
            "finite_time",
            "Theorem 1",
            "σ converges in finite time",
            f"`nominal` run, before the disturbance: |σ| ≤ {prm['sigma_band']:g} from no later than Lemma 1's t_σ + h on, "
            f"up to {prm['t_event']:g} s",
            numbers,
        )
    )
    compare(
        "smooth",
        "Fig. 10",
        "FTSMC's output is smoother on the rig",
        "experiment",
        "u_total_variation",
        "total variation Σ|Δu|",
    )
    return claims


#: The step-convergence table runs every claim at h / k for each k.
STEP_DIVISORS = (1, 2, 4, 8)


def _convergence(steps: list[tuple[int, Runs]]) -> list[str]:
    """The step-convergence table: each claim's metric at h, h/2, h/4, h/8, its drift and its verdict at each step.

    The noise is held per ``noise_period``, so every step sees the same realisation."""
    h0 = steps[0][1][("nominal", "ftsmc")].params["h"]
    claims = [(k, {c.key: c for c in evaluate_claims(runs)}) for k, runs in steps]
    heads = [f"h/{k} = {h0 / k:g} s" if k > 1 else f"h = {h0:g} s" for k, _ in steps]
    lines = [
        "## Step convergence of each claim",
        "",
        "Each claim at the step and at its halvings. Comparisons show FTSMC / PID; Theorem 1 shows when σ stays in its",
        "band. The noise is held per `noise_period`, so every step sees the same realisation. Drift: the FTSMC's value",
        "at h against the finest step's.",
        "",
        "| claim | " + " | ".join(heads) + " | drift h → finest |",
        "|---|" + "---|" * (len(heads) + 1),
    ]
    only_at_h = []
    for key, first in claims[0][1].items():
        cells = []
        for _, by_key in claims:
            c = by_key[key]
            n = c.numbers
            value = f"{format_metric(n.ftsmc)} / {format_metric(n.pid)}" if isinstance(n, Comparison) else n.cell()
            cells.append(f"{'✓' if c.holds else '✗'} {value}")
        finest = claims[-1][1][key].numbers
        coarse = first.numbers
        if isinstance(coarse, Comparison) and isinstance(finest, Comparison):
            drift = f"{100 * (coarse.ftsmc - finest.ftsmc) / finest.ftsmc:+.0f} %" if finest.ftsmc else "–"
        elif isinstance(coarse, FiniteTime) and isinstance(finest, FiniteTime):
            drift = f"{coarse.settle - finest.settle:+.3g} s"
        else:  # pragma: no cover - a claim keeps its kind across steps
            drift = "–"
        if first.holds != claims[-1][1][key].holds:
            only_at_h.append(f"{first.source} ({key})")
        lines.append(f"| {first.source}: {key} | " + " | ".join(cells) + f" | {drift} |")
    lines += [
        "",
        (
            f"Verdicts that hold or fail only at the paper's step (they flip by h/{steps[-1][0]}): {', '.join(only_at_h)}."
            if only_at_h
            else f"No verdict changes between h and h/{steps[-1][0]}."
        ),
    ]
    return lines


def _write_metrics(path: str, rows: list[tuple[str, Runs]]) -> None:
    names = metric_names()
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "run", "controller", "status", *names])
        for label, runs in rows:
            for (run, c), r in runs.items():
                w.writerow([label, run, c, r.status, *(repr(float(r.metrics[n])) for n in names)])


def _figures(runs: Runs, out: str) -> list[tuple[int, str, str]]:
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI chooses Agg)

    from ftsmc.plotting import paper_figure

    made = []
    for run in PAPER_RUNS:
        pair = [runs[(run, c)] for c in PAPER_CONTROLLERS]
        for number, which in zip(PAPER_FIGURES[run], ("states", "control"), strict=True):
            name = f"fig{number:02d}_{run}_{which}.png"
            fig = paper_figure(pair, which, number, f"{run} run ({RUN_TITLES[run]})")
            fig.savefig(os.path.join(out, name), dpi=110)
            plt.close(fig)
            made.append((number, name, run))
    return made


def _metrics_table(runs: Runs) -> list[str]:
    p = next(iter(runs.values())).params
    pre, post = f"[0,{p['t_event']:g})", f"[{p['t_event']:g},{p['t_end']:g}]"
    cols = [
        ("rms_e1_pre", f"RMS e1 {pre}"),
        ("rms_e1_post", f"RMS e1 {post}"),
        ("max_abs_e1_post", f"max|e1| {post}"),
        ("itae", "ITAE"),
        ("u_l2", "∫u² dt"),
        ("u_max_abs", "max|u|"),
        ("u_total_variation", "Σ|Δu|"),
        ("sigma_settle_pre", "σ in band from"),
    ]
    units = {m["name"]: m["unit"] for m in _core.metrics()}
    heads = [f"{h} ({units[m]})" for m, h in cols]
    lines = ["| run | controller | " + " | ".join(heads) + " |", "|---|---|" + "---|" * len(cols)]
    for (run, c), r in runs.items():
        lines.append(f"| {run} | {c} | " + " | ".join(format_metric(r.metrics[m]) for m, _ in cols) + " |")
    return lines


#: What each FTSMC reading means, for the report's header.
_READING_WORDS = {
    ("accel", "plant"): "σ from the plant's true acceleration",
    ("accel", "model"): "σ's ṡ from the nominal model",
    ("phi_sdot", "model"): "Φ times the nominal ŝ' of eq. 8",
    ("phi_sdot", "sigma"): "Φ times the ṡ that σ uses",
}


def _readings(p: dict[str, Any]) -> list[str]:
    """The FTSMC readings a run used, from its parameters."""

    def choice(name: str) -> str:
        words = _READING_WORDS.get((name, p[name]))
        return f"`{name}={p[name]}`" + (f" ({words})" if words else "")

    return [
        f"FTSMC readings used: {choice('accel')}, {choice('phi_sdot')},",
        f"η = {_fraction(p['eta'])}, s_min = {p['s_min']:g}, μ = {p['mu']:g} (the printed ℓ), χ = {p['chi']:g} (the printed β).",
    ]


def _disturbance_chi(p: dict[str, Any]) -> list[str]:
    """Eq. 9's requirement from the disturbance alone, at Φ's least (λ) and at its clamp, from the run's parameters."""
    a = p["d_amp"] / p["m_hat"]  # the disturbance's acceleration on the nominal mass
    phi_clamp = p["lam"] + p["mu"] * p["eta"] * p["s_min"] ** (p["eta"] - 1)

    def need(phi: float) -> float:
        return (p["c1"] + p["c2"] * phi) * a + p["c2"] * a * p["d_omega"]

    return [
        f"Coulomb friction. After {p['d_on']:g} s the disturbance d = A_d·sin(ω_d·t) alone asks for",
        "χ ≥ (c1 + c2·Φ)·A_d/m̂ + c2·(A_d/m̂)·ω_d: d enters the acceleration as d/m̂, and ḋ as (A_d/m̂)·ω_d.",
        f"Here c2 = {p['c2']:g} s (the weight of e2 in s, eq. 6), A_d/m̂ = {p['d_amp']:g} N / {p['m_hat']:.4g} kg "
        f"= {a:.3g} m/s², ω_d = {p['d_omega']:.3g} rad/s.",
        "Φ = λ + μ·η·|s|^(η−1) is the gain eq. 8 puts on ṡ; it is least, λ, for large |s| and grows as |s| shrinks,",
        "until the clamp |s| ≥ s_min holds it.",
        f"With Φ at its least, λ = {p['lam']:g} 1/s: ({p['c1']:g} + {p['c2']:g}·{p['lam']:g})·{a:.3g} + "
        f"{p['c2']:g}·{a:.3g}·{p['d_omega']:.3g} ≈ {need(p['lam']):.3g} m/s².",
        f"At the clamp, where a sliding run spends its time, Φ = λ + μ·η·s_min^(η−1) = {p['lam']:g} + "
        f"{p['mu']:g}·{_fraction(p['eta'])}·{p['s_min']:g}^({p['eta'] - 1:.3g}) ≈ {phi_clamp:.3g} 1/s, and the requirement is "
        f"≈ {need(phi_clamp):.3g} m/s², against χ = {p['chi']:g}.",
    ]


def _family(seed: int, out: str) -> tuple[Runs, list[tuple[str, str]]]:
    """Every law of the family on the four paper runs with its default gains, and one figure
    per run overlaying them all."""
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI chooses Agg)

    from ftsmc.plotting import family_figure

    runs = {(run, c): simulate(run, c, seed=seed) for run in PAPER_RUNS for c in CONTROLLERS}
    made = []
    for run in PAPER_RUNS:
        name = f"family_{run}.png"
        fig = family_figure(
            [runs[(run, c)] for c in CONTROLLERS], f"Every law, default gains: {run} run ({RUN_TITLES[run]})"
        )
        fig.savefig(os.path.join(out, name), dpi=110)
        plt.close(fig)
        made.append((run, name))
    return runs, made


def reproduce(out: str, seed: int = 0, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the paper's runs and the sensitivity study; write figures, ``metrics.csv`` and ``report.md`` into ``out``."""
    start = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    warned: dict[str, list[str]] = {}

    def caught(label: str, fn: Callable[[], Any]) -> Any:
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            value = fn()
        messages = list(dict.fromkeys(str(w.message) for w in got))
        if messages:
            warned.setdefault(label, []).extend(messages)
        return value

    study: list[tuple[str, str, Runs]] = [
        (label, why, caught(label, functools.partial(run_all, ov, seed))) for label, why, ov in VARIANTS
    ]
    base = study[0][2]
    h0 = base[("nominal", "ftsmc")].params["h"]
    base_overrides = VARIANTS[0][2]
    # The convergence table's runs: the defaults at h / k (the noise is held per noise_period: one realisation).
    steps: list[tuple[int, Runs]] = [
        (k, caught(f"h/{k}", functools.partial(run_all, {**base_overrides, "h": h0 / k}, seed))) if k > 1 else (1, base)
        for k in STEP_DIVISORS
    ]
    verdicts = {label: evaluate_claims(runs) for label, _, runs in study}
    figures = _figures(base, out)
    chi = chi_requirement(base[("nominal", "ftsmc")])
    family, family_figures = caught("family", lambda: _family(seed, out))
    _write_metrics(os.path.join(out, "metrics.csv"), [(label, runs) for label, _, runs in study] + [("family", family)])
    elapsed = time.perf_counter() - start

    prm = base[("nominal", "ftsmc")].params
    runs_per_variant = len(PAPER_RUNS) * len(PAPER_CONTROLLERS)
    lines = [
        "# ftsmc reproduction of Amirkhani, Mobayen et al. (IJARS 2019)",
        "",
        "Generated by `ftsmc reproduce`: every number below comes from runs made by this command,",
        f"under the defaults of `{MODEL_DOC}` in the ftsmc repository ({prm['mode']}-mode BS3, h = {prm['h']:g} s, "
        f"noise seed {seed}) unless a row says otherwise.",
        *_readings(prm),
        "",
        f"## The paper's claims under {MODEL_DOC}'s defaults",
        "",
        "| claim | source | test | numbers | holds? |",
        "|---|---|---|---|---|",
    ]
    for c in verdicts["defaults"]:
        lines.append(f"| {c.statement} | {c.source} | {c.test} | {c.evidence} | {'**yes**' if c.holds else '**no**'} |")
    lines += [
        "",
        "## Which verdicts hinge on the step and on the choices the paper left open",
        "",
        f"Each row re-runs all {runs_per_variant} simulations with one change; ✓ = the claim holds, ✗ = it does not.",
        "The number beside each mark is the FTSMC/PID ratio of the claim's metric (for Theorem 1: the time from",
        f"which σ stays in its band before {prm['t_event']:g} s, against Lemma 1's bound).",
        "",
        "| variant | change | " + " | ".join(f"{c.source}: {c.key}" for c in verdicts["defaults"]) + " |",
        "|---|---|" + "---|" * len(verdicts["defaults"]),
    ]
    marks = {label: f" †{i}" for i, label in enumerate(warned, start=1)}
    for label, why, _ in study:
        cells = [f"{'✓' if c.holds else '✗'} {c.numbers.cell()}" for c in verdicts[label]]
        lines.append(f"| {label}{marks.get(label, '')} | {why} | " + " | ".join(cells) + " |")
    if warned:
        lines += ["", "Warnings raised while running a row (†):", ""]
        for label, messages in warned.items():
            for m in messages:
                lines.append(f"- †{marks[label].strip('† ')} `{label}`: {m}")
    lines += ["", *_convergence(steps)]
    keys = [c.key for c in verdicts["defaults"]]
    holds = {(label, c.key): c.holds for label, claims in verdicts.items() for c in claims}
    stable = [k for k in keys if len({holds[(label, k)] for label, _, _ in study}) == 1]
    lines += [
        "",
        f"Verdicts that no variant changes: {', '.join(stable) if stable else 'none'}.",
        "Verdicts that some variant flips: " + (", ".join(k for k in keys if k not in stable) or "none") + ".",
        "",
        "## Theorem 1's assumption along the nominal run (eq. 9)",
        "",
        f"With χ = {chi.chi:g}, eq. 9's requirement |(c1 + c2Φ)(Δf + d) + c2(Δḟ + ḋ)| reaches {format_metric(chi.max_required)} m/s²;",
        f"it is first violated at t = {format_metric(chi.first_violation)} s and violated on {100 * chi.violated_fraction:.1f} % of the samples.",
        "Friction switches make Δḟ a spike of order jump/h, so no finite χ satisfies eq. 9 at every instant of a run with",
        *_disturbance_chi(prm),
        "",
        "## Figures",
        "",
    ]
    for number, name, run in figures:
        lines += [f"### Fig. {number}: {run} run ({RUN_TITLES[run]})", "", f"![Fig. {number}]({name})", ""]
    lines += [
        f"## Metrics under {MODEL_DOC}'s defaults",
        "",
        *_metrics_table(base),
        "",
        "`metrics.csv` holds every metric of every run of every variant.",
        "",
    ]
    laws = {law["name"]: law for law in _core.laws()}
    lines += [
        "## The controller family on the paper's runs",
        "",
        "Every law of ftsmc on the same plant, runs and noise, each with its **default gains: starting points that",
        "track the nominal reference, not tuned designs** (`ftsmc tune` finds tuned ones). Their models and",
        f'derivations are in `{MODEL_DOC}`, "The controller family".',
        "",
        "| law | what | source |",
        "|---|---|---|",
        *(f"| {n} | {laws[n]['title']} | {laws[n]['source']} |" for n in CONTROLLERS),
        "",
        *_metrics_table(family),
        "",
    ]
    for run, name in family_figures:
        lines += [f"### Every law: {run} run", "", f"![every law, {run} run]({name})", ""]
    from ftsmc.tuning import claims_section  # issue 13: the committed tuned gains of examples/tune, certified

    lines += claims_section()
    lines += [
        "## How this was made",
        "",
        f"`ftsmc reproduce --out {out}` ran {runs_per_variant * (len(VARIANTS) + len(STEP_DIVISORS) - 1) + len(family)} "
        "closed-loop simulations and "
        f"drew {len(figures) + len(family_figures)} figures in {elapsed:.1f} s.",
        "Metrics are accumulated during each run on the output grid t_n = n·h (trapezoidal integrals; e1 is the true error).",
        "",
    ]
    with open(os.path.join(out, "report.md"), "w") as fh:
        fh.write("\n".join(lines))
    from ftsmc.report import write_markdown_report

    write_markdown_report(
        os.path.join(out, "report.md"), os.path.join(out, "report.html"), "ftsmc reproduction of Amirkhani et al. 2019"
    )
    log(
        f"wrote {len(figures) + len(family_figures)} figures, metrics.csv, report.md and report.html to {out} "
        f"in {elapsed:.1f} s"
    )
    for c in verdicts["defaults"]:
        log(f"  {c.source:>9}  {c.statement}: {'holds' if c.holds else 'does not hold'} ({c.evidence})")
    if warned:
        n = sum(len(m) for m in warned.values())
        log(f"{n} warning(s) in {len(warned)} row(s) ({', '.join(warned)}): see report.md, marked †")
    return {"claims": verdicts, "elapsed": elapsed, "figures": [n for _, n, _ in figures]}
