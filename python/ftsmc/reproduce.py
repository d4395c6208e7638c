"""``ftsmc reproduce``: the paper's simulations and experiment, its claims
tested against MODEL.md's defaults, and how much the verdicts move when the
fixed step and the choices the paper left open change."""

from __future__ import annotations

import csv
import os
import time
from dataclasses import dataclass
from typing import Any, Callable

from ftsmc.simulation import CONTROLLERS, PAPER_RUNS, SimulationResult, format_metric, metric_names, simulate
from ftsmc.theory import chi_requirement, t_sigma

RUN_TITLES = {
    "nominal": "no noise, 5 N disturbance from 20 s",
    "noisy": "measurement noise, disturbance from 20 s",
    "noisy_mass": "noise, disturbance and +1.5 kg from 20 s",
    "experiment": "the rig: noise, +1.5 kg at 20 s, no disturbance",
}
FIGURES = {"nominal": (2, 3), "noisy": (4, 5), "noisy_mass": (6, 7), "experiment": (9, 10)}

#: The variants of the sensitivity study: a label, why, and the overrides.
VARIANTS: list[tuple[str, str, dict[str, Any]]] = [
    ("defaults", "MODEL.md's defaults", {}),
    ("h/2", "step halved: h = 0.005 s", {"h": 0.005}),
    ("accel=model", "σ's ṡ from the nominal model instead of the plant's acceleration", {"accel": "model"}),
    ("phi_sdot=sigma", "Φ multiplied by the ṡ that σ uses", {"phi_sdot": "sigma"}),
    ("eta=5/7", "assumed η = 5/7 instead of 3/5", {"eta": 5 / 7}),
    ("eta=1/3", "assumed η = 1/3", {"eta": 1 / 3}),
    ("s_min=1e-3", "Φ clamp s_min = 1e-3", {"s_min": 1e-3}),
    ("s_min=1e-6", "Φ clamp s_min = 1e-6", {"s_min": 1e-6}),
    ("chi=10", "larger switching gain χ = 10", {"chi": 10.0}),
    ("sampled", "controller sampled every 10 ms, u held (the rig's reading)", {"mode": "sampled"}),
    ("friction=sign", "eq. 17 literally: kinetic friction always", {"friction": "sign"}),
]

Runs = dict[tuple[str, str], SimulationResult]


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, the numbers that test it, and the verdict."""

    key: str
    source: str
    statement: str
    test: str
    evidence: str
    holds: bool


def run_all(overrides: dict[str, Any], seed: int) -> Runs:
    """The four paper runs under both controllers with ``overrides``."""
    return {(run, c): simulate(run, c, seed=seed, **overrides) for run in PAPER_RUNS for c in CONTROLLERS}


def _ratio(a: float, b: float) -> str:
    return format_metric(a / b) if b else "nan"


def evaluate_claims(runs: Runs) -> list[Claim]:
    """Each claim of the paper, tested on ``runs``."""
    f = lambda run, m: runs[(run, "ftsmc")].metrics[m]  # noqa: E731
    p = lambda run, m: runs[(run, "pid")].metrics[m]  # noqa: E731
    claims = []

    def compare(key: str, source: str, statement: str, run: str, metric: str, what: str) -> None:
        a, b = f(run, metric), p(run, metric)
        claims.append(
            Claim(
                key,
                source,
                statement,
                f"`{run}` run: {what} (`{metric}`) of FTSMC < PID",
                f"FTSMC {format_metric(a)}, PID {format_metric(b)} (ratio {_ratio(a, b)})",
                bool(a < b),
            )
        )

    compare("tracking", "Fig. 2", "FTSMC tracks better than PID under the disturbance", "nominal", "rms_e1_post", "RMS of e1 over [20, 40] s")
    compare("effort", "Fig. 3", "FTSMC uses less control effort", "nominal", "u_l2", "∫u² dt")
    compare("noise", "Fig. 5", "FTSMC's output oscillates less under noise", "noisy", "u_total_variation", "total variation Σ|Δu|")
    compare("mass", "Fig. 6", "FTSMC is robust to the +1.5 kg", "noisy_mass", "rms_e1_post", "RMS of e1 over [20, 40] s")
    nominal = runs[("nominal", "ftsmc")]
    prm = nominal.params
    bound = t_sigma(float(nominal.sigma[0]), prm["gamma"], prm["kappa"], prm["eta"])
    entry, settle = nominal.metrics["sigma_entry"], nominal.metrics["sigma_settle_pre"]
    holds = entry <= bound + prm["h"] and settle <= bound + prm["h"]
    claims.append(
        Claim(
            "finite_time",
            "Theorem 1",
            "σ converges in finite time",
            f"`nominal` run, before the disturbance: |σ| ≤ {prm['sigma_band']:g} from no later than Lemma 1's t_σ + h on, up to 20 s",
            f"t_σ = {format_metric(bound)} s; σ first in band at {format_metric(entry)} s; stays in band from {format_metric(settle)} s",
            bool(holds),
        )
    )
    compare("smooth", "Fig. 10", "FTSMC's output is smoother on the rig", "experiment", "u_total_variation", "total variation Σ|Δu|")
    return claims


def _write_metrics(path: str, rows: list[tuple[str, Runs]]) -> None:
    names = metric_names()
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["variant", "run", "controller", "status", *names])
        for label, runs in rows:
            for (run, c), r in runs.items():
                w.writerow([label, run, c, r.status, *(repr(float(r.metrics[n])) for n in names)])


def _figures(runs: Runs, out: str) -> list[tuple[int, str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ftsmc.plotting import paper_figure

    made = []
    for run in PAPER_RUNS:
        pair = [runs[(run, c)] for c in CONTROLLERS]
        for number, which in zip(FIGURES[run], ("states", "control")):
            name = f"fig{number:02d}_{run}_{which}.png"
            fig = paper_figure(pair, which, number, f"{run} run ({RUN_TITLES[run]})")
            fig.savefig(os.path.join(out, name), dpi=110)
            plt.close(fig)
            made.append((number, name, run))
    return made


def _metrics_table(runs: Runs) -> list[str]:
    cols = [
        ("rms_e1_pre", "RMS e1 [0,20) (m)"),
        ("rms_e1_post", "RMS e1 [20,40] (m)"),
        ("max_abs_e1_post", "max|e1| [20,40] (m)"),
        ("itae", "ITAE (m·s²)"),
        ("u_l2", "∫u² dt (m²s)"),
        ("u_max_abs", "max|u| (m)"),
        ("u_total_variation", "Σ|Δu| (m)"),
        ("sigma_settle_pre", "σ in band from (s)"),
    ]
    lines = ["| run | controller | " + " | ".join(h for _, h in cols) + " |", "|---|---|" + "---|" * len(cols)]
    for (run, c), r in runs.items():
        lines.append(f"| {run} | {c} | " + " | ".join(format_metric(r.metrics[m]) for m, _ in cols) + " |")
    return lines


def reproduce(out: str, seed: int = 0, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the paper's runs and the sensitivity study; write figures, ``metrics.csv`` and ``report.md`` into ``out``."""
    start = time.perf_counter()
    os.makedirs(out, exist_ok=True)
    study = [(label, why, run_all(ov, seed)) for label, why, ov in VARIANTS]
    base = study[0][2]
    verdicts = {label: evaluate_claims(runs) for label, _, runs in study}
    figures = _figures(base, out)
    _write_metrics(os.path.join(out, "metrics.csv"), [(label, runs) for label, _, runs in study])
    chi = chi_requirement(base[("nominal", "ftsmc")])
    elapsed = time.perf_counter() - start

    lines = [
        "# ftsmc reproduction of Amirkhani, Mobayen et al. (IJARS 2019)",
        "",
        "Generated by `ftsmc reproduce`: every number below comes from runs made by this command,",
        f"under MODEL.md's defaults (continuous-mode BS3, h = 0.01 s, noise seed {seed}) unless a row says otherwise.",
        "FTSMC readings used: `accel=plant` (σ from the plant's true acceleration), `phi_sdot=model` (Φ times the",
        "nominal ŝ' of eq. 8), η = 3/5, s_min = 1e-4, μ = 1.5 (the printed ℓ), χ = 2 (the printed β).",
        "",
        "## The paper's claims under MODEL.md's defaults",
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
        "Each row re-runs all eight simulations with one change; ✓ = the claim holds, ✗ = it does not.",
        "The number beside each mark is the FTSMC/PID ratio of the claim's metric (for Theorem 1: the time from",
        "which σ stays in its band before 20 s, against Lemma 1's bound).",
        "",
        "| variant | change | " + " | ".join(f"{c.source}: {c.key}" for c in verdicts["defaults"]) + " |",
        "|---|---|" + "---|" * len(verdicts["defaults"]),
    ]
    for label, why, runs in study:
        cells = []
        for c in verdicts[label]:
            number = c.evidence.split("ratio ")[-1].rstrip(")") if "ratio" in c.evidence else c.evidence.split("from ")[-1]
            cells.append(f"{'✓' if c.holds else '✗'} {number}")
        lines.append(f"| {label} | {why} | " + " | ".join(cells) + " |")
    keys = [c.key for c in verdicts["defaults"]]
    holds = {(label, c.key): c.holds for label, claims in verdicts.items() for c in claims}
    stable = [k for k in keys if len({holds[(label, k)] for label, _, _ in study}) == 1]
    lines += [
        "",
        f"Verdicts that no variant changes: {', '.join(stable) if stable else 'none'}.",
        "Verdicts that some variant flips: "
        + (", ".join(k for k in keys if k not in stable) or "none")
        + ".",
        "",
        "## Theorem 1's assumption along the nominal run (eq. 9)",
        "",
        f"With χ = {chi.chi:g}, eq. 9's requirement |(c1 + c2Φ)(Δf + d) + c2(Δḟ + ḋ)| reaches {format_metric(chi.max_required)};",
        f"it is first violated at t = {format_metric(chi.first_violation)} s and violated on {100 * chi.violated_fraction:.1f} % of the samples.",
        "Friction switches make Δḟ a spike of order jump/h, so no finite χ satisfies eq. 9 at every instant of a run with",
        "Coulomb friction; after 20 s the 5 N disturbance alone asks for χ ≈ (1 + 0.05·Φ)·5.3 + 0.05·5.3·π ≈ 9 or more.",
        "",
        "## Figures",
        "",
    ]
    for number, name, run in figures:
        lines += [f"### Fig. {number}: {run} run ({RUN_TITLES[run]})", "", f"![Fig. {number}]({name})", ""]
    lines += ["## Metrics under MODEL.md's defaults", "", *_metrics_table(base), "", "`metrics.csv` holds every metric of every run of every variant.", ""]
    lines += [
        "## How this was made",
        "",
        f"`ftsmc reproduce --out {out}` ran {8 * len(VARIANTS)} closed-loop simulations and drew {len(figures)} figures in {elapsed:.1f} s.",
        "Metrics are accumulated during each run on the output grid t_n = n·h (trapezoidal integrals; e1 is the true error).",
        "",
    ]
    with open(os.path.join(out, "report.md"), "w") as fh:
        fh.write("\n".join(lines))
    log(f"wrote {len(figures)} figures, metrics.csv and report.md to {out} in {elapsed:.1f} s")
    for c in verdicts["defaults"]:
        log(f"  {c.source:>9}  {c.statement}: {'holds' if c.holds else 'does not hold'} ({c.evidence})")
    return {"claims": verdicts, "elapsed": elapsed, "figures": [n for _, n, _ in figures]}
