"""The ``ugvplan plan`` command: points given in the wrong form say so."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import computed_region

from ugvplan.cli import main


@pytest.fixture(scope="module")
def region(tmp_path_factory, hmmwv, soils) -> Path:
    return computed_region(tmp_path_factory.mktemp("region"), hmmwv, soils)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    rc = main(["plan", *argv])
    return rc, capsys.readouterr().err


UTM11 = "EPSG:32611 (WGS 84 / UTM zone 11N)"


@pytest.mark.parametrize(
    ("start", "says"),
    [
        # UTM numbers with --lonlat used to say "(inf, inf) is outside the region"
        (
            ["500015", "4000015"],
            "--start = (500015, 4000015) is not a longitude, latitude (|lon| <= 180, "
            f"|lat| <= 90): the coordinates are not lon/lat (projected, or swapped?); if they "
            f"are x, y in the region's CRS {UTM11}, drop --lonlat",
        ),
        (["-27", "0"], f"--start = (-27, 0) has no position in the DEM CRS {UTM11}"),
    ],
)
def test_lonlat_that_are_not_say_so(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], start, says
) -> None:
    argv = [str(region), "--start", *start, "--goal", "-117", "36.1", "--lonlat"]
    rc, err = _run([*argv, "--out", str(tmp_path / "p")], capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert says in err and "inf, inf) is outside" not in err
    assert not (tmp_path / "p").exists()


def test_the_same_points_as_x_y_plan(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(region), "--start", "500015", "4000015", "--goal", "500045", "4000045"]
    rc, err = _run([*argv, "--out", str(tmp_path / "p")], capsys)
    assert rc == 0, err
    assert (tmp_path / "p" / "summary.json").exists()


def test_via_points_and_several_goals_from_the_command_line(
    region: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    start = ["--start", "500010", "4000010"]
    argv = [str(region), *start, "--via", "500030", "4000050", "--goal", "500050", "4000010"]
    rc, err = _run([*argv, "--out", str(tmp_path / "via")], capsys)
    assert rc == 0, err
    s = json.loads((tmp_path / "via" / "summary.json").read_text())
    assert s["via_xy"] == [[500030.0, 4000050.0]] and len(s["legs"]) == 2
    goals = ["--goal", "500050", "4000050", "--goal", "500030", "4000020"]
    rc, err = _run([str(region), *start, *goals, "--out", str(tmp_path / "any")], capsys)
    assert rc == 0, err
    s = json.loads((tmp_path / "any" / "summary.json").read_text())
    assert s["goal_any_xy"] == [[500050.0, 4000050.0], [500030.0, 4000020.0]]
    assert s["goal_xy"] == [500030.0, 4000020.0]  # the nearer one is the cheaper
    rc, err = _run([*argv[:-3], "--via", "600000", "4000000", *argv[-3:],
                    "--out", str(tmp_path / "bad")], capsys)  # fmt: skip
    assert rc == 2 and "leg 2 (via[0] → via[1]): via[1]:" in err
    assert not (tmp_path / "bad").exists()
