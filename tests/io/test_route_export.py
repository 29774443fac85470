"""Tests of the route exports: GPX, KML and the waypoint CSV."""

from __future__ import annotations

import gpxpy
import numpy as np
import pandas as pd
import pyogrio
import pytest
import shapely
from pyproj import Transformer

from ugvplan.errors import InputError
from ugvplan.io.route_export import (
    ExportRoute,
    waypoints,
    write_gpx,
    write_kml,
    write_waypoints_csv,
)

CRS = "EPSG:32611"
TO_LL = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True)


def routes():
    a = ExportRoute(
        "sw_to_ne",
        np.array(
            [
                [394_726.0, 3_797_415.0],
                [394_726.0, 3_797_445.0],
                [394_752.0, 3_797_460.0],
                [394_804.0, 3_797_460.0],
            ]
        ),
        np.array([0.0, 4.0, 9.5, 20.25]),
        description="risk-averse, 40 members <test & check>",
    )
    b = ExportRoute("w_to_e", [[395_000.0, 3_798_000.0], [395_100.0, 3_798_010.0]], [0.0, 30.0])
    return [a, b]


def test_gpx_round_trip(tmp_path):
    write_gpx(routes(), CRS, tmp_path / "routes.gpx")
    text = (tmp_path / "routes.gpx").read_text()
    assert 'version="1.1"' in text and "<rte>" in text and 'creator="ugvplan"' in text
    gpx = gpxpy.parse(text)
    assert [r.name for r in gpx.routes] == ["sw_to_ne", "w_to_e"]
    assert gpx.routes[0].description == "risk-averse, 40 members <test & check>"
    for route, rte in zip(routes(), gpx.routes, strict=True):
        lon, lat = TO_LL.transform(route.xy[:, 0], route.xy[:, 1])
        got = np.array([[p.longitude, p.latitude] for p in rte.points])
        np.testing.assert_allclose(got, np.c_[lon, lat], atol=1e-6, rtol=0)
        times = [float(p.comment.removeprefix("time_s=")) for p in rte.points]
        np.testing.assert_allclose(times, route.time_s, atol=0.05)
        assert [p.name for p in rte.points] == [str(i) for i in range(len(route.xy))]
    assert not gpx.tracks and not gpx.waypoints
    assert [p.name for p in tmp_path.iterdir()] == ["routes.gpx"]  # no temporary left


def test_kml_round_trip(tmp_path):
    write_kml(routes(), CRS, tmp_path / "routes.kml")
    df = pyogrio.read_dataframe(tmp_path / "routes.kml")
    assert list(df["Name"]) == ["sw_to_ne", "w_to_e"]
    # GDAL reads KML with LIBKML when it has it ("description"), else KML ("Description").
    desc = df["description"] if "description" in df else df["Description"]
    assert desc.iloc[0] == "risk-averse, 40 members <test & check>"
    assert list(df.geometry.geom_type) == ["LineString", "LineString"]
    for route, geom in zip(routes(), df.geometry, strict=True):
        lon, lat = TO_LL.transform(route.xy[:, 0], route.xy[:, 1])
        got = shapely.get_coordinates(geom)
        np.testing.assert_allclose(got, np.c_[lon, lat], atol=1e-6, rtol=0)
    assert pyogrio.list_layers(tmp_path / "routes.kml")[0][0] == "routes"
    extra = pyogrio.read_dataframe(tmp_path / "routes.kml", columns=["length_m", "duration_s"])
    np.testing.assert_allclose(extra["duration_s"].astype(float), [20.2, 30.0], atol=0.06)
    np.testing.assert_allclose(
        extra["length_m"].astype(float), [r.length_m for r in routes()], atol=0.06
    )


def test_waypoints_of_an_l_shaped_route(tmp_path):
    # North 300 m in 30 s, then east 200 m in 40 s.
    route = ExportRoute("L", [[1000.0, 2000.0], [1000.0, 2300.0], [1200.0, 2300.0]], [0, 30, 70])
    wp = waypoints(route)
    assert list(wp.columns) == ["x", "y", "z", "heading_deg", "speed_mps", "time_s"]
    np.testing.assert_allclose(wp["heading_deg"], [0.0, 90.0, 90.0])
    np.testing.assert_allclose(wp["speed_mps"], [10.0, 5.0, 0.0])
    np.testing.assert_allclose(wp["time_s"], [0, 30, 70])
    np.testing.assert_allclose(wp[["x", "y"]], route.xy)
    write_waypoints_csv(route, tmp_path / "L.csv")
    back = pd.read_csv(tmp_path / "L.csv")
    pd.testing.assert_frame_equal(back, wp, check_dtype=False)


def test_headings_cover_the_compass_and_speeds_are_leg_length_over_time():
    pts = [[0, 0], [0, -10], [-10, -10], [-10, 0], [-5, 5 * np.sqrt(3) + 0]]
    route = ExportRoute("loop", pts, [0, 1, 3, 7, 9])
    wp = waypoints(route)
    np.testing.assert_allclose(wp["heading_deg"], [180, 270, 0, 30, 30], atol=1e-9)
    assert ((wp["heading_deg"] >= 0) & (wp["heading_deg"] < 360)).all()
    np.testing.assert_allclose(wp["speed_mps"], [10, 5, 2.5, 5, 0])
    # A hex route with a ring-2 leg: 30 m at 0°, then √3·30 m at 30°.
    hexr = ExportRoute("hex", [[0, 0], [0, 30], [45, 30 + 15 * np.sqrt(3)]], [0, 3, 9])
    hw = waypoints(hexr)
    np.testing.assert_allclose(hw["heading_deg"], [0, 60, 60])
    np.testing.assert_allclose(hw["speed_mps"], [10, np.hypot(45, 15 * np.sqrt(3)) / 6, 0])
    # A repeated vertex keeps the previous heading.
    rep = waypoints(ExportRoute("rep", [[0, 0], [10, 0], [10, 0], [10, 10]], [0, 1, 2, 3]))
    np.testing.assert_allclose(rep["heading_deg"], [90, 90, 0, 0])
    rep2 = waypoints(ExportRoute("rep2", [[0, 0], [10, 0], [10, 0]], [0, 1, 2]))
    np.testing.assert_allclose(rep2["heading_deg"], [90, 90, 90])


def test_export_route_checks():
    with pytest.raises(InputError, match=r"route 'a': xy must have shape \(n, 2\) with n ≥ 2"):
        ExportRoute("a", [[0, 0]], [0])
    with pytest.raises(InputError, match="one value per vertex"):
        ExportRoute("a", [[0, 0], [1, 1]], [0, 1, 2])
    with pytest.raises(InputError, match="must start at 0"):
        ExportRoute("a", [[0, 0], [1, 1]], [5, 6])
    with pytest.raises(InputError, match="increase strictly"):
        ExportRoute("a", [[0, 0], [1, 1], [2, 2]], [0, 3, 3])
    with pytest.raises(InputError, match="finite"):
        ExportRoute("a", [[0, 0], [np.nan, 1]], [0, 1])
    r = ExportRoute("a", [[0, 0], [3, 4]], [0, 1])
    assert r.length_m == 5.0 and r.duration_s == 1.0
    with pytest.raises(ValueError, match="read-only"):
        r.xy[0, 0] = 1.0
    with pytest.raises(AttributeError):
        r.name = "b"


def test_writer_checks(tmp_path):
    with pytest.raises(InputError, match="no route"):
        write_gpx([], CRS, tmp_path / "x.gpx")
    r = ExportRoute("a", [[395_000, 3_798_000], [395_100, 3_798_000]], [0, 10])
    with pytest.raises(InputError, match="duplicate route names 'a'"):
        write_kml([r, r], CRS, tmp_path / "x.kml")
    assert not list(tmp_path.iterdir())


def test_gpx_carries_elevation_and_planned_times_from_the_epoch(tmp_path):
    from ugvplan.io.route_export import GPX_EPOCH

    a = routes()[0]
    z = np.array([512.25, 514.5, np.nan, 520.0])
    route = ExportRoute(a.name, a.xy, a.time_s, z=z)
    write_gpx([route], CRS, tmp_path / "routes.gpx")
    (rte,) = gpxpy.parse((tmp_path / "routes.gpx").read_text()).routes
    assert [p.elevation for p in rte.points] == [512.25, 514.5, None, 520.0]
    assert rte.points[0].time == GPX_EPOCH
    got = [(p.time - GPX_EPOCH).total_seconds() for p in rte.points]
    np.testing.assert_allclose(got, route.time_s, atol=1e-3)
    # without z no <ele>
    write_gpx([a], CRS, tmp_path / "plain.gpx")
    assert "<ele>" not in (tmp_path / "plain.gpx").read_text()


def test_waypoints_and_kml_carry_the_elevation(tmp_path):
    a = routes()[0]
    z = np.array([512.254, 514.5, 517.0, 520.0])
    route = ExportRoute(a.name, a.xy, a.time_s, z=z)
    write_waypoints_csv(route, tmp_path / "w.csv")
    df = pd.read_csv(tmp_path / "w.csv")
    assert list(df.columns) == ["x", "y", "z", "heading_deg", "speed_mps", "time_s"]
    np.testing.assert_allclose(df["z"], z, atol=0.005)
    assert waypoints(a)["z"].isna().all()
    write_kml([route], CRS, tmp_path / "r.kml")
    geom = pyogrio.read_dataframe(tmp_path / "r.kml").geometry.iloc[0]
    assert geom.has_z
    np.testing.assert_allclose(shapely.get_coordinates(geom, include_z=True)[:, 2], z)


def test_a_z_of_the_wrong_length_is_named():
    a = routes()[0]
    with pytest.raises(InputError, match="z must have one value per vertex"):
        ExportRoute(a.name, a.xy, a.time_s, z=[1.0, 2.0])
