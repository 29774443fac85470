"""Outputs are complete or absent, even when the job writing them is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from ugvplan.io.files import atomic_dir, atomic_path, write_table

CHILD = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from ugvplan.io.files import atomic_dir, atomic_path
    target, kind = Path(sys.argv[1]), sys.argv[2]
    if kind == "file":
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half of a table")
            print("writing", flush=True)
            time.sleep(60)
    else:
        with atomic_dir(target) as tmp:
            (tmp / "summary.json").write_text("{}")
            print("writing", flush=True)
            time.sleep(60)
    """
)


def _killed_while_writing(target: Path, kind: str) -> None:
    """Run a writer in a child process and kill it (SIGKILL, as the kernel's OOM killer
    or SLURM does) in the middle of writing."""
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(target), kind], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == -signal.SIGKILL


def test_a_killed_writer_leaves_no_output(tmp_path: Path) -> None:
    target = tmp_path / "maneuver_costs.parquet"
    _killed_while_writing(target, "file")
    assert not target.exists()
    # what is left is a hidden part file, which no rule takes for an output
    assert all(p.name.startswith(".") for p in tmp_path.iterdir())


def test_a_killed_rewrite_of_a_folder_keeps_the_old_one(tmp_path: Path) -> None:
    target = tmp_path / "plans"
    with atomic_dir(target) as tmp:
        (tmp / "summary.json").write_text('{"old": true}')
    _killed_while_writing(target, "dir")
    assert (target / "summary.json").read_text() == '{"old": true}'


def test_an_error_while_writing_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "risk.parquet"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"partial")
        raise RuntimeError("job failed")
    assert list(tmp_path.iterdir()) == []
    write_table(pd.DataFrame({"cell": [0, 1]}), target)
    assert pd.read_parquet(target)["cell"].tolist() == [0, 1]


def test_several_files_are_renamed_only_when_all_are_written(tmp_path: Path) -> None:
    from ugvplan.io.files import atomic_paths

    a, b = tmp_path / "a.json", tmp_path / "sub" / "b.png"
    a.write_text("old")
    with pytest.raises(RuntimeError), atomic_paths([a, b]) as (ta, tb):
        ta.write_text("new")
        raise RuntimeError("the second failed")
    assert a.read_text() == "old" and not b.exists()
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a.json", "sub"]
    with atomic_paths([a, b]) as (ta, tb):
        ta.write_text("new")
        tb.write_text("png")
    assert a.read_text() == "new" and b.read_text() == "png"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a.json", "b.png", "sub"]


def _dead_pid() -> int:
    """The number of a process that has ended."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_the_next_writer_removes_what_a_killed_one_left(tmp_path: Path) -> None:
    target = tmp_path / "maneuver_costs.parquet"
    _killed_while_writing(target, "file")
    assert [p.name.startswith(".maneuver_costs.part") for p in tmp_path.iterdir()] == [True]
    write_table(pd.DataFrame({"cell": [0, 1]}), target)
    assert [p.name for p in tmp_path.iterdir()] == ["maneuver_costs.parquet"]

    folder = tmp_path / "m00"
    _killed_while_writing(folder, "dir")
    assert any(p.name.startswith(".m00.part") for p in tmp_path.iterdir())
    with atomic_dir(folder) as tmp:
        (tmp / "summary.json").write_text("{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m00", "maneuver_costs.parquet"]


def test_only_leftovers_of_the_target_and_of_dead_processes_are_removed(tmp_path: Path) -> None:
    from ugvplan.io.files import remove_leftovers

    dead, alive = _dead_pid(), os.getppid()
    gone = [
        f".evaluation.part{dead}.parquet",
        f"..evaluation.part{dead}.part{dead}.parquet",  # atomic_paths + write_table
        f".plans.part{dead}",
        f".plans.old{dead}",
    ]
    kept = [
        f".evaluation.part{alive}.parquet",  # a writer still at work
        f".evaluation.part{dead}.json",  # another target
        f".other.part{dead}.parquet",
        f".half_evaluation.part{dead}.parquet",
        ".evaluation.partial.parquet",
        "evaluation.parquet",
    ]
    for name in gone + kept:
        if "plans" in name:
            (tmp_path / name).mkdir()
            (tmp_path / name / "summary.json").write_text("{}")
        else:
            (tmp_path / name).write_text("x")
    assert sorted(p.name for p in remove_leftovers(tmp_path / "evaluation.parquet")) == sorted(
        gone[:2]
    )
    assert sorted(p.name for p in remove_leftovers(tmp_path / "plans")) == sorted(gone[2:])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(kept)
    assert remove_leftovers(tmp_path / "missing" / "x.json") == []
