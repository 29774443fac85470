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


def test_soil_messages_name_the_config_keys_in_a_workflow_run(tmp_path):
    """A polygon layer without a class field, without a CRS (a Shapefile without .prj) or
    not covering the cells: the fix names the flag on the command line, the region's key
    in a workflow run."""
    from ugvplan.terrain.soilmap import SoilKeys

    keys = SoilKeys.config("tiny")
    path = tmp_path / "soil.gpkg"
    gpd.GeoDataFrame({"uscs": ["GW"]}, geometry=[AREA], crs=UTM).to_file(path)
    with pytest.raises(
        InputError, match=r"column with regions\.tiny\.soil\.field; fields are uscs"
    ):
        assign_soil(X, Y, UTM, SOILS, path, keys=keys)
    with pytest.raises(InputError, match="column with --soil-field FIELD; fields are uscs"):
        assign_soil(X, Y, UTM, SOILS, path)
    shp = tmp_path / "soil.shp"
    gpd.GeoDataFrame({"uscs": ["GW"]}, geometry=[AREA]).to_file(shp)
    with pytest.raises(InputError) as err:
        assign_soil(X, Y, UTM, SOILS, shp, soil_field="uscs", keys=keys)
    msg = str(err.value)
    assert msg.startswith(f"{shp}: the soil layer has no CRS; assign one (ogr2ogr -a_srs")
    assert msg.endswith("or give one class with regions.tiny.soil.class") and "--" not in msg
    small = tmp_path / "small.gpkg"
    part = shapely.box(500_000, 4_000_000, 500_150, 4_000_300)
    gpd.GeoDataFrame({"uscs": ["GW"]}, geometry=[part], crs=UTM).to_file(small)
    with pytest.raises(InputError, match=r"give one class with regions\.tiny\.soil\.class$"):
        assign_soil(X, Y, UTM, SOILS, small, soil_field="uscs", keys=keys)
