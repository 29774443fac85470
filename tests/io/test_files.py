"""Outputs are complete or absent, even when the job writing them is killed."""

from __future__ import annotations

import errno
import os
import platform
import re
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


# --------------------------------------------------------------------------- a full disk


def _full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_is_one_line_naming_the_file(tmp_path: Path, monkeypatch) -> None:
    from ugvplan.errors import OutputError

    target = tmp_path / "risk.parquet"
    monkeypatch.setattr(pd.DataFrame, "to_parquet", _full)
    with pytest.raises(OutputError) as err:
        write_table(pd.DataFrame({"cell": [0]}), target)
    message = str(err.value)
    assert re.fullmatch(
        rf"{re.escape(str(target))}: the disk is full \(No space left on device; \d+ MB free\); "
        r"free space and re-run",
        message,
    ), message
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "error",
    [
        "pyogrio.errors.DataSourceError('Failed to commit transaction')",  # GDAL, GeoPackage
        "OSError('Error writing bytes to file. Detail: [errno 28] No space left on device')",
        "RuntimeError('database or disk is full')",  # SQLite
    ],
)
def test_what_gdal_arrow_and_sqlite_say_of_a_full_disk_is_one_line(
    tmp_path: Path, monkeypatch, error: str
) -> None:
    import geopandas as gpd
    import pyogrio
    import shapely

    from ugvplan.errors import OutputError
    from ugvplan.io.files import write_layers

    def fail(*args, **kwargs):
        raise eval(error, {"pyogrio": pyogrio})

    monkeypatch.setattr(gpd.GeoDataFrame, "to_file", fail)
    target = tmp_path / "hyperpath.gpkg"
    layer = gpd.GeoDataFrame(geometry=[shapely.Point(0, 0)], crs="EPSG:26915")
    with pytest.raises(OutputError, match=r"hyperpath.gpkg: the disk is full \(.*free space and"):
        write_layers({"start": layer}, target)
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_while_rewriting_a_folder_keeps_the_old_one(tmp_path: Path) -> None:
    from ugvplan.errors import OutputError

    target = tmp_path / "m00"
    with atomic_dir(target) as tmp:
        (tmp / "summary.json").write_text('{"old": true}')
    with pytest.raises(OutputError, match="m00: the disk is full"), atomic_dir(target) as tmp:
        (tmp / "map.png").write_text("half")
        _full()
    assert (target / "summary.json").read_text() == '{"old": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m00"]


def test_an_unwritable_output_is_one_line_and_other_errors_pass(tmp_path: Path) -> None:
    from ugvplan.errors import OutputError

    target = tmp_path / "summary.json"
    with pytest.raises(OutputError, match=r"summary.json: cannot write it \(Permission denied"):
        with atomic_path(target) as tmp:
            raise PermissionError(errno.EACCES, "Permission denied", str(tmp))
    # an input that cannot be read elsewhere is not the output's fault
    with pytest.raises(PermissionError), atomic_path(target):
        raise PermissionError(errno.EACCES, "Permission denied", "/elsewhere/input.csv")
    with pytest.raises(OSError) as err, atomic_path(target):
        raise OSError(errno.EIO, "Input/output error")
    assert type(err.value) is OSError


def test_a_full_disk_names_the_targets_not_the_temporary_files(tmp_path: Path) -> None:
    """A writer nested in atomic_paths (write_table into its temporary name) names the
    target; an error of the block itself names every target, in one line."""
    from ugvplan.errors import OutputError
    from ugvplan.io.files import atomic_paths, write_json

    names = ("evaluation.parquet", "evaluation.json")
    targets = [tmp_path / "plans" / n for n in names]
    with pytest.raises(OutputError) as err, atomic_paths(targets) as (table, summary):
        write_json({}, summary)
        with atomic_path(table):
            _full()
    assert str(err.value).startswith(f"{targets[0]}: the disk is full (")
    with pytest.raises(OutputError) as err, atomic_paths(targets):
        _full()
    assert str(err.value).startswith(
        f"{tmp_path / 'plans'}/{{evaluation.parquet, evaluation.json}}: the disk is full ("
    )
    with pytest.raises(OutputError) as err, atomic_dir(tmp_path / "m00") as folder:
        write_json({}, folder / "summary.json")
        with atomic_path(folder / "map.png"):
            _full()
    assert str(err.value).startswith(f"{tmp_path / 'm00' / 'map.png'}: the disk is full (")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["plans"]
    with atomic_paths([]) as none:
        assert none == []


_FREED_AT_ONCE = """
import os, sys
import numpy as np
from ugvplan.io.files import free_large_arrays_at_once

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

if sys.argv[1] == "fixed":
    assert free_large_arrays_at_once()
big = np.ones(2**21)  # 16 MB, mapped; freeing it raises glibc's threshold to 16 MB
del big
arrays = [np.ones(2**20) for _ in range(12)]  # 12 arrays of 8 MB, then one small one
keep = np.ones(1000)
before = rss()
del arrays
print((before - rss()) / 2**20)
"""


@pytest.mark.skipif(
    not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc",
    reason="glibc's malloc only",
)
def test_large_arrays_go_back_to_the_system_when_freed():
    """With the threshold fixed, 8 MB arrays freed after a 16 MB one go back to the
    system (96 MB); with glibc's dynamic threshold they stay in its heap."""

    def freed_mb(mode: str) -> float:
        out = subprocess.run(
            [sys.executable, "-c", _FREED_AT_ONCE, mode], capture_output=True, text=True,
            check=True,
        )  # fmt: skip
        return float(out.stdout)

    assert freed_mb("fixed") >= 90
    assert freed_mb("default") < 20
