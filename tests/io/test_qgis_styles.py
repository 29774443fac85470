"""QGIS styles stored in the GeoPackages (ugvplan.io.qgis_styles, files.add_layer_styles)."""

import sqlite3
import xml.etree.ElementTree as ET

import geopandas as gpd
import numpy as np
import pandas as pd
import pyogrio
import pytest
import shapely

from ugvplan.io.files import add_layer_styles, write_layers
from ugvplan.io.qgis_styles import cell_styles, hyperpath_styles


def _layers():
    cells = gpd.GeoDataFrame(
        {"cell": [0, 1], "p_any": [0.1, 0.7], "status": np.array([0, 3], np.int8)},
        geometry=[shapely.box(0, 0, 1, 1), shapely.box(1, 0, 2, 1)],
        crs="EPSG:32611",
    )
    links = gpd.GeoDataFrame(
        {"P": [0.3, 1.0]},
        geometry=[shapely.LineString([(0, 0), (1, 1)]), shapely.LineString([(1, 1), (2, 0)])],
        crs="EPSG:32611",
    )
    route = gpd.GeoDataFrame(
        {"probability": [0.3]}, geometry=[shapely.LineString([(0, 0), (2, 0)])], crs="EPSG:32611"
    )
    return {"cells": cells, "hyperpath_links": links, "most_likely_route": route}


def test_every_style_is_qml():
    styles = {"cells": cell_styles(), **hyperpath_styles()}
    for entries in styles.values():
        for _, qml, _ in entries:
            root = ET.fromstring(qml.split("\n", 1)[1])  # after the DOCTYPE line
            assert root.tag == "qgis"
            renderer = root.find("renderer-v2")
            assert renderer is not None and renderer.find("symbols/symbol/layer") is not None
    links = ET.fromstring(styles["hyperpath_links"][0][1].split("\n", 1)[1]).find("renderer-v2")
    assert links.get("type") == "graduatedSymbol" and links.get("attr") == "P"
    widths = [float(p.get("v")) for p in links.iter("prop") if p.get("k") == "line_width"]
    assert widths == sorted(widths) and len(widths) == len(links.findall("ranges/range"))
    status = ET.fromstring(styles["cells"][1][1].split("\n", 1)[1]).find("renderer-v2")
    assert status.get("type") == "categorizedSymbol"
    assert [c.get("value") for c in status.iter("category")] == ["0", "1", "2", "3", "4"]


def test_styles_are_stored_and_the_layers_read_unchanged(tmp_path):
    layers = _layers()
    path = tmp_path / "out.gpkg"
    styles = {"cells": cell_styles(), **hyperpath_styles(), "absent": []}
    write_layers(layers, path, styles=styles)
    assert [p.name for p in tmp_path.iterdir()] == ["out.gpkg"]
    with sqlite3.connect(path) as db:
        rows = db.execute(
            "SELECT f_table_name, f_geometry_column, styleName, styleQML, useAsDefault "
            "FROM layer_styles"
        ).fetchall()
        kind = db.execute(
            "SELECT data_type FROM gpkg_contents WHERE table_name = 'layer_styles'"
        ).fetchone()
    assert kind == ("attributes",)
    table = pd.DataFrame(rows, columns=["layer", "geom", "name", "qml", "default"])
    assert table.groupby("layer")["default"].sum().to_dict() == {
        "cells": 1,
        "hyperpath_links": 1,
        "most_likely_route": 1,
    }
    assert (table["geom"] == "geometry").all() or (table["geom"] == "geom").all()
    for name, gdf in layers.items():
        back = gpd.read_file(path, layer=name)
        pd.testing.assert_frame_equal(
            pd.DataFrame(back.drop(columns="geometry")),
            pd.DataFrame(gdf.drop(columns="geometry")),
            check_dtype=False,
        )
        assert back.geometry.equals(gdf.geometry)
        assert back.crs == gdf.crs
    names = {n for n, _ in pyogrio.list_layers(path)}
    assert set(layers) <= names <= set(layers) | {"layer_styles"}
    # re-styling replaces a layer's styles
    add_layer_styles(path, {"cells": cell_styles()[:1]})
    with sqlite3.connect(path) as db:
        n = db.execute("SELECT count(*) FROM layer_styles WHERE f_table_name='cells'").fetchone()
    assert n == (1,)


def test_bad_styles_are_refused(tmp_path):
    path = tmp_path / "out.gpkg"
    write_layers(_layers(), path)
    with pytest.raises(ValueError, match="no layer"):
        add_layer_styles(path, {"nope": cell_styles()})
    two = [(n, q, True) for n, q, _ in cell_styles()]
    with pytest.raises(ValueError, match="more than one default"):
        add_layer_styles(path, {"cells": two})
