"""Parameter sweeps: many closed-loop runs over parameter axes, in parallel,
reproducible per run, optionally out of core (Parquet) or on a Dask cluster.

A spec has the same structure as a TOML sweep file (see the README, "Sweeps")::

    {"run": "noisy_mass", "controllers": ["ftsmc", "pid"], "seeds": 1,
     "samples": 1000, "seed": 42, "set": {"t_end": 40.0},
     "axes": [{"name": "m_c", "lhs": [0.6, 1.2]},
              {"name": "mu_s", "values": [0.1, 0.24, 0.4]}]}
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping

import numpy as np

from ftsmc import _core
from ftsmc._errors import parameter_error
from ftsmc._limits import SWEEP_BYTES_PER_ROW, refuse_if_too_big
from ftsmc.simulation import SimulationResult, _simulate, metric_names

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    import pyarrow

STATUS_NAMES = ("completed", "diverged", "invalid")
#: Wall time one chunk of runs aims at: Ctrl-C is honoured between chunks.
CHUNK_SECONDS = 0.25
#: Most runs in one local chunk: keeps a chunk's arrays near glibc's mmap threshold, so
#: resident memory stays flat over 10^7-run sweeps instead of creeping with heap fragmentation.
MAX_CHUNK_RUNS = 16_384
#: Rows per row group of the merged Parquet file (memory while merging is bounded by it).
MERGE_ROW_GROUP = 65_536


@dataclass(frozen=True)
class SweepSpec:
    """A sweep specification: the dict of a TOML sweep file, checked by the engine on construction."""

    spec: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.engine  # noqa: B018 - validate now, with the engine's errors

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> "SweepSpec":
        """Read a TOML sweep file."""
        import tomllib

        try:
            with open(path, "rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise parameter_error("toml", str(path), f"a valid TOML file ({exc})") from None
        return cls(data)

    @property
    def engine(self) -> Any:
        """The Rust engine for this spec."""
        try:
            text = json.dumps(dict(self.spec), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise parameter_error("spec", type(self.spec).__name__, f"a dict of numbers, strings and lists ({exc})") from None
        return _core.SweepEngine.from_json(text)

    def to_json(self) -> str:
        """The spec as canonical JSON (what identifies a sweep on resume)."""
        return json.dumps(dict(self.spec), sort_keys=True, allow_nan=False)

    @property
    def n_runs(self) -> int:
        """Number of runs: points × seeds × controllers."""
        return int(self.engine.n_runs)


def _as_spec(spec: Any) -> SweepSpec:
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, Mapping):
        return SweepSpec(spec)
    if isinstance(spec, (str, os.PathLike)) and str(spec).endswith(".toml"):
        return SweepSpec.from_toml(spec)
    raise parameter_error("spec", type(spec).__name__, "a dict, a SweepSpec or the path of a .toml file")


def _threads(threads: Any) -> int:
    if threads is None:
        return os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or not 1 <= threads <= 1024:
        raise parameter_error("threads", threads, "an integer from 1 to 1024")
    return int(threads)


def _columns(engine: Any, raw: dict) -> dict[str, Any]:
    """The engine's columns for one chunk, with codes turned into names."""
    n = raw["rows"]
    cols: dict[str, Any] = {"index": raw["index"], "point": raw["point"], "noise_seed": raw["noise_seed"]}
    cols["controller"] = np.asarray(engine.controllers, dtype=object)[raw["controller"]] if n else np.array([], dtype=object)
    for name, options in zip(engine.axis_names, engine.axis_options):
        cols[name] = np.asarray(options, dtype=object)[raw[name]] if options is not None else raw[name]
    cols["status"] = np.asarray(STATUS_NAMES, dtype=object)[raw["status"]] if n else np.array([], dtype=object)
    cols["t_diverged"] = raw["t_diverged"]
    cols["step_ratio"] = raw["step_ratio"]
    cols.update(raw["metrics"])
    message = np.full(n, "", dtype=object)
    for k, text in raw["messages"].items():
        message[k] = text
    cols["message"] = message
    return cols


def _to_arrow(cols: dict[str, Any]) -> "pyarrow.Table":
    import pyarrow as pa

    arrays = {}
    for name, values in cols.items():
        if values.dtype == object:
            arrays[name] = pa.array(values.tolist(), type=pa.string())
        else:
            arrays[name] = pa.array(values)
    return pa.table(arrays)


def _concat(chunks: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    return {name: np.concatenate([c[name] for c in chunks]) if chunks else np.array([]) for name in names}


def _ranges(start: int, end: int, size: int) -> Iterator[tuple[int, int]]:
    for a in range(start, end, size):
        yield a, min(a + size, end)


def _parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


class _Parts:
    """Out-of-core output: one Parquet file per finished chunk in ``<out>.parts/``, merged at the end.

    A chunk's file is written under a hidden temporary name and renamed when
    complete, so however the sweep dies (Ctrl-C, SIGKILL, power kept) the
    folder holds only whole chunks, one row group each: it reads back as a
    Parquet dataset (:func:`read_sweep`, ``pandas.read_parquet``) and
    ``resume`` skips them. The merged file is written under a temporary name
    too and renamed over ``out`` before the folder is removed.
    """

    def __init__(self, out: Path, spec: SweepSpec, resume: bool) -> None:
        self.out = out
        self.dir = _parts_dir(out)
        key = self.dir / "_spec.json"
        if self.dir.exists():
            if not resume:
                shutil.rmtree(self.dir)
            elif key.exists() and key.read_text() != spec.to_json():
                raise parameter_error("out", str(out), f"a path whose unfinished sweep in {self.dir} has the same spec (or resume=False)")
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / ".spec.json.tmp"
        tmp.write_text(spec.to_json())
        os.replace(tmp, key)

    def done(self) -> list[tuple[int, int]]:
        spans = []
        for p in self.dir.glob("part-*.parquet"):
            a, b = p.stem.split("-")[1:3]
            spans.append((int(a), int(b)))
        return sorted(spans)

    def write(self, a: int, b: int, table: "pyarrow.Table") -> None:
        import pyarrow.parquet as pq

        final = self.dir / f"part-{a:013d}-{b:013d}.parquet"
        tmp = self.dir / f".{final.name}.tmp"  # hidden: dataset readers skip it
        pq.write_table(table, tmp)
        os.replace(tmp, final)

    def merge(self, row_group: int = MERGE_ROW_GROUP) -> None:
        """Stream the parts, in run order, into the Parquet file in row groups of about ``row_group`` rows."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = sorted(self.dir.glob("part-*.parquet"))
        tmp = self.out.with_name(self.out.name + ".tmp")
        writer = None
        pending: list[Any] = []
        rows = 0

        def flush() -> None:
            nonlocal writer, pending, rows
            if not pending:
                return
            table = pa.concat_tables(pending)
            if writer is None:
                writer = pq.ParquetWriter(tmp, table.schema)
            writer.write_table(table, row_group_size=max(rows, 1))
            pending, rows = [], 0

        try:
            for p in parts:
                table = pq.read_table(p)
                pending.append(table)
                rows += table.num_rows
                if rows >= row_group:
                    flush()
            flush()
        finally:
            if writer is not None:
                writer.close()
        os.replace(tmp, self.out)
        shutil.rmtree(self.dir)


def _missing(done: list[tuple[int, int]], n_runs: int) -> list[tuple[int, int]]:
    gaps, pos = [], 0
    for a, b in done:
        if a > pos:
            gaps.append((pos, a))
        pos = max(pos, b)
    if pos < n_runs:
        gaps.append((pos, n_runs))
    return gaps


def _progress(total: int, enabled: bool | None) -> Any:
    if enabled is False or (enabled is None and total < 20_000):
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="run", smoothing=0.1, dynamic_ncols=True)


def sweep(
    spec: Any,
    *,
    threads: int | None = None,
    out: str | os.PathLike[str] | None = None,
    client: Any = None,
    output: str = "pandas",
    progress: bool | None = None,
    resume: bool = True,
    chunk_size: int | None = None,
    max_seconds: float | None = None,
) -> Any:
    """Run every run of a sweep and return one row per run.

    Parameters
    ----------
    spec : dict, SweepSpec or path to a .toml file
        The sweep (module docstring; README "Sweeps").
    threads : int, optional
        Worker threads (default: every core). Results do not depend on it.
    out : path, optional
        Write the rows to this Parquet file as chunks finish instead of keeping
        them in memory; an interrupted sweep resumes from its finished chunks.
    client : dask.distributed.Client, optional
        Run the chunks as tasks on this cluster; rows are identical to a local run.
    output : {"pandas", "arrow", "numpy"}
        The result's form when ``out`` is not given: a DataFrame, a
        ``pyarrow.Table`` or a dict of numpy arrays.
    progress : bool, optional
        Show a tqdm bar (default: for sweeps of 20,000 runs or more).
    resume : bool, default True
        With ``out``, continue an interrupted sweep of the same spec.
    chunk_size : int, optional
        Runs per chunk (default: sized to about a quarter of a second each).
    max_seconds : float, optional
        Stop cleanly after the first chunk that ends past this wall time. A
        ``RuntimeWarning`` says how many runs were done; in memory the rows
        done so far are returned (runs ``0 .. n``), and with ``out`` the
        finished chunks are kept for ``resume`` and None is returned.

    Returns
    -------
    DataFrame, pyarrow.Table, dict of ndarray, or Path
        The rows in run order: ``index, point, noise_seed, controller``, the
        axes' values, ``status, t_diverged``, ``step_ratio`` (h times the
        largest rate the FTSMC's gains imply; above 2.5 the explicit RK3 is
        unstable; NaN for the PID), every metric, ``message``. With ``out``,
        the Parquet file's path.

    Raises
    ------
    ParameterError
        For a bad spec or argument, naming the field.
    KeyboardInterrupt
        On Ctrl-C, within about a chunk's time (a quarter of a second); with
        ``out``, the finished chunks are kept for ``resume``.
    """
    spec = _as_spec(spec)
    engine = spec.engine
    n_threads = _threads(threads)
    if not isinstance(output, str) or output not in ("pandas", "arrow", "numpy"):
        raise parameter_error("output", output, "one of pandas, arrow, numpy")
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1):
        raise parameter_error("chunk_size", chunk_size, "an integer >= 1")
    if max_seconds is not None and (
        isinstance(max_seconds, bool) or not isinstance(max_seconds, (int, float)) or not 0 < max_seconds < float("inf")
    ):
        raise parameter_error("max_seconds", max_seconds, "a finite number of seconds > 0")
    n_runs = int(engine.n_runs)
    if out is None:
        refuse_if_too_big(
            "out",
            None,
            n_runs * SWEEP_BYTES_PER_ROW[output],
            f"keeping {n_runs:,} rows in memory as {output}",
            "give out='results.parquet' to write them as they finish",
        )
    started_at = time.perf_counter()
    done_runs = 0
    names = ["index", "point", "noise_seed", "controller", *engine.axis_names, "status", "t_diverged", "step_ratio", *metric_names(), "message"]
    parts = _Parts(Path(out), spec, resume) if out is not None else None
    todo = _missing(parts.done(), n_runs) if parts else [(0, n_runs)]
    bar = _progress(sum(b - a for a, b in todo), progress)
    chunks: list[dict[str, Any]] = []

    def finish(a: int, b: int, cols: dict[str, Any]) -> bool:
        """Keep a finished chunk; False when max_seconds says to stop."""
        nonlocal done_runs
        if parts is not None:
            parts.write(a, b, _to_arrow(cols))
        else:
            chunks.append(cols)
        done_runs += b - a
        if bar is not None:
            bar.update(b - a)
        return max_seconds is None or time.perf_counter() - started_at < max_seconds

    try:
        if client is not None:
            from ftsmc.distributed import run_on_cluster

            size = chunk_size or max(1, min(100_000, n_runs // max(1, 8 * len(client.nthreads() or [1]))))
            for a, b, cols in run_on_cluster(client, spec.to_json(), [r for span in todo for r in _ranges(*span, size)]):
                if not finish(a, b, cols):
                    break
        else:
            size = chunk_size or 4 * n_threads
            going = True
            for span_start, span_end in todo:
                a = span_start
                while going and a < span_end:
                    b = min(a + size, span_end)
                    started = time.perf_counter()
                    cols = _columns(engine, engine.run_range(a, b, n_threads))
                    going = finish(a, b, cols)
                    if chunk_size is None:  # aim each chunk at CHUNK_SECONDS
                        took = max(time.perf_counter() - started, 1e-6)
                        size = int(min(max(size * CHUNK_SECONDS / took, n_threads), 2 * size, MAX_CHUNK_RUNS))
                    a = b
    finally:
        if bar is not None:
            bar.close()
    remaining = sum(b - a for a, b in todo) - done_runs
    if remaining > 0:
        import warnings

        where = f"; run again with the same spec and out={str(out)!r} to resume" if parts is not None else f" (rows 0..{done_runs} returned)"
        warnings.warn(
            f"sweep stopped after max_seconds = {max_seconds:g} s: {n_runs - remaining} of {n_runs} runs done{where}",
            RuntimeWarning,
            stacklevel=2,
        )
        if parts is not None:
            return None
    if parts is not None:
        parts.merge()
        return Path(out)  # type: ignore[arg-type]
    cols = _concat(chunks, names)
    if output == "numpy":
        return cols
    table = _to_arrow(cols)
    return table if output == "arrow" else table.to_pandas()


def read_sweep(out: str | os.PathLike[str]) -> "pandas.DataFrame":
    """The rows a sweep wrote to ``out``, finished or not.

    A finished sweep is the Parquet file ``out``. An interrupted one (Ctrl-C,
    ``max_seconds``, a killed process) has its finished chunks in
    ``<out>.parts/``: they are read in run order, with a ``RuntimeWarning``
    saying how many rows are there; the same ``sweep(spec, out=out)`` resumes it.
    """
    import pandas as pd

    path = Path(out)
    if path.is_file():
        return pd.read_parquet(path)
    parts = sorted(_parts_dir(path).glob("part-*.parquet"))
    if not parts:
        raise parameter_error("out", str(out), f"a sweep's Parquet file, or the folder {_parts_dir(path).name} of an unfinished one")
    import warnings

    frame = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    warnings.warn(f"{out}: an unfinished sweep, {len(frame)} rows in {len(parts)} finished chunks", RuntimeWarning, stacklevel=2)
    return frame


def rerun(spec: Any, index: int) -> SimulationResult:
    """Recompute run ``index`` of a sweep alone, with its full trajectory.

    Its metrics are bit-identical to the sweep's row ``index``.
    """
    spec = _as_spec(spec)
    engine = spec.engine
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise parameter_error("index", index, f"an integer 0 <= index < {engine.n_runs}")
    params, controller, noise_key = engine.config(int(index))
    return _simulate(engine.run, controller, dict(params), int(engine.seed), None, int(noise_key))


