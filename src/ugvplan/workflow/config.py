"""The configuration checks, at parse time: the schema (with its defaults), then the
meaning of every region (files, CRS, bounds, points inside the region, memory), which
build each region's :class:`~ugvplan.settings.RegionSettings`.

The Snakefile calls :func:`check_config` before any job runs, so a misspelled key, a
missing file or a start outside its region stops the run with one message naming the
region and the field.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
import os
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import jsonschema
import numpy as np
import yaml
from pyproj import CRS

from ugvplan.errors import InputError
from ugvplan.io.raster import Dem, DemGrid, check_elevations, read_dem
from ugvplan.models.dem_error import MemberSettings, resolve_dem_error
from ugvplan.models.vehicle import load_vehicle
from ugvplan.settings import (
    MISSIONS_PER_JOB,
    Mission,
    ObserverSettings,
    RegionSettings,
    TessellationSettings,
    VisibilitySettings,
    freeze,
)

if TYPE_CHECKING:
    from ugvplan.settings import Point
from ugvplan.terrain.hexgrid import (
    SQRT3,
    axial_to_xy,
    candidates_in_bbox,
    hexagons,
    hexagons_in_box,
    xy_to_axial,
)
from ugvplan.terrain.soils import load_soil_table
from ugvplan.workflow.resources import (
    check_memory,
    check_missions_per_job,
    memory_limit_mb,
)

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry


# --------------------------------------------------------------------------- config


def _with_defaults(validator_class: Any) -> Any:
    """jsonschema validator that fills ``default`` values (the jsonschema FAQ recipe)."""
    validate_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(
        validator: Any, properties: dict[str, Any], instance: Any, schema: dict[str, Any]
    ) -> Iterator[jsonschema.ValidationError]:
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if "default" in sub:
                    instance.setdefault(prop, _copy(sub["default"]))
        yield from validate_properties(validator, properties, instance, schema)

    # types-jsonschema leave `extend` unannotated
    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})  # type: ignore[no-untyped-call]


def _copy(value: Any) -> Any:
    return yaml.safe_load(yaml.safe_dump(value))


def _where(error: jsonschema.ValidationError) -> str:
    parts = [str(p) for p in error.absolute_path]
    return ".".join(parts) if parts else "(top level)"


def _schema_message(error: jsonschema.ValidationError, schema: dict) -> str:
    where = _where(error)
    if error.validator == "additionalProperties":
        # an additionalProperties error is raised on a mapping, by an object schema
        known = sorted(cast(dict, error.schema).get("properties", {}))
        extra = sorted(set(cast(dict, error.instance)) - set(known))
        if known:
            hints = []
            for key in extra:
                close = difflib.get_close_matches(key, known, n=1)
                hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            return f"{where}: unknown key {', '.join(hints)}; known keys: {', '.join(known)}"
    if error.validator == "required":
        return f"{where}: {error.message}"
    if error.validator == "pattern" and "x-pattern-message" in cast(dict, error.schema):
        return f"{where}: {error.instance!r}: {cast(dict, error.schema)['x-pattern-message']}"
    if error.validator in ("allOf", "anyOf", "not", "oneOf") and ".missions." in where:
        return (
            f"{where}: give exactly one of start / start_lonlat and one of goal / "
            "goal_lonlat / goal_any / goal_any_lonlat (via or via_lonlat optional)"
        )
    if error.validator == "minItems" and ".missions." in where and error.instance == []:
        return f"{where}: is empty; give at least one [x, y] point, or drop the key"
    if error.validator == "maximum":
        # a bound against runs of days: the schema's description says why ("...; at most
        # N: why")
        bound = f"at most {error.validator_value}"
        text = str(cast(dict, error.schema).get("description", ""))
        why = text.split(f"{bound}:", 1)[1].strip() if f"{bound}:" in text else ""
        return f"{where} = {error.instance}: give {bound}" + (f"; {why}" if why else "")
    return f"{where}: {error.message}"


def check_schema(config: dict, schema_path: str | Path) -> dict:
    """Validate ``config`` against the JSON schema, filling defaults in place.

    Raises
    ------
    InputError
        With the path of the offending field (``regions.<name>.<key>``) and the fix.
    """
    schema = yaml.safe_load(Path(schema_path).read_text())
    cls = _with_defaults(jsonschema.Draft202012Validator)
    validator = cls(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        raise InputError(f"config: {_schema_message(best, schema)}")
    return config


def mission_points(region: dict, crs: CRS) -> dict[str, Mission]:
    """Every mission of a region (start, via points, goal or goals) in the DEM CRS.

    ``<key>_lonlat`` (``start_lonlat``, ``goal_lonlat``, ``via_lonlat``,
    ``goal_any_lonlat``) are WGS 84 longitude, latitude.

    Raises
    ------
    InputError
        ``missions.<name>.<key>_lonlat`` that is not a longitude, latitude, or has no
        position in the DEM CRS (:func:`ugvplan.io.missions_file.lonlat_to_crs`: the
        coordinates are likely in the DEM CRS; the fix is to drop ``_lonlat``).
    """
    from ugvplan.io.missions_file import crs_label, lonlat_to_crs

    def points(name: str, m: dict, key: str, many: bool) -> list[Point]:
        if key in m:
            given = m[key] if many else [m[key]]
            return [(float(p[0]), float(p[1])) for p in given]
        if f"{key}_lonlat" not in m:
            return []
        given = m[f"{key}_lonlat"] if many else [m[f"{key}_lonlat"]]
        form = "[[x, y], ...]" if many else "[x, y]"
        fix = (
            f"if they are x, y in the DEM CRS {crs_label(crs)}, give them as "
            f"{key}: {form} (without _lonlat)"
        )
        out = []
        for k, (lon, lat) in enumerate(given):
            field = f"missions.{name}.{key}_lonlat" + (f"[{k}]" if many else "")
            out.append(lonlat_to_crs(float(lon), float(lat), crs, field, fix))
        return out

    out = {}
    for name, m in region.get("missions", {}).items():
        # in the mission's order, so that the first bad point is the one named
        start = points(name, m, "start", False)[0]
        via = points(name, m, "via", True)
        goals = points(name, m, "goal", False) or points(name, m, "goal_any", True)
        out[name] = Mission(start=start, goals=tuple(goals), via=tuple(via))
    return out


def _resolve(base: Path, value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else base / p


def tessellation_region(region: dict) -> tuple[float, ...] | str | None:
    """The ``region`` argument of :func:`ugvplan.terrain.grid.tessellate` for a region's config:
    its ``bounds``, else its ``region_file``, else None (the whole DEM)."""
    if region.get("bounds"):
        return tuple(region["bounds"])
    return region.get("region_file")


def check_region(
    name: str,
    region: dict,
    base: Path,
    memory_mb: float = float("inf"),
    results: str | Path = "results",
    root_seed: int = 0,
) -> RegionSettings:
    """Semantic checks of one region (files, bounds, observers, vehicle, mission points)
    and its :class:`~ugvplan.settings.RegionSettings`.

    A DEM that the ``prepare_dem`` job has yet to write is not prepared here: the checks
    read its grid from the sources' headers (:func:`ugvplan.io.dem_prepare.prepared_grid`),
    and the checks that need its elevations (nodata around the mission points, observers
    on the ground) run at the next parse, and in the jobs that read them, with the same
    messages.

    Raises
    ------
    InputError
        Naming ``regions.<name>.<field>`` and the fix.
    """

    at = f"regions.{name}"
    try:
        region["dem_error"] = resolve_dem_error(region["dem_error"])
    except InputError as exc:
        raise InputError(f"config: {at}.{exc}") from exc

    def need_file(field: str, value: str) -> Path:
        path = _resolve(base, value)
        if not path.exists():
            raise InputError(f"config: {at}.{field}: file not found: {value}")
        return path

    try:
        sources = dem_sources(region, base)
        dem, prepared, dem_path = region_dem(name, region, sources, results)
    except InputError as exc:
        raise InputError(f"config: {at}.dem: {exc}") from exc
    xmin, ymin, xmax, ymax = dem.bounds
    given = [k for k in ("bounds", "bounds_lonlat", "region_file") if k in region]
    if len(given) > 1:
        raise InputError(f"config: {at}: give one of bounds, bounds_lonlat, region_file")
    if "bounds_lonlat" in region:
        from ugvplan.io.dem_prepare import bounds_from_lonlat

        try:
            region["bounds"] = list(bounds_from_lonlat(region.pop("bounds_lonlat"), dem.crs))
        except InputError as exc:
            raise InputError(f"config: {at}.bounds_lonlat: {exc}") from exc
    if "bounds" in region:
        bx0, by0, bx1, by1 = region["bounds"]
        if not (bx0 < bx1 and by0 < by1):
            raise InputError(
                f"config: {at}.bounds: need [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax"
            )
        if bx1 <= xmin or bx0 >= xmax or by1 <= ymin or by0 >= ymax:
            raise InputError(
                f"config: {at}.bounds {region['bounds']} do not overlap the DEM "
                f"{[round(v, 1) for v in dem.bounds]} (bounds are in the DEM CRS)"
            )
    if "region_file" in region:
        need_file("region_file", region["region_file"])
    from ugvplan.terrain.grid import region_window

    try:
        box, polygon = region_window(dem, tessellation_region(region))
    except InputError as exc:
        where = "region_file" if "region_file" in region else "bounds"
        raise InputError(f"config: {at}.{where}: {exc}") from exc
    if isinstance(dem, Dem):  # a DEM still to prepare: the prepare_dem job checks it
        check_dem_values(name, region, dem, box)
    if region["spacing_m"] < 0.5 * max(dem.res):
        raise InputError(
            f"config: {at}.spacing_m = {region['spacing_m']} is finer than half the DEM "
            f"resolution ({max(dem.res)} m); use at least {0.5 * max(dem.res)}"
        )
    check_spacing_fits(name, float(region["spacing_m"]), box, 0.5 * max(dem.res))
    check_memory(name, region, box, memory_mb)
    warning = short_correlation_warning(name, region, max(dem.res))
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    soil = region["soil"]
    try:
        table = load_soil_table(need_file("soil.table", soil["table"]))
        if "file" in soil:
            need_file("soil.file", soil["file"])
        else:
            table.code(soil["class"])
    except InputError as exc:
        raise InputError(f"config: {at}.soil: {exc}") from exc
    obs = region["observers"]
    if "file" in obs and "auto" in obs:
        raise InputError(f"config: {at}.observers: give file or auto, not both")
    if "file" in obs:
        need_file("observers.file", obs["file"])
    if "candidates" in obs:
        need_file("observers.candidates.file", obs["candidates"]["file"])
    try:
        load_vehicle(need_file("vehicle", region["vehicle"]))
    except InputError as exc:
        raise InputError(f"config: {at}.vehicle: {exc}") from exc
    check_blocks(name, region)
    no_go = check_areas(name, region, dem)
    nogo_class = "file" not in soil and all(
        table.nogo[state][table.code(soil["class"])] for state in table.nogo
    )
    try:
        missions = mission_points(region, dem.crs)
    except InputError as exc:
        raise InputError(f"config: {at}.{exc}") from exc
    batch = file_missions(name, region, dem.crs, base, dem.bounds)
    per_job_given = "missions_per_job" in region
    region.setdefault("missions_per_job", MISSIONS_PER_JOB)
    if batch:  # a job holds at most the file's missions
        per_job = min(int(region["missions_per_job"]), len(batch))
        check_missions_per_job(name, region, box, memory_mb, per_job, per_job_given)
    both = sorted(set(missions) & set(batch))
    if both:
        raise InputError(
            f"config: {at}: missions {both} are both in missions and in missions_file "
            f"{region['missions_file']}; rename them in one of the two"
        )
    settings = region_settings(
        name, region, dem_path, sources, prepared, box, missions, batch, root_seed, dem.res
    )
    if isinstance(dem, Dem):
        check_on_dem(settings, dem, polygon)
    for mission, m in {**missions, **batch}.items():
        for label, (x, y) in m.labelled():
            field = _point_field(settings, mission, label)
            if no_go is not None and _in_area(x, y, region["spacing_m"], no_go):
                raise InputError(
                    f"config: {field} ({x:.1f}, {y:.1f}) is in a no-go area of "
                    f"{at}.no_go; move it out"
                )
            if nogo_class:
                raise InputError(
                    f"config: {field} is on an impassable cell: soil class "
                    f"{soil['class']!r} is NO-GO in every state; change {at}.soil"
                )
    return settings


def _point_field(settings: RegionSettings, mission: str, label: str) -> str:
    at = f"regions.{settings.name}"
    if mission in settings.missions:
        return f"{at}.missions.{mission}.{label}"
    return f"{at}.missions_file {settings.inputs['missions_file']}: mission {mission!r}, {label}"


def _check_legs(where: str, cells: list[tuple[str, tuple[int, int]]], spacing_m: float) -> None:
    """Consecutive points of a mission (start, via points, goal or any goal) in different
    cells: a leg that starts in its goal's cell is no leg."""
    ends = [c for c in cells if not c[0].startswith("goal_any")]
    for (a, ca), (b, cb) in itertools.pairwise(ends):
        if ca == cb:
            raise InputError(
                f"{where}: {a} and {b} are in the same {spacing_m} m cell; move them apart"
            )
    last = ends[-1]
    for label, cell in cells:
        if label.startswith("goal_any") and cell == last[1]:
            raise InputError(
                f"{where}: {label} is in the same {spacing_m} m cell as {last[0]} (the "
                "last leg's origin); move it"
            )


def check_on_dem(settings: RegionSettings, dem: Dem, polygon: BaseGeometry | None = None) -> None:
    """The checks that read the DEM's elevations: every mission point on a kept cell, start
    and goal in different cells, the observers file and the candidates on the ground.

    Raises
    ------
    InputError
        Naming ``regions.<name>.<field>`` and the fix.
    """
    from ugvplan.terrain.grid import kept_cell

    at = f"regions.{settings.name}"
    t = settings.tessellation
    box = settings.box
    for mission, m in {**settings.missions, **settings.batch}.items():
        cells: dict[str, tuple[int, int]] = {}
        for label, (x, y) in m.labelled():
            cell = kept_cell(dem, x, y, t.spacing_m, box, polygon)
            if cell is None:
                field = _point_field(settings, mission, label)
                coarse = _hexagon_sticks_out(x, y, t.spacing_m, box, 0.5 * max(dem.res))
                if coarse:
                    raise InputError(f"config: {field} ({x:.1f}, {y:.1f} in the DEM CRS) {coarse}")
                inside = "the region_file polygon" if polygon is not None else "the box"
                raise InputError(
                    f"config: {_point_field(settings, mission, label)} ({x:.1f}, {y:.1f} in "
                    f"the DEM CRS) is outside the tessellated region (the whole hexagon "
                    f"around it must lie inside {inside} {[round(v, 1) for v in box]} and "
                    "touch no DEM nodata pixel); move it inside"
                )
            cells[label] = cell
        _check_legs(f"config: {at}.missions.{mission}", list(cells.items()), t.spacing_m)
    try:
        if isinstance(settings.observers.fixed, str):
            settings.observers.load_fixed(dem)
        settings.observers.load_candidates(dem)
    except InputError as exc:
        raise InputError(f"config: {at}.observers: {exc}") from exc


def check_dem_values(
    name: str, region: dict, dem: Dem, box: tuple[float, float, float, float]
) -> None:
    """The DEM's elevations are plausible, and the DEM error smaller than the terrain.

    An elevation outside :data:`ugvplan.io.raster.Z_RANGE` (an undeclared nodata value,
    a corrupted pixel) would give slopes of 90° around it; a ``dem_error.rmse_m`` larger
    than the relief of the region box (max − min elevation; often metres given in
    centimetres) makes every member noise, and the run fails only at plan time. A DEM of
    one elevation in the box (a synthetic plane) has no relief to compare with.

    Raises
    ------
    InputError
        Naming ``regions.<name>.dem`` (the value and its pixel) or
        ``regions.<name>.dem_error.rmse_m`` (the relief), and the fix.
    """
    at = f"config: regions.{name}"
    try:
        check_elevations(dem)
    except InputError as exc:
        raise InputError(f"{at}.dem: {exc}") from exc
    z = dem.window(box, pad=0).z
    if not np.isfinite(z).any():
        return  # all nodata: the check of the mission points names it
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    rmse = float(region["dem_error"]["rmse_m"])
    relief = zmax - zmin
    if relief > 0 and rmse > relief:
        raise InputError(
            f"{at}.dem_error.rmse_m = {rmse:g} m is larger than the DEM's relief in the "
            f"region ({relief:.3g} m, from {zmin:.1f} to {zmax:.1f} m), so every member would "
            "be noise rather than terrain; give the DEM's vertical RMSE in metres, not "
            "centimetres or millimetres (about 0.1-0.3 m for lidar, 5-10 m for SRTM)"
        )


#: Whole hexagons a region box must hold for a mission (a start and a goal cell).
MIN_HEXAGONS = 2


def largest_spacing(width: float, height: float) -> float:
    """The largest spacing whose lattice puts :data:`MIN_HEXAGONS` whole hexagons in a
    ``width`` × ``height`` box wherever the box lies on the lattice.

    A flat-top hexagon of spacing s is 2s/√3 wide and s high; its columns lie (√3/2)·s
    apart, each shifted by s/2 from the next. Two hexagons fit in one column when the box
    is at least 2s/√3 + (√3/2)·s wide and 3s high, or side by side in two columns when it
    is 2s/√3 + √3·s wide and 2s high.
    """
    one_column = min(width / (2 / SQRT3 + SQRT3 / 2), height / 3)
    two_columns = min(width / (2 / SQRT3 + SQRT3), height / 2)
    return max(one_column, two_columns)


def _round_down(value: float) -> float:
    """``value`` rounded down to two significant figures (a spacing to suggest)."""
    if value <= 0:
        return 0.0
    unit = 10.0 ** (math.floor(math.log10(value)) - 1)
    return math.floor(value / unit) * unit


def check_spacing_fits(
    name: str, spacing: float, box: tuple[float, float, float, float], finest: float
) -> None:
    """The region box holds at least :data:`MIN_HEXAGONS` whole hexagons of ``spacing``.

    A spacing as large as the region leaves no cell, and every mission point would be
    reported outside the region; the fix is a finer ``spacing_m``.

    Raises
    ------
    InputError
        Naming ``regions.<name>.spacing_m``, the box and the largest spacing that fits.
    """
    n = candidates_in_bbox(*box, spacing)[0].size
    if n >= MIN_HEXAGONS:
        return
    width, height = box[2] - box[0], box[3] - box[1]
    fit = max(_round_down(largest_spacing(width, height)), finest)
    raise InputError(
        f"config: regions.{name}.spacing_m = {spacing:g} is too coarse for the region: its "
        f"box ({width:.0f} m × {height:.0f} m) holds {n} whole hexagon(s) of that spacing, "
        f"a mission needs {MIN_HEXAGONS}; use spacing_m <= {fit:g} (or a larger region)"
    )


def _hexagon_sticks_out(
    x: float, y: float, spacing: float, box: tuple[float, float, float, float], finest: float
) -> str | None:
    """Why a point inside the box has no cell when its hexagon reaches out of the box
    (the fix: move it inward, or a finer spacing), else None."""
    x0, y0, x1, y1 = box
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        return None
    q, r = xy_to_axial([x], [y], spacing)
    cx, cy = axial_to_xy(q, r, spacing)
    if hexagons_in_box(cx, cy, spacing, box)[0]:
        return None
    # the hexagon holding a point reaches at most 2s/√3 from it in x and s in y
    dx, dy = min(x - x0, x1 - x), min(y - y0, y1 - y)
    need = max(2 * spacing / SQRT3 - dx, spacing - dy, 0.0)
    fit = _round_down(min(dx * SQRT3 / 2, dy))
    finer = (
        f", or use a finer spacing_m (at most {fit:g} fits the hexagon around this point)"
        if fit >= max(finest, spacing / 2)
        else ""
    )
    return (
        f"is outside the tessellated region: the {spacing:g} m hexagon around it (centre "
        f"{cx[0]:.1f}, {cy[0]:.1f}) reaches out of the box {[round(v, 1) for v in box]}; "
        f"move the point at least {math.ceil(need)} m further inside{finer}"
    )


def dem_sources(region: dict, base: Path) -> list[Path]:
    """The DEM files of a region (``dem``: one raster, a list of tiles, globs)."""
    from ugvplan.io.dem_prepare import resolve_sources

    return resolve_sources(region["dem"], base)


def region_dem(
    name: str, region: dict, sources: list[Path], results: str | Path
) -> tuple[Dem | DemGrid, bool, str]:
    """The region's DEM as the checks see it, whether it is prepared, and the path every
    job reads.

    A single raster projected in metres is read as it is. Otherwise (tiles, a geographic
    CRS, ``dem_crs``) the rule ``prepare_dem`` writes ``results/<region>/dem.tif``: once
    it is there (and newer than the sources) it is read; until then only its grid is
    computed from the sources' headers (nothing is prepared, nothing is written).
    """
    from ugvplan.io.dem_prepare import needs_preparation, prepared_grid

    dst = region.get("dem_crs")
    if not needs_preparation(sources, dst):
        return read_dem(sources[0]), False, str(sources[0])
    out = Path(results) / name / "dem.tif"
    newest = max(p.stat().st_mtime for p in sources)
    if out.exists() and out.stat().st_mtime >= newest:
        return read_dem(out), True, str(out)
    return prepared_grid(sources, dst, out), True, str(out)


def file_missions(
    name: str,
    region: dict,
    crs: CRS,
    base: Path,
    dem_bounds: tuple[float, float, float, float] | None = None,
) -> dict:
    """The missions of ``missions_file`` (in the DEM CRS), or {} without one; with
    ``dem_bounds``, a file whose points all lie off the DEM is an error."""
    if "missions_file" not in region:
        return {}
    from ugvplan.io.missions_file import read_missions

    path = _resolve(base, region["missions_file"])
    try:
        return read_missions(path, crs, region.get("missions_crs"), dem_bounds)
    except InputError as exc:
        raise InputError(f"config: regions.{name}.missions_file: {exc}") from exc


def check_areas(name: str, region: dict, dem: Dem | DemGrid) -> BaseGeometry | None:
    """Read the no-go areas and the roads once, so that a bad layer or class stops the run
    before any job; returns the no-go geometry (or None)."""
    at = f"config: regions.{name}"
    area = None
    if "no_go" in region:
        from ugvplan.terrain.areas import load_no_go

        try:
            area = load_no_go(
                region["no_go"]["files"], dem.crs, region["no_go"]["buffer_m"], dem.bounds
            )
        except InputError as exc:
            raise InputError(f"{at}.no_go: {exc}") from exc
    if "roads" in region:
        from ugvplan.terrain.roads import load_roads

        r = region["roads"]
        try:
            load_roads(r["file"], r["class_field"], r["classes"], dem.crs, dem.bounds)
        except InputError as exc:
            raise InputError(f"{at}.roads: {exc}") from exc
    return area


def _in_area(x: float, y: float, spacing: float, area: BaseGeometry) -> bool:
    """Whether the hexagon holding (x, y) is blocked by a no-go area."""
    from ugvplan.terrain.areas import cells_in_areas

    q, r = xy_to_axial([x], [y], spacing)
    cx, cy = axial_to_xy(q, r, spacing)
    return bool(cells_in_areas(hexagons(cx, cy, spacing), area)[0])


def check_blocks(name: str, region: dict) -> None:
    """Build the region's planner, evaluation and speed-model settings once, so that a bad
    value stops the run before any job with ``regions.<name>.<block>.<key>`` and the fix."""
    from ugvplan.evaluation.settings import EvaluationSettings
    from ugvplan.models.detection import Detection
    from ugvplan.models.mobility import ModelParams
    from ugvplan.plan.planner import PlannerOptions

    at = f"config: regions.{name}"
    try:
        PlannerOptions.from_config(region.get("planner"))
        ModelParams.from_config(region.get("speed_model"))
        Detection.from_config(region["observers"].get("detection"))
    except InputError as exc:
        raise InputError(f"{at}.{exc}") from exc
    try:
        EvaluationSettings(**region.get("evaluation", {}))
    except TypeError as exc:
        raise InputError(f"{at}.evaluation: {exc}") from exc
    except InputError as exc:
        raise InputError(f"{at}.{exc}") from exc


#: Pixels below which a correlation length is "short": independent (or nearly) noise
#: spikes block grazing sight lines and lower visibility on average.
SHORT_CORRELATION_PIXELS = 3


def corr_length(region: dict, dem_res: float) -> float:
    """The region's DEM error correlation length in metres.

    ``dem_error.corr_length_m`` when given, else ``max(3 DEM pixels, spacing_m)``.
    Measured on the 1 m lidar with 0.3 m RMSE: independent noise (L = 0) lowers the mean
    share of observers seeing a cell by 11 %, L = 10 m by 5 %, L = 30 m by 3 %; on the 30 m
    SRTM the effect is below 1 % at any L.
    """
    value = region["dem_error"].get("corr_length_m")
    if value is None:
        return float(max(SHORT_CORRELATION_PIXELS * dem_res, region["spacing_m"]))
    return float(value)


def short_correlation_warning(name: str, region: dict, dem_res: float) -> str | None:
    """A warning when the correlation length is below a few DEM pixels, else None."""
    value = region["dem_error"].get("corr_length_m")
    if value is None or value >= SHORT_CORRELATION_PIXELS * dem_res:
        return None
    source = region["dem_error"].get("source")
    least = SHORT_CORRELATION_PIXELS * dem_res
    fix = (
        f"give a corr_length_m of at least {least:g} m (the lengths of the source "
        f"{source!r} are made for the product's own pixels)"
        if source
        else "remove the key for the default max(3 pixels, spacing_m)"
    )
    return (
        f"regions.{name}.dem_error.corr_length_m = {value:g} m is below "
        f"{SHORT_CORRELATION_PIXELS} DEM pixels ({least:g} m): "
        "nearly independent noise spikes block grazing sight lines, so visibility comes out "
        f"lower than the DEM's on average (11 % lower on the 1 m lidar at L = 0); {fix}"
    )


_PATH_FIELDS = (
    ("region_file",),
    ("missions_file",),
    ("roads", "file"),
    ("vehicle",),
    ("soil", "file"),
    ("soil", "table"),
    ("observers", "file"),
    ("observers", "candidates", "file"),
)


def resolve_paths(region: dict, base: Path, fallback: Path | None) -> None:
    """Make a region's relative file paths usable from the working directory.

    A relative path is kept when it exists under ``base`` (the working directory);
    otherwise, when it exists under ``fallback`` (the workflow's folder, which ships the
    default vehicle and soil tables and the example data), it is rewritten to that path.
    """
    if fallback is None:
        return

    def resolved(value: str) -> str:
        if Path(value).is_absolute() or _exists(base, value) or not _exists(fallback, value):
            return value
        return str(fallback / value)

    for keys in _PATH_FIELDS:
        holder = region
        for key in keys[:-1]:
            holder = holder.get(key, {})
        value = holder.get(keys[-1])
        if value:
            holder[keys[-1]] = resolved(value)
    dem = region.get("dem")
    if isinstance(dem, list):
        region["dem"] = [resolved(v) for v in dem]
    elif dem:
        region["dem"] = resolved(dem)
    no_go = region.get("no_go")
    if no_go and isinstance(no_go.get("files"), list):
        no_go["files"] = [resolved(v) for v in no_go["files"]]


def _exists(base: Path, value: str) -> bool:
    """A relative file, or a glob matching some file, under ``base``."""
    import glob

    if set("*?[") & set(value):
        return bool(glob.glob(str(base / value), recursive=True))
    return (base / value).exists()


def _nearest_existing(path: Path) -> Path:
    """``path`` if it exists, else its nearest parent that does."""
    for candidate in (path, *path.absolute().parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(path.anchor or "/")


def check_results_folder(results: str | Path, regions: list[str]) -> None:
    """Check that the workflow can write its outputs before any job runs.

    The ``results:`` folder (while it does not exist, the nearest parent that does) and,
    where they exist, each region's folder and the folders in it down to
    ``plans/<mission>`` and ``members/b<batch>`` must be folders this user can write.

    Parameters
    ----------
    results : path
        The ``results:`` folder.
    regions : list of str
        The regions' names.

    Raises
    ------
    InputError
        Naming ``results:``, the folder and the fix, in one line.
    """
    results = Path(results)
    fix = "make it writable (chmod u+w) or set results: to a folder you can write"
    at = _nearest_existing(results)
    shown = f"{results}" if at == results else f"{results} (to be created in {at})"
    if not at.is_dir():
        raise InputError(f"config: results: {shown}: {at} is a file, not a folder; {fix}")
    folders = [at]
    for region in regions if at == results else []:
        top = results / region
        if top.is_dir():
            folders.append(top)
            for sub in sorted(p for p in top.iterdir() if p.is_dir()):
                folders.append(sub)
                if sub.name in ("plans", "members"):
                    folders += sorted(p for p in sub.iterdir() if p.is_dir())
    for folder in folders:
        if not os.access(folder, os.W_OK | os.X_OK):
            where = shown if folder == at else str(folder)
            raise InputError(f"config: results: {where}: the folder is not writable; {fix}")


def check_config(
    config: dict,
    schema_path: str | Path,
    base: str | Path = ".",
    fallback: str | Path | None = None,
    memory_mb: float | None = None,
) -> dict:
    """Validate the whole configuration (schema with defaults, then every region).

    Parameters
    ----------
    config : dict
        The Snakemake ``config`` (modified in place: defaults are filled).
    schema_path : str or Path
        ``config/schema.yaml``.
    base : str or Path
        Folder relative paths in the config are resolved against.
    fallback : str or Path, optional
        Second folder for relative paths (see :func:`resolve_paths`).
    memory_mb : float, optional
        Memory a job may use (default the machine's RAM; see :func:`memory_limit_mb`).

    Returns
    -------
    dict
        :class:`~ugvplan.settings.RegionSettings` per region name (the ``config`` itself
        is completed in place:
        defaults, resolved paths, ``bounds`` from ``bounds_lonlat``).
    """
    check_schema(config, schema_path)
    # one spelling of the folder for the rules' patterns and the targets ("results/",
    # "./results" and "results" name the same files)
    config["results"] = os.path.normpath(config["results"])
    check_results_folder(config["results"], list(config["regions"]))
    limit = memory_limit_mb(memory_mb)
    infos = {}
    for name, region in config["regions"].items():
        resolve_paths(region, Path(base), Path(fallback) if fallback else None)
        infos[name] = check_region(
            name, region, Path(base), limit, config["results"], config["root_seed"]
        )
    return infos


def check_storage(settings: Mapping[str, RegionSettings]) -> None:
    """Refuse what a run through a storage provider (``--default-storage-provider``,
    docs/cluster.md) cannot carry: the missions of a ``missions_file``. Their
    ``plan_batch`` jobs write the mission folders (``plans/<mission>/``) beside their one
    declared output, the group's index, and only declared outputs go to the storage, so
    the evaluation and the maps of the group would not find them.

    Raises
    ------
    InputError
        Naming ``regions.<name>.missions_file`` and the fixes.
    """
    for name, s in settings.items():
        if s.batch:
            raise InputError(
                f"config: regions.{name}.missions_file: a missions file needs a shared file "
                "system (its jobs write the mission folders beside their declared outputs, "
                "which a storage provider does not carry); run without "
                f"--default-storage-provider, or list the missions under regions.{name}.missions"
            )


def target_height(region: dict) -> float:
    """Height of the vehicle as observers see it: ``visibility.target_height_m``, else the
    vehicle file's ``height_m``, else the default vehicle's (the HMMWV's 1.83 m).

    Read at parse time, so editing the vehicle re-runs the visibility only when its height
    changes.
    """

    value = region["visibility"].get("target_height_m")
    if value is not None:
        return float(value)
    height = load_vehicle(region["vehicle"]).height_m
    # the default profile gives height_m
    return float(height if height is not None else cast(float, load_vehicle().height_m))


def soil_classes(region: dict) -> list[str]:
    """Classes and USCS aliases of a region's soil table (what the tessellation needs of
    it), so editing coefficients does not re-tessellate."""

    return load_soil_table(region["soil"]["table"]).as_list()


def region_settings(
    name: str,
    region: dict,
    dem: str,
    sources: list[Path],
    prepared: bool,
    box: tuple[float, float, float, float],
    missions: dict,
    batch: dict,
    root_seed: int,
    dem_res: tuple[float, float],
) -> RegionSettings:
    """The :class:`~ugvplan.settings.RegionSettings` of a region's checked config."""
    soil = region["soil"]
    roads = region.get("roads")
    inputs: dict[str, Any] = {}
    for role, value in (
        ("region_file", region.get("region_file")),
        ("missions_file", region.get("missions_file")),
        ("soil_file", soil.get("file")),
        ("roads_file", roads["file"] if roads else None),
    ):
        if value:
            inputs[role] = value
    if region.get("no_go"):
        inputs["no_go"] = tuple(region["no_go"]["files"])
    return RegionSettings(
        name=name,
        dem=dem,
        dem_sources=tuple(str(p) for p in sources),
        dem_crs=region.get("dem_crs"),
        prepared=prepared,
        box=tuple(float(v) for v in box),
        members=int(region["members"]),
        member=MemberSettings(
            rmse_m=region["dem_error"]["rmse_m"],
            corr_length_m=corr_length(region, max(dem_res)),
            model=region["dem_error"]["model"],
            seed=region_seed(root_seed, name),
            source=region["dem_error"].get("source"),
        ),
        vehicle=region["vehicle"],
        soil_table=soil["table"],
        tessellation=TessellationSettings(
            region=freeze(tessellation_region(region)),
            spacing_m=region["spacing_m"],
            connectivity=region["connectivity"],
            max_turn_deg=region["max_turn_deg"],
            soil=freeze({k: v for k, v in soil.items() if k != "table"}),
            soil_classes=tuple(soil_classes(region)),
            no_go_buffer_m=region.get("no_go", {}).get("buffer_m", 0.0),
            roads=freeze({k: v for k, v in roads.items() if k != "file"}) if roads else None,
        ),
        observers=ObserverSettings.from_config(region),
        visibility=VisibilitySettings(
            target_height_m=target_height(region),
            curvature=region["visibility"]["curvature"],
            max_range_m=region["visibility"]["max_range_m"],
        ),
        speed_model=freeze(region["speed_model"]),
        planner=freeze(region["planner"]),
        evaluation=freeze(region["evaluation"]),
        missions={k: freeze(v) for k, v in missions.items()},
        batch={k: freeze(v) for k, v in batch.items()},
        inputs=inputs,
        missions_per_job=int(region["missions_per_job"]),
    )


def member_batches(n_members: int, per_job: int) -> list[list[int]]:
    """Members grouped per job: batch b holds members [b·per_job, (b+1)·per_job) ∩ [0, N).

    With N a multiple of ``per_job``, raising N only adds batches, so only the new
    members are computed.
    """
    return [list(range(s, min(s + per_job, n_members))) for s in range(0, n_members, per_job)]


def region_seed(root_seed: int, region: str) -> int:
    """Root seed of a region: the workflow's root seed mixed with the region name."""
    digest = hashlib.sha256(f"{root_seed}:{region}".encode()).digest()
    return int.from_bytes(digest[:8], "little") & (2**63 - 1)
