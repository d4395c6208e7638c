"""Parameter sweeps: many closed-loop runs over parameter axes, in parallel,
reproducible per run, optionally out of core (Parquet) or on a Dask cluster.

A spec has the same structure as a TOML sweep file (see the README, "Sweeps")::

    {"run": "noisy_mass", "controllers": ["ftsmc", "pid"], "seeds": 1,
     "samples": 1000, "seed": 42, "set": {"t_end": 40.0},
     "axes": [{"name": "m_c", "lhs": [0.6, 1.2]},
              {"name": "mu_s", "values": [0.1, 0.24, 0.4]}]}
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ftsmc import _core
from ftsmc._errors import parameter_error, unreadable_file, wrong_type
from ftsmc._limits import SWEEP_BYTES_PER_ROW, refuse_if_too_big
from ftsmc.rows import column_names, columns, concat, to_arrow
from ftsmc.simulation import SimulationResult, simulate_keyed
from ftsmc.store import Key, Store, check_path, read

if TYPE_CHECKING:  # pragma: no cover
    import pandas

#: Wall time one chunk of runs aims at: Ctrl-C is honoured between chunks.
CHUNK_SECONDS = 0.25
#: Most runs in one local chunk: keeps a chunk's arrays near glibc's mmap threshold, so
#: resident memory stays flat over 10^7-run sweeps instead of creeping with heap fragmentation.
MAX_CHUNK_RUNS = 16_384


@dataclass(frozen=True)
class SweepSpec:
    """A sweep specification: the dict of a TOML sweep file, checked by the engine on construction.

    ``spec`` is the dict given; for :meth:`from_toml`, the file's spec in canonical form
    (every default filled in). The engine is built once, on construction.
    """

    spec: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.engine  # noqa: B018 - validate now, with the engine's errors

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """Read a TOML sweep file (errors give the file's line and column)."""
        if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
            raise wrong_type("spec", path, "the path of a .toml file")
        where = os.path.expanduser(os.fspath(path))
        try:
            with open(where, "rb") as fh:
                data = fh.read()
        except IsADirectoryError:
            raise unreadable_file("spec", path, "it is a directory, not a TOML file") from None
        except FileNotFoundError:
            raise unreadable_file("spec", path, "no such file") from None
        except OSError as exc:
            raise unreadable_file("spec", path, exc.strerror or str(exc)) from None
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise unreadable_file(
                "spec", path, f"not UTF-8 text (byte {exc.start} is {data[exc.start]:#04x})"
            ) from None
        engine = _core.SweepEngine.from_toml(text)
        return cls(json.loads(engine.canonical_json))

    @functools.cached_property
    def engine(self) -> Any:
        """The Rust engine for this spec (built once)."""
        try:
            text = json.dumps(dict(self.spec), allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise parameter_error(
                "spec", type(self.spec).__name__, f"a dict of numbers, strings and lists ({exc})"
            ) from None
        return _core.SweepEngine.from_json(text)

    def to_json(self) -> str:
        """The spec in canonical JSON: every default filled in, numbers normalised (what identifies a sweep on resume)."""
        return str(self.engine.canonical_json)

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


def _ranges(start: int, end: int, size: int) -> Iterator[tuple[int, int]]:
    for a in range(start, end, size):
        yield a, min(a + size, end)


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
    overwrite: bool = False,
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
        them in memory; an interrupted sweep resumes from its finished chunks,
        kept in ``<out>.parts/`` (README "Sweeps"; :mod:`ftsmc.store`). ``~`` is
        expanded; its folder must exist. If ``out`` already is this sweep's
        finished file (same canonical spec and engine), it is returned as is.
    client : dask.distributed.Client, optional
        Run the chunks as tasks on this cluster; rows are identical to a local run.
    output : {"pandas", "arrow", "numpy"}
        The result's form when ``out`` is not given: a DataFrame, a
        ``pyarrow.Table`` or a dict of numpy arrays.
    progress : bool, optional
        Show a tqdm bar (default: for sweeps of 20,000 runs or more).
    resume : bool, default True
        With ``out``, continue an interrupted sweep of the same spec from its
        finished chunks. ``False`` computes this spec's chunks again (it never
        discards another spec's: that takes ``overwrite``).
    overwrite : bool, default False
        With ``out``, allow replacing a file at ``out`` that is not this
        sweep's finished result (another spec's, a CSV, ...), and discarding
        another spec's unfinished chunks in ``<out>.parts/``. The old file is
        replaced only once the new one is complete. A directory, a symbolic
        link, or a ``.parts`` folder ftsmc did not write is refused even so.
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
        the Parquet file's path (``~`` expanded).

    Raises
    ------
    ParameterError
        For a bad spec or argument, naming the field; with ``out``, before any
        work, for a path that cannot be written or holds what is not this
        sweep's (another spec's file or chunks, a folder ftsmc did not make,
        another sweep writing it now): the message says what is there and how
        to proceed.
    OSError
        When writing fails (a full disk, ...): the message names the file,
        keeps the finished chunks and says to rerun the same command.
    KeyboardInterrupt
        On Ctrl-C, within about a chunk's time (a quarter of a second); with
        ``out``, the finished chunks are kept for ``resume``. Later Ctrl-Cs are
        ignored until the sweep has returned, so none cuts its cleanup short.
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
    for name, flag in (("resume", resume), ("overwrite", overwrite)):
        if not isinstance(flag, bool):
            raise wrong_type(name, flag, "True or False")
    n_runs = int(engine.n_runs)
    path = check_path(out) if out is not None else None
    if path is None:
        refuse_if_too_big(
            "out",
            None,
            n_runs * SWEEP_BYTES_PER_ROW[output],
            f"keeping {n_runs:,} rows in memory as {output}",
            "give out='results.parquet' to write them as they finish",
        )
    names = column_names(engine)
    with _CtrlC() as ctrl_c:
        store = None
        try:
            if path is not None:
                key = Key.current(spec.to_json(), n_runs)
                store = Store.open(path, key, resume=resume, overwrite=overwrite, critical=ctrl_c.held)
                if store is None:
                    return path  # already this sweep's finished file
            return _run(
                spec, engine, n_threads, store, path, client, output, progress, chunk_size, max_seconds, names, ctrl_c
            )
        finally:
            if store is not None:
                with ctrl_c.held():
                    store.close()


class _CtrlC:
    """Ctrl-C (SIGINT) held back while a sweep's main thread is in a critical section.

    Python raises KeyboardInterrupt between any two bytecodes, so a Ctrl-C inside
    ``queue.Queue.put`` can leave the queue's lock held, and the sweep and its part writer
    then wait for each other forever; a second Ctrl-C inside the cleanup of the first can
    skip the part writer's close. (Measured on double Ctrl-Cs in a sweep's first 0.2 s: 1
    hang in 60 with a close that caught KeyboardInterrupt itself, 0 in 180 with this guard.)

    So inside :meth:`held` a Ctrl-C is only noted, and the handler installed before the
    sweep runs as the section ends; elsewhere, as in the engine's compute, it acts at once.
    Once it has acted, the sweep is cleaning up: every later Ctrl-C is dropped, as the
    KeyboardInterrupt is already on its way. Signals reach only the main thread, and a
    handler that is not a Python callable (ignored, or the default action) raises nothing:
    there this does nothing.
    """

    def __init__(self) -> None:
        self._depth = 0
        self._pending: tuple[int, Any] | None = None
        self._previous: Any = None
        self._acted = False

    def __enter__(self) -> _CtrlC:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            previous = signal.getsignal(signal.SIGINT)
            if callable(previous):
                self._previous = previous
                signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._previous is not None:
            import signal

            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum: int, frame: Any) -> None:
        if self._acted:
            return
        if self._depth:
            self._pending = (signum, frame)
        else:
            try:
                self._previous(signum, frame)
            except BaseException:
                self._acted = True  # a handler that only takes note (raises nothing) runs each time
                raise

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """A critical section: a Ctrl-C inside it takes effect as it ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if self._depth == 0 and self._pending is not None:
                pending, self._pending = self._pending, None
                self._handle(*pending)


class _PartWriter:
    """Writes a store's parts on one thread of its own while the engine computes the next chunk.

    At most one chunk waits for it, so memory stays at about three chunks. The engine
    releases the GIL while it computes, so a part is written while the next chunk computes
    instead of between chunks. Parts are still written one by one, in the order handed over.
    """

    def __init__(self, store: Store) -> None:
        import queue
        import threading

        self._store = store
        self._queue: queue.Queue[tuple[int, int, dict[str, Any]] | None] = queue.Queue(maxsize=1)
        self._error: BaseException | None = None
        # Waited on instead of Thread.join: on Python <= 3.12 a join cut short by an exception
        # marks a thread that is still running as stopped (CPython's bpo-45274 handler releases
        # the lock the running thread holds), so join() would return while a part is written.
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="ftsmc-part-writer")
        self._thread.start()

    def _loop(self) -> None:
        try:
            while (item := self._queue.get()) is not None:
                if self._error is None:
                    try:
                        self._store.write(item[0], item[1], to_arrow(item[2]))
                    except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
                        self._error = exc
        finally:
            self._done.set()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def put(self, start: int, end: int, cols: dict[str, Any]) -> None:
        """Hand over runs ``start .. end``; raises the error of a part written before, if any."""
        self._raise()
        self._queue.put((start, end, cols))

    def close(self, raise_error: bool = True) -> None:
        """Wait until every chunk handed over is written; then raise the first error (``raise_error``).

        The caller holds Ctrl-C back around this (:meth:`_CtrlC.held`): a Ctrl-C must not cut the wait
        short (at most two parts are left to write), as the store must not be closed, nor its lock
        released, while a part is being written.
        """
        self._queue.put(None)
        self._done.wait()
        if raise_error:
            self._raise()


def _run(
    spec: SweepSpec,
    engine: Any,
    n_threads: int,
    store: Store | None,
    path: Path | None,
    client: Any,
    output: str,
    progress: bool | None,
    chunk_size: int | None,
    max_seconds: float | None,
    names: list[str],
    ctrl_c: _CtrlC,
) -> Any:
    n_runs = int(engine.n_runs)
    started_at = time.perf_counter()
    done_runs = 0
    todo = store.missing() if store is not None else [(0, n_runs)]
    bar = _progress(sum(b - a for a, b in todo), progress)
    chunks: list[dict[str, Any]] = []
    writer: _PartWriter | None = None

    def finish(a: int, b: int, cols: dict[str, Any]) -> bool:
        """Keep a finished chunk; False when max_seconds says to stop."""
        nonlocal done_runs
        with ctrl_c.held():  # the hand-over's and the bar's locks
            if writer is not None:
                writer.put(a, b, cols)
            else:
                chunks.append(cols)
            done_runs += b - a
            if bar is not None:
                bar.update(b - a)
        return max_seconds is None or time.perf_counter() - started_at < max_seconds

    def compute(todo: list[tuple[int, int]]) -> bool:
        """Run the ranges ``todo``; False when max_seconds stopped it."""
        if client is not None:
            from ftsmc.distributed import run_on_cluster

            size = chunk_size or max(1, min(100_000, n_runs // max(1, 8 * len(client.nthreads() or [1]))))
            for a, b, cols in run_on_cluster(
                client, spec.to_json(), [r for span in todo for r in _ranges(*span, size)]
            ):
                if not finish(a, b, cols):
                    return False
            return True
        size = chunk_size or 4 * n_threads
        for span_start, span_end in todo:
            a = span_start
            while a < span_end:
                b = min(a + size, span_end)
                started = time.perf_counter()
                cols = columns(engine, engine.run_range(a, b, n_threads))
                going = finish(a, b, cols)
                if chunk_size is None:  # aim each chunk at CHUNK_SECONDS
                    took = max(time.perf_counter() - started, 1e-6)
                    size = int(min(max(size * CHUNK_SECONDS / took, n_threads), 2 * size, MAX_CHUNK_RUNS))
                a = b
                if not going:
                    return False
        return True

    def compute_and_write(todo: list[tuple[int, int]]) -> bool:
        """:func:`compute`, then wait for the part writer; it finishes the chunks handed over even on error."""
        nonlocal writer
        writer = None
        try:
            if store is not None:
                with ctrl_c.held():  # a writer started is a writer closed
                    writer = _PartWriter(store)
            complete = compute(todo)
        except BaseException:
            if writer is not None:
                with ctrl_c.held():
                    writer.close(raise_error=False)
            raise
        if writer is not None:
            with ctrl_c.held():
                writer.close()
        return complete

    try:
        if store is not None:
            store.merge_as_written(names)
        complete = compute_and_write(todo)
        # A part found damaged by the merge is dropped and its runs computed again.
        while complete and store is not None and not store.merge(names, critical=ctrl_c.held):
            complete = compute_and_write(store.missing())
    finally:
        if bar is not None:
            with ctrl_c.held():
                bar.close()
    if not complete:
        import warnings

        left = sum(b - a for a, b in store.missing()) if store is not None else n_runs - done_runs
        where = (
            f"; the finished chunks are kept: run the same sweep with out={str(path)!r} again to resume"
            if store is not None
            else f" (rows 0..{done_runs} returned)"
        )
        warnings.warn(
            f"sweep stopped after max_seconds = {max_seconds:g} s: {n_runs - left} of {n_runs} runs done{where}",
            RuntimeWarning,
            stacklevel=3,
        )
        if store is not None:
            return None
    if store is not None:
        return path
    cols = concat(chunks, names)
    if output == "numpy":
        return cols
    table = to_arrow(cols)
    return table if output == "arrow" else table.to_pandas()


def read_sweep(out: str | os.PathLike[str], *, unfinished: bool = False) -> pandas.DataFrame:
    """The rows a sweep wrote to ``out``, finished or not.

    A finished sweep is the Parquet file ``out`` (any Parquet file is read). An
    interrupted one (Ctrl-C, ``max_seconds``, a killed process) has its
    finished chunks in ``<out>.parts/``: each is checked against its checksum
    and read in run order, with a ``RuntimeWarning`` saying how many rows are
    there and how many are missing; a damaged chunk is named in a warning and
    left out. The same ``sweep(spec, out=out)`` resumes it.

    When a finished file and another sweep's unfinished chunks are both there
    (a sweep run with ``overwrite=True`` and interrupted), the finished file is
    returned with a ``RuntimeWarning`` naming both specs; ``unfinished=True``
    reads the chunks instead. ``out`` may be a symbolic link (it is followed
    for reading; :func:`sweep` refuses to write through one).

    Raises
    ------
    ParameterError
        Naming ``out``: nothing is there, a directory, a file that is not
        Parquet, or a ``.parts`` folder ftsmc did not write.
    """
    if not isinstance(unfinished, bool):
        raise wrong_type("unfinished", unfinished, "True or False")
    return read(out, unfinished=unfinished)


def rerun(spec: Any, index: int) -> SimulationResult:
    """Recompute run ``index`` of a sweep alone, with its full trajectory.

    Its metrics are bit-identical to the sweep's row ``index``.

    Raises
    ------
    WrongTypeError
        ``index`` is not an integer (a bool is not one).
    OutOfRangeError
        ``index`` is negative or not below the sweep's ``n_runs``.
    """
    spec = _as_spec(spec)
    engine = spec.engine
    n = int(engine.n_runs)
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise wrong_type("index", index, f"an integer 0 <= index < {n}")
    if not 0 <= int(index) < n:
        raise parameter_error("index", int(index), f"0 <= index < {n} (the sweep's n_runs)")
    params, controller, noise_key = engine.config(int(index))
    return simulate_keyed(engine.run, controller, dict(params), int(engine.seed), None, int(noise_key))
