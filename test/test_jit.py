"""The kernels' on-disk cache (inssim_ros.core._jit): numba's own cache=True, one folder per version of the core."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import REPO

# In a fresh process: call one small kernel and say where numba cached it and whether it compiled or loaded it.
# (Dispatcher.stats is what numba's own cache tests read.)
CALL_A_KERNEL = """
import json, numpy as np
from inssim_ros.core import _jit
from inssim_ros.core.nav import attitude
attitude.quat_mul(np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0, 0.0]))
stats = attitude.quat_mul.stats
print(json.dumps({"folder": str(_jit.cache_directory()), "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def _call(package_root: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(package_root), "NUMBA_CACHE_DIR": str(cache)}
    result = subprocess.run([sys.executable, "-c", CALL_A_KERNEL], env=env, capture_output=True, text=True,
                            check=True, cwd=package_root)
    return json.loads(result.stdout.splitlines()[-1])


def test_an_edit_anywhere_in_the_core_gets_its_own_cache_folder(tmp_path):
    """A second process loads the kernel from the cache; after an edit to another core module (one the kernel
    does not even use) the kernel is compiled again into a new folder, and the old folder is left as it was."""
    copy = tmp_path / "src"
    shutil.copytree(REPO / "inssim_ros", copy / "inssim_ros", ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"

    first = _call(copy, cache)
    assert first["misses"] == 1 and first["hits"] == 0
    assert Path(first["folder"]).parent == cache and Path(first["folder"]).name.startswith("inssim_ros-")
    old_folder = Path(first["folder"])
    old_files = {p: p.read_bytes() for p in old_folder.rglob("*") if p.is_file()}
    assert any(p.suffix == ".nbi" for p in old_files)

    again = _call(copy, cache)
    assert (again["folder"], again["hits"], again["misses"]) == (first["folder"], 1, 0)

    limits = copy / "inssim_ros" / "core" / "scenario" / "limits.py"
    limits.write_text(limits.read_text() + "\n# an edit\n")
    edited = _call(copy, cache)
    assert edited["folder"] != first["folder"]
    assert (edited["hits"], edited["misses"]) == (0, 1)
    assert {p: p.read_bytes() for p in old_folder.rglob("*") if p.is_file()} == old_files


def test_the_core_uses_no_private_numba_module():
    """Only numba's public API: njit, its cache=True and numba.config (no numba.core.* import anywhere)."""
    for path in (REPO / "inssim_ros").rglob("*.py"):
        assert "numba.core" not in path.read_text(), path
