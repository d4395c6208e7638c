"""The hand-written stub python/ftsmc/_core.pyi matches the compiled binding (mypy.stubtest)."""

import os
import subprocess
import sys


def test_core_stub_matches_the_binding(tmp_path):
    env = {**os.environ, "MYPY_CACHE_DIR": str(tmp_path / "mypy_cache")}
    p = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "ftsmc._core"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "Success" in p.stdout
