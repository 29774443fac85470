"""Offline interactive maps (HTML): a mission's hyperpath and a region's results.

Each map is one self-contained HTML file: Leaflet (vendored under ``assets/leaflet/``,
BSD-2-Clause), the map's data as GeoJSON in a JSON ``<script>`` and its images as PNG data
URIs are all inlined, so it opens from disk without a network (no CDN, no tile server).

Leaflet draws in Web Mercator on lon/lat coordinates: the vectors are reprojected from
the region's projected CRS to EPSG:4326 (coordinates rounded to 6 decimals, about 0.1 m)
and the rasters (the DEM's hillshade, the per-cell rasters of ``maps/*.tif``) are warped
to EPSG:3857, where an ``L.imageOverlay`` is placed exactly.

* :func:`mission_map` — the hillshade, the visibility risk, no-go areas, roads,
  observers with their sectors, the hyperpath's links (width and colour by P, a popup per
  link with P, C, D, p_block, p, the arc cost and the label), the most-likely route, the
  hyperpath's links off that route, the next likeliest routes, the baselines, start and
  goal; :func:`write_mission_map` reads them from a plan folder and the region's files.
* :func:`region_map` — the hillshade, risk, speed and passability rasters, no-go areas,
  roads, observers and candidate posts or areas; :func:`write_region_map`.

Both have a layer control, a legend and a scale bar. Opened with the URL hash ``#test``,
a map opens the popup of the likeliest hyperpath link and writes a JSON report (layers,
popup text, page errors) into ``<pre id="test-report">`` (what the browser test reads).
"""

from __future__ import annotations

import base64
import io
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import geopandas as gpd
import numpy as np
import pandas as pd
import shapely
from matplotlib import colormaps
from matplotlib.colors import LightSource, to_hex
from PIL import Image

from ugvplan.figures.maps import MEASURE_TITLES, NO_GO_COLOUR, STATUS_COLOURS, STATUS_LABELS
from ugvplan.io.files import atomic_path
from ugvplan.io.raster import Dem, read_dem

if TYPE_CHECKING:
    from affine import Affine
    from pyproj import CRS

    from ugvplan.models.observers import Candidates

#: Decimals of the lon/lat coordinates (1e-6 degree: about 0.1 m).
DIGITS = 6
#: Longest side (pixels) of the hillshade image; the DEM is upsampled up to it.
HILLSHADE_PIXELS = 1200
#: Longest side (pixels) of a per-cell raster image (nearest-neighbour, crisp cells).
RASTER_PIXELS = 900

OBSERVER_COLOUR = "#1f4fff"
CANDIDATE_COLOUR = "#0b6e4f"
ROAD_COLOUR = "#8c510a"
START_COLOUR, VIA_COLOUR, GOAL_COLOUR = "#1a9641", "#fdae61", "#d7191c"
#: The baselines of a plan folder's hyperpath.gpkg: label, colour, dash pattern.
BASELINES = {
    "fastest_C": ("fastest on C (every arc)", "#00a0ff", "8 5"),
    "fastest_C_allowed": ("fastest on C (allowed arcs)", "#9c27b0", "2 5"),
    "fastest_C_plus_D": ("fastest on C + D (allowed arcs)", "#ff8c00", "1 4"),
}
ALTERNATIVE_COLOURS = ("#e7298a", "#66a61e", "#e6ab02")

LINK_FIELDS = [
    ["link", "link"],
    ["P", "P: probability the link is driven"],
    ["C_s", "C: undelayed time into it (s)"],
    ["D_s", "D: maximum delay (s)"],
    ["p_block", "p_block: blocking probability"],
    ["p_seen", "p: probability of being seen"],
    ["cost_s", "planner's arc cost (s)"],
    ["label_s", "label u: expected cost to the goal (s)"],
    ["on_route", "on the most-likely route"],
]
ROUTE_FIELDS = [
    ["probability", "probability of being driven"],
    ["length_m", "length (m)"],
    ["time_s", "planned time (s)"],
    ["worst_time_s", "worst-case time (s)"],
    ["exposure_s", "exposure (s)"],
    ["risk_max", "maximum risk"],
    ["p_blocked", "probability of being blocked"],
    ["description", "description"],
]
OBSERVER_FIELDS = [
    ["observer", "observer"],
    ["height_m", "height above ground (m)"],
    ["z_ground", "ground elevation (m)"],
    ["max_range_m", "range (m)"],
    ["azimuth_deg", "azimuth (°, clockwise from north)"],
    ["fov_deg", "field of view (°)"],
]


@dataclass(frozen=True)
class Overlay:
    """A raster image placed on the map.

    Attributes
    ----------
    url : str
        The PNG as a ``data:`` URI.
    bounds : list
        ``[[south, west], [north, east]]`` in degrees (the image's EPSG:3857 extent).
    """

    url: str
    bounds: list


# ----------------------------------------------------------------------------- rasters
def _png_uri(pixels: np.ndarray) -> str:
    """A (rows, cols) grey, (rows, cols, 2) grey + alpha or (rows, cols, 4) RGBA uint8
    array as a PNG data URI (zlib's default level: ``optimize`` saves ~10 % at 10 times
    the time)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def warp_to_mercator(
    values: np.ndarray,
    transform: Affine,
    crs: CRS | str,
    max_pixels: int,
    resampling: str = "nearest",
) -> tuple[np.ndarray, list]:
    """Warp a raster to EPSG:3857, upsampled so its longest side is up to ``max_pixels``.

    Parameters
    ----------
    values : ndarray, shape (rows, cols)
        Float values, NaN where there is no data.
    transform : affine.Affine
        Its pixel → map transform.
    crs : pyproj.CRS or str
        Its CRS.
    max_pixels : int
        Longest side of the result; the raster is never downsampled below its own size
        (nor upsampled more than 8 times).
    resampling : str
        A :class:`rasterio.enums.Resampling` name: ``nearest`` for per-cell values,
        ``bilinear`` for a hillshade.

    Returns
    -------
    ndarray, list
        The warped float32 values (NaN outside) and their ``[[south, west], [north,
        east]]`` bounds in degrees.
    """
    from pyproj import Transformer
    from rasterio.crs import CRS as RioCRS
    from rasterio.enums import Resampling
    from rasterio.transform import array_bounds
    from rasterio.warp import calculate_default_transform, reproject

    rows, cols = values.shape
    src_crs = RioCRS.from_user_input(crs)
    west, south, east, north = array_bounds(rows, cols, transform)
    _, w0, h0 = calculate_default_transform(
        src_crs, "EPSG:3857", cols, rows, west, south, east, north
    )
    scale = min(8.0, max(1.0, max_pixels / max(w0, h0)))
    w, h = max(1, round(w0 * scale)), max(1, round(h0 * scale))
    dst_transform, w, h = calculate_default_transform(
        src_crs, "EPSG:3857", cols, rows, west, south, east, north, dst_width=w, dst_height=h
    )
    out = np.full((h, w), np.nan, dtype=np.float32)
    reproject(
        np.asarray(values, dtype=np.float32),
        out,
        src_transform=transform,
        src_crs=src_crs,
        src_nodata=np.nan,
        dst_transform=dst_transform,
        dst_crs="EPSG:3857",
        dst_nodata=np.nan,
        resampling=Resampling[resampling],
    )
    x0, y0 = dst_transform @ (0, 0)
    x1, y1 = dst_transform @ (w, h)
    to_deg = Transformer.from_crs("EPSG:3857", "EPSG:4326", always_xy=True)
    lon0, lat0 = to_deg.transform(min(x0, x1), min(y0, y1))
    lon1, lat1 = to_deg.transform(max(x0, x1), max(y0, y1))
    return out, [[round(lat0, 7), round(lon0, 7)], [round(lat1, 7), round(lon1, 7)]]


def hillshade_overlay(dem: Dem, max_pixels: int = HILLSHADE_PIXELS) -> Overlay:
    """The DEM's grey hillshade (sun from the north-west, as the PNG maps) as an overlay;
    nodata pixels are transparent."""
    z = dem.z
    fill = np.where(np.isfinite(z), z, np.nanmean(z) if np.isfinite(z).any() else 0.0)
    shade = LightSource(azdeg=315, altdeg=45).hillshade(
        fill, vert_exag=1.0, dx=dem.res[0], dy=dem.res[1]
    )
    shade = np.where(np.isfinite(z), shade, np.nan)
    warped, bounds = warp_to_mercator(shade, dem.transform, dem.crs, max_pixels, "bilinear")
    ok = np.isfinite(warped)
    grey = np.clip(np.where(ok, warped, 0) * 255, 0, 255).astype(np.uint8)
    if ok.all():
        return Overlay(_png_uri(grey), bounds)
    return Overlay(_png_uri(np.dstack([grey, np.where(ok, 255, 0).astype(np.uint8)])), bounds)


def colour_overlay(
    values: np.ndarray,
    transform: Affine,
    crs: CRS | str,
    colours: list[str],
    vmin: float,
    vmax: float,
    max_pixels: int = RASTER_PIXELS,
) -> Overlay:
    """Per-cell values as an image: ``colours`` spread evenly over ``[vmin, vmax]`` (a
    class per colour for categories), NaN transparent; fully transparent colours (alpha
    0, e.g. ``#ffffff00``) stay transparent."""
    warped, bounds = warp_to_mercator(values, transform, crs, max_pixels)
    table = np.array(
        [
            [int(c[i : i + 2], 16) for i in (1, 3, 5)] + [int(c[7:9], 16) if len(c) > 7 else 255]
            for c in (to_hex(c, keep_alpha=True) for c in colours)
        ],
        dtype=np.uint8,
    )
    ok = np.isfinite(warped)
    t = (np.where(ok, warped, vmin) - vmin) / max(vmax - vmin, 1e-12)
    idx = np.clip(np.rint(t * (len(colours) - 1)), 0, len(colours) - 1).astype(np.intp)
    rgba = table[idx]
    rgba[~ok] = 0
    return Overlay(_png_uri(rgba), bounds)


def ramp(cmap: str, n: int = 11) -> list[str]:
    """``n`` colours of a matplotlib colormap, as hex strings (for images and legends)."""
    cm = colormaps[cmap]
    return [to_hex(cm(i / (n - 1))) for i in range(n)]


def _read_band(path: str | Path) -> tuple[np.ndarray, Affine, CRS]:
    """A one-band GeoTIFF as float64 with NaN at nodata, its transform and CRS."""
    import rasterio

    with rasterio.open(path) as src:
        a = src.read(1, masked=True).astype(np.float64)
        return np.ma.filled(a, np.nan), src.transform, src.crs


# ----------------------------------------------------------------------------- vectors
def _value(v: Any) -> Any:
    """A property value as JSON: 4 significant digits, NaN → null, infinity → "∞"."""
    if isinstance(v, bool | np.bool_):
        return bool(v)
    if isinstance(v, int | np.integer):
        return int(v)
    if isinstance(v, float | np.floating):
        f = float(v)
        if math.isnan(f):
            return None
        if math.isinf(f):
            return "∞" if f > 0 else "-∞"
        return float(f"{f:.4g}")
    if v is None or v is pd.NA:
        return None
    return str(v)


def geojson(gdf: gpd.GeoDataFrame, columns: list[str] | None = None) -> dict:
    """A GeoDataFrame as a GeoJSON FeatureCollection in EPSG:4326 (lon/lat rounded to
    :data:`DIGITS` decimals) with the given property ``columns`` (default: all)."""
    if gdf.crs is not None and not gdf.crs.equals("EPSG:4326"):
        gdf = gdf.to_crs("EPSG:4326")
    geoms = shapely.set_precision(gdf.geometry.to_numpy(), 10.0**-DIGITS)
    cols = [c for c in (columns if columns is not None else gdf.columns) if c in gdf.columns]
    cols = [c for c in cols if c != gdf.geometry.name]
    records = gdf[cols].to_dict("records")
    features = [
        {
            "type": "Feature",
            "properties": {k: _value(v) for k, v in rec.items()},
            "geometry": shapely.geometry.mapping(g),
        }
        for g, rec in zip(geoms, records, strict=True)
        if g is not None and not g.is_empty
    ]
    return {"type": "FeatureCollection", "features": features}


def road_lines(cells: pd.DataFrame, links: pd.DataFrame, crs: Any) -> gpd.GeoDataFrame:
    """The links that follow a road (one per pair of directions), merged into lines; each
    carries the region's top road speed (``top_speed_kmh``)."""
    if "road_speed_mps" not in links.columns or not len(links):
        return gpd.GeoDataFrame(geometry=[], crs=crs)
    v = links["road_speed_mps"].to_numpy(np.float64)
    lf, lt = links["from_cell"].to_numpy(), links["to_cell"].to_numpy()
    on = np.isfinite(v) & (v > 0) & (lf < lt)
    xy = np.column_stack([cells["x"].to_numpy(np.float64), cells["y"].to_numpy(np.float64)])
    pos = pd.Series(np.arange(len(cells)), index=cells["cell"].to_numpy())
    a, b = pos.loc[lf[on]].to_numpy(), pos.loc[lt[on]].to_numpy()
    if not a.size:
        return gpd.GeoDataFrame(geometry=[], crs=crs)
    segs = shapely.linestrings(np.stack([xy[a], xy[b]], axis=1))
    merged = shapely.line_merge(shapely.union_all(segs))
    parts = shapely.get_parts(merged)
    kmh = pd.Series(v[on] * 3.6)
    return gpd.GeoDataFrame(
        {"road": ["road / trail"] * len(parts), "top_speed_kmh": [float(kmh.max())] * len(parts)},
        geometry=parts,
        crs=crs,
    )


def no_go_areas(cells: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """The cells of no-go areas (a ``no_go`` column), dissolved into polygons."""
    if "no_go" not in cells.columns or not cells["no_go"].to_numpy(bool).any():
        return gpd.GeoDataFrame(geometry=[], crs=cells.crs)
    blocked = cells.geometry[cells["no_go"].to_numpy(bool)].to_numpy()
    # a tiny buffer closes the slivers between neighbouring hexagons
    area = shapely.union_all(shapely.buffer(blocked, 0.01)).simplify(0.05)
    parts = shapely.get_parts(area)
    return gpd.GeoDataFrame(
        {"area": ["no-go area"] * len(parts), "area_ha": shapely.area(parts) / 1e4},
        geometry=parts,
        crs=cells.crs,
    )


def observer_layers(
    observers: pd.DataFrame | None, crs: Any, default_range_m: float
) -> tuple[gpd.GeoDataFrame, gpd.GeoDataFrame]:
    """(posts, sectors) of the observers: points with their attributes, and for each a
    field-of-view wedge (``fov_deg < 360``) or range circle (finite ``max_range_m``); an
    unlimited wedge gets ``default_range_m`` (as the PNG maps: a fifth of the map)."""
    if observers is None or observers.empty:
        empty = gpd.GeoDataFrame(geometry=[], crs=crs)
        return empty, empty
    obs = observers.reset_index(drop=True)
    if "observer" not in obs.columns:
        obs = obs.assign(observer=np.arange(len(obs)))
    x, y = obs["x"].to_numpy(np.float64), obs["y"].to_numpy(np.float64)

    def column(name: str, default: float) -> np.ndarray:
        if name not in obs.columns:
            return np.full(len(obs), default)
        v = pd.to_numeric(obs[name], errors="coerce").to_numpy(np.float64)
        return np.where(np.isnan(v), default, v)

    rng, az, fov = (
        column("max_range_m", math.inf),
        column("azimuth_deg", 0.0),
        column("fov_deg", 360.0),
    )
    posts = gpd.GeoDataFrame(
        obs.drop(columns=["geometry"], errors="ignore"), geometry=shapely.points(x, y), crs=crs
    )
    shapes: list[shapely.Geometry] = []
    kinds, ids = [], []
    for i in range(len(obs)):
        r = rng[i] if math.isfinite(rng[i]) else default_range_m
        if fov[i] < 360.0:
            b = np.radians(np.linspace(az[i] - fov[i] / 2, az[i] + fov[i] / 2, 33))
            ring = np.column_stack([x[i] + r * np.sin(b), y[i] + r * np.cos(b)])
            shapes.append(shapely.Polygon(np.vstack([[x[i], y[i]], ring, [[x[i], y[i]]]])))
            kinds.append("field of view")
        elif math.isfinite(rng[i]):
            shapes.append(shapely.Point(x[i], y[i]).buffer(r, quad_segs=16).exterior)
            kinds.append("range")
        else:
            continue
        ids.append(_value(obs["observer"].iloc[i]))
    sectors = gpd.GeoDataFrame({"observer": ids, "sector": kinds}, geometry=shapes, crs=crs)
    return posts, sectors


def candidate_layer(candidates: Candidates | None, crs: Any) -> gpd.GeoDataFrame:
    """Candidate observer posts (points of positive weight) or areas (polygons)."""
    if candidates is None:
        return gpd.GeoDataFrame(geometry=[], crs=crs)
    if candidates.kind == "points":
        keep = np.asarray(candidates.weights) > 0
        geoms = np.asarray(candidates.geoms)[keep]
        label = "candidate post"
    else:
        geoms = np.asarray(list(candidates.parts), dtype=object)
        label = "candidate area"
    return gpd.GeoDataFrame(
        {"candidate": [label] * len(geoms), "drawn_per_member": [candidates.count] * len(geoms)},
        geometry=list(geoms),
        crs=crs,
    )


def link_labels(links: gpd.GeoDataFrame, hyperpath: pd.DataFrame | None) -> gpd.GeoDataFrame:
    """The hyperpath's links with the planner's arc cost (``cost_s``, P-weighted over the
    arcs into the link) and the label of the link (``label_s``: the expected cost from it
    to the goal), from ``hyperpath.parquet``; sorted by P (the likeliest drawn on top)."""
    out = links.copy()
    if hyperpath is not None and len(hyperpath):
        h = hyperpath[hyperpath["out_link"].notna()]
        head = h["out_link"].astype(np.int64).to_numpy()
        P = h["P"].to_numpy(np.float64)
        df = pd.DataFrame(
            {
                "link": head,
                "w": P,
                "wc": P * h["cost_s"].to_numpy(np.float64),
                "u": h["u_head_s"].to_numpy(np.float64),
            }
        )
        # a mission with via points: each leg's links with that leg's labels
        keys = ["leg", "link"] if "leg" in h and "leg" in links else ["link"]
        if len(keys) == 2:
            df["leg"] = h["leg"].to_numpy()
        g = df.groupby(keys)
        per = pd.DataFrame({"label_s": g["u"].first(), "wc": g["wc"].sum(), "w": g["w"].sum()})
        per["cost_s"] = np.where(per["w"] > 0, per["wc"] / per["w"].where(per["w"] > 0, 1), np.nan)
        out = out.merge(per[["cost_s", "label_s"]], left_on=keys, right_index=True, how="left")
    return out.sort_values("P", kind="stable").reset_index(drop=True)


# ----------------------------------------------------------------------------- the page
def _layer(
    name: str,
    kind: str,
    gdf: gpd.GeoDataFrame,
    style: dict,
    fields: list,
    show: bool = True,
    popup_title: str | None = None,
) -> dict:
    return {
        "name": name,
        "kind": kind,
        "data": geojson(gdf, [f[0] for f in fields] + ([popup_title] if popup_title else [])),
        "style": style,
        "fields": fields,
        "show": show,
        "popup_title": popup_title,
    }


def _asset(*parts: str) -> bytes:
    return resources.files("ugvplan.figures").joinpath("assets", *parts).read_bytes()


def leaflet_assets() -> tuple[str, str]:
    """(leaflet.js, leaflet.css) of the vendored Leaflet, the CSS's images as data URIs
    (and without the source-map comment, the CSS with Unix line ends)."""
    css = _asset("leaflet", "leaflet.css").decode("utf-8")
    for name in (
        "layers-2x.png",
        "layers.png",
        "marker-icon-2x.png",
        "marker-icon.png",
        "marker-shadow.png",
    ):
        uri = (
            "data:image/png;base64," + base64.b64encode(_asset("leaflet", "images", name)).decode()
        )
        css = css.replace(f"url(images/{name})", f"url({uri})")
    js = _asset("leaflet", "leaflet.js").decode("utf-8")
    # no source map beside the page (a browser's developer tools would ask for the file)
    js = js.replace("//# sourceMappingURL=leaflet.js.map", "")
    return js, css.replace("\r\n", "\n")


def render_html(spec: dict) -> str:
    """The HTML page of a map ``spec`` (``title``, ``subtitle``, ``bounds``, ``images``,
    ``layers``, ``legend``, ``test_layer``: what :func:`mission_map` and
    :func:`region_map` build)."""
    js, css = leaflet_assets()
    data = json.dumps(spec, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    # inside <script>: no "</" (a "</script>" in a label would end the element)
    data = data.replace("</", "<\\/")
    page = _asset("interactive.html").decode("utf-8")
    title = str(spec.get("title", "ugvplan map"))
    title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    for key, value in (
        ("@@TITLE@@", title),
        ("@@LEAFLET_CSS@@", css),
        ("@@LEAFLET_JS@@", js),
        ("@@APP_JS@@", _asset("interactive.js").decode("utf-8")),
        ("@@DATA@@", data),  # last: the data may contain any of the other markers
    ):
        page = page.replace(key, value, 1)
    return page


def write_html(spec: dict, out: str | Path) -> int:
    """Write a map's page atomically; return its size in bytes."""
    page = render_html(spec).encode("utf-8")
    with atomic_path(out) as tmp:
        tmp.write_bytes(page)
    return len(page)


def _bounds(dem: Dem, cells: gpd.GeoDataFrame, points: pd.DataFrame | None = None) -> list:
    """``[[south, west], [north, east]]`` of the cells and the ``points`` (``x, y``, e.g.
    the observers) in degrees: the initial view."""
    xmin, ymin, xmax, ymax = cells.total_bounds
    if points is not None and len(points):
        px, py = points["x"].to_numpy(np.float64), points["y"].to_numpy(np.float64)
        xmin, xmax = min(xmin, px.min()), max(xmax, px.max())
        ymin, ymax = min(ymin, py.min()), max(ymax, py.max())
    box = gpd.GeoSeries([shapely.box(xmin, ymin, xmax, ymax)], crs=cells.crs or dem.crs)
    w, s, e, n = box.to_crs("EPSG:4326").total_bounds
    return [[float(s), float(w)], [float(n), float(e)]]


def _base_layers(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    links: pd.DataFrame | None,
    observers: pd.DataFrame | None,
    candidates: Candidates | None = None,
) -> tuple[list, list]:
    """The layers and legend entries every map has: no-go areas, roads, observers."""
    crs = cells.crs or dem.crs
    layers, legend = [], []
    nogo = no_go_areas(cells)
    if len(nogo):
        layers.append(
            _layer(
                "No-go areas",
                "area",
                nogo,
                {"color": NO_GO_COLOUR, "fill_opacity": 0.55, "weight": 1},
                [["area_ha", "area (ha)"]],
                popup_title="area",
            )
        )
        legend.append(
            {"type": "area", "color": NO_GO_COLOUR, "opacity": 0.55, "label": "no-go area"}
        )
    roads = road_lines(cells, links, crs) if links is not None else None
    if roads is not None and len(roads):
        layers.append(
            _layer(
                "Roads / trails",
                "line",
                roads,
                {"color": ROAD_COLOUR, "weight": 3, "opacity": 0.85},
                [["top_speed_kmh", "top road speed in the region (km/h)"]],
                popup_title="road",
            )
        )
        legend.append({"type": "line", "color": ROAD_COLOUR, "label": "road / trail"})
    cand = candidate_layer(candidates, crs)
    if len(cand):
        kind = "point" if candidates is not None and candidates.kind == "points" else "area"
        layers.append(
            _layer(
                "Candidate observers",
                kind,
                cand,
                {
                    "color": CANDIDATE_COLOUR,
                    "radius": 4,
                    "stroke": CANDIDATE_COLOUR,
                    "fill_opacity": 0.0,
                    "dash": "6 4",
                    "weight": 2,
                },
                [["drawn_per_member", "drawn per member"]],
                popup_title="candidate",
            )
        )
        legend.append(
            {
                "type": "line",
                "color": CANDIDATE_COLOUR,
                "dash": "6 4",
                "label": str(cand["candidate"].iloc[0]),
            }
        )
    xmin, ymin, xmax, ymax = cells.total_bounds
    posts, sectors = observer_layers(observers, crs, max(xmax - xmin, ymax - ymin) / 5)
    if len(sectors):
        layers.append(
            _layer(
                "Observer sectors",
                "area",
                sectors,
                {"color": OBSERVER_COLOUR, "fill_opacity": 0.15, "weight": 1},
                [["observer", "observer"]],
                popup_title="sector",
            )
        )
        legend.append(
            {
                "type": "area",
                "color": OBSERVER_COLOUR,
                "opacity": 0.2,
                "label": "observer field of view / range",
            }
        )
    if len(posts):
        layers.append(
            _layer("Observers", "observer", posts, {"color": OBSERVER_COLOUR}, OBSERVER_FIELDS)
        )
        legend.append({"type": "observer", "color": OBSERVER_COLOUR, "label": "observer"})
    return layers, legend


def _risk_image(risk: tuple[np.ndarray, Affine, CRS], measure: str) -> tuple[dict, dict]:
    values, transform, crs = risk
    vmax = max(1.0, float(np.nanmax(values, initial=1.0)))
    colours = ramp("Reds")
    ov = colour_overlay(values, transform, crs, colours, 0.0, vmax)
    image = {
        "name": f"Visibility risk ({measure})",
        "url": ov.url,
        "bounds": ov.bounds,
        "opacity": 0.45,
        "pane": "raster",
        "show": True,
    }
    label = MEASURE_TITLES.get(measure, measure).split(":")[0]
    entry = {
        "type": "ramp",
        "colours": colours,
        "min": 0,
        "max": vmax,
        "label": f"visibility risk {label} (the planner's measure)",
    }
    return image, entry


def _hillshade_image(dem: Dem) -> dict:
    hs = hillshade_overlay(dem)
    return {
        "name": "Hillshade (DEM)",
        "url": hs.url,
        "bounds": hs.bounds,
        "opacity": 1.0,
        "pane": "shade",
        "show": True,
    }


def mission_map(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    layers: dict[str, gpd.GeoDataFrame],
    summary: dict,
    risk: tuple[np.ndarray, Affine, CRS] | None = None,
    links: pd.DataFrame | None = None,
    observers: pd.DataFrame | None = None,
    hyperpath: pd.DataFrame | None = None,
    routes: gpd.GeoDataFrame | None = None,
) -> dict:
    """The spec of a mission's interactive map (:func:`render_html` makes the page).

    Parameters
    ----------
    dem : Dem
        The region's DEM (the hillshade).
    cells : geopandas.GeoDataFrame
        The hexagons (``cell``, optionally ``no_go``) in the DEM's CRS.
    layers : dict of str to geopandas.GeoDataFrame
        The layers of the plan's ``hyperpath.gpkg`` (``hyperpath_links``,
        ``most_likely_route``, ``alternatives``, the baselines, ``start``, ``goal``).
    summary : dict
        The plan's ``summary.json``.
    risk : (ndarray, Affine, CRS), optional
        The risk raster (``maps/risk.tif``: the planner's measure per cell).
    links : pandas.DataFrame, optional
        The graph's links (``from_cell, to_cell, road_speed_mps``), for the roads; the
        cells then need ``x, y``.
    observers : pandas.DataFrame, optional
        ``observers.parquet``.
    hyperpath : pandas.DataFrame, optional
        ``hyperpath.parquet``: the arc cost and label of each link's popup.
    routes : geopandas.GeoDataFrame, optional
        The ``routes`` of ``routes.gpx`` (``name``, ``desc``): the next likeliest routes.

    Returns
    -------
    dict
        The map's spec.
    """
    st = summary.get("strategy", {})
    measure = summary.get("planner", {}).get("risk_measure", "p_any")
    mlr = summary.get("most_likely_route", {})
    images = [_hillshade_image(dem)]
    legend: list[dict] = []
    if risk is not None:
        image, entry = _risk_image(risk, measure)
        images.append(image)
        legend.append(entry)
    specs, base_legend = _base_layers(dem, cells, links, observers)
    for name, (label, colour, dash) in BASELINES.items():
        if name in layers and len(layers[name]):
            specs.append(
                _layer(
                    f"Baseline: {label}",
                    "route",
                    layers[name],
                    {"color": colour, "weight": 3, "dash": dash, "opacity": 0.95},
                    ROUTE_FIELDS,
                    show=name != "fastest_C_allowed",
                )
            )
            legend.append({"type": "line", "color": colour, "dash": dash, "label": label})
    flow = link_labels(layers["hyperpath_links"], hyperpath)
    colours = ramp("viridis")
    specs.append(
        _layer(
            "Hyperpath links (P > 0)",
            "flow",
            flow,
            {"by": "P", "colours": colours, "min_width": 1.5, "width": 6.0},
            LINK_FIELDS,
        )
    )
    legend.insert(
        0,
        {
            "type": "ramp",
            "colours": colours,
            "min": 0,
            "max": 1,
            "label": "hyperpath link: P, the probability it is driven (also width)",
        },
    )
    alt = layers.get("alternatives")
    if alt is not None and len(alt):
        specs.append(
            _layer(
                "Hyperpath links off the most-likely route",
                "line",
                link_labels(alt, hyperpath),
                {"color": "#ff00ff", "weight": 2, "dash": "3 3", "opacity": 0.8},
                LINK_FIELDS,
                show=False,
            )
        )
    if routes is not None and len(routes):
        alts = routes[routes["name"].astype(str).str.startswith("alternative")]
        for k, (_, row) in enumerate(alts.iterrows()):
            one = gpd.GeoDataFrame(
                {"description": [row.get("desc")]}, geometry=[row.geometry], crs=routes.crs
            )
            colour = ALTERNATIVE_COLOURS[k % len(ALTERNATIVE_COLOURS)]
            name = str(row["name"]).replace("_", " ")
            specs.append(
                _layer(
                    f"Next likeliest route: {name}",
                    "route",
                    one,
                    {"color": colour, "weight": 3, "opacity": 0.9, "dash": "6 3"},
                    ROUTE_FIELDS,
                    show=False,
                )
            )
            legend.append({"type": "line", "color": colour, "dash": "6 3", "label": name})
    route = layers.get("most_likely_route")
    if route is not None and len(route):
        route = route.assign(probability=mlr.get("probability"))
        specs.append(
            _layer(
                "Most-likely route",
                "route",
                route,
                {"color": "#000000", "weight": 2.5, "opacity": 1.0},
                ROUTE_FIELDS,
            )
        )
        prob = mlr.get("probability")
        legend.append(
            {
                "type": "line",
                "color": "#000000",
                "weight": 2.5,
                "label": "most-likely route" + (f" (driven with P = {prob:.2g})" if prob else ""),
            }
        )
    for name, colour in (("start", START_COLOUR), ("via", VIA_COLOUR), ("goal", GOAL_COLOUR)):
        if name in layers and len(layers[name]):
            pt = layers[name].assign(point=name)
            fields = [["cell", "cell"]]
            if "probability" in pt:  # goal_any: where the strategy arrives
                fields.append(["probability", "P(arrive here)"])
            specs.append(
                _layer(
                    name.capitalize(),
                    "point",
                    pt,
                    {"color": colour, "radius": 8 if name == "goal" else 7},
                    fields,
                    popup_title="point",
                )
            )
            legend.append({"type": "point", "color": colour, "label": name})
    legend += base_legend
    subtitle = []
    if st:
        subtitle.append(
            f"expected time {st['expected_time_s'] / 60:.1f} min, exposure "
            f"{st['expected_exposure_s']:.0f} s, {st['links_with_flow']} links with P > 0"
        )
    subtitle.append(f"risk measure {measure}; vehicle {summary.get('vehicle', '?')}")
    return {
        "title": f"{summary.get('region', '')} / {summary.get('mission', '')}: hyperpath",
        "subtitle": subtitle,
        "bounds": _bounds(dem, cells),
        "images": images,
        "layers": specs,
        "legend": legend,
        "test_layer": "Hyperpath links (P > 0)",
    }


def region_map(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    rasters: dict[str, tuple[np.ndarray, Affine, CRS]],
    measure: str = "p_any",
    links: pd.DataFrame | None = None,
    observers: pd.DataFrame | None = None,
    candidates: Candidates | None = None,
    region: str = "",
) -> dict:
    """The spec of a region's interactive map (:func:`render_html` makes the page).

    Parameters
    ----------
    dem : Dem
    cells : geopandas.GeoDataFrame
        The hexagons (``cell``, ``x``, ``y``, optionally ``no_go``).
    rasters : dict
        ``risk``, ``speed``, ``status`` (any of them): the rasters of ``maps/*.tif`` as
        (values, transform, CRS).
    measure : str
        The planner's risk measure (what ``risk.tif`` holds).
    links, observers, candidates : optional
        As :func:`mission_map`; candidate posts or areas of the observers' model.
    region : str
        Its name, for the title.

    Returns
    -------
    dict
        The map's spec.
    """
    images = [_hillshade_image(dem)]
    legend: list[dict] = []
    if "risk" in rasters:
        image, entry = _risk_image(rasters["risk"], measure)
        images.append(image)
        legend.append(entry)
    if "speed" in rasters:
        v, t, crs = rasters["speed"]
        vmax = max(1.0, float(np.nanmax(v, initial=1.0)))
        colours = ramp("viridis")
        ov = colour_overlay(v, t, crs, colours, 0.0, vmax)
        images.append(
            {
                "name": "Undelayed speed (km/h)",
                "url": ov.url,
                "bounds": ov.bounds,
                "opacity": 0.7,
                "pane": "raster",
                "show": False,
            }
        )
        legend.append(
            {
                "type": "ramp",
                "colours": colours,
                "min": 0,
                "max": round(vmax, 1),
                "label": "undelayed speed through the cell (km/h; layer off at start)",
            }
        )
    if "status" in rasters:
        v, t, crs = rasters["status"]
        colours = list(STATUS_COLOURS)
        ov = colour_overlay(v, t, crs, colours, 0.0, len(colours) - 1.0)
        images.append(
            {
                "name": "Passability",
                "url": ov.url,
                "bounds": ov.bounds,
                "opacity": 0.8,
                "pane": "raster",
                "show": False,
            }
        )
        legend += [
            {"type": "area", "color": c[:7], "opacity": 0.8, "label": f"passability: {lab}"}
            for c, lab in zip(colours[1:], STATUS_LABELS[1:], strict=True)
        ]
    specs, base_legend = _base_layers(dem, cells, links, observers, candidates)
    return {
        "title": f"{region}: region" if region else "region",
        "subtitle": [f"{len(cells):,} cells; risk measure {measure}"],
        "bounds": _bounds(dem, cells, observers),
        "images": images,
        "layers": specs,
        "legend": legend + base_legend,
        "test_layer": "Observers",
    }


# ----------------------------------------------------------------------------- from files
def _read_cells(path: str | Path) -> gpd.GeoDataFrame:
    import pyarrow.parquet as pq

    names = set(pq.read_schema(path).names)
    cols = [c for c in ("cell", "x", "y", "no_go", "geometry") if c in names]
    return gpd.read_parquet(path, columns=cols)


def _observers(path: str | Path | None) -> pd.DataFrame | None:
    if path is None or not Path(path).exists():
        return None
    return pd.read_parquet(path)


def write_mission_map(
    plan_dir: str | Path,
    dem: str | Path,
    cells: str | Path,
    out: str | Path,
    links: str | Path | None = None,
    observers: str | Path | None = None,
    risk: str | Path | None = None,
) -> int:
    """Read a plan folder (``hyperpath.gpkg``, ``summary.json``, ``hyperpath.parquet`` and
    ``routes.gpx`` when present) and the region's files, and write its map.

    Parameters
    ----------
    plan_dir : path
        The plan folder.
    dem, cells : path
        The DEM and ``grid/cells.parquet``.
    out : path
        The HTML file (written atomically).
    links, observers, risk : path, optional
        ``grid/links.parquet`` (roads), ``observers.parquet``, ``maps/risk.tif``.

    Returns
    -------
    int
        The page's size in bytes.
    """
    import pyogrio

    folder = Path(plan_dir)
    gpkg = folder / "hyperpath.gpkg"
    names = [str(n) for n, geom in pyogrio.list_layers(gpkg) if geom is not None]
    layers = {n: gpd.read_file(gpkg, layer=n) for n in names}
    summary = json.loads((folder / "summary.json").read_text())
    table = folder / "hyperpath.parquet"
    hyperpath = None
    if table.exists():
        import pyarrow.parquet as pq

        # a mission with via points carries each arc's leg
        leg = ["leg"] if "leg" in pq.read_schema(table).names else []
        hyperpath = pd.read_parquet(table, columns=[*leg, "out_link", "P", "cost_s", "u_head_s"])
    gpx = folder / "routes.gpx"
    routes = gpd.read_file(gpx, layer="routes") if gpx.exists() else None
    spec = mission_map(
        read_dem(dem),
        _read_cells(cells),
        layers,
        summary,
        risk=_read_band(risk) if risk is not None else None,
        links=pd.read_parquet(links) if links is not None else None,
        observers=_observers(observers),
        hyperpath=hyperpath,
        routes=routes,
    )
    return write_html(spec, out)


def write_region_map(
    dem: str | Path,
    cells: str | Path,
    out: str | Path,
    rasters: dict[str, str | Path],
    measure: str = "p_any",
    links: str | Path | None = None,
    observers: str | Path | None = None,
    candidates: Candidates | None = None,
    region: str = "",
) -> int:
    """Read a region's files and write its map (see :func:`region_map`).

    Parameters
    ----------
    dem, cells : path
        The DEM and ``grid/cells.parquet``.
    out : path
        The HTML file (written atomically).
    rasters : dict of str to path
        ``risk``, ``speed``, ``status`` GeoTIFFs (``maps/*.tif``).
    measure, candidates, region
        As :func:`region_map`.
    links, observers : path, optional
        ``grid/links.parquet``, ``observers.parquet``.

    Returns
    -------
    int
        The page's size in bytes.
    """
    spec = region_map(
        read_dem(dem),
        _read_cells(cells),
        {k: _read_band(p) for k, p in rasters.items()},
        measure=measure,
        links=pd.read_parquet(links) if links is not None else None,
        observers=_observers(observers),
        candidates=candidates,
        region=region,
    )
    return write_html(spec, out)
