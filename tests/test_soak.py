"""Load: sweeps back to back for FTSMC_SOAK_SECONDS (default 600) with memory and file handles watched.

Not in the default suite (``-m slow``)::

    FTSMC_SOAK_LOG=soak.csv python3 -m pytest tests/test_soak.py -m slow -s

Each cycle runs what a long session does: an in-memory sweep, a Parquet sweep
that is stopped by ``max_seconds`` and resumed, ``read_sweep``, ``rerun``, a
plain ``simulate``, and a refused spec. After a warm-up of a quarter of the
soak (allocator arenas, lazily started library thread pools
and imports settle; a first 10-minute soak saw one thread start at 62 s and
stay), resident memory must stay within ``RSS_SLACK`` of its warm value and
the open file descriptors and threads must not grow at all. A leak of one cycle's rows (about 3 MB) per cycle would pass
the slack within a dozen cycles; the soak runs hundreds.
"""

import os
import time

import pytest

import ftsmc

RSS_SLACK = 32 * 2**20
SPEC = {
    "run": "noisy_mass",
    "controllers": ["ftsmc", "pid"],
    "samples": 1000,
    "seed": 5,
    "set": {"t_end": 20.0},
    "axes": [
        {"name": "m_c", "lhs": [0.6, 2.0]},
        {"name": "d_amp", "sobol": [0.0, 10.0]},
        {"name": "chi", "loguniform": [0.5, 20.0]},
    ],
}


def rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def threads() -> int:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("Threads:"))


def one_cycle(tmp, k: int) -> int:
    """One session's worth of work; returns the runs it did."""
    spec = {**SPEC, "seed": k}  # new rows every cycle
    rows = ftsmc.sweep(spec, threads=2, progress=False)
    assert len(rows) == 2000 and (rows["status"] != "invalid").all()
    out = tmp / "soak.parquet"
    with pytest.warns(RuntimeWarning, match="max_seconds"):
        assert ftsmc.sweep(spec, threads=2, out=out, chunk_size=200, max_seconds=0.05, progress=False) is None
    with pytest.warns(RuntimeWarning, match="unfinished sweep"):
        assert 0 < len(ftsmc.read_sweep(out)) < 2000
    ftsmc.sweep(spec, threads=2, out=out, chunk_size=200, progress=False)
    back = ftsmc.read_sweep(out)
    assert back["index"].tolist() == list(range(2000))
    out.unlink()
    r = ftsmc.rerun(spec, 1999)
    assert r.metrics["iae"] == back["iae"].iloc[1999] or r.status != "completed"
    assert ftsmc.simulate("noisy", "ftsmc", seed=k).status == "completed"
    with pytest.raises(ftsmc.ParameterError):
        ftsmc.sweep({**spec, "seeds": 0})
    return 4000 + 1 + 1


@pytest.mark.slow
def test_soak_memory_and_handles_stay_flat(tmp_path):
    seconds = float(os.environ.get("FTSMC_SOAK_SECONDS", "600"))
    samples = []  # (t, cycles, runs, rss, fds, threads)
    t0 = time.perf_counter()
    cycles = runs = 0
    while (t := time.perf_counter() - t0) < seconds:
        runs += one_cycle(tmp_path, cycles)
        cycles += 1
        samples.append((time.perf_counter() - t0, cycles, runs, rss_bytes(), open_fds(), threads()))
    if log := os.environ.get("FTSMC_SOAK_LOG"):
        with open(log, "w") as fh:
            fh.write("t_s,cycles,runs,rss_mb,open_fds,threads\n")
            for t, c, n, rss, fds, th in samples:
                fh.write(f"{t:.1f},{c},{n},{rss / 2**20:.1f},{fds},{th}\n")
    warm = [s for s in samples if s[0] >= seconds / 4]
    assert len(warm) >= 3, "the soak ran long enough to watch"
    first, last = warm[0], warm[-1]
    peak = max(s[3] for s in warm)
    print(
        f"\nsoak: {seconds:.0f} s, {cycles} cycles, {runs} runs; RSS after warm-up {first[3] / 2**20:.1f} MB, "
        f"at the end {last[3] / 2**20:.1f} MB, peak {peak / 2**20:.1f} MB; fds {first[4]} -> {last[4]}; threads {first[5]} -> {last[5]}"
    )
    assert peak - first[3] <= RSS_SLACK, f"RSS grew {(peak - first[3]) / 2**20:.1f} MB after warm-up"
    assert max(s[4] for s in warm) == first[4], "open file descriptors grew"
    assert max(s[5] for s in warm) == first[5], "threads grew"
