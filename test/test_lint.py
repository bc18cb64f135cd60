"""The code base is ruff-clean (the configuration is ruff.toml)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import REPO


def test_ruff_finds_nothing():
    """ruff check over the repository reports no finding."""
    result = subprocess.run([str(Path(sys.prefix) / "bin" / "ruff"), "check", "--no-cache", str(REPO)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
