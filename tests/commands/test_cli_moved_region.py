"""A computed region folder copied elsewhere is planned and evaluated from its new place,
with the original gone: region.json names its files relative to the region folder and
holds copies of the small inputs (vehicle, soil table), so nothing points back."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import REPO, computed_region

from ugvplan.cli import main
from ugvplan.io.files import write_table
from ugvplan.io.raster import read_dem
from ugvplan.workflow.config import check_config

START, GOAL = ["500015", "4000015"], ["500045", "4000045"]


def _project(root: Path, hmmwv, soils) -> Path:
    """``root/data/flat.tif`` and ``root/results/flat`` as the workflow leaves them: the
    graph and costs (conftest.computed_region), observers.parquet, region.json with its
    inputs/ and one planned mission ``m``; the region folder is returned."""
    (root / "results" / "flat").mkdir(parents=True)
    region = computed_region(root / "results" / "flat", hmmwv, soils)
    (root / "data").mkdir()
    dem = (region / "flat.tif").rename(root / "data" / "flat.tif")
    (root / "data" / "observers.csv").write_text("name,x,y,height_m\nw,500005.5,4000030.5,2.0\n")
    config = {
        "results": "results",
        "regions": {
            "flat": {
                "dem": "data/flat.tif",
                "bounds": [500000, 4000000, 500060, 4000060],
                "spacing_m": 10,
                "soil": {"class": "GF"},
                "dem_error": {"rmse_m": 0.3, "corr_length_m": 5},
                "members": 1,
                "observers": {"file": "data/observers.csv"},
                "missions": {"m": {"start": [500015, 4000015], "goal": [500045, 4000045]}},
                "evaluation": {"realizations": 3},
            }
        },
    }
    # the workflow's working directory is root; the default vehicle and soil table are
    # the repository's (check_config's fallback)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        s = check_config(config, REPO / "config" / "schema.yaml", fallback=REPO)["flat"]
        obs = s.observers.load_fixed(read_dem(dem), tuple(s.box), file=s.observers.fixed)
        write_table(obs, region / "observers.parquet")
        s.write(region / "region.json")
    return region


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 0, err
    return err


def test_a_copied_region_plans_and_evaluates_with_the_original_gone(
    tmp_path: Path, hmmwv, soils, capsys: pytest.CaptureFixture[str]
) -> None:
    original = _project(tmp_path / "original", hmmwv, soils)
    region_json = json.loads((original / "region.json").read_text())
    assert region_json["dem"] == "../../data/flat.tif"
    assert region_json["vehicle"] == "inputs/vehicle.yaml"
    assert not [v for v in json.dumps(region_json).split('"') if v.startswith("/")]
    points = ["--start", *START, "--goal", *GOAL]
    (original / "plans").mkdir()
    _run(["plan", str(original), *points, "--out", str(original / "plans" / "m")], capsys)
    evaluate = ["evaluate", "--mission", "m", "--realizations", "3"]
    _run([evaluate[0], str(original), *evaluate[1:], "--out", str(tmp_path / "e0")], capsys)

    # the results and the DEM copied together (as a project folder) to a deeper place
    moved_root = tmp_path / "another" / "place"
    shutil.copytree(tmp_path / "original", moved_root)
    (tmp_path / "original").rename(tmp_path / "gone")
    moved = moved_root / "results" / "flat"
    _run(["plan", str(moved), *points, "--out", str(tmp_path / "p")], capsys)
    assert (tmp_path / "p" / "profile.png").exists()  # the DEM was found (relative)
    planned = json.loads((tmp_path / "p" / "summary.json").read_text())
    workflow = json.loads((moved / "plans" / "m" / "summary.json").read_text())
    assert planned["sf_cost"] == pytest.approx(workflow["sf_cost"], rel=1e-12)
    _run([evaluate[0], str(moved), *evaluate[1:], "--out", str(tmp_path / "e")], capsys)
    before = json.loads((tmp_path / "e0" / "evaluation.json").read_text())
    after = json.loads((tmp_path / "e" / "evaluation.json").read_text())
    assert after == before

    # the region folder alone: the DEM, left behind, is given with --dem
    alone = tmp_path / "alone" / "flat"
    shutil.copytree(moved, alone)
    shutil.rmtree(tmp_path / "another")
    dem = ["--dem", str(tmp_path / "gone" / "data" / "flat.tif")]
    out = tmp_path / "e2"
    assert main([evaluate[0], str(alone), *evaluate[1:], "--out", str(out)]) == 2
    assert "--dem" in capsys.readouterr().err
    _run([evaluate[0], str(alone), *evaluate[1:], *dem, "--out", str(out)], capsys)
    assert json.loads((out / "evaluation.json").read_text()) == before
