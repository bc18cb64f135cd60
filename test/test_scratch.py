"""Scratch entries (inssim_ros.scratch): outputs appear complete or not at all; stale scratch is found by its
released lock, a live writer's is not touched; --force replaces only what the program wrote."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from inssim_ros.scratch import OutputExistsError, Scratch, check_target, sweep_stale

HOLD_A_SCRATCH = """\
import sys
from inssim_ros.scratch import Scratch
with Scratch(sys.argv[1], directory=True) as scratch:
    (scratch.path / "part").write_text("half")
    print(scratch.path, flush=True)
    sys.stdin.read()
"""


def test_a_committed_folder_replaces_the_target_and_leaves_nothing_beside_it(tmp_path):
    """Files written in the scratch folder appear at the target on commit; the old target is gone; only the
    target remains in the parent."""
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with Scratch(target, directory=True) as scratch:
        assert scratch.path.name.startswith("out.inssim-partial-") and scratch.path.is_dir()
        (scratch.path / "new.txt").write_text("new")
        scratch.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]


def test_leaving_without_a_commit_removes_the_scratch_and_keeps_the_target(tmp_path):
    """An exception inside the block: the scratch folder is removed, the target as it was."""
    target = tmp_path / "out.html"
    target.write_text("the old page")
    with pytest.raises(RuntimeError), Scratch(target, directory=False) as scratch:
        scratch.path.write_text("half a page")
        raise RuntimeError("stop")
    assert target.read_text() == "the old page" and sorted(p.name for p in tmp_path.iterdir()) == ["out.html"]


def test_sweep_removes_a_dead_writers_scratch_and_leaves_a_live_ones(tmp_path):
    """A child process holds a scratch folder (and its lock): the sweep leaves it. Once the child is killed
    (SIGKILL: no cleanup runs) its lock is gone and the sweep removes the folder, with a note naming it."""
    child = subprocess.Popen([sys.executable, "-c", HOLD_A_SCRATCH, str(tmp_path / "out")], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    held = child.stdout.readline().strip()
    assert sweep_stale(tmp_path) == [] and (tmp_path / held).exists()
    child.kill()
    child.wait()
    (note,) = sweep_stale(tmp_path)
    assert note.startswith(f"removed {held} ") and not list(tmp_path.iterdir())


@pytest.mark.parametrize(("setup", "force", "refused"), [
    ("absent", False, None), ("empty", False, None), ("file", False, "exists and is not a folder"),
    ("foreign", False, "exists and is not empty (use --force"), ("ours", False, "exists and is not empty"),
    ("ours", True, None), ("foreign", True, "is not an export (no run.yaml in it)"),
    ("file", True, "exists and is not a folder"),
])
def test_check_target_replaces_only_what_the_program_wrote(tmp_path, setup, force, refused):
    """Absent or empty: fine. Non-empty: refused without --force; with it, only if it holds the program's marker
    (an export's run.yaml), never another folder or a file."""
    target = tmp_path / "out"
    if setup == "file":
        target.write_text("x")
    elif setup != "absent":
        target.mkdir()
        if setup in ("foreign", "ours"):
            (target / ("run.yaml" if setup == "ours" else "mine.txt")).write_text("x")
    if refused is None:
        check_target(target, force=force, kind="export", marker="run.yaml")
    else:
        with pytest.raises(OutputExistsError, match=re.escape(refused)):
            check_target(target, force=force, kind="export", marker="run.yaml")
