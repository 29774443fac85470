"""The ``ugvplan evaluate`` command: its outputs never replace the workflow's unless asked."""

from __future__ import annotations

from pathlib import Path

import pytest

from ugvplan.cli import main


@pytest.fixture
def region(tmp_path: Path) -> Path:
    """A results folder with one planned mission that has been evaluated (no region.json:
    a command that gets past its checks of the options stops there)."""
    base = tmp_path / "results" / "r"
    plan = base / "plans" / "m"
    plan.mkdir(parents=True)
    (plan / "summary.json").write_text("{}")
    for name in ("evaluation.json", "evaluation.parquet", "evaluation.png"):
        (plan / name).write_text("the workflow's")
    return base


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        rc = main(["evaluate", *argv])
    except SystemExit as exc:  # argparse
        rc = int(exc.code or 0)
    err = capsys.readouterr().err
    return rc, err


def test_out_is_required(region: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, err = _run([str(region), "--mission", "m"], capsys)
    assert rc == 2 and "--out" in err
    assert (region / "plans" / "m" / "evaluation.json").read_text() == "the workflow's"


def test_an_existing_evaluation_needs_force(
    region: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = region / "plans" / "m"
    rc, err = _run([str(region), "--mission", "m", "--out", str(plan)], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ugvplan evaluate: error: --out ")
    assert str(plan / "evaluation.json") in lines[0] and "--force" in lines[0]
    assert (plan / "evaluation.json").read_text() == "the workflow's"
    # with --force the command goes on (and stops at the missing region.json)
    rc, err = _run([str(region), "--mission", "m", "--out", str(plan), "--force"], capsys)
    assert rc == 2 and "no region.json" in err


def test_the_out_folder_s_parent_must_exist(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "nope" / "ev"
    rc, err = _run([str(region), "--mission", "m", "--out", str(out)], capsys)
    assert rc == 2
    assert f"folder {tmp_path / 'nope'} does not exist; create it first" in err
    assert not (tmp_path / "nope").exists()


@pytest.mark.parametrize("n", ["0", "-3"])
def test_realizations_must_be_at_least_one(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], n: str
) -> None:
    out = tmp_path / "ev"
    rc, err = _run([str(region), "--mission", "m", "--out", str(out), "--realizations", n], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert f"--realizations {n}: give a number of held-out realizations >= 1" in err
    assert not out.exists()


def test_realizations_are_bounded_as_in_the_config(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ev"
    argv = [str(region), "--mission", "m", "--out", str(out), "--realizations", "10001"]
    rc, err = _run(argv, capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "--realizations 10001: give at most 10000 (about 12 s each" in err
    assert not out.exists()


def test_out_is_a_folder(region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "ev.json"
    out.write_text("mine")
    rc, err = _run([str(region), "--mission", "m", "--out", str(out), "--force"], capsys)
    assert rc == 2 and f"--out {out}: is a file; give a folder" in err
    assert out.read_text() == "mine"
