"""Tests of the soil polygons' checks: a layer that misses the cells names its CRS."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely
from conftest import SOILS, write_raw_geojson
from pyproj import CRS

from ugvplan.errors import InputError
from ugvplan.terrain.soilmap import assign_soil

UTM = CRS.from_epsg(32611)
X = np.array([500_100.0, 500_200.0, 500_300.0])
Y = np.array([4_000_100.0, 4_000_200.0, 4_000_100.0])
AREA = shapely.box(500_000, 4_000_000, 500_400, 4_000_300)


def test_soil_polygons_in_metres_without_crs_member_are_an_error(tmp_path):
    gj = write_raw_geojson(tmp_path / "soil.geojson", [AREA], [{"uscs": "GW"}])
    with pytest.raises(InputError) as err:
        assign_soil(X, Y, UTM, SOILS, gj, soil_field="uscs")
    msg = str(err.value)
    assert msg.startswith(f"{gj}: the soil layer") and "GeoJSON's default" in msg


def test_soil_polygons_labelled_with_the_wrong_zone_are_an_error(tmp_path):
    path = tmp_path / "soil.gpkg"
    gpd.GeoDataFrame({"uscs": ["GW"]}, geometry=[AREA], crs="EPSG:32612").to_file(path)
    with pytest.raises(InputError, match=r"soil\.gpkg: .*does not overlap the cells.*label"):
        assign_soil(X, Y, UTM, SOILS, path, soil_field="uscs")
    gpd.GeoDataFrame({"uscs": ["GW"]}, geometry=[AREA], crs=UTM).to_file(path)
    codes = assign_soil(X, Y, UTM, SOILS, path, soil_field="uscs")
    assert (codes == SOILS.code("GW")).all()
