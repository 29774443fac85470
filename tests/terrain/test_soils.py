"""Soil tables (ugvplan.terrain.soils): bad tables are named, NO-GO classes need no coefficients."""

from __future__ import annotations

from pathlib import Path

import pytest

from ugvplan.errors import InputError
from ugvplan.terrain.soils import load_soil_table


def _soil_csv(tmp_path: Path, row: str) -> Path:
    path = tmp_path / "soils.csv"
    path.write_text("soil,mu_dry,fr_dry,mu_wet,fr_wet,nogo_dry,nogo_wet\n" + row + "\n")
    return path


def test_bad_soil_table_missing_wet_coefficient(tmp_path):
    path = _soil_csv(tmp_path, "ML,0.65,0.04,,0.13,false,false")
    with pytest.raises(InputError) as err:
        load_soil_table(path)
    msg = str(err.value)
    assert str(path) in msg and "'ML'" in msg and "mu_wet" in msg and "nan" in msg


def test_bad_soil_table_class_without_coefficients(tmp_path):
    path = _soil_csv(tmp_path, "XX,,,,,false,false")
    with pytest.raises(InputError, match=r"soils\.csv.*'XX'.*mu_dry"):
        load_soil_table(path)


def test_bad_soil_table_missing_column(tmp_path):
    path = tmp_path / "soils.csv"
    path.write_text("soil,mu_dry,fr_dry,nogo_dry,nogo_wet\nML,0.6,0.04,false,false\n")
    with pytest.raises(InputError, match=r"soils\.csv.*mu_wet"):
        load_soil_table(path)


def test_nogo_class_needs_no_coefficients(tmp_path):
    table = load_soil_table(_soil_csv(tmp_path, "W,,,,,true,true"))
    assert table.nogo["dry"][0] and table.nogo["wet"][0]
