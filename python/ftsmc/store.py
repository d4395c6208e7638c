"""A sweep's output as a small store that never loses, mixes or hides data.

A sweep with ``out="r.parquet"`` writes its finished chunks into the folder
``r.parquet.parts/`` and, once every run is there, merges them into
``r.parquet``. The rules (README, "Sweeps"):

**The manifest.** ``r.parquet.parts/_ftsmc_manifest.json`` (format
``ftsmc-sweep-parts``, version 1) holds the sweep's key: its canonical spec
(``SweepEngine.canonical_json``: defaults filled in, numbers normalised, so a
dict and its TOML give the same text), ``ENGINE_VERSION``, ``NOISE_STREAM``
and ``n_runs``; and for each finished part its file name, run range, row count,
byte size and SHA-256. It is rewritten atomically (temporary file, fsync,
rename, fsync of the folder) after each part. ftsmc reads and deletes only the
files its manifest lists, and its own temporary files, recognised by name
(``*.ftsmc-tmp`` with a random 16-hex token). A ``.parts`` folder without a
valid manifest is refused, never adopted and never deleted. Files the user put
inside a folder ftsmc made are never read nor deleted.

**One writer.** A writer holds ``fcntl.flock`` on ``_ftsmc.lock`` in the folder
for the whole sweep, and writes its PID, host and start time in it. A second
writer refuses at once and names them. The kernel drops the lock when its
holder dies, so a stale lock (a killed sweep) is simply taken over.

**The merge** proves before it writes: the parts cover runs ``0 .. n_runs``
exactly once, each with its row count, size, checksum and run indices. It writes
``.r.parquet.<token>.ftsmc-tmp`` beside ``out`` (the name is recorded in the
manifest first, so a killed merge's file is removed by the next run), fsyncs
it and renames it over ``out``. The file's schema metadata (key
``ftsmc.sweep``) records the key, so a finished file is recognised.
A fresh sweep writes that temporary file as it goes (:meth:`Store.merge_as_written`):
each part, once listed, is appended to it too, so at the end only the last row
group is left to write and no part is read back. A resume, or parts that do not
come in order, take the merge above, which reads and checks every part.

**Never replace what is not ours.** An existing ``out`` that is not the
finished result of this key (another spec's or engine's file, a CSV, any
other file) is refused unless ``overwrite=True``; it is replaced only when the
new file is complete. A directory, a symbolic link or a special file at
``out`` is always refused: ftsmc does not write through symbolic links (give the
link's target itself).

**Damage** (a part whose size, checksum, rows or indices are wrong, or that is
missing) is named in a ``RuntimeWarning``; :func:`read` leaves it out and says
how many rows are missing; a writer deletes it (it is listed, so it is ours) and
recomputes its runs.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import re
import secrets
import socket
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ftsmc._errors import ParameterError, wrong_type

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    import pyarrow

FORMAT = "ftsmc-sweep-parts"
VERSION = 1
MANIFEST = "_ftsmc_manifest.json"
LOCK = "_ftsmc.lock"
#: Schema-metadata key of a finished sweep file (the key as JSON).
META_KEY = b"ftsmc.sweep"
#: Schema-metadata key of each compared controller's law and full gain set (JSON list).
CONTROLLERS_KEY = b"ftsmc.controllers"
#: Schema-metadata key of a part (the digest of its sweep's key).
PART_KEY = b"ftsmc.part"
TMP_SUFFIX = ".ftsmc-tmp"
#: Rows per row group of the merged Parquet file (memory while merging is bounded by it).
MERGE_ROW_GROUP = 65_536

_TOKEN = r"[0-9a-f]{16}"
_PART_RE = re.compile(rf"part-(\d{{13}})-(\d{{13}})\.({_TOKEN})\.parquet")
_PART_TMP_RE = re.compile(rf"\.part-\d{{13}}-\d{{13}}\.{_TOKEN}\.parquet{re.escape(TMP_SUFFIX)}")
_MANIFEST_TMP_RE = re.compile(rf"\.{re.escape(MANIFEST)}\.{_TOKEN}{re.escape(TMP_SUFFIX)}")
_DISK_FULL = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}


def _token() -> str:
    return secrets.token_hex(8)


def controllers_metadata(canonical_json: str) -> list[dict[str, Any]]:
    """Each controller a sweep compares: its name, law, overrides and full gain set (the law's
    gains after the base configuration and the overrides; ``"axis"`` for a gain an axis varies)."""
    from ftsmc import _core

    engine = _core.SweepEngine.from_json(canonical_json)
    gains = {law["name"]: law["gains"] for law in _core.laws()}
    out = []
    for c, (name, law, own) in enumerate(engine.instances()):
        params = engine.config(c)[0]  # run c is controller c at the first point
        full = {g: ("axis" if g in engine.axis_names else params[g]) for g in gains[law]}
        out.append({"name": name, "law": law, "set": dict(own), "gains": full})
    return out


def _short(spec: str, limit: int = 300) -> str:
    return spec if len(spec) <= limit else spec[: limit - 3] + "..."


def _refuse(name: str, path: object, found: str, advice: str) -> ParameterError:
    return ParameterError(
        f"parameter `{name}` = {str(path)!r}: {found}; {advice}", parameter=name, value=str(path), allowed=advice
    )


@dataclass(frozen=True)
class Key:
    """What identifies a sweep's rows: its canonical spec, the engine and noise-stream versions, n_runs."""

    spec: str
    engine_version: str
    noise_stream: str
    n_runs: int

    @classmethod
    def current(cls, canonical_json: str, n_runs: int) -> Key:
        """The key of a sweep run by this ftsmc."""
        from ftsmc import _core

        return cls(canonical_json, str(_core.ENGINE_VERSION), str(_core.NOISE_STREAM), int(n_runs))

    def to_dict(self) -> dict[str, Any]:
        return {
            "spec": self.spec,
            "engine_version": self.engine_version,
            "noise_stream": self.noise_stream,
            "n_runs": self.n_runs,
        }

    @classmethod
    def from_dict(cls, d: Any) -> Key:
        if not isinstance(d, dict):
            raise ValueError("not a JSON object")
        spec, ev, ns, n = d.get("spec"), d.get("engine_version"), d.get("noise_stream"), d.get("n_runs")
        if not (isinstance(spec, str) and isinstance(ev, str) and isinstance(ns, str)):
            raise ValueError("spec, engine_version and noise_stream must be strings")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError("n_runs must be an integer >= 1")
        return cls(spec, ev, ns, n)

    def digest(self) -> str:
        """SHA-256 of the key: recorded in each part's schema metadata, so a part is never read for another key."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()

    def describe(self) -> str:
        return f"spec {_short(self.spec)} (engine {self.engine_version}, noise {self.noise_stream}, {self.n_runs} runs)"

    def difference(self, other: Key) -> str:
        """How ``other`` (this ftsmc's sweep) differs from this recorded key, in words."""
        if self.spec != other.spec:
            return f"another spec: {_short(self.spec)}"
        return f"this spec computed by engine {self.engine_version} / noise {self.noise_stream}, not {other.engine_version} / {other.noise_stream}"


# ---------------------------------------------------------------------------------------------
# Paths


def parts_dir(out: Path) -> Path:
    """The folder of a sweep's finished chunks: ``<out>.parts``."""
    return out.with_name(out.name + ".parts")


def check_path(out: Any, name: str = "out") -> Path:
    """``out`` as a Path, ``~`` expanded; degenerate names (``""``, ``"."``, ``".."``, ``"/"``, ``"x/"``) refused."""
    if isinstance(out, bytes) or not isinstance(out, (str, os.PathLike)):
        raise wrong_type(name, out, "a path (str or os.PathLike) of a Parquet file, e.g. 'results.parquet'")
    text = os.fspath(out)
    if not isinstance(text, str):
        raise wrong_type(name, out, "a path given as text, not bytes")
    if "\0" in text:
        raise _refuse(
            name, text, "a path with a NUL character", "give the path of a Parquet file, e.g. 'results.parquet'"
        )
    expanded = os.path.expanduser(text)
    if expanded.startswith("~"):
        raise _refuse(
            name, text, f"cannot expand {text.split('/')[0]!r} (no such user or no HOME)", "give the path without ~"
        )
    base = os.path.basename(expanded)
    if base in ("", ".", ".."):
        raise _refuse(
            name,
            text,
            "not the name of a file (a folder, '', '.', '..' or '/')",
            "give the path of a file, e.g. 'results.parquet'",
        )
    return Path(expanded)


def check_writable(out: Path, name: str = "out") -> None:
    """Before any work: the parent folder exists; ``out`` is not a directory, link or special file."""
    parent = out.parent
    if not parent.is_dir():
        found = (
            f"its folder {str(parent)!r} does not exist" if not parent.exists() else f"{str(parent)!r} is not a folder"
        )
        raise _refuse(name, out, found, "create the folder first, or give a path in an existing folder")
    if out.is_symlink():
        target = os.readlink(out)
        raise _refuse(
            name,
            out,
            f"a symbolic link (to {target!r}); ftsmc does not write through links",
            f"give the target's path ({target!r}) itself, or remove the link",
        )
    if out.is_dir():
        raise _refuse(name, out, "a directory", f"give the path of a file, e.g. {str(out / 'results.parquet')!r}")
    if out.exists() and not out.is_file():
        raise _refuse(name, out, "not a regular file (a FIFO, socket or device)", "give the path of a regular file")
    parts = parts_dir(out)
    if parts.is_symlink() or (parts.exists() and not parts.is_dir()):
        raise _refuse(
            name,
            out,
            f"{str(parts)!r} is not a folder ftsmc wrote (a link or a file)",
            "move it away, or give another out=",
        )


# ---------------------------------------------------------------------------------------------
# Low-level file operations


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_new(path: Path, data: bytes) -> None:
    """Create ``path`` (it must not exist), write ``data``, fsync."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    finally:
        os.close(fd)


def _unlink(path: Path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def io_error(exc: OSError, path: Path, parts: Path | None, doing: str) -> OSError:
    """An OSError that names the path and says what to do."""
    kept = f"the finished chunks are kept in {str(parts)!r}" if parts is not None else "nothing was written"
    reason = exc.strerror or str(exc)
    if exc.errno in _DISK_FULL:
        text = f"disk full while {doing} {str(path)!r} ({reason}); {kept}; free space and rerun the same command"
    else:
        text = f"cannot finish {doing} {str(path)!r} ({reason}); {kept}; fix the cause and rerun the same command"
    return OSError(exc.errno, text)


# ---------------------------------------------------------------------------------------------
# The manifest


@dataclass
class Part:
    """One finished chunk: runs ``start .. end`` in ``file``."""

    file: str
    start: int
    end: int
    rows: int
    size: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "start": self.start,
            "end": self.end,
            "rows": self.rows,
            "size": self.size,
            "sha256": self.sha256,
        }

    @classmethod
    def from_dict(cls, d: Any) -> Part:
        if not isinstance(d, dict):
            raise ValueError("a part is not a JSON object")
        m = _PART_RE.fullmatch(str(d.get("file")))
        ints = [d.get(k) for k in ("start", "end", "rows", "size")]
        if m is None or any(isinstance(v, bool) or not isinstance(v, int) for v in ints):
            raise ValueError(f"malformed part entry {d!r}")
        part = cls(d["file"], d["start"], d["end"], d["rows"], d["size"], str(d.get("sha256")))
        if (int(m.group(1)), int(m.group(2))) != (part.start, part.end) or not re.fullmatch(
            "[0-9a-f]{64}", part.sha256
        ):
            raise ValueError(f"malformed part entry {d!r}")
        return part


@dataclass
class Manifest:
    key: Key
    parts: list[Part] = field(default_factory=list)
    merge_tmp: str | None = None

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": FORMAT,
                "version": VERSION,
                **self.key.to_dict(),
                "parts": [p.to_dict() for p in sorted(self.parts, key=lambda p: p.start)],
                "merge_tmp": self.merge_tmp,
            },
            indent=1,
        )

    @classmethod
    def parse(cls, text: str) -> Manifest:
        d = json.loads(text)
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"not an ftsmc manifest (format is not {FORMAT!r})")
        if d.get("version") != VERSION:
            raise ValueError(f"manifest version {d.get('version')!r}, this ftsmc reads version {VERSION}")
        parts = d.get("parts")
        if not isinstance(parts, list):
            raise ValueError("parts is not a list")
        merge_tmp = d.get("merge_tmp")
        if merge_tmp is not None and not (
            isinstance(merge_tmp, str) and merge_tmp.endswith(TMP_SUFFIX) and "/" not in merge_tmp
        ):
            raise ValueError("malformed merge_tmp")
        key = Key.from_dict(d)
        listed = sorted((Part.from_dict(p) for p in parts), key=lambda p: p.start)
        pos = 0
        for p in listed:
            if p.start < pos or not p.start < p.end <= key.n_runs:
                raise ValueError(f"part {p.file} overlaps another or lies outside runs 0..{key.n_runs}")
            pos = p.end
        return cls(key, listed, merge_tmp)

    def runs_done(self) -> int:
        return sum(p.end - p.start for p in self.parts)


class NotOurs(Exception):
    """A ``.parts`` folder without a valid manifest."""


def load_manifest(parts: Path) -> Manifest:
    """The manifest of ``parts``, or NotOurs saying why there is none that is valid."""
    path = parts / MANIFEST
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise NotOurs("it has no manifest " + MANIFEST) from None
    except IsADirectoryError:
        raise NotOurs(f"its {MANIFEST} is a directory") from None
    except OSError as exc:
        raise NotOurs(f"its manifest cannot be read ({exc.strerror or exc})") from None
    try:
        return Manifest.parse(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise NotOurs(f"its manifest is not valid ({exc})") from None


def save_manifest(parts: Path, manifest: Manifest) -> None:
    """Replace the manifest atomically: temporary file, fsync, rename, fsync of the folder."""
    tmp = parts / f".{MANIFEST}.{_token()}{TMP_SUFFIX}"
    try:
        _write_new(tmp, manifest.to_json().encode())
        os.replace(tmp, parts / MANIFEST)
    except BaseException:
        _unlink(tmp)
        raise
    _fsync_dir(parts)


def _foreign_folder(name: str, out: Path, parts: Path, why: str) -> ParameterError:
    return _refuse(
        name,
        out,
        f"the folder {str(parts)!r} exists but ftsmc did not make it ({why}); ftsmc neither adopts nor deletes it",
        "move or rename it yourself, or give another out=",
    )


# ---------------------------------------------------------------------------------------------
# Finished files


def describe_file(path: Path) -> tuple[Key | None, int | None, str]:
    """(key, rows, what it is in words) of the file at ``path``; key None when it is not a finished sweep file."""
    import pyarrow.parquet as pq

    try:
        meta = pq.ParquetFile(path).metadata
    except Exception:  # noqa: BLE001 - any failure to read a footer means "not Parquet"
        return None, None, "a file that is not a sweep file (not Parquet)"
    rows = int(meta.num_rows)
    raw = (meta.metadata or {}).get(META_KEY)
    if raw is None:
        return None, rows, f"a Parquet file of {rows} rows that no ftsmc sweep wrote"
    try:
        key = Key.from_dict(json.loads(raw.decode("utf-8")))
    except (UnicodeDecodeError, ValueError):
        return None, rows, f"a Parquet file of {rows} rows with damaged ftsmc metadata"
    if rows != key.n_runs:
        return None, rows, f"a damaged sweep file: {rows} rows where its spec has {key.n_runs}"
    return key, rows, f"the finished sweep of {key.describe()}"


# ---------------------------------------------------------------------------------------------
# Reading and checking parts


def _hash(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_part(parts: Path, part: Part, key: Key, columns: list[str] | None = None) -> tuple[pyarrow.Table | None, str]:
    """The part's table, or (None, what is wrong with it)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        data = (parts / part.file).read_bytes()
    except FileNotFoundError:
        return None, "the file is missing"
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    if len(data) != part.size:
        return None, f"{len(data)} bytes where {part.size} were written (truncated or changed)"
    if _hash(data) != part.sha256:
        return None, "its checksum does not match (the file was changed or damaged)"
    try:
        table = pq.read_table(pa.BufferReader(data))
    except Exception as exc:  # noqa: BLE001 - a Parquet file that fails to parse is damage
        return None, f"not readable Parquet ({exc})"
    if (table.schema.metadata or {}).get(PART_KEY) != key.digest().encode():
        return None, "it was written for another sweep (its key is not the manifest's)"
    if table.num_rows != part.rows or part.rows != part.end - part.start:
        return None, f"{table.num_rows} rows where runs {part.start}..{part.end} need {part.end - part.start}"
    if columns is not None and table.column_names != columns:
        return None, "its columns are not this sweep's"
    if "index" not in table.column_names or not np.array_equal(
        table.column("index").to_numpy(), np.arange(part.start, part.end, dtype=np.uint64)
    ):
        return None, f"its run indices are not {part.start}..{part.end}"
    return table, ""


def _damage_warning(out: Path, part: Part, why: str, then: str) -> None:
    warnings.warn(
        f"{out}: damaged chunk {part.file} (runs {part.start}..{part.end}): {why}; {then}", RuntimeWarning, stacklevel=4
    )


def _gaps(spans: list[tuple[int, int]], n_runs: int) -> list[tuple[int, int]]:
    gaps, pos = [], 0
    for a, b in sorted(spans):
        if a > pos:
            gaps.append((pos, a))
        pos = max(pos, b)
    if pos < n_runs:
        gaps.append((pos, n_runs))
    return gaps


def _ranges_text(gaps: list[tuple[int, int]], limit: int = 5) -> str:
    text = ", ".join(f"{a}..{b}" for a, b in gaps[:limit])
    return text + (f" and {len(gaps) - limit} more" if len(gaps) > limit else "")


# ---------------------------------------------------------------------------------------------
# The lock


def _holder(path: Path) -> str:
    try:
        d = json.loads(path.read_text())
        return f"process {d['pid']} on {d['host']}, started {d['started']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "a process that has not yet written its PID"


def _take_lock(parts: Path, out: Path, name: str) -> int | None:
    """flock ``parts/_ftsmc.lock``; the fd, or None if the lock file vanished (the folder was finished meanwhile)."""
    path = parts / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise _refuse(
            name,
            out,
            f"another sweep is writing it now ({_holder(path)}); two writers would mix their rows",
            "wait for it to finish or stop it, or give another out=",
        ) from None
    try:
        same = os.fstat(fd).st_ino == os.stat(path).st_ino
    except FileNotFoundError:
        same = False
    if not same:  # the holder finished and removed the folder between our open and flock
        os.close(fd)
        return None
    _write_holder(fd)
    return fd


def _write_holder(fd: int) -> None:
    info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%d %H:%M:%S %z")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(info).encode(), 0)


def _ours(name: str) -> bool:
    """A name only ftsmc gives a file in a ``.parts`` folder."""
    return name in (LOCK, MANIFEST) or any(r.fullmatch(name) for r in (_PART_RE, _PART_TMP_RE, _MANIFEST_TMP_RE))


def _remove_dead_creations(out: Path) -> None:
    """Folders ``.<out>.parts.<token>.ftsmc-tmp`` a killed writer was creating or removing (its lock is free): removed."""
    pattern = re.compile(rf"\.{re.escape(out.name)}\.parts\.{_TOKEN}{re.escape(TMP_SUFFIX)}")
    try:
        entries = list(os.scandir(out.parent))
    except OSError:
        return
    for entry in entries:
        if not pattern.fullmatch(entry.name) or not entry.is_dir(follow_symlinks=False):
            continue
        folder = Path(entry.path)
        names = set(os.listdir(folder))
        if not all(_ours(n) for n in names):
            continue  # something else inside: not only ours, leave it
        try:
            fd = os.open(folder / LOCK, os.O_RDWR)
        except FileNotFoundError:
            fd = None
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue  # a live writer is creating it
        try:
            for n in names:
                _unlink(folder / n)
            os.rmdir(folder)
        except OSError:
            pass
        finally:
            if fd is not None:
                os.close(fd)


# ---------------------------------------------------------------------------------------------
# The writer


class Store:
    """A sweep's output while one writer (this process) holds it: use :meth:`open`."""

    def __init__(self, out: Path, key: Key, fd: int, manifest: Manifest, overwrite: bool, name: str) -> None:
        self.out = out
        self.parts = parts_dir(out)
        self.key = key
        self._fd: int | None = fd
        self.manifest = manifest
        self.overwrite = overwrite
        self.name = name
        self._ahead: _MergedFile | None = None

    # -- opening ------------------------------------------------------------------------------

    @classmethod
    def open(
        cls,
        out: Path,
        key: Key,
        *,
        resume: bool = True,
        overwrite: bool = False,
        name: str = "out",
        critical: Callable[[], AbstractContextManager[object]] = nullcontext,
    ) -> Store | None:
        """Take ``out`` for writing the sweep ``key``: None when ``out`` already is its finished result.

        Refuses (ParameterError naming ``name``) what is not ours; cleans our own leftovers;
        checks every listed part, warning of and dropping damaged ones. The folder's creation
        and the lock's taking run inside ``critical()`` (the sweep holds Ctrl-C back there, so
        no lock is left held by an fd nobody owns); the checks of the parts do not.
        """
        check_writable(out, name)
        parts = parts_dir(out)
        _remove_dead_creations(out)
        for _attempt in range(20):
            if cls._finished(out, key, overwrite, name):
                cls._tidy(out, key, name)
                return None
            if not parts.exists():
                with critical():
                    store = cls._create(out, key, overwrite, name)
                if store is not None:
                    return store
                continue  # someone else created it meanwhile: look again
            try:
                load_manifest(parts)
            except NotOurs as why:
                raise _foreign_folder(name, out, parts, str(why)) from None
            store = None
            try:
                with critical():  # a Ctrl-C held here acts at its end, inside this try
                    fd = _take_lock(parts, out, name)
                    if fd is None:
                        continue
                    try:
                        manifest = load_manifest(parts)  # again, now that it cannot change under us
                    except BaseException as why:
                        os.close(fd)
                        if isinstance(why, NotOurs):
                            raise _foreign_folder(name, out, parts, str(why)) from None
                        raise
                    store = cls(out, key, fd, manifest, overwrite, name)
                if cls._finished(out, key, overwrite, name):  # finished by a writer that has just left
                    if manifest.key == key:
                        store._remove_folder()
                    store.close()
                    return None
                store._adopt(resume)
            except BaseException:
                if store is not None:
                    store.close()
                raise
            return store
        raise _refuse(
            name, out, "its folder keeps changing under this sweep", "make sure only one program writes it, and rerun"
        )

    @classmethod
    def _tidy(cls, out: Path, key: Key, name: str) -> None:
        """``out`` is finished: remove a folder of this key left by a merge killed before its cleanup.

        Another sweep's unfinished folder is kept, but its dead writer's temporary files go (its
        merge file written ahead can be as big as the parts): its resume would remove them too.
        """
        parts = parts_dir(out)
        try:
            manifest = load_manifest(parts)
        except NotOurs:
            return  # no folder, or not ours: leave it
        try:
            fd = _take_lock(parts, out, name)
        except ParameterError:
            return  # a writer is in it now
        if fd is None:
            return
        try:
            manifest = load_manifest(parts)  # again, now that it cannot change under us
        except NotOurs:
            os.close(fd)
            return
        store = cls(out, manifest.key, fd, manifest, False, name)
        try:
            if manifest.key == key:
                store._remove_folder()
            else:
                store._clean_leftovers()
        finally:
            store.close()

    @staticmethod
    def _finished(out: Path, key: Key, overwrite: bool, name: str) -> bool:
        """True when ``out`` is this key's finished file; refuses any other file unless ``overwrite``."""
        if not out.exists():
            return False
        found_key, _rows, what = describe_file(out)
        if found_key == key:
            return True
        if overwrite:
            return False
        parts = parts_dir(out)
        kept = ""
        try:
            m = load_manifest(parts)
            if m.key == key and m.parts:
                kept = f"; the {m.runs_done()} finished runs of this sweep in {str(parts)!r} are kept"
        except NotOurs:
            pass
        raise _refuse(
            name,
            out,
            f"it holds {what}, not the finished result of this sweep{kept}",
            "give another out=, or pass overwrite=True (CLI --overwrite) to replace it once this sweep has finished",
        )

    @classmethod
    def _create(cls, out: Path, key: Key, overwrite: bool, name: str) -> Store | None:
        """Make ``<out>.parts`` with its lock held and its manifest written, all at once (a rename)."""
        _remove_dead_creations(out)
        tmp = out.with_name(f".{out.name}.parts.{_token()}{TMP_SUFFIX}")
        parts = parts_dir(out)
        try:
            os.mkdir(tmp)
        except OSError as exc:
            raise io_error(exc, tmp, None, "creating the folder") from None
        fd = None
        try:
            fd = os.open(tmp / LOCK, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            _write_holder(fd)
            manifest = Manifest(key)
            save_manifest(tmp, manifest)
            if parts.exists():
                raise FileExistsError(errno.EEXIST, "exists")
            os.rename(tmp, parts)
        except BaseException as exc:
            for n in os.listdir(tmp):
                _unlink(tmp / n)
            os.rmdir(tmp)
            if fd is not None:
                os.close(fd)
            if isinstance(exc, OSError) and exc.errno in (errno.EEXIST, errno.ENOTEMPTY):
                return None
            if isinstance(exc, OSError):
                raise io_error(exc, parts, None, "creating the folder") from None
            raise
        try:
            _fsync_dir(out.parent)
        except BaseException as exc:
            os.close(fd)  # the folder stays: empty, valid, and taken over by the next run
            if isinstance(exc, OSError):
                raise io_error(exc, parts, None, "creating the folder") from None
            raise
        return cls(out, key, fd, manifest, overwrite, name)

    def _adopt(self, resume: bool) -> None:
        """Under the lock: a manifest of another key, or ``resume=False``; our leftovers; damaged parts."""
        m = self.manifest
        if m.key != self.key:
            if not self.overwrite:
                raise _refuse(
                    self.name,
                    self.out,
                    f"{str(self.parts)!r} holds an unfinished sweep of {m.key.difference(self.key)}, "
                    f"{m.runs_done()} of {m.key.n_runs} runs done (its spec is in {str(self.parts / MANIFEST)!r})",
                    "finish it with its own spec and version, or give another out=; overwrite=True (CLI --overwrite) "
                    "discards its finished runs",
                )
            self._discard_parts()
        elif not resume:
            self._discard_parts()
        self._clean_leftovers()
        damaged = []
        for part in list(self.manifest.parts):
            _table, why = read_part(self.parts, part, self.key)
            if why:
                damaged.append((part, why))
        if damaged:
            for part, why in damaged:
                _damage_warning(self.out, part, why, "it is removed and its runs are computed again")
            self._drop([p for p, _ in damaged])

    def _discard_parts(self) -> None:
        """A new, empty manifest of this key. The old merge file goes first: only the old
        manifest names it, so a kill after the new one is saved would leave it behind for good.
        Unlisted parts left by such a kill are found by their names (:meth:`_clean_leftovers`)."""
        old = self.manifest
        if old.merge_tmp:
            _unlink(self.out.parent / old.merge_tmp)
        self.manifest = Manifest(self.key)
        self._save()
        for part in old.parts:
            _unlink(self.parts / part.file)

    def _clean_leftovers(self) -> None:
        """Remove our temporary files (by name) and unlisted parts (by name): never anything else."""
        m = self.manifest
        self._forget_merge_file()
        listed = {p.file for p in m.parts}
        for n in os.listdir(self.parts):
            if (
                _PART_TMP_RE.fullmatch(n)
                or _MANIFEST_TMP_RE.fullmatch(n)
                or (_PART_RE.fullmatch(n) and n not in listed)
            ):
                _unlink(self.parts / n)

    def _drop(self, parts: list[Part]) -> None:
        names = {p.file for p in parts}
        self.manifest.parts = [p for p in self.manifest.parts if p.file not in names]
        self._save()
        for n in names:
            _unlink(self.parts / n)

    def _save(self) -> None:
        try:
            save_manifest(self.parts, self.manifest)
        except OSError as exc:
            raise io_error(exc, self.parts / MANIFEST, self.parts, "writing") from None

    # -- writing ------------------------------------------------------------------------------

    def missing(self) -> list[tuple[int, int]]:
        """The run ranges no listed part holds."""
        return _gaps([(p.start, p.end) for p in self.manifest.parts], self.key.n_runs)

    def write(self, start: int, end: int, table: pyarrow.Table) -> None:
        """Keep runs ``start .. end``: the part file (temporary name, fsync, rename), then the manifest."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        sink = pa.BufferOutputStream()
        pq.write_table(
            table.replace_schema_metadata({PART_KEY: self.key.digest().encode()}), sink, **_encoding(table.schema)
        )
        data = sink.getvalue().to_pybytes()
        final = f"part-{start:013d}-{end:013d}.{_token()}.parquet"
        tmp = self.parts / f".{final}{TMP_SUFFIX}"  # hidden: dataset readers skip it
        try:
            try:
                _write_new(tmp, data)
                os.replace(tmp, self.parts / final)
            except BaseException:
                _unlink(tmp)
                raise
        except OSError as exc:
            raise io_error(exc, tmp, self.parts, "writing") from None
        self.manifest.parts.append(Part(final, start, end, table.num_rows, len(data), _hash(data)))
        self._save()
        if self._ahead is not None:
            self._append_ahead(start, end, table)

    def _metadata(self) -> dict[bytes, bytes]:
        """The finished file's schema metadata: the key and the compared controllers."""
        return {
            META_KEY: json.dumps({"format": "ftsmc-sweep", "version": VERSION, **self.key.to_dict()}).encode(),
            CONTROLLERS_KEY: json.dumps(controllers_metadata(self.key.spec)).encode(),
        }

    def _open_merged_file(self, columns: list[str], row_group: int) -> _MergedFile:
        """Record a new temporary name for ``out`` in the manifest, then create that file (exclusively)."""
        tmp_name = f".{self.out.name}.{_token()}{TMP_SUFFIX}"
        tmp = self.out.parent / tmp_name
        self.manifest.merge_tmp = tmp_name
        self._save()
        try:
            fh = os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644), "wb")
        except OSError as exc:
            raise io_error(exc, tmp, self.parts, "writing") from None
        try:
            return _MergedFile(tmp, fh, columns, row_group, self._metadata())
        except BaseException:  # a Ctrl-C: the file itself goes when the store closes (by its name)
            fh.close()
            raise

    @contextmanager
    def _writing(self, merged: _MergedFile, cleanup: Callable[[], None]) -> Iterator[None]:
        """On any error: ``cleanup()`` (which removes ``merged``'s file), then an OSError names that file."""
        try:
            yield
        except BaseException as exc:
            cleanup()
            if isinstance(exc, OSError) and not isinstance(exc, ParameterError):
                raise io_error(exc, merged.tmp, self.parts, "writing") from None
            raise

    def merge_as_written(self, columns: list[str], row_group: int = MERGE_ROW_GROUP) -> bool:
        """Write ``out``'s temporary file while the parts are written, when none is listed yet.

        Each part :meth:`write` lists is appended to it as well while the parts come in run order,
        in row groups of at least ``row_group`` rows, as :meth:`merge` would write them; the first
        part out of order ends this, and :meth:`merge` then reads the parts. The file's name is
        in the manifest before it exists, so a killed sweep's file is removed by the next run.
        False (nothing started) when parts are already listed: a resume merges them.
        """
        if self.manifest.parts or self._ahead is not None:
            return False
        self._ahead = self._open_merged_file(columns, row_group)
        return True

    def _append_ahead(self, start: int, end: int, table: pyarrow.Table) -> None:
        ahead = self._ahead
        assert ahead is not None
        with self._writing(ahead, self._abandon_ahead):
            if not ahead.append(start, end, table):
                self._abandon_ahead()

    def _abandon_ahead(self) -> None:
        """Stop writing ahead: close and delete its file, and take its name off the manifest."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None:
            ahead.discard()
        self._forget_merge_file()

    def _forget_merge_file(self) -> None:
        """Delete the temporary ``out`` the manifest names, if any, and take its name off.

        The name is recorded before the file is made, so this finds it whatever was cut short.
        """
        if self.manifest.merge_tmp:
            _unlink(self.out.parent / self.manifest.merge_tmp)
            self.manifest.merge_tmp = None
            self._save()

    def merge(
        self,
        columns: list[str],
        row_group: int = MERGE_ROW_GROUP,
        critical: Callable[[], AbstractContextManager[object]] = nullcontext,
    ) -> bool:
        """Prove and merge the parts into ``out``; False (and the damaged parts dropped) when a part fails its checks.

        The last steps (the last row group, the rename, the folder's removal) run inside
        ``critical()``: the sweep holds Ctrl-C back there, so none leaves a folder moved aside.
        """
        parts = sorted(self.manifest.parts, key=lambda p: p.start)
        pos = 0
        for p in parts:
            if p.start != pos or p.rows != p.end - p.start:
                raise RuntimeError(
                    f"internal error: the parts of {self.out} do not tile 0..{self.key.n_runs} at run {pos}"
                )
            pos = p.end
        if pos != self.key.n_runs:
            raise RuntimeError(f"internal error: the parts of {self.out} end at run {pos}, not {self.key.n_runs}")
        ahead = self._ahead
        if ahead is not None and (ahead.pos != self.key.n_runs or ahead.columns != columns):
            self._abandon_ahead()
        merged, self._ahead = self._ahead, None
        if merged is None:  # read the parts back, checking each
            merged = self._open_merged_file(columns, row_group)
            damaged: list[tuple[Part, str]] = []
            with self._writing(merged, merged.discard):
                for p in parts:
                    table, why = read_part(self.parts, p, self.key, columns)
                    if table is None:
                        damaged.append((p, why))
                    elif not damaged:  # past the first damage, only finding the rest of it
                        merged.append(p.start, p.end, table)
            if damaged:
                merged.discard()
                for part, why in damaged:
                    _damage_warning(self.out, part, why, "it is removed and its runs are computed again")
                self.manifest.merge_tmp = None
                self._drop([p for p, _ in damaged])
                return False
        with critical():
            with self._writing(merged, merged.discard):
                merged.finish()
                self._publish(merged.tmp)
            self._remove_folder()
        return True

    def _publish(self, tmp: Path) -> None:
        """Rename the complete, fsynced ``tmp`` over ``out``, once ``out`` is checked again."""
        # Someone may have put a file at `out` while we ran: check again before replacing it.
        if self.out.is_symlink() or self.out.is_dir():
            check_writable(self.out, self.name)
        self._finished(self.out, self.key, self.overwrite, self.name)
        os.replace(tmp, self.out)
        _fsync_dir(self.out.parent)

    def _remove_folder(self) -> None:
        """After a merge: empty the manifest, move the folder aside (one rename), then delete what is ours in it.

        A kill at any point leaves either a valid manifest (the next run finishes the cleanup) or a
        hidden ``.<out>.parts.<token>.ftsmc-tmp`` folder of ftsmc's files only (removed by the next run).
        """
        self.manifest.parts = []
        self.manifest.merge_tmp = None
        self._save()
        folder = self.parts
        if all(_ours(n) for n in os.listdir(folder)):
            aside = self.out.with_name(f".{self.out.name}.parts.{_token()}{TMP_SUFFIX}")
            try:
                os.rename(folder, aside)
                folder = aside
            except OSError:
                pass
        for n in os.listdir(folder):
            if _ours(n):
                _unlink(folder / n)  # the lock last but one: we hold it, a newcomer finds no folder
        try:
            os.rmdir(folder)
        except OSError:
            if folder != self.parts and not self.parts.exists():
                os.rename(folder, self.parts)  # a file appeared meanwhile: put the folder back for its owner
            left = sorted(os.listdir(self.parts))
            warnings.warn(
                f"{self.out}: left the folder {str(self.parts)!r} in place: it holds files ftsmc did not write: "
                f"{', '.join(left[:5])}{' ...' if len(left) > 5 else ''}",
                RuntimeWarning,
                stacklevel=4,
            )

    def close(self) -> None:
        """Release the lock. A temporary ``out`` not published (written ahead, or a merge cut short)
        is deleted first: found by the name the manifest records before the file is made, so
        also when a Ctrl-C came between its making and its hand-over to this store."""
        try:
            self._abandon_ahead()
        except OSError:
            pass  # its file is gone; a name left in the manifest is harmless (the next run unlinks it)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _encoding(schema: pyarrow.Schema) -> dict[str, Any]:
    """Parquet options of every file ftsmc writes: dictionary encoding for the string columns only.

    A sweep's numbers are nearly all distinct, so a dictionary never pays for them: pyarrow
    builds one and then falls back to plain encoding. Measured on 65,536 rows of a mixed
    sweep: 131 ms and 14.5 MB with dictionaries on every column, 37 ms and 12.4 MB like this.
    """
    import pyarrow as pa

    return {"use_dictionary": [f.name for f in schema if f.type == pa.string()]}


@dataclass
class _MergedFile:
    """``out``'s temporary file while it is written: parts appended in run order, in row groups.

    Written ahead while a fresh sweep keeps its parts (:meth:`Store.merge_as_written`), or
    from the parts read back (:meth:`Store.merge`).
    """

    tmp: Path
    fh: Any
    columns: list[str]
    #: Rows per row group, at least (memory while merging is bounded by it).
    row_group: int
    metadata: dict[bytes, bytes]
    writer: Any = None
    pending: list[Any] = field(default_factory=list)
    rows: int = 0
    #: The first run not yet appended.
    pos: int = 0

    def append(self, start: int, end: int, table: pyarrow.Table) -> bool:
        """Append runs ``start .. end``; False (nothing appended) when they do not come next."""
        if start != self.pos:
            return False
        self.pending.append(table.select(self.columns))
        self.rows += table.num_rows
        self.pos = end
        if self.rows >= self.row_group:
            self._flush()
        return True

    def _flush(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not self.pending:
            return
        table = pa.concat_tables(self.pending)
        if self.writer is None:
            self.writer = pq.ParquetWriter(
                self.fh, table.schema.with_metadata(self.metadata), **_encoding(table.schema)
            )
        self.writer.write_table(table.replace_schema_metadata(self.metadata), row_group_size=max(self.rows, 1))
        self.pending, self.rows = [], 0

    def finish(self) -> None:
        """The last row group, the footer, fsync; the file is closed and complete."""
        with self.fh:
            try:
                self._flush()
            finally:
                writer, self.writer = self.writer, None
                if writer is not None:
                    writer.close()
            self.fh.flush()
            os.fsync(self.fh.fileno())

    def discard(self) -> None:
        """Close and delete the file (never another: its name carries our token)."""
        try:
            if self.writer is not None:
                self.writer.close()
        except Exception:  # noqa: BLE001 - the file is deleted next; its error does not matter
            pass
        finally:
            self.writer = None
            self.fh.close()
            _unlink(self.tmp)


# ---------------------------------------------------------------------------------------------
# Reading


def _empty_frame(key: Key) -> pandas.DataFrame:
    """No rows, with the columns and types of the sweep's rows."""
    from ftsmc import _core
    from ftsmc.rows import columns, to_arrow

    engine = _core.SweepEngine.from_json(key.spec)
    return to_arrow(columns(engine, engine.run_range(0, 0, 1))).to_pandas()


def read(out: Any, *, unfinished: bool = False, name: str = "out") -> pandas.DataFrame:
    """The rows at ``out``: its finished file, or the verified chunks of its unfinished sweep (see :func:`ftsmc.read_sweep`)."""
    import pandas as pd
    import pyarrow as pa

    path = check_path(out, name)
    if path.is_dir():
        raise _refuse(name, path, "a directory", "give the path of the sweep's Parquet file")
    parts = parts_dir(path)
    if path.exists() and not unfinished:
        key, rows, what = describe_file(path)
        if rows is None:
            raise _refuse(name, path, what, "give the path of a sweep's Parquet file")
        try:
            frame = pd.read_parquet(path)
        except Exception as exc:  # noqa: BLE001 - name the file and say what it is
            raise _refuse(name, path, f"a Parquet file that cannot be read ({exc})", "write it again") from None
        if parts.is_dir():
            try:
                m = load_manifest(parts)
            except NotOurs:
                m = None
            if m is not None and m.key != key:
                mine = f"the finished sweep of {key.describe()}" if key is not None else what
                warnings.warn(
                    f"{path}: returned {mine}, {len(frame)} rows; beside it, {str(parts)!r} holds an "
                    f"unfinished sweep of {m.key.describe()}: {m.runs_done()} of {m.key.n_runs} runs done. "
                    f"read_sweep(out, unfinished=True) reads those; running that sweep again with overwrite=True "
                    f"finishes it and replaces the file",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return frame
    if not parts.exists():
        found = "no such file, and no folder of an unfinished sweep " + repr(parts.name)
        raise _refuse(name, path, found, "give the path a sweep wrote with out=")
    for _attempt in range(5):
        try:
            m = load_manifest(parts)
        except NotOurs as why:
            if path.exists() and not unfinished:
                return read(out, name=name)  # the merge finished meanwhile
            raise _foreign_folder(name, path, parts, str(why)) from None
        tables, damaged = [], []
        for part in sorted(m.parts, key=lambda p: p.start):
            table, why = read_part(parts, part, m.key)
            if table is None:
                damaged.append((part, why))
            else:
                tables.append((part, table))
        if any(why == "the file is missing" for _p, why in damaged) and (not parts.exists() or path.exists()):
            continue  # a merge removed the folder while we read: look again
        break
    for part, why in damaged:
        _damage_warning(path, part, why, "its rows are left out; the same sweep(spec, out=...) recomputes them")
    if tables:
        frame = pa.concat_tables([t for _p, t in tables]).to_pandas()
    else:
        frame = _empty_frame(m.key)
    gaps = _gaps([(p.start, p.end) for p, _t in tables], m.key.n_runs)
    missing = sum(b - a for a, b in gaps)
    warnings.warn(
        f"{path}: an unfinished sweep, {len(frame)} rows in {len(tables)} finished chunks; {missing} of {m.key.n_runs} rows "
        f"are missing (runs {_ranges_text(gaps) if gaps else 'none'}); the same sweep(spec, out=...) resumes it",
        RuntimeWarning,
        stacklevel=3,
    )
    return frame


__all__ = [
    "Key",
    "Manifest",
    "Part",
    "Store",
    "check_path",
    "check_writable",
    "describe_file",
    "io_error",
    "parts_dir",
    "read",
]
