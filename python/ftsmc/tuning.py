"""Robust design: ``ftsmc tune`` finds gains of one law that meet a spec under uncertainty, and certifies them.

A tuning spec (TOML or the same structure as a dict; README, "Tuning")::

    law = "ftsmc"                         # or: [instance] name = "mine", law = "ftsmc", set = {chi = 10}
    seed = 1                              # scenarios, noise and optimiser
    [fixed]                               # gains held fixed (besides the instance's own `set`)
    eta = 0.714
    [gains]                               # the gains to tune: bounds and scale (linear | log)
    chi = { bounds = [0.5, 100.0], scale = "log" }
    c1  = { bounds = [0.5, 20.0] }
    [uncertainty]                         # a sweep spec without `controllers`/`samples`/`seed`
    run = "noisy_mass"
    set = { t_end = 40.0 }
    axes = [{ name = "m_c", lhs = [0.595, 1.105] }, { name = "d_amp", uniform = [0.0, 7.0] }]
    [objective]                           # share meeting a threshold (maximised) ...
    metric = "max_abs_e1_post"
    le = 0.001
    # ... or a statistic (minimised): stat = "quantile" (q = 0.9) | "mean" | "cvar" (alpha = 0.9)
    [[constraints]]                       # optional, same forms; a share needs `min_share`, a statistic `max`
    metric = "u_total_variation"
    stat = "quantile"
    q = 0.9
    max = 500.0
    [objective2]                          # optional second objective: a Pareto front (NSGA-II)
    metric = "u_total_variation"
    stat = "median"
    [budget]
    trials = 96
    scenarios = 500
    batch = 8
    [certificate]
    epsilon = 0.01
    delta = 0.05

Each batch of candidates is one :func:`ftsmc.sweep` with every candidate a named controller
instance on the same scenarios and noise (common random numbers). Diverged and invalid runs
are failures. The study lives in ``DIR/study.db`` (Optuna RDB storage) and resumes after a
kill; :func:`tune` returns a :class:`TuneResult`.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ftsmc import _core
from ftsmc._errors import (
    InvalidSpecError,
    SpecSyntaxError,
    parameter_error,
    unknown_name,
    unreadable_file,
    wrong_type,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

STATS = ("share", "quantile", "median", "mean", "cvar")
#: Spec keys at the top level.
TOP_KEYS = (
    "law",
    "instance",
    "seed",
    "fixed",
    "gains",
    "uncertainty",
    "objective",
    "objective2",
    "constraints",
    "budget",
    "certificate",
)
#: Keys of the uncertainty that the tuner owns.
OWNED = ("controllers", "samples", "seed")
#: Value handed to the optimiser in place of an infinite statistic (every run failed).
BIG = 1e12


def _laws() -> dict[str, dict[str, Any]]:
    return {law["name"]: law for law in _core.laws()}


def _metrics() -> dict[str, dict[str, Any]]:
    return {m["name"]: m for m in _core.metrics()}


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise wrong_type(where, value, "a finite number")
    return float(value)


@dataclass(frozen=True)
class Measure:
    """An objective or constraint: the share of runs with ``metric <= le`` (maximised), or a statistic (minimised)."""

    metric: str
    stat: str = "share"
    le: float | None = None
    q: float = 0.9
    alpha: float = 0.9
    max: float | None = None
    min_share: float | None = None

    @classmethod
    def parse(cls, where: str, d: Any, constraint: bool = False) -> Measure:
        if not isinstance(d, Mapping):
            raise wrong_type(where, d, "a table with `metric` and `le` (a share) or `stat`")
        known = ("metric", "stat", "le", "q", "alpha") + (("max", "min_share") if constraint else ())
        for key in d:
            if key not in known:
                raise unknown_name(where, key, list(known), "field")
        metrics = _metrics()
        metric = d.get("metric")
        if not isinstance(metric, str):
            raise wrong_type(f"{where}.metric", metric, "a metric name")
        if metric not in metrics:
            raise unknown_name(f"{where}.metric", metric, list(metrics), "metric")
        stat = d.get("stat", "share" if "le" in d else None)
        if stat is None:
            raise InvalidSpecError(
                f"`{where}` needs `le` (the share of runs with {metric} <= le) or `stat` (one of {', '.join(STATS[1:])})",
                parameter=where,
                value=dict(d),
                allowed="le = value, or stat = ...",
            )
        if stat not in STATS:
            raise unknown_name(f"{where}.stat", stat, list(STATS), "statistic")
        le = _number(f"{where}.le", d["le"]) if "le" in d else None
        if stat == "share" and le is None:
            raise InvalidSpecError(
                f"`{where}`: a share needs a threshold `le`", parameter=f"{where}.le", allowed="a number"
            )
        q = _number(f"{where}.q", d.get("q", 0.9))
        alpha = _number(f"{where}.alpha", d.get("alpha", 0.9))
        for name, v in (("q", q), ("alpha", alpha)):
            if not 0.0 <= v < 1.0 + (name == "q"):
                raise parameter_error(f"{where}.{name}", v, "0 <= q <= 1, 0 <= alpha < 1")
        mx = _number(f"{where}.max", d["max"]) if "max" in d else None
        ms = _number(f"{where}.min_share", d["min_share"]) if "min_share" in d else None
        if constraint:
            if stat == "share" and ms is None:
                raise InvalidSpecError(
                    f"`{where}`: a share constraint needs `min_share`", parameter=f"{where}.min_share"
                )
            if stat != "share" and mx is None:
                raise InvalidSpecError(f"`{where}`: a statistic constraint needs `max`", parameter=f"{where}.max")
        return cls(metric, str(stat), le, q, alpha, mx, ms)

    @property
    def maximise(self) -> bool:
        return self.stat == "share"

    @property
    def label(self) -> str:
        unit = _metrics()[self.metric]["unit"]
        if self.stat == "share":
            return f"share with {self.metric} ≤ {self.le:g} {unit} (%)"
        extra = {"quantile": f" q={self.q:g}", "cvar": f" α={self.alpha:g}"}.get(self.stat, "")
        return f"{self.stat}{extra} of {self.metric} ({unit})"

    def evaluate(self, values: np.ndarray, ok: np.ndarray) -> dict[str, float]:
        """``share`` (plain share, runs passing) or ``stat``; and ``score`` (what the optimiser minimises)."""
        x = np.where(ok, values, np.inf)
        n = len(x)
        if self.stat == "share":
            passed = x <= self.le
            k = int(passed.sum())
            share = k / n
            failing = x[~passed]
            # Lexicographic tie-break: among equal shares, the smaller median of the failing runs' metric
            # (relative to the threshold) wins; its weight is below one run's worth of share.
            if len(failing) == 0:
                tie = 0.0
            else:
                med = float(np.median(failing))
                tie = 1.0 if not math.isfinite(med) else 1.0 - 1.0 / (1.0 + math.log1p(max(med / self.le - 1, 0)))
            return {"share": share, "k": float(k), "tie": tie, "score": -share + 0.5 / n * tie}
        with np.errstate(invalid="ignore"):
            if self.stat == "quantile":
                s = float(np.quantile(x, self.q, method="higher"))
            elif self.stat == "median":
                s = float(np.quantile(x, 0.5, method="higher"))
            elif self.stat == "mean":
                s = float(np.mean(x))
            else:
                tail = np.sort(x)[int(math.floor(self.alpha * n)) :]
                s = float(np.mean(tail))
        return {"stat": s, "score": s if math.isfinite(s) else BIG}

    def violation(self, ev: dict[str, float]) -> float:
        """How far a constraint is from being met (<= 0: met)."""
        if self.stat == "share":
            return float(self.min_share - ev["share"])  # type: ignore[operator]
        s = ev["stat"]
        return float(s - self.max) if math.isfinite(s) else BIG  # type: ignore[operator]


@dataclass(frozen=True)
class Gain:
    name: str
    low: float
    high: float
    log: bool


@dataclass
class TuneSpec:
    """A tuning spec, checked on construction (module docstring; README "Tuning")."""

    spec: Mapping[str, Any]
    law: str = field(init=False)
    name: str = field(init=False)
    base_set: dict[str, Any] = field(init=False)
    gains: list[Gain] = field(init=False)
    objective: Measure = field(init=False)
    objective2: Measure | None = field(init=False)
    constraints: list[Measure] = field(init=False)
    trials: int = field(init=False)
    scenarios: int = field(init=False)
    batch: int = field(init=False)
    seed: int = field(init=False)
    epsilon: float = field(init=False)
    delta: float = field(init=False)
    cert_seed: int = field(init=False)
    uncertainty: dict[str, Any] = field(init=False)

    def __post_init__(self) -> None:
        d = self.spec
        if not isinstance(d, Mapping):
            raise wrong_type("spec", d, "a dict or the path of a .toml tuning spec")
        for key in d:
            if key not in TOP_KEYS:
                raise unknown_name("spec", key, list(TOP_KEYS), "field")
        laws = _laws()
        if ("law" in d) == ("instance" in d):
            raise InvalidSpecError(
                "a tuning spec names exactly one of `law` or `instance`", parameter="law", allowed="law or instance"
            )
        if "instance" in d:
            inst = d["instance"]
            if not isinstance(inst, Mapping) or "law" not in inst:
                raise wrong_type("instance", inst, "a table {name, law, set}")
            law, name, base = inst["law"], str(inst.get("name", inst["law"])), dict(inst.get("set", {}))
        else:
            law, name, base = d["law"], str(d["law"]), {}
        if law not in laws:
            raise unknown_name("law", law, list(laws), "law")
        self.law, self.name = str(law), name
        vocab = {p["name"]: p for p in _core_parameters()}
        law_gains = list(laws[law]["gains"])
        fixed = d.get("fixed", {})
        if not isinstance(fixed, Mapping):
            raise wrong_type("fixed", fixed, "a table of gain = value")
        base.update(fixed)
        for g in base:
            self._check_gain("fixed", g, law_gains, vocab)
        self.base_set = base
        gains = d.get("gains")
        if not isinstance(gains, Mapping) or not gains:
            raise InvalidSpecError(
                "`gains` names at least one gain to tune: gains.chi = { bounds = [lo, hi], scale = 'log' }",
                parameter="gains",
                allowed="a table of gain = {bounds, scale}",
            )
        self.gains = []
        for g, spec in gains.items():
            where = f"gains.{g}"
            self._check_gain("gains", g, law_gains, vocab)
            if g in base:
                raise InvalidSpecError(
                    f"`{g}` is both tuned and fixed", parameter=where, allowed="tuned or fixed, not both"
                )
            if not isinstance(spec, Mapping):
                raise wrong_type(where, spec, "a table {bounds = [lo, hi], scale = 'linear' | 'log'}")
            for key in spec:
                if key not in ("bounds", "scale"):
                    raise unknown_name(where, key, ["bounds", "scale"], "field")
            b = spec.get("bounds")
            if not isinstance(b, (list, tuple)) or len(b) != 2:
                raise wrong_type(f"{where}.bounds", b, "[low, high]")
            lo, hi = _number(f"{where}.bounds", b[0]), _number(f"{where}.bounds", b[1])
            if not lo < hi:
                raise parameter_error(f"{where}.bounds", [lo, hi], "low < high (these bounds are reversed or empty)")
            scale = spec.get("scale", "linear")
            if scale not in ("linear", "log"):
                raise unknown_name(f"{where}.scale", scale, ["linear", "log"], "scale")
            if scale == "log" and lo <= 0:
                raise parameter_error(
                    f"{where}.bounds", [lo, hi], "low > 0 on a log scale (this range includes 0 or negatives)"
                )
            self.gains.append(Gain(str(g), lo, hi, scale == "log"))
        if "objective" not in d:
            raise InvalidSpecError("a tuning spec needs an `objective`", parameter="objective")
        self.objective = Measure.parse("objective", d["objective"])
        self.objective2 = Measure.parse("objective2", d["objective2"]) if "objective2" in d else None
        cons = d.get("constraints", [])
        if not isinstance(cons, list):
            raise wrong_type("constraints", cons, "a list of tables ([[constraints]])")
        self.constraints = [Measure.parse(f"constraints[{i}]", c, True) for i, c in enumerate(cons)]
        budget = d.get("budget", {})
        for key in budget:
            if key not in ("trials", "scenarios", "batch"):
                raise unknown_name("budget", key, ["trials", "scenarios", "batch"], "field")
        self.trials = _count("budget.trials", budget.get("trials", 96))
        self.scenarios = _count("budget.scenarios", budget.get("scenarios", 500))
        self.batch = _count("budget.batch", budget.get("batch", 8))
        self.seed = _count("seed", d.get("seed", 0), 0)
        cert = d.get("certificate", {})
        for key in cert:
            if key not in ("epsilon", "delta", "seed"):
                raise unknown_name("certificate", key, ["epsilon", "delta", "seed"], "field")
        self.epsilon = _number("certificate.epsilon", cert.get("epsilon", 0.01))
        self.delta = _number("certificate.delta", cert.get("delta", 0.05))
        if not 0 < self.epsilon < 1 or not 0 < self.delta < 1:
            raise parameter_error("certificate", dict(cert), "0 < epsilon < 1 and 0 < delta < 1")
        self.cert_seed = _count("certificate.seed", cert.get("seed", self.seed + 1_000_003), 0)
        if self.cert_seed == self.seed:
            raise InvalidSpecError(
                "the certificate's seed must differ from the tuning seed (fresh scenarios)",
                parameter="certificate.seed",
            )
        unc = d.get("uncertainty")
        if not isinstance(unc, Mapping):
            raise wrong_type("uncertainty", unc, "a sweep spec table (run, set, axes)")
        for key in OWNED:
            if key in unc:
                raise InvalidSpecError(
                    f"`uncertainty.{key}` is set by the tuner (budget.scenarios, seed)", parameter=f"uncertainty.{key}"
                )
        self.uncertainty = dict(unc)
        axes = {a.get("name") for a in unc.get("axes", []) if isinstance(a, Mapping)}
        for g in [*base, *(g.name for g in self.gains)]:
            if g in axes:
                raise InvalidSpecError(
                    f"`{g}` is both a gain and an uncertainty axis", parameter=g, allowed="a gain or an axis"
                )
        # Let the engine check the uncertainty (and the fixed gains' values) now.
        self.sweep_spec({"start": self.start()}, 1, self.seed)

    @staticmethod
    def _check_gain(where: str, g: str, law_gains: list[str], vocab: Mapping[str, Any]) -> None:
        if g in law_gains:
            return
        if g in vocab:
            raise InvalidSpecError(
                f"`{where}.{g}`: `{g}` is a parameter but not a gain of this law; its gains: {', '.join(law_gains)}",
                parameter=f"{where}.{g}",
                value=g,
                allowed="one of " + ", ".join(law_gains),
            )
        raise unknown_name(where, g, law_gains, "gain")

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> TuneSpec:
        """Read a TOML tuning spec; a syntax error is a :class:`SpecSyntaxError` with ``.line`` and ``.col``."""
        try:
            text = Path(os.path.expanduser(os.fspath(path))).read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise unreadable_file("spec", path, "no such file") from None
        except IsADirectoryError:
            raise unreadable_file("spec", path, "it is a directory, not a TOML file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise unreadable_file("spec", path, str(exc)) from None
        return cls.from_text(text)

    @classmethod
    def from_text(cls, text: str) -> TuneSpec:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            line, col = _line_col(str(exc))
            raise SpecSyntaxError(
                f"tuning spec: {exc}", parameter="spec", value=None, allowed="TOML", line=line, col=col
            ) from None
        return cls(data)

    def start(self) -> dict[str, Any]:
        """The starting gains: the fixed ones and the law's defaults (the tuned gains take their defaults)."""
        return dict(self.base_set)

    def canonical_json(self) -> str:
        """The spec that identifies a study (every field but ``budget.trials``, which may grow on resume)."""
        d = json.loads(json.dumps(self.spec, sort_keys=True, default=str))
        d.get("budget", {}).pop("trials", None)
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    def instance(self, name: str, gains: Mapping[str, float]) -> dict[str, Any]:
        return {"name": name, "law": self.law, "set": {**self.base_set, **{k: float(v) for k, v in gains.items()}}}

    def sweep_spec(
        self, candidates: Mapping[str, Mapping[str, Any]], samples: int, seed: int, extra_set: Mapping[str, Any] = ()
    ) -> dict[str, Any]:
        """One sweep: every candidate (name -> full ``set``) a named instance on the same ``samples`` scenarios."""
        unc = dict(self.uncertainty)
        unc["set"] = {**unc.get("set", {}), **dict(extra_set)}
        unc["controllers"] = [{"name": n, "law": self.law, "set": dict(s)} for n, s in candidates.items()]
        unc["samples"] = int(samples)
        unc["seed"] = int(seed)
        from ftsmc.sweeps import SweepSpec

        SweepSpec(unc)
        return unc

    @property
    def measures(self) -> list[Measure]:
        return [self.objective, *([self.objective2] if self.objective2 else []), *self.constraints]


def _core_parameters() -> list[dict[str, Any]]:
    from ftsmc.simulation import parameters

    return list(parameters())


def _count(where: str, v: Any, low: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise wrong_type(where, v, f"an integer >= {low}")
    if v < low:
        raise parameter_error(where, v, f"an integer >= {low}")
    return int(v)


def _line_col(message: str) -> tuple[int | None, int | None]:
    import re

    m = re.search(r"line (\d+), column (\d+)", message)
    return (int(m.group(1)), int(m.group(2))) if m else (None, None)


def as_spec(spec: Any) -> TuneSpec:
    if isinstance(spec, TuneSpec):
        return spec
    if isinstance(spec, Mapping):
        return TuneSpec(spec)
    if isinstance(spec, (str, os.PathLike)):
        return TuneSpec.from_toml(spec)
    raise wrong_type("spec", spec, "a dict, a TuneSpec or the path of a .toml tuning spec")


# ---------------------------------------------------------------- evaluation


@dataclass
class Timing:
    engine: float = 0.0
    total: float = 0.0

    @property
    def overhead(self) -> float:
        return max(self.total - self.engine, 0.0)


def evaluate(
    spec: TuneSpec,
    candidates: Mapping[str, Mapping[str, Any]],
    samples: int,
    seed: int,
    threads: int | None,
    timing: Timing | None = None,
    extra_set: Mapping[str, Any] = (),
) -> dict[str, dict[str, Any]]:
    """Score every candidate (name -> full ``set``) in ONE sweep on the same scenarios; per name, each measure's result
    (``objective``, ``objective2``, ``constraints``), plus the medians of every metric and the failure count."""
    from ftsmc.sweeps import sweep

    sw = spec.sweep_spec(candidates, samples, seed, extra_set)
    t0 = time.perf_counter()
    cols = sweep(sw, threads=threads, output="numpy", progress=False)
    if timing is not None:
        timing.engine += time.perf_counter() - t0
    names = np.asarray(cols["controller"]).astype(str)
    ok_all = np.asarray(cols["status"]).astype(str) == "completed"
    out: dict[str, dict[str, Any]] = {}
    for n in candidates:
        sel = names == n
        ok = ok_all[sel]
        r: dict[str, Any] = {"failures": int((~ok).sum()), "runs": int(sel.sum())}
        ms = spec.measures
        evs = [m.evaluate(np.asarray(cols[m.metric], dtype=float)[sel], ok) for m in ms]
        r["objective"] = evs[0]
        r["objective2"] = evs[1] if spec.objective2 else None
        r["constraints"] = evs[1 + (spec.objective2 is not None) :]
        for metric in ("u_total_variation", "u_l2", spec.objective.metric):
            v = np.asarray(cols[metric], dtype=float)[sel][ok]
            r[f"median_{metric}"] = float(np.median(v)) if len(v) else math.nan
        out[n] = r
    return out


# ---------------------------------------------------------------- the study


def _distributions(spec: TuneSpec) -> dict[str, Any]:
    import optuna

    return {g.name: optuna.distributions.FloatDistribution(g.low, g.high, log=g.log) for g in spec.gains}


def _defaults(spec: TuneSpec) -> dict[str, float]:
    """The starting gains: the fixed values and the vocabulary's defaults, clipped into the bounds for x0."""
    vocab = {p["name"]: p for p in _core_parameters()}
    return {g.name: float(min(max(float(vocab[g.name]["default"]), g.low), g.high)) for g in spec.gains}


def _start_set(spec: TuneSpec) -> dict[str, Any]:
    """The starting instance's set: the fixed gains only (every tuned gain at its default)."""
    return dict(spec.base_set)


def _sampler(spec: TuneSpec) -> Any:
    import optuna

    if spec.objective2 is None:
        return optuna.samplers.CmaEsSampler(
            seed=spec.seed, popsize=max(spec.batch, 2), n_startup_trials=0, warn_independent_sampling=False
        )

    # Constraints reach NSGA-II through Trial.set_constraint (see _tell).
    return optuna.samplers.NSGAIISampler(population_size=max(spec.batch, 2), seed=spec.seed)


def _fast_sqlite(storage: Any) -> None:
    """WAL journal, synchronous=NORMAL: a commit no longer waits for the disk (about 14 per trial), and a committed
    transaction still survives the process being killed (only a power cut may lose the last few)."""
    from sqlalchemy import event

    engine = storage.engine

    def pragmas(conn: Any, _record: Any) -> None:
        cur = conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    event.listen(engine, "connect", pragmas)
    engine.dispose()  # connections made before the listener are closed; new ones get the pragmas


def _close_storage(storage: Any) -> None:
    """Close every SQLite connection of the storage: its session (this thread's) and the engine's pool. Left to the
    garbage collector, each is closed with a ResourceWarning (Python 3.13+), and study.db-wal and -shm stay meanwhile."""
    try:
        storage.remove_session()
    finally:
        storage.engine.dispose()


@contextmanager
def _open_study(spec: TuneSpec, out: Path) -> Iterator[Any]:
    """The study in ``out/study.db``, for the ``with`` block; its storage is closed when the block ends, also on an
    error or Ctrl-C. Do not use the study after the block: it would open a new connection that nothing closes."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if spec.objective2 is None:
        import cmaes  # noqa: F401 - CmaEsSampler imports it lazily, on the first ask: import it before the clock starts
    storage = optuna.storages.RDBStorage(f"sqlite:///{out / 'study.db'}")
    try:
        _fast_sqlite(storage)
        yield _load_study(spec, out, storage)
    finally:
        _close_storage(storage)


def _load_study(spec: TuneSpec, out: Path, storage: Any) -> Any:
    """The study of ``spec`` in the storage, created (with the starting gains enqueued) if missing; another spec's is
    refused."""
    import optuna

    directions = ["minimize"] + (["minimize"] if spec.objective2 else [])
    study = optuna.create_study(
        storage=storage, study_name="ftsmc-tune", directions=directions, sampler=_sampler(spec), load_if_exists=True
    )
    from ftsmc._errors import ParameterError

    canon = spec.canonical_json()
    have = study.user_attrs.get("spec")
    versions = _versions()
    if have is None:
        study.set_user_attr("spec", canon)
        study.set_user_attr("versions", versions)
        # Trial 0 is the starting gains (the defaults, clipped into the bounds): the baseline of the search.
        study.enqueue_trial(_defaults(spec))
    elif have != canon:
        raise ParameterError(
            f"{out} holds the study of another tuning spec; give another --out, or delete {out / 'study.db'} to start over. "
            f"There: {have}",
            parameter="out",
            value=str(out),
            allowed="a folder holding no study or this spec's",
        )
    elif study.user_attrs.get("versions") != versions:
        # Its trials' numbers came from another engine or noise stream: continuing would mix them.
        there = study.user_attrs.get("versions") or "not recorded (an ftsmc before noise stream chacha8-bm52-v2)"
        raise ParameterError(
            f"{out} holds a study of this spec computed by another engine or noise stream ({there}; this ftsmc: "
            f"{versions}); its trials cannot be continued with these numbers. Give another --out, or delete "
            f"{out / 'study.db'} to start over.",
            parameter="out",
            value=str(out),
            allowed="a folder holding no study or this spec's, made by this engine and noise stream",
        )
    return study


def _versions() -> dict[str, str]:
    """What a study's numbers depend on besides its spec: the engine's and the noise stream's versions."""
    from ftsmc import _core

    return {"engine_version": str(_core.ENGINE_VERSION), "noise_stream": str(_core.NOISE_STREAM)}


def _values(spec: TuneSpec, r: dict[str, Any]) -> list[float]:
    vals = [r["objective"]["score"]]
    if spec.objective2:
        vals.append(r["objective2"]["score"])
    viol = [c.violation(e) for c, e in zip(spec.constraints, r["constraints"], strict=True)]
    if spec.objective2 is None and viol:
        # CMA-ES has no constraints: a violated candidate scores worse than any feasible one.
        worst = max(viol)
        if worst > 0:
            vals[0] = 1.0 + worst if spec.objective.maximise else 1e9 * (1.0 + worst)
    return vals


def _tell(study: Any, spec: TuneSpec, trial: Any, r: dict[str, Any]) -> None:
    """One user attribute (one write to the storage) holds everything the trial measured."""
    attrs: dict[str, Any] = {
        "share": r["objective"].get("share"),
        "stat": r["objective"].get("stat"),
        "violations": [c.violation(e) for c, e in zip(spec.constraints, r["constraints"], strict=True)],
        "failures": r["failures"],
        "median_u_total_variation": r["median_u_total_variation"],
        "median_u_l2": r["median_u_l2"],
    }
    if spec.objective2:
        attrs["share2"] = r["objective2"].get("share")
        attrs["stat2"] = r["objective2"].get("stat")
    trial.set_user_attr("result", attrs)
    if spec.objective2 and spec.constraints:
        for i, v in enumerate(attrs["violations"]):
            trial.set_constraint(f"constraint{i}", v)
    vals = _values(spec, r)
    study.tell(trial, vals if spec.objective2 else vals[0])


def run_study(
    spec: TuneSpec,
    out: Path,
    trials: int,
    threads: int | None,
    progress: bool | None,
    timing: Timing,
) -> Any:
    """Run the study in ``out/study.db`` until ``trials`` trials are complete; return them (``_trials_frame``). The
    storage is closed on return, on an error and on Ctrl-C."""
    with _open_study(spec, out) as study:
        _run_batches(study, spec, trials, threads, progress, timing)
        return _trials_frame(spec, study)


def _run_batches(
    study: Any,
    spec: TuneSpec,
    trials: int,
    threads: int | None,
    progress: bool | None,
    timing: Timing,
) -> None:
    """Ask, evaluate and tell in batches until ``trials`` trials are complete. Trials left RUNNING by a killed process
    (asked but not told) are evaluated first with their stored gains, so none is lost or asked twice."""
    import optuna

    dists = _distributions(spec)
    states = optuna.trial.TrialState

    def count_done() -> int:
        return len(study.get_trials(deepcopy=False, states=(states.COMPLETE,)))

    bar = None
    if progress or (progress is None and sys.stderr.isatty()):
        from tqdm.auto import tqdm

        bar = tqdm(total=trials, initial=min(count_done(), trials), unit="trial", dynamic_ncols=True)
    try:
        while True:
            t0 = time.perf_counter()  # the whole batch: ask, sweep, tell
            pending = [
                optuna.trial.Trial(study, t._trial_id)
                for t in study.get_trials(deepcopy=False, states=(states.RUNNING,))
            ]
            done = count_done()
            if not pending and done >= trials:
                timing.total += time.perf_counter() - t0
                break
            # A new batch, or one a kill or Ctrl-C left part-asked: (re)fill it to the batch size, so batches
            # fall on the same trial numbers as in an uninterrupted run.
            fill = min(spec.batch, trials - done) - len(pending)
            pending += [study.ask(dists) for _ in range(max(fill, 0))]
            for t in pending:  # a trial killed mid-ask may lack some gains: suggest them now (stored ones are kept)
                for g in spec.gains:
                    t.suggest_float(g.name, g.low, g.high, log=g.log)
            cands = {f"t{t.number}": spec.instance("", t.params)["set"] for t in pending}
            res = evaluate(spec, cands, spec.scenarios, spec.seed, threads, timing)
            for t in pending:
                _tell(study, spec, t, res[f"t{t.number}"])
            timing.total += time.perf_counter() - t0
            if bar is not None:
                bar.update(len(pending))
    finally:
        if bar is not None:
            bar.close()


# ---------------------------------------------------------------- certificate


def n_certificate(epsilon: float = 0.01, delta: float = 0.05) -> int:
    """Runs for a two-sided Hoeffding bound: N >= ln(2/δ) / (2ε²) (18,445 for ε = 0.01, δ = 0.05)."""
    return int(math.ceil(math.log(2 / delta) / (2 * epsilon**2)))


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper–Pearson) interval of scipy's ``binomtest(k, n).proportion_ci``."""
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=confidence, method="exact")
    return float(ci.low), float(ci.high)


@dataclass
class Certified:
    """One instance on fresh scenarios: k of n meeting the objective's threshold, and its interval."""

    label: str
    k: int | None
    n: int
    share: float | None
    low: float | None
    high: float | None
    stat: float | None
    median_tv: float
    median_l2: float
    failures: int

    def statement(self, confidence: float = 0.95) -> str:
        if self.low is None:
            return f"{self.label}: statistic {self.stat:.4g} on {self.n} fresh scenarios"
        return f"with {100 * confidence:.0f} % confidence, P(spec met) ≥ {self.low:.4f} ({self.k} of {self.n} runs)"


def certify(
    spec: TuneSpec,
    instances: Mapping[str, Mapping[str, Any]],
    n: int,
    seed: int,
    threads: int | None,
    extra_set: Mapping[str, Any] = (),
    timing: Timing | None = None,
) -> dict[str, Certified]:
    """Each instance (name -> set) on ``n`` scenarios drawn with ``seed``, all in one sweep."""
    res = evaluate(spec, instances, n, seed, threads, timing, extra_set)
    out = {}
    for name, r in res.items():
        ev = r["objective"]
        if "share" in ev:
            k = int(ev["k"])
            lo, hi = clopper_pearson(k, n, 1 - spec.delta)
            out[name] = Certified(
                name, k, n, k / n, lo, hi, None, r["median_u_total_variation"], r["median_u_l2"], r["failures"]
            )
        else:
            out[name] = Certified(
                name,
                None,
                n,
                None,
                None,
                None,
                ev["stat"],
                r["median_u_total_variation"],
                r["median_u_l2"],
                r["failures"],
            )
    return out


@dataclass
class Certificate:
    best: Certified
    start: Certified
    half_step: Certified
    sampled: Certified
    seed: int

    @property
    def moved(self) -> dict[str, bool]:
        """True where a check moves the share by more than the certificate's interval width."""
        if self.best.share is None:
            return {"h/2": False, "sampled": False}
        width = self.best.high - self.best.low  # type: ignore[operator]
        return {
            "h/2": abs(self.half_step.share - self.best.share) > width,  # type: ignore[operator]
            "sampled": abs(self.sampled.share - self.best.share) > width,  # type: ignore[operator]
        }


def full_certificate(
    spec: TuneSpec, best_set: Mapping[str, Any], n: int, threads: int | None, timing: Timing | None = None
) -> Certificate:
    vocab = {p["name"]: p for p in _core_parameters()}
    base_h = float(spec.uncertainty.get("set", {}).get("h", vocab["h"]["default"]))
    both = certify(spec, {"best": best_set, "start": _start_set(spec)}, n, spec.cert_seed, threads, timing=timing)
    half = certify(spec, {"best": best_set}, n, spec.cert_seed, threads, {"h": base_h / 2}, timing)["best"]
    sampled = certify(spec, {"best": best_set}, n, spec.cert_seed, threads, {"mode": "sampled"}, timing)["best"]
    return Certificate(both["best"], both["start"], half, sampled, spec.cert_seed)


# ---------------------------------------------------------------- result and outputs


@dataclass
class TuneResult:
    """What :func:`tune` found: ``.best`` (an instance ``{name, law, set}``), ``.trials``, ``.certificate``."""

    spec: TuneSpec
    best: dict[str, Any]
    trials: Any
    certificate: Certificate | None
    out: Path
    timing: Timing
    cert_seconds: float = 0.0

    def plot(self, path: str | os.PathLike[str] | None = None) -> Path:
        """The convergence plot (and, with two objectives, the Pareto front) as a PNG; returns its path."""
        return plot_convergence(self.spec, self.trials, Path(path) if path else self.out / "convergence.png")


def _trials_frame(spec: TuneSpec, study: Any) -> Any:
    import optuna
    import pandas as pd

    rows = []
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        row: dict[str, Any] = {"number": t.number}
        row.update({g.name: t.params[g.name] for g in spec.gains})
        vals = t.values
        row["value"] = vals[0]
        if spec.objective2:
            row["value2"] = vals[1]
        got = t.user_attrs.get("result", {})
        for key in ("share", "stat", "share2", "stat2", "failures", "median_u_total_variation", "median_u_l2"):
            if key in got:
                row[key] = got[key]
        for i, v in enumerate(got.get("violations", [])):
            row[f"constraint{i}"] = v
        rows.append(row)
    df = pd.DataFrame(rows)
    return df.sort_values("number").reset_index(drop=True) if len(df) else df


def _best_number(spec: TuneSpec, df: Any) -> int:
    """The best trial: among those meeting every constraint (all, if none does), the smallest value of the first
    objective (for a share: the largest plain share, then the tie-break); with two objectives it is on the front."""
    cols = [c for c in df.columns if str(c).startswith("constraint")]
    ok = (df[cols] <= 0).all(axis=1) if cols else None
    pool = df[ok] if ok is not None and ok.any() else df
    if spec.objective2 is not None:
        pool = pool.sort_values(["value", "value2"])
        return int(pool.iloc[0]["number"])
    return int(pool.loc[pool["value"].idxmin(), "number"])


def plot_convergence(spec: TuneSpec, df: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    obj = spec.objective
    if spec.objective2 is None:
        fig, ax = plt.subplots(figsize=(7, 4))
        if obj.maximise:
            y = 100 * df["share"].to_numpy(float)
            best = np.maximum.accumulate(y)
        else:
            y = df["stat"].to_numpy(float)
            best = np.minimum.accumulate(y)
        ax.plot(df["number"], y, ".", color="0.6", label="trial")
        ax.step(df["number"], best, where="post", color="C0", label="best so far")
        ax.set_xlabel("trial (number)")
        ax.set_ylabel(obj.label)
        ax.set_title(f"ftsmc tune: {spec.law}, {spec.scenarios} scenarios per trial")
        ax.legend()
    else:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        o2 = spec.objective2

        def col(m: Measure, key: str, val: str) -> np.ndarray:
            return 100 * df[key].to_numpy(float) if m.maximise else df[val].to_numpy(float)

        x, y = col(obj, "share", "stat"), col(o2, "share2", "stat2")
        ax.plot(x, y, ".", color="0.6", label="trial")
        sx = np.where(obj.maximise, -x, x)
        sy = np.where(o2.maximise, -y, y)
        front = [i for i in range(len(x)) if not np.any((sx <= sx[i]) & (sy <= sy[i]) & ((sx < sx[i]) | (sy < sy[i])))]
        order = sorted(front, key=lambda i: x[i])
        ax.plot(x[order], y[order], "o-", color="C3", label="Pareto front")
        ax.set_xlabel(obj.label)
        ax.set_ylabel(o2.label)
        ax.set_title(f"ftsmc tune: {spec.law}, Pareto front")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_best_toml(best: Mapping[str, Any], path: Path) -> None:
    lines = [
        "# The tuned instance: usable as is, e.g. controllers = [best] in a sweep, or",
        "# ftsmc.simulate(run, best['law'], **best['set'])",
        f'name = "{best["name"]}"',
        f'law = "{best["law"]}"',
        "",
        "[set]",
    ]
    for k, v in best["set"].items():
        lines.append(f"{k} = {json.dumps(v)}")
    path.write_text("\n".join(lines) + "\n")


def read_best_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    with open(path, "rb") as fh:
        return dict(tomllib.load(fh))


def _unit(metric: str) -> str:
    return str(_metrics()[metric]["unit"])


def _fmt_cert(c: Certified) -> str:
    if c.share is None:
        return f"{c.stat:.4g}"
    return f"{100 * c.share:.2f} % ({c.k} of {c.n}) [{100 * c.low:.2f}, {100 * c.high:.2f}] %"  # type: ignore[operator]


def write_report(res: TuneResult, command: str | None) -> Path:
    spec, cert = res.spec, res.certificate
    t = res.timing
    lines = [
        f"# ftsmc tune: {spec.law}",
        "",
        f"Made by: `{command}`" if command else "Made by `ftsmc.tune`.",
        "",
        "## Spec",
        "",
        "```json",
        json.dumps(spec.spec, indent=2, sort_keys=True, default=str),
        "```",
        "",
        "## Budget",
        "",
        f"{len(res.trials)} trials × {spec.scenarios} scenarios (batches of {spec.batch}, seed {spec.seed}); "
        f"optimiser: {'NSGA-II' if spec.objective2 else 'CMA-ES'} (Optuna).",
        f"Time: {t.total:.1f} s in the study, of which the engine {t.engine:.1f} s and the optimiser and Python "
        f"{t.overhead:.1f} s ({100 * t.overhead / max(t.total, 1e-9):.1f} %).",
        "",
        "## Winner",
        "",
        "| gain | tuned | bounds | scale |",
        "|---|---|---|---|",
    ]
    for g in spec.gains:
        lines.append(
            f"| {g.name} | {res.best['set'][g.name]:.6g} | [{g.low:g}, {g.high:g}] | {'log' if g.log else 'linear'} |"
        )
    if cert is not None:
        lines += [
            "",
            f"## Certificate ({cert.best.n} fresh scenarios, seed {cert.seed}; {res.cert_seconds:.1f} s with the checks)",
            "",
            f"Objective: {spec.objective.label}. Clopper–Pearson intervals (scipy `binomtest(...).proportion_ci`, exact).",
            "",
            f"| gains | share / statistic [interval] | median TV(u) ({_unit('u_total_variation')}) | "
            f"median ∫u² ({_unit('u_l2')}) | failed runs |",
            "|---|---|---|---|---|",
            f"| tuned | {_fmt_cert(cert.best)} | {cert.best.median_tv:.4g} | {cert.best.median_l2:.4g} | {cert.best.failures} |",
            f"| starting | {_fmt_cert(cert.start)} | {cert.start.median_tv:.4g} | {cert.start.median_l2:.4g} | {cert.start.failures} |",
            "",
            f"Tuned: {cert.best.statement(1 - spec.delta)}.",
            f"Starting: {cert.start.statement(1 - spec.delta)}.",
            "",
            "## Numerical checks of the winner (same fresh scenarios)",
            "",
            "| check | share / statistic [interval] | moved by more than the interval's width? |",
            "|---|---|---|",
        ]
        moved = cert.moved
        for label, c in (("h/2", cert.half_step), ("sampled mode", cert.sampled)):
            key = "h/2" if label == "h/2" else "sampled"
            flag = (
                '<span style="color:red">**yes: the tuned share depends on the numerics**</span>'
                if moved[key]
                else "no"
            )
            lines.append(f"| {label} | {_fmt_cert(c)} | {flag} |")
    lines += ["", "![convergence](convergence.png)", ""]
    if spec.objective2:
        lines += ["Two objectives: the plot is the Pareto front; `trials.parquet` holds every trial.", ""]
    path = res.out / "report.md"
    path.write_text("\n".join(lines))
    return path


def tune(
    spec: Any,
    *,
    out: str | os.PathLike[str],
    trials: int | None = None,
    threads: int | None = None,
    progress: bool | None = None,
    certify_n: int | None = None,
    command: str | None = None,
) -> TuneResult:
    """Tune the gains of a tuning spec (module docstring; README "Tuning") and certify the winner.

    Parameters
    ----------
    spec : dict, TuneSpec or path to a .toml tuning spec
    out : folder
        Created if missing; holds ``study.db`` (resumable: the same call continues a killed or
        interrupted study; another spec is refused), ``best.toml``, ``trials.parquet``,
        ``convergence.png`` and ``report.md``.
    trials : int, optional
        Overrides ``budget.trials`` (a study may be continued with more).
    threads : int, optional
        Engine threads (default every core); results do not depend on it.
    certify_n : int, optional
        Fresh scenarios for the certificate (default ⌈ln(2/δ)/(2ε²)⌉; 0 skips it).

    Returns
    -------
    TuneResult
        ``.best`` ({name, law, set}), ``.trials`` (DataFrame), ``.certificate``, ``.plot()``.
    """
    spec = as_spec(spec)
    n_trials = spec.trials if trials is None else _count("trials", trials)
    outp = Path(os.path.expanduser(os.fspath(out)))
    outp.mkdir(parents=True, exist_ok=True)
    timing = Timing()
    df = run_study(spec, outp, n_trials, threads, progress, timing)
    df.to_parquet(outp / "trials.parquet", index=False)
    num = _best_number(spec, df)
    row = df.loc[df["number"] == num].iloc[0]
    best = spec.instance(f"{spec.name}_tuned", {g.name: float(row[g.name]) for g in spec.gains})
    # The law's readings and model set for the whole study (uncertainty.set: accel, m_hat, ...) are
    # part of the tuned law: best.toml carries them, so ftsmc.Controller(best.toml) is that law.
    reads = set(_core.controller_parameters(spec.law))
    for name, value in spec.uncertainty.get("set", {}).items():
        if name in reads:
            best["set"].setdefault(name, value)
    write_best_toml(best, outp / "best.toml")
    n = n_certificate(spec.epsilon, spec.delta) if certify_n is None else int(certify_n)
    t0 = time.perf_counter()
    cert = full_certificate(spec, best["set"], n, threads) if n > 0 else None
    res = TuneResult(spec, best, df, cert, outp, timing, cert_seconds=time.perf_counter() - t0)
    res.plot()
    write_report(res, command)
    return res


# ---------------------------------------------------------------- the reproduction's section


def _tuned_examples() -> Path:
    """``examples/tune`` of the repository: in the working directory (``ftsmc reproduce`` run from
    the repository root, as the README says, with an installed package), else beside the source
    tree of an editable install."""
    here = Path.cwd() / "examples" / "tune"
    return here if here.is_dir() else Path(__file__).resolve().parents[2] / "examples" / "tune"


def claims_section(root: str | os.PathLike[str] | None = None, n: int = 2000, threads: int | None = None) -> list[str]:
    """Markdown lines of "Can the paper's claims hold?": per law, the share meeting the spec with default and with tuned
    gains (each with its Clopper–Pearson interval) on ``n`` fresh scenarios, and the medians of TV(u) and ∫u², read from
    the committed ``examples/tune/<law>/best.toml`` and certified now."""
    base = Path(root) if root is not None else _tuned_examples()
    lines = ["## Can the paper's claims hold?", ""]
    rows = claims_rows(base, n, threads)
    if not rows:
        return [*lines, f"No tuned results found in `{base}` (run the commands in examples/tune/README.md).", ""]
    spec0 = rows[0]["spec"]
    lines += [
        f"Each law's gains were tuned by `ftsmc tune` (`examples/tune/`: {spec0.objective.label} on "
        f"{spec0.uncertainty.get('run')} with uncertain mass, friction and disturbance; the same budget for every law).",
        f"Here each is certified on {n} fresh scenarios (seed {spec0.cert_seed}); intervals are Clopper–Pearson 95 %.",
        "",
        f"| law | default share [95 % CI] | tuned share [95 % CI] | tuned median TV(u) ({_unit('u_total_variation')}) | "
        f"tuned median ∫u² ({_unit('u_l2')}) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        d, t = r["default"], r["tuned"]
        lines.append(
            f"| {r['law']} | {_pct(d)} | {_pct(t)} | {t.median_tv:.4g} (default {d.median_tv:.4g}) | "
            f"{t.median_l2:.4g} (default {d.median_l2:.4g}) |"
        )
    by = {r["law"]: r["tuned"] for r in rows}
    lines.append("")
    if "ftsmc" in by and "pid" in by:
        f, p = by["ftsmc"], by["pid"]
        if f.low > p.high:  # type: ignore[operator]
            verdict = "**yes**: a tuned FTSMC beats a tuned PID (the intervals do not overlap)."
        elif p.low > f.high:  # type: ignore[operator]
            verdict = "**no**: a tuned PID beats a tuned FTSMC (the intervals do not overlap)."
        else:
            verdict = "**not shown**: the intervals of tuned FTSMC and tuned PID overlap."
        lines.append(f"Does a tuned FTSMC beat a tuned PID on this spec? {verdict}")
        lines.append(
            "The verdict holds for this spec and this budget (the same for every law), at the run's step and mode. "
            "Each winner's checks at h/2 and in sampled mode are in `examples/tune/<law>/report.md`; a share that "
            "moves there by more than its interval is flagged in red."
        )
    lines.append("")
    return lines


def _pct(c: Certified) -> str:
    return f"{100 * c.share:.1f} % [{100 * c.low:.1f}, {100 * c.high:.1f}]"  # type: ignore[operator]


def claims_rows(base: Path, n: int, threads: int | None) -> list[dict[str, Any]]:
    rows = []
    for law in ("ftsmc", "pid", "smc", "ntsmc", "sta"):
        spec_path, best_path = base / f"{law}.toml", base / law / "best.toml"
        if not spec_path.exists() or not best_path.exists():
            continue
        spec = TuneSpec.from_toml(spec_path)
        best = read_best_toml(best_path)
        c = certify(spec, {"tuned": best["set"], "default": _start_set(spec)}, n, spec.cert_seed, threads)
        rows.append({"law": law, "spec": spec, "tuned": c["tuned"], "default": c["default"]})
    return rows


__all__ = [
    "Certificate",
    "Certified",
    "Measure",
    "TuneResult",
    "TuneSpec",
    "claims_section",
    "clopper_pearson",
    "n_certificate",
    "tune",
]
