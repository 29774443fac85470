"""Routes out to the vehicle and the mission planner: GPX, KML and a waypoint CSV.

A route is a polyline of cell centroids in the DEM's CRS with the cumulative planned time
at every vertex and, when known, the DEM's elevation there (:class:`ExportRoute`). The
writers:

* :func:`write_gpx` — GPX 1.1, one ``<rte>`` per route, ``<rtept lat lon>`` in WGS 84,
  the vertex number as ``<name>``, the elevation as ``<ele>``, the cumulative planned time
  as ``<cmt>time_s=…</cmt>`` and as ``<time>`` counted from :data:`GPX_EPOCH`;
* :func:`write_kml` — KML (GDAL's KML driver), one LineString placemark per route (with
  the elevations as z, clamped to the ground), with ``length_m`` and ``duration_s`` as
  extended data;
* :func:`write_waypoints_csv` — the :func:`waypoints` table: position, elevation, heading
  and planned speed of every leg, cumulative time.

Every writer writes to a temporary name and renames it at the end
(:func:`ugvplan.io.files.atomic_path`).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import geopandas as gpd
import gpxpy
import gpxpy.gpx
import numpy as np
import pandas as pd
import shapely
from pyproj import CRS, Transformer

from ugvplan.errors import InputError
from ugvplan.io.files import atomic_path

#: Creator attribute of the GPX files.
GPX_CREATOR = "ugvplan"

#: The clock time of a route's first point in GPX ``<time>``: GPX times are absolute
#: (UTC), and a plan has no departure time, so the planned times are written from this
#: fixed, obviously artificial epoch; ``<time>`` minus the first point's is the planned
#: time (also in ``<cmt>``).
GPX_EPOCH = dt.datetime(2000, 1, 1, tzinfo=dt.UTC)


@dataclass(frozen=True, eq=False)
class ExportRoute:
    """One planned route, ready to export.

    Attributes
    ----------
    name : str
        Route name (mission name, say ``sw_to_ne``), written as the GPX/KML name.
    xy : ndarray of float64, shape (n, 2)
        Vertices (cell centroids) in the DEM's CRS, n ≥ 2.
    time_s : ndarray of float64, shape (n,)
        Cumulative planned time at each vertex in seconds, 0 at the first vertex and
        strictly increasing.
    description : str
        Free text (KML description, GPX ``<desc>``).
    z : ndarray of float64, shape (n,), optional
        Elevation of each vertex in metres (the DEM there; NaN where it has nodata).

    Raises
    ------
    InputError
        Wrong shapes, fewer than two vertices, non-finite values, a first time other than
        0, or times that do not increase.
    """

    name: str
    xy: np.ndarray
    time_s: np.ndarray
    description: str = ""
    z: np.ndarray | None = None

    def __post_init__(self) -> None:
        xy = np.array(self.xy, dtype=np.float64)
        t = np.array(self.time_s, dtype=np.float64)
        where = f"route {self.name!r}"
        if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 2:
            raise InputError(f"{where}: xy must have shape (n, 2) with n ≥ 2, got {xy.shape}")
        if t.shape != (xy.shape[0],):
            raise InputError(
                f"{where}: time_s must have one value per vertex ({xy.shape[0]}), got {t.shape}"
            )
        if not (np.isfinite(xy).all() and np.isfinite(t).all()):
            raise InputError(f"{where}: xy and time_s must be finite")
        if t[0] != 0:
            raise InputError(f"{where}: time_s is cumulative and must start at 0, got {t[0]}")
        if not (np.diff(t) > 0).all():
            raise InputError(f"{where}: time_s must increase strictly from vertex to vertex")
        if self.z is not None:
            z = np.array(self.z, dtype=np.float64)
            if z.shape != t.shape:
                raise InputError(
                    f"{where}: z must have one value per vertex ({xy.shape[0]}), got {z.shape}"
                )
            z.setflags(write=False)
            object.__setattr__(self, "z", z)
        xy.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "time_s", t)

    @property
    def length_m(self) -> float:
        """Length of the polyline in metres (in the DEM's CRS)."""
        return float(np.hypot(*np.diff(self.xy, axis=0).T).sum())

    @property
    def duration_s(self) -> float:
        """Planned time of the whole route."""
        return float(self.time_s[-1])


def _lonlat(xy: np.ndarray, crs: Any) -> tuple[np.ndarray, np.ndarray]:
    tr = Transformer.from_crs(CRS.from_user_input(crs), CRS.from_epsg(4326), always_xy=True)
    lon, lat = tr.transform(xy[:, 0], xy[:, 1])
    return np.asarray(lon), np.asarray(lat)


def _check_routes(routes: Iterable[ExportRoute]) -> list[ExportRoute]:
    routes = list(routes)
    if not routes:
        raise InputError("export: no route to write")
    names = [r.name for r in routes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"export: duplicate route names {', '.join(map(repr, dup))}")
    return routes


def write_gpx(routes: list[ExportRoute], crs: Any, path: str | Path) -> None:
    """Write routes as GPX 1.1 ``<rte>`` elements with WGS 84 route points.

    Each route point has ``lat``/``lon`` (reprojected from ``crs``), ``<name>`` = its
    vertex number (0, 1, …), ``<ele>`` = the route's ``z`` (metres, 0.01 m; left out
    without ``z`` or where it is NaN), ``<cmt>time_s=T</cmt>`` with T the cumulative
    planned time in seconds (0.1 s) and ``<time>`` = :data:`GPX_EPOCH` + T (to the
    millisecond). The route has ``<name>``, ``<desc>`` (the description) and
    ``<number>`` (1, 2, …).

    Parameters
    ----------
    routes : list of ExportRoute
    crs : CRS-like
        The CRS of the routes' ``xy`` (the DEM's).
    path : str or Path
        The ``.gpx`` file to write.
    """
    routes = _check_routes(routes)
    gpx = gpxpy.gpx.GPX()
    gpx.creator = GPX_CREATOR
    for k, route in enumerate(routes, start=1):
        lon, lat = _lonlat(route.xy, crs)
        rte = gpxpy.gpx.GPXRoute(name=route.name, description=route.description or None)
        rte.number = k
        z = route.z if route.z is not None else np.full(len(lat), np.nan)
        for i, (la, lo, t, ele) in enumerate(zip(lat, lon, route.time_s, z, strict=True)):
            pt = gpxpy.gpx.GPXRoutePoint(
                latitude=float(la),
                longitude=float(lo),
                elevation=round(float(ele), 2) if np.isfinite(ele) else None,
                time=GPX_EPOCH + dt.timedelta(milliseconds=round(1000 * float(t))),
                name=str(i),
            )
            pt.comment = f"time_s={t:.1f}"
            rte.points.append(pt)
        gpx.routes.append(rte)
    xml = gpx.to_xml(version="1.1")
    with atomic_path(path) as tmp:
        tmp.write_text(xml, encoding="utf-8")


def write_kml(routes: list[ExportRoute], crs: Any, path: str | Path) -> None:
    """Write routes as KML, one LineString placemark per route, via GDAL's KML driver.

    Placemark ``name`` = route name, ``description`` = its description, extended data
    ``length_m`` and ``duration_s``; coordinates in WGS 84 longitude, latitude and, when
    the route has a finite ``z`` at every vertex, its elevation (KML's default altitude
    mode, clamped to the ground: viewers drape the line on their terrain).

    Parameters
    ----------
    routes : list of ExportRoute
    crs : CRS-like
        The CRS of the routes' ``xy`` (the DEM's).
    path : str or Path
        The ``.kml`` file to write.
    """
    routes = _check_routes(routes)
    gdf = gpd.GeoDataFrame(
        {
            "Name": [r.name for r in routes],
            "Description": [r.description for r in routes],
            "length_m": [round(r.length_m, 1) for r in routes],
            "duration_s": [round(r.duration_s, 1) for r in routes],
        },
        geometry=[shapely.LineString(_xyz(r)) for r in routes],
        crs=CRS.from_user_input(crs),
    ).to_crs("EPSG:4326")
    with atomic_path(path) as tmp:
        gdf.to_file(tmp, driver="KML", engine="pyogrio", layer=Path(path).stem)


def _xyz(route: ExportRoute) -> np.ndarray:
    """The vertices with their elevation when every one is known, else x, y."""
    if route.z is None or not np.isfinite(route.z).all():
        return route.xy
    return np.column_stack([route.xy, route.z])


def waypoints(route: ExportRoute) -> pd.DataFrame:
    """The route as a waypoint table for the vehicle.

    Columns
    -------
    x, y : float
        Vertex in the DEM's CRS.
    z : float
        Elevation of the vertex in metres (the route's ``z``: the DEM at the vertex; NaN
        when unknown).
    heading_deg : float
        Compass bearing of the leg leaving the vertex, clockwise from grid north (the
        CRS's +y axis), in [0, 360). The last vertex repeats the previous heading; a
        zero-length leg takes the heading of the leg before it (of the first leg with a
        length, at the start).
    speed_mps : float
        Planned speed on the leg leaving the vertex: leg length / leg time; 0 at the last
        vertex.
    time_s : float
        Cumulative planned time at the vertex.
    """
    xy = route.xy
    d = np.diff(xy, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    dt = np.diff(route.time_s)
    heading: np.ndarray = np.degrees(np.arctan2(d[:, 0], d[:, 1])) % 360.0
    heading = np.where(heading >= 360.0, 0.0, heading)
    filled = pd.Series(np.where(length > 0, heading, np.nan)).ffill().bfill().fillna(0.0)
    heading = filled.to_numpy()
    return pd.DataFrame(
        {
            "x": xy[:, 0],
            "y": xy[:, 1],
            "z": route.z if route.z is not None else np.full(len(xy), np.nan),
            "heading_deg": np.append(heading, heading[-1]),
            "speed_mps": np.append(length / dt, 0.0),
            "time_s": route.time_s,
        }
    )


def write_waypoints_csv(route: ExportRoute, path: str | Path) -> None:
    """Write :func:`waypoints` of one route as CSV (columns ``x, y, z, heading_deg,
    speed_mps, time_s``; x, y to the millimetre, z to the centimetre (empty when unknown),
    the rest to 3 decimals)."""
    df = waypoints(route)
    with atomic_path(path) as tmp:
        df.round({"x": 3, "y": 3, "z": 2, "heading_deg": 3, "speed_mps": 3, "time_s": 3}).to_csv(
            tmp, index=False
        )
