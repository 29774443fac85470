"""Outputs are complete or absent, even when the job writing them is killed."""

from __future__ import annotations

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


def test_an_intermediate_table_is_checked_against_its_companions(tmp_path: Path) -> None:
    """check_table / read_table / table_rows: one line naming the file, what is wrong and
    the fix, for a file cut short, of another length, or with other columns."""
    from ugvplan.errors import InputError
    from ugvplan.io.files import check_table, read_table, table_rows

    path = tmp_path / "t.parquet"
    write_table(pd.DataFrame({"a": range(10), "b": 0.5}), path)
    assert table_rows(path) == 10
    assert read_table(path, ["a"], expect_rows=10).columns.tolist() == ["a"]
    cut = tmp_path / "cut.parquet"
    cut.write_bytes(path.read_bytes()[:40])
    cases = [
        (lambda: check_table(cut), cut, "not a Parquet file (truncated or corrupted: 40 bytes"),
        (
            lambda: read_table(path, expect_rows=12, rows_of="the graph has 12 cells"),
            path,
            "10 rows, the graph has 12 cells",
        ),
        (lambda: read_table(path, ["a", "c"]), path, "missing column c (it has a, b)"),
        (lambda: table_rows(path, ["c", "d"]), path, "missing columns c, d"),
        (lambda: read_table(path, require=["cell"]), path, "missing column cell"),
        (lambda: check_table(tmp_path / "none.parquet"), tmp_path / "none.parquet", "not found"),
    ]
    for call, where, what in cases:
        with pytest.raises(InputError) as err:
            call()
        msg = str(err.value)
        assert msg.startswith(f"{where}: ") and what in msg and "\n" not in msg, msg
        assert msg.endswith("delete it and re-run the workflow") or "not found" in msg
