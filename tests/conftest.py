"""Shared fixtures: writing small GeoTIFF DEMs, the speed model's tables, probing imports."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

from ugvplan.models.vehicle import load_vehicle
from ugvplan.terrain import hexgrid
from ugvplan.terrain.soils import load_soil_table

REPO = Path(__file__).resolve().parents[1]
#: The repository's example data, and the tests' own small inputs.
DATA = REPO / "data"
TEST_DATA = REPO / "tests" / "data"
#: The shipped soil table and the default vehicle, loaded once for every test module.
SOILS = load_soil_table()
HMMWV = load_vehicle()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The longest tests first (marked ``long``: a workflow run of minutes), then the other
    end-to-end runs (marked ``workflow``), then the rest; each module's tests stay
    together, so that a module's fixtures are set up once per worker. ``pytest -n 2
    --dist worksteal`` starts the long runs early and fills the other worker with the
    short tests (it steals from the end of a queue), instead of ending on a long run while
    the other worker idles."""
    modules_with_long = {item.module for item in items if item.get_closest_marker("long")}
    order = {id(item): k for k, item in enumerate(items)}
    items.sort(
        key=lambda item: (
            item.module not in modules_with_long,
            item.get_closest_marker("workflow") is None,
            item.get_closest_marker("long") is None,
            order[id(item)],
        )
    )


def probe_import(
    module: str, sys_path: Sequence[str | Path] = (), timeout: float = 120.0
) -> str | None:
    """Import ``module`` in a fresh interpreter (with ``sys_path`` put first on its path) and
    return None when that works, else why not, as a skip reason.

    A compiled extension built for CPU instructions this machine lacks kills the interpreter
    with SIGILL, which no ``try`` (nor ``pytest.importorskip``) can catch: probe such an
    import in a subprocess before importing it in-process."""
    code = f"import sys; sys.path[:0] = {[str(p) for p in sys_path]!r}; import {module}"
    try:
        proc = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return f"importing {module} did not finish within {timeout:g} s"
    if proc.returncode == 0:
        return None
    package = module.partition(".")[0]
    if proc.returncode < 0:
        try:
            sig = f"{signal.Signals(-proc.returncode).name} (signal {-proc.returncode})"
        except ValueError:
            sig = f"signal {-proc.returncode}"
        reason = f"importing {module} killed the interpreter with {sig}"
        if -proc.returncode == signal.SIGILL:
            reason += (
                ": its wheel needs CPU instructions this machine lacks; "
                f"pin another {package} version"
            )
        return reason
    lines = proc.stderr.strip().splitlines()
    return f"importing {module} failed (exit {proc.returncode}): {lines[-1] if lines else ''}"


def write_dem(
    path: Path,
    z: np.ndarray,
    x0: float = 500000.0,
    y_top: float | None = None,
    res: float = 1.0,
    crs: str | None = "EPSG:32611",
    nodata: float | None = None,
    dtype: str = "float32",
) -> Path:
    """Write ``z`` (rows north to south) as a one-band GeoTIFF of square ``res`` pixels with
    its top-left corner at ``(x0, y_top)`` (default: the bottom edge at y = 4,000,000); NaN
    becomes ``nodata`` when there is one. The tests' one GeoTIFF writer (DEMs, soil codes)."""
    z = np.asarray(z)
    rows, cols = z.shape
    top = 4000000.0 + rows * res if y_top is None else y_top
    if nodata is not None and np.issubdtype(z.dtype, np.floating):
        z = np.where(np.isnan(z), nodata, z)
    profile = dict(
        driver="GTiff", height=rows, width=cols, count=1, dtype=dtype,
        transform=from_origin(x0, top, res, res), nodata=nodata,
    )  # fmt: skip
    if crs is not None:
        profile["crs"] = crs
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(z.astype(dtype), 1)
    return Path(path)


def write_raw_geojson(path: Path, geoms, properties=None) -> Path:
    """Write shapely geometries as a GeoJSON FeatureCollection *without* a ``crs`` member,
    coordinates as given (so GDAL reads it as EPSG:4326, GeoJSON's default)."""
    import json

    import shapely.geometry

    properties = properties or [{} for _ in geoms]
    features = [
        {"type": "Feature", "properties": p, "geometry": shapely.geometry.mapping(g)}
        for g, p in zip(geoms, properties, strict=True)
    ]
    Path(path).write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return Path(path)


def hex_lattice(box, spacing):
    """Centroids, hexagons and every directed link to the 12 neighbours on the lattice
    (from, to, direction k) of the cells whose hexagons fit in ``box``: all pairs, unlike
    the tessellation, which drops ring-2 links without both flanks."""
    q, r = hexgrid.candidates_in_bbox(*box, spacing)
    x, y = hexgrid.axial_to_xy(q, r, spacing)
    frm, to, k = hexgrid.neighbour_links(q, r)
    return x, y, hexgrid.hexagons(x, y, spacing), frm, to, k


def grid_arcs(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """(tail, head) of a two-way 4-connected grid of nx × ny nodes, node = row · nx + col:
    the eastward and northward arcs, then their reverses."""
    idx = np.arange(nx * ny).reshape(ny, nx)
    a = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
    b = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])
    return np.concatenate([a, b]), np.concatenate([b, a])


@pytest.fixture(scope="session")
def soils():
    """The shipped soil table."""
    return SOILS


@pytest.fixture(scope="session")
def hmmwv():
    """The default vehicle."""
    return HMMWV


def region_costs(graph, members_z, vehicle, soils, params=None):
    """``maneuver_costs`` and ``half_costs`` tables of a graph from the given member
    elevations, through the workflow's own accumulators (as one batch)."""
    import pandas as pd

    from ugvplan.models.costs import cost_columns
    from ugvplan.models.travel_times import TimeAccumulator, member_times

    man = TimeAccumulator.empty(len(graph.maneuvers))
    dep = TimeAccumulator.empty(len(graph.links))
    arr = TimeAccumulator.empty(len(graph.links))
    for z in members_z:
        t, h = member_times(graph, z, vehicle, soils, params)
        man.add(t[["t_dry_s", "t_wet_s"]].to_numpy().T, t[["limit_dry", "limit_wet"]].to_numpy().T)
        dep.add(
            h[["t_depart_dry_s", "t_depart_wet_s"]].to_numpy().T,
            h[["limit_depart_dry", "limit_depart_wet"]].to_numpy().T,
        )
        arr.add(
            h[["t_arrive_dry_s", "t_arrive_wet_s"]].to_numpy().T,
            h[["limit_arrive_dry", "limit_arrive_wet"]].to_numpy().T,
        )
    costs = pd.DataFrame(cost_columns(man, man.n_samples))
    half = pd.DataFrame({**cost_columns(dep, dep.n_samples, "depart"),
                         **cost_columns(arr, arr.n_samples, "arrive")})  # fmt: skip
    return costs, half


def computed_region(base: Path, vehicle, soils) -> Path:
    """A results folder as the workflow leaves it (grid/, maneuver_costs, half_costs, risk)
    of a flat 60 m square at 10 m spacing in UTM 11N (x 500,000..500,060, y 4,000,000..
    4,000,060), one member: what ``read_region`` and ``ugvplan plan`` read."""
    import pandas as pd

    from ugvplan.io.files import write_table
    from ugvplan.terrain.grid import tessellate, write_graph

    write_dem(base / "flat.tif", np.full((60, 60), 100.0), y_top=4000060.0)
    graph = tessellate(base / "flat.tif", spacing=10.0, soil="GF")
    write_graph(graph, base / "grid")
    costs, half = region_costs(graph, [graph.cells["z"].to_numpy()], vehicle, soils)
    write_table(costs, base / "maneuver_costs.parquet")
    write_table(half, base / "half_costs.parquet")
    zero = np.zeros(len(graph.cells))
    risk = pd.DataFrame({"cell": np.arange(zero.size), "R": zero, "p_mean": zero, "p_any": zero})
    write_table(risk, base / "risk.parquet")
    return base
