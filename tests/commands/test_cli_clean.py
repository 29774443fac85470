"""The ``ugvplan clean`` command and the parse-time warning about stale plan folders."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

from ugvplan.cli import main
from ugvplan.workflow.folders import stale_plan_folders, stale_warning, stale_warnings


def _region(tmp_path: Path) -> Path:
    """A results folder of region r: missions a and b in missions.csv; plans of a, b and
    of the removed old and older; things clean must leave alone (a hidden leftover, a
    file, a link to a folder outside, a folder outside plans/, what a job still running
    is writing)."""
    region = tmp_path / "results" / "r"
    plans = region / "plans"
    for name in ("a", "b", "old", "older"):
        (plans / name).mkdir(parents=True)
        (plans / name / "summary.json").write_text("{}\n")
    (plans / f".old.part{os.getppid()}").mkdir()  # a job still writing it
    (plans / "notes.txt").write_text("mine\n")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("keep\n")
    (plans / "linked").symlink_to(outside, target_is_directory=True)
    (region / "grid").mkdir()
    (region / "missions.csv").write_text("mission,source,status\na,config,ok\nb,missions_file,ok\n")
    past = time.time() - 3600
    for name in ("a", "b", "old", "older"):
        os.utime(plans / name, (past, past))
    os.utime(region / "missions.csv", (past + 60, past + 60))  # written after the plans
    return region


def _left(region: Path) -> set[str]:
    return {p.name for p in (region / "plans").iterdir()}


def test_clean_removes_only_the_plan_folders_of_missions_no_longer_listed(
    tmp_path: Path, capsys
) -> None:
    region = _region(tmp_path)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (region / "plans" / f".b.part{dead.pid}").mkdir()  # a killed plan_batch's
    before = _left(region)
    assert main(["clean", str(region), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == [
        f"would remove {region}/plans/old/",
        f"would remove {region}/plans/older/",
        f"would remove {region}/plans/.b.part{dead.pid}/ (left by a killed job)",
    ]
    assert _left(region) == before
    assert main(["clean", str(region)]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"removed {region}/plans/old/",
        f"removed {region}/plans/older/",
        f"removed {region}/plans/.b.part{dead.pid}/ (left by a killed job)",
    ]
    assert _left(region) == {"a", "b", f".old.part{os.getppid()}", "notes.txt", "linked"}
    assert (tmp_path / "outside" / "precious.txt").read_text() == "keep\n"
    assert (region / "grid").is_dir() and (region / "missions.csv").exists()
    assert main(["clean", str(region)]) == 0
    assert "no folder of a mission missing from missions.csv" in capsys.readouterr().out


def test_clean_keeps_a_folder_newer_than_missions_csv(tmp_path: Path, capsys) -> None:
    """A mission added since the last run is not in missions.csv yet: its folder stays."""
    region = _region(tmp_path)
    (region / "plans" / "new").mkdir()
    assert main(["clean", str(region)]) == 0
    out = capsys.readouterr().out
    assert f"kept {region}/plans/new/: newer than missions.csv" in out
    assert "new" in _left(region) and "old" not in _left(region)


def test_clean_errors_are_one_line(tmp_path: Path, capsys) -> None:
    region = _region(tmp_path)
    for args, message in (
        ([str(tmp_path / "nowhere")], "no such results folder"),
        ([str(tmp_path / "outside")], "missions.csv: not found; run the workflow first"),
    ):
        assert main(["clean", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    (region / "missions.csv").write_text("name\nx\n")
    assert main(["clean", str(region)]) == 2
    assert "no 'mission' column" in capsys.readouterr().err
    assert _left(region) >= {"old", "older"}
    moved = tmp_path / "elsewhere"
    (region / "plans").rename(moved)
    (region / "plans").symlink_to(moved, target_is_directory=True)
    (region / "missions.csv").write_text("mission\na\n")
    assert main(["clean", str(region)]) == 2
    assert "is a link" in capsys.readouterr().err
    assert (moved / "old").is_dir()


def test_the_stale_warning_names_the_folders_and_the_command(tmp_path: Path) -> None:
    region = _region(tmp_path)
    assert [p.name for p in stale_plan_folders(region / "plans", ["a", "b"])] == ["old", "older"]
    line = stale_warning(tmp_path / "results", "r", ["a", "b"])
    assert line is not None and "\n" not in line
    assert "old/, older/" in line and "regions.r" in line
    assert f"ugvplan clean {region}" in line
    assert stale_warning(tmp_path / "results", "r", ["a", "b", "old", "older"]) is None
    assert stale_warning(tmp_path / "results", "nothing_yet", ["a"]) is None
    regions = {
        "r": SimpleNamespace(missions={"a": None}, batch={"b": None}),
        "q": SimpleNamespace(missions={}, batch={}),
    }
    assert stale_warnings(tmp_path / "results", regions) == [line]  # type: ignore[arg-type]


def test_the_suggested_command_is_quoted_for_the_shell(tmp_path: Path) -> None:
    import shlex

    results = tmp_path / "my res'ults $(x)"
    (results / "r" / "plans" / "old").mkdir(parents=True)
    line = stale_warning(results, "r", [])
    assert line is not None
    command = line.split("`")[1]
    assert shlex.split(command) == ["ugvplan", "clean", str(results / "r")]
