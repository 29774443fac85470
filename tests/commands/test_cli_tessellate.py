"""The ``ugvplan tessellate`` command."""

from __future__ import annotations

import geopandas as gpd
import pandas as pd
import pytest
from conftest import DATA

from ugvplan.cli import main
from ugvplan.commands import tessellate as cmd

DEM = DATA / "mn_lidar_dem_1m.tif"
# A 200 m x 200 m box in the middle of the 400 m x 400 m DEM (EPSG:26915).
BBOX = ["429352.3", "5150585.4", "429552.3", "5150785.4"]


def test_tessellate_command_writes_the_graph(tmp_path, capsys):
    out = tmp_path / "grid"
    rc = main(
        [
            "tessellate",
            str(DEM),
            "--out",
            str(out),
            "--bbox",
            *BBOX,
            "--spacing",
            "10",
            "--soil",
            "SM",
        ]
    )
    assert rc == 0
    cells = gpd.read_parquet(out / "cells.parquet")
    links = pd.read_parquet(out / "links.parquet")
    man = pd.read_parquet(out / "maneuvers.parquet")
    # 40 000 m² / 86.6 m² = 462 hexagons at most; the box edges cut part rows/columns.
    assert 400 <= len(cells) <= 462
    assert cells.crs.to_epsg() == 26915
    assert (cells["soil"] == "SF").all()  # USCS SM → class SF
    assert set(links["ring"]) == {1, 2} and set(links["length_m"].round(6)) == {10.0, 17.320508}
    assert man["turn_deg"].max() == 90.0
    assert (
        f"{len(cells)} cells, {len(links)} links, {len(man)} maneuvers" in capsys.readouterr().out
    )


def test_tessellate_command_6_connected(tmp_path):
    out = tmp_path / "g6"
    rc = main(
        [
            "tessellate",
            str(DEM),
            "--out",
            str(out),
            "--bbox",
            *BBOX,
            "--spacing",
            "10",
            "--connectivity",
            "6",
            "--max-turn",
            "60",
        ]
    )
    assert rc == 0
    links = pd.read_parquet(out / "links.parquet")
    man = pd.read_parquet(out / "maneuvers.parquet")
    assert set(links["ring"]) == {1}
    assert set(man["turn_deg"]) == {0.0, 60.0}


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--bbox", "0", "0", "10", "10"], "does not overlap the DEM"),
        (["--spacing", "0.2"], "smaller than half the DEM resolution"),
        (["--soil", "LAVA"], "unknown soil class 'LAVA'"),
        (["--soil-file", "nowhere.gpkg", "--soil-field", "x"], "nowhere.gpkg: soil file not found"),
        (["--soil-field", "x"], "--soil-field needs --soil-file"),
    ],
)
def test_tessellate_command_bad_input_exits_2(tmp_path, capsys, extra, message):
    rc = main(["tessellate", str(DEM), "--out", str(tmp_path / "o"), *extra])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("ugvplan tessellate: error: ") and message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "cells.parquet").exists()


def test_soil_codes_parser():
    assert cmd._soil_codes("1=ML, 2=SM") == {1: "ML", 2: "SM"}
    assert cmd._soil_codes(None) is None
    with pytest.raises(ValueError, match="CODE=CLASS"):
        cmd._soil_codes("1:ML")


def test_tessellate_out_checks_before_the_work(tmp_path, capsys):
    def run(out, *extra):
        rc = main(["tessellate", str(DEM), "--out", str(out), "--bbox", *BBOX, *extra])
        return rc, capsys.readouterr().err

    rc, err = run(tmp_path / "nope" / "grid")
    assert rc == 2 and f"folder {tmp_path / 'nope'} does not exist; create it first" in err
    assert not (tmp_path / "nope").exists()
    a_file = tmp_path / "grid.txt"
    a_file.write_text("mine")
    rc, err = run(a_file)  # was a FileExistsError traceback
    assert rc == 2 and "is a file, not a folder" in err and "--force" in err
    assert len(err.strip().splitlines()) == 1 and a_file.read_text() == "mine"
    grid = tmp_path / "grid"
    grid.mkdir()
    (grid / "cells.parquet").write_text("the workflow's")
    rc, err = run(grid)
    assert rc == 2 and f"{grid / 'cells.parquet'} exists; pass --force" in err
    assert (grid / "cells.parquet").read_text() == "the workflow's"
    rc, _ = run(a_file, "--spacing", "20", "--force")
    assert rc == 0 and (a_file / "cells.parquet").exists()
