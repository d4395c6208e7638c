"""The ``ftsmc`` command line: ``ftsmc simulate`` and ``ftsmc reproduce``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from ftsmc import _core
from ftsmc._errors import ParameterError, SpecSyntaxError, wrong_type
from ftsmc.simulation import CONTROLLERS, PAPER_RUNS, parameters, simulate


def _parameter_help() -> str:
    """The epilog of ``simulate``: every parameter, under its group, each group once."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for p in parameters():
        groups.setdefault(p["group"], []).append(p)
    lines = ["parameters (--set name=value), by group:"]
    for group, members in groups.items():
        lines.append(f"  {group}:")
        for p in members:
            default = p["default"] if isinstance(p["default"], str) else f"{p['default']:g}"
            lines.append(f"    {p['name']:<15} [{p['unit']}] {p['doc']} (default {default}; {p['allowed']})")
    lines.append(
        "The run's own values (noise off for nominal, dm = 1.5 for the mass runs, d_amp = 0 for experiment) "
        "replace the defaults first."
    )
    return "\n".join(lines)


def _sweep_help() -> str:
    """The epilog of ``sweep``: where the parameters go (CONFIG, not the command line)."""
    return (
        "The sweep's parameters are set in CONFIG, not on the command line: its [set] table overrides any\n"
        "parameter by name and each [[axes]] table varies one (see the README, 'Sweeps', and\n"
        "examples/robustness.toml). `ftsmc simulate --help` lists every parameter with its unit, default and range."
    )


def _reproduce_help() -> str:
    """The epilog of ``reproduce``: it takes no parameter overrides."""
    return (
        "reproduce runs the paper's values (docs/model.md) and the sensitivity variants its report lists;\n"
        "it takes no parameter overrides. To run one configuration of your own, use `ftsmc simulate --set`;\n"
        "for many, `ftsmc sweep`."
    )


def _summarize_help() -> str:
    """The epilog of ``summarize``: the metrics a threshold or a map may name, with their units."""
    lines = ["metrics (for --threshold and --map):"]
    for m in _core.metrics():
        lines.append(f"  {m['name']:<20} [{m['unit']}] {m['doc']}")
    return "\n".join(lines)


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            allowed = "name=value, e.g. --set chi=5"
            raise SpecSyntaxError(
                f"parameter `--set`: cannot parse {item!r}: expected {allowed}",
                parameter="--set",
                value=item,
                allowed=allowed,
            )
        try:
            out[name] = float(text)
        except ValueError:
            out[name] = text.strip()
    return out


def _seed(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise wrong_type("seed", text, "an integer 0 <= seed < 2**64") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ftsmc``."""
    parser = argparse.ArgumentParser(
        prog="ftsmc",
        description="Fast terminal sliding mode control of the nonlinear uncertain mass-spring benchmark (Amirkhani et al. 2019).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser(
        "simulate",
        help="simulate one closed-loop run and write its time series as CSV",
        description="Simulate one closed-loop run; write t,x1,x2,u,x1d,e1,s,sigma as CSV (SI units: s, m, m/s).",
        epilog=_parameter_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument(
        "--run", default="nominal", help=f"paper run to start from: {', '.join(PAPER_RUNS)} (default nominal)"
    )
    sim.add_argument("--controller", default="ftsmc", help=f"controller: {', '.join(CONTROLLERS)} (default ftsmc)")
    sim.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter (repeatable); see below",
    )
    sim.add_argument("--seed", type=str, default="0", help="seed of the measurement-noise stream (default 0)")
    sim.add_argument("--out", required=True, help="CSV file to write")

    rep = sub.add_parser(
        "reproduce",
        help="reproduce the paper: figures, metrics.csv and report.md",
        description=(
            "Run the paper's four runs (nominal, noisy, noisy_mass, experiment) under FTSMC and PID; write the counterparts "
            "of figs. 2-7 and 9-10 as PNG, metrics.csv, and report.md testing each claim of the paper, with a sensitivity "
            "study over h, the readings of eqs. 7-8 (accel, phi_sdot), eta, s_min, chi, sampled mode and the friction law."
        ),
        epilog=_reproduce_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rep.add_argument("--out", required=True, help="directory to write into (created if missing)")
    rep.add_argument("--seed", type=str, default="0", help="seed of the measurement-noise stream (default 0)")

    sw = sub.add_parser(
        "sweep",
        help="run a parameter sweep from a TOML file into Parquet",
        description="Run every run of the sweep in CONFIG (TOML; see the README, 'Sweeps') and write one row per run to Parquet. An interrupted sweep resumes when run again with the same CONFIG and --out.",
        epilog=_sweep_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sw.add_argument("config", help="the sweep's TOML file")
    sw.add_argument("--out", required=True, help="Parquet file to write")
    sw.add_argument(
        "--threads", type=int, default=None, help="worker threads (default: every core); results do not depend on it"
    )
    sw.add_argument(
        "--scheduler", default=None, help="address of a dask.distributed scheduler, e.g. tcp://10.0.0.5:8786"
    )
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--fresh", action="store_true", help="discard an unfinished sweep at --out instead of resuming it")
    sw.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a file at --out that is not this sweep's finished result (another spec's, a CSV, ...) once this sweep has finished, "
        "and discard another spec's unfinished chunks in --out.parts",
    )

    sm = sub.add_parser(
        "summarize",
        help="quantiles of a sweep's metrics per controller; threshold shares; failure maps",
        description="Print each metric's quantiles (5, 25, 50, 75, 95 %) with its unit per controller (and per level of --by), "
        "the share of completed runs meeting each --threshold with its exact (Clopper-Pearson) 95 % interval, and the "
        "worst rows with the command that reruns each.",
        epilog=_summarize_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sm.add_argument("results", help="Parquet file written by `ftsmc sweep`")
    sm.add_argument(
        "--threshold",
        action="append",
        default=[],
        metavar="METRIC<=VALUE",
        help="e.g. max_abs_e1_post<=0.001 (repeatable; <, <=, >, >=)",
    )
    sm.add_argument(
        "--map",
        nargs=3,
        metavar=("X", "Y", "METRIC"),
        help="draw METRIC's median over axes X, Y binned (run count per cell) as a PNG; with a --threshold on METRIC, "
        "the share meeting it too, on the fixed scale 0-1",
    )
    sm.add_argument("--png", default="map.png", help="file for --map (default map.png)")
    sm.add_argument("--by", default=None, metavar="AXIS", help="also group by this axis (its levels, or 8 bins)")
    sm.add_argument(
        "--metrics", default=None, metavar="M1,M2", help="comma-separated metrics to show (default: every metric)"
    )
    sm.add_argument("--worst", type=int, default=5, help="worst rows to list with their rerun commands (default 5)")

    rr = sub.add_parser(
        "rerun",
        help="rerun one row of a sweep with its trajectory; overlay other controllers on the same noise",
        description="Rerun row INDEX of a sweep (SPEC: its TOML file or its results Parquet) and plot it; --compare "
        "overlays other controllers at the same point, on the same noise realisation.",
    )
    rr.add_argument("spec", help="the sweep's TOML file, or the Parquet file `ftsmc sweep` wrote")
    rr.add_argument("index", type=str, help="the row's index")
    rr.add_argument("--compare", nargs="+", default=[], metavar="LAW", help="other controllers to overlay")
    rr.add_argument("--png", default=None, help="write the figure to this PNG")
    rr.add_argument("--csv", default=None, help="write the row's time series to this CSV")

    rp = sub.add_parser(
        "report",
        help="one self-contained HTML report of a sweep",
        description="Write one self-contained HTML file (figures inlined, no network at view time): the spec, run and "
        "status counts, quantile tables with units, shares with intervals, failure maps, worst rows with their rerun "
        "commands, step-size warnings.",
    )
    rp.add_argument("results", help="Parquet file written by `ftsmc sweep`")
    rp.add_argument("--out", default="report.html", help="HTML file to write (default report.html)")
    rp.add_argument(
        "--threshold", action="append", default=[], metavar="METRIC<=VALUE", help="as for summarize (repeatable)"
    )
    rp.add_argument("--map", nargs=3, action="append", default=[], metavar=("X", "Y", "METRIC"), help="a failure map")
    rp.add_argument("--metrics", default=None, metavar="M1,M2", help="comma-separated metrics for the tables")

    # --- tune (issue 13): a self-contained block ---
    tu = sub.add_parser(
        "tune",
        help="tune a law's gains to meet a spec under uncertainty, and certify them",
        description="Tune the gains in SPEC (TOML; see the README, 'Tuning', and examples/tune/) with Optuna (CMA-ES, or "
        "NSGA-II for two objectives), each batch of candidates one sweep on common scenarios; certify the winner on "
        "fresh scenarios. The study lives in DIR/study.db: the same command continues a killed or interrupted run.",
    )
    tu.add_argument("spec", help="the tuning spec (TOML)")
    tu.add_argument("--out", required=True, help="folder for study.db, best.toml, trials.parquet, report.md, PNGs")
    tu.add_argument("--trials", type=int, default=None, help="trials (default: the spec's budget.trials)")
    tu.add_argument("--threads", type=int, default=None, help="engine threads (default: every core)")
    tu.add_argument(
        "--certify", type=int, default=None, help="fresh runs of the certificate (default from epsilon, delta)"
    )
    tu.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ftsmc``; returns the exit status (2 for bad input)."""
    args = build_parser().parse_args(argv)
    if args.command in ("reproduce", "summarize", "rerun", "report", "tune"):
        _choose_backend()
    try:
        if args.command == "simulate":
            result = simulate(args.run, args.controller, seed=_seed(args.seed), **_parse_set(args.set))
            result.to_csv(args.out)
            print(f"{result.message}; wrote {args.out}")
            if not result.ok:
                return 1
        elif args.command == "reproduce":
            from ftsmc.reproduce import reproduce

            reproduce(args.out, seed=_seed(args.seed))
        elif args.command == "sweep":
            return _sweep(args)
        elif args.command == "tune":
            return _tune(args, argv)
        elif args.command == "summarize":
            from ftsmc.summarize import failure_map, parse_threshold, read_rows, summary_text

            thresholds = [parse_threshold(t) for t in args.threshold]
            metrics = _metrics_arg(args.metrics)
            df = read_rows(args.results)
            print(summary_text(df, thresholds, metrics, args.by, results=args.results, worst=args.worst))
            if args.map:
                failure_map(df, *args.map, args.png, thresholds=thresholds)
                print(f"wrote {args.png}")
        elif args.command == "rerun":
            from ftsmc.report import rerun_cli

            return rerun_cli(args.spec, args.index, args.compare, args.png, args.csv)
        elif args.command == "report":
            from ftsmc.report import write_report
            from ftsmc.summarize import parse_threshold

            thresholds = [parse_threshold(t) for t in args.threshold]
            write_report(args.results, args.out, thresholds, args.map, _metrics_arg(args.metrics))
            print(f"wrote {args.out}")
    except ParameterError as exc:
        print(f"ftsmc: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"ftsmc: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _metrics_arg(text: str | None) -> list[str] | None:
    if text is None:
        return None
    from ftsmc.summarize import check_metrics

    return check_metrics([m.strip() for m in text.split(",") if m.strip()])


def _choose_backend() -> None:
    """The CLI only writes figures to files: Agg, chosen before pyplot is imported.

    Only the CLI chooses a backend; the library's plotting functions use the caller's.
    """
    import matplotlib

    matplotlib.use("Agg")


def _sweep(args: argparse.Namespace) -> int:
    import time

    from ftsmc.sweeps import SweepSpec, sweep

    spec = SweepSpec.from_toml(args.config)
    client = None
    if args.scheduler:
        from dask.distributed import Client

        client = Client(args.scheduler)
    started = time.perf_counter()
    try:
        sweep(
            spec,
            threads=args.threads,
            out=args.out,
            client=client,
            progress=False if args.no_progress else None,
            resume=not args.fresh,
            overwrite=args.overwrite,
        )
    except KeyboardInterrupt:
        print("ftsmc: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    took = time.perf_counter() - started
    print(f"{spec.n_runs} runs in {took:.1f} s ({spec.n_runs / took:,.0f} runs/s); wrote {args.out}")
    return 0


def _tune(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    """``ftsmc tune``: Ctrl-C stops between batches, resumably (exit 130)."""
    from ftsmc.tuning import tune

    command = "ftsmc " + " ".join(sys.argv[1:] if argv is None else argv)
    try:
        res = tune(
            args.spec,
            out=args.out,
            trials=args.trials,
            threads=args.threads,
            progress=False if args.no_progress else None,
            certify_n=args.certify,
            command=command,
        )
    except KeyboardInterrupt:
        print("ftsmc: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    t = res.timing
    print(f"best: {res.best}")
    if res.certificate is not None:
        print(f"certificate: {res.certificate.best.statement()}")
    print(f"study {t.total:.1f} s (engine {t.engine:.1f} s, overhead {t.overhead:.1f} s); wrote {res.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
