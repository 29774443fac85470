"""A region's settings as one typed, frozen object.

:class:`RegionSettings` is built once per region from the validated configuration (the
schema fills the defaults, :func:`ugvplan.workflow.config.check_config` checks the
meaning) and is the only way the rules, the job scripts, the command line and the
evaluation learn a region's settings. It is made of blocks, each a frozen dataclass with
its own ``to_dict`` / ``from_dict``:

* :class:`ugvplan.models.dem_error.MemberSettings` (``member``): the DEM error model and seed;
* :class:`TessellationSettings` (``tessellation``): region, spacing, soil, no-go, roads;
* :class:`ObserverSettings` (``observers``): fixed observers, candidates, detection;
* :class:`VisibilitySettings` (``visibility``): target height, curvature, range;
* the ``speed_model``, ``planner`` and ``evaluation`` blocks, kept as their validated
  mappings and turned into :class:`ugvplan.models.mobility.ModelParams`,
  :class:`ugvplan.plan.planner.PlannerOptions` (the methods of the same names) and
  :class:`ugvplan.evaluation.settings.EvaluationSettings` (its ``for_region``: the
  evaluation stands above the settings, which know nothing of it).

A rule passes the blocks it depends on as ``params`` (plain dicts, so that Snakemake
re-runs it when they change and only then), and its script turns them back into the
typed blocks with :func:`job_blocks`. ``results/<region>/region.json`` holds the whole
object (:meth:`RegionSettings.write`, :meth:`RegionSettings.read`): its file paths are
relative to the region's folder, and the small inputs the evaluation reads (vehicle, soil
table, candidate areas) are copied into ``results/<region>/inputs/``, so that a copied
results folder can be planned and evaluated from its new place.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from ugvplan.errors import InputError
from ugvplan.models.dem_error import MemberSettings

if TYPE_CHECKING:
    import pandas as pd

    from ugvplan.io.raster import Dem
    from ugvplan.models.detection import Detection
    from ugvplan.models.mobility import ModelParams
    from ugvplan.models.observers import Candidates
    from ugvplan.plan.planner import PlannerOptions

#: Version of the ``region.json`` layout (raised when a key changes meaning).
SETTINGS_VERSION = 2

#: Most Monte Carlo members of a region (the schema's ``members`` maximum): a member costs
#: about 26 s of line of sight and speed model on a 700 km² region (``bench/scale.py``),
#: so more would run for days, while the sampling error of a blocking probability is
#: already below 0.01.
MAX_MEMBERS = 5000
#: Most held-out realizations per mission (the schema's ``evaluation.realizations``
#: maximum and ``ugvplan evaluate --realizations``'): about 12 s each on a 700 km² region,
#: so 10,000 take 33 core-hours, while the sampling error of an arrival rate is already
#: below 0.005.
MAX_REALIZATIONS = 10_000

Point = tuple[float, float]


@dataclass(frozen=True)
class Mission:
    """Where a mission goes, in the DEM CRS: from ``start`` through the ``via`` points in
    their order to the goal, or to the cheapest of several goals.

    Attributes
    ----------
    start : (x, y)
    goals : tuple of (x, y)
        One goal (``goal``), or the candidates of ``goal_any``: the plan's last leg ends
        at whichever of them the strategy reaches (a virtual destination behind them all).
    via : tuple of (x, y)
        Points driven through in order: one leg, and one hyperpath, per stretch between
        two consecutive points.
    """

    start: Point
    goals: tuple[Point, ...]
    via: tuple[Point, ...] = ()

    @property
    def goal(self) -> Point:
        """The goal (the first candidate of ``goal_any``)."""
        return self.goals[0]

    @property
    def legs(self) -> list[tuple[Point, tuple[Point, ...]]]:
        """(origin, goals) of each leg, in driving order: start → via 1 → … → goal(s)."""
        stops = [self.start, *self.via]
        ends = [(v,) for v in self.via] + [self.goals]
        return list(zip(stops, ends, strict=True))

    def labelled(self) -> list[tuple[str, Point]]:
        """Every point with the config key that names it (``start``, ``via[0]``, ``goal``
        or ``goal_any[1]``): what error messages cite."""
        out = [("start", self.start)]
        out += [(f"via[{k}]", p) for k, p in enumerate(self.via)]
        if len(self.goals) == 1:
            return [*out, ("goal", self.goal)]
        return out + [(f"goal_any[{k}]", p) for k, p in enumerate(self.goals)]

    def to_dict(self) -> dict:
        """The plain form rules pass as ``params`` (``start``, ``goal`` or ``goal_any``,
        and ``via`` when there are via points)."""
        d: dict = {"start": list(self.start)}
        if self.via:
            d["via"] = [list(p) for p in self.via]
        if len(self.goals) == 1:
            d["goal"] = list(self.goal)
        else:
            d["goal_any"] = [list(p) for p in self.goals]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Mission:
        """Inverse of :meth:`to_dict`."""

        def pt(v: Any) -> Point:
            return (float(v[0]), float(v[1]))

        goals = [data["goal"]] if "goal" in data else list(data["goal_any"])
        return cls(
            start=pt(data["start"]),
            goals=tuple(pt(g) for g in goals),
            via=tuple(pt(v) for v in data.get("via", ())),
        )


def freeze(value: Any) -> Any:
    """Lists to tuples, recursively (mappings stay dicts: frozen dataclasses hold them)."""
    if isinstance(value, list | tuple):
        return tuple(freeze(v) for v in value)
    if isinstance(value, Mapping):
        return {k: freeze(v) for k, v in value.items()}
    return value


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively: the JSON form, and what Snakemake tracks as params."""
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, Mission):
        return value.to_dict()
    return value


def _from_dict(cls: Any, data: Mapping[str, Any], where: str) -> Any:
    """``cls(**data)`` with the keys checked: a missing or unknown key names ``where``."""
    _check_keys(cls, data, where)
    return cls(**{k: freeze(v) for k, v in data.items()})


def _check_keys(cls: Any, data: Mapping[str, Any], where: str) -> None:
    """A missing or unknown key of ``cls``'s fields is an error naming ``where``."""
    names = {f.name for f in fields(cls)}
    required = {
        f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING
    }
    given = set(data)
    unknown, missing = sorted(given - names), sorted(required - given)
    if unknown or missing:
        what = "; ".join(
            [f"unknown key(s) {unknown}" for _ in [0] if unknown]
            + [f"missing key(s) {missing}" for _ in [0] if missing]
        )
        raise InputError(
            f"{where}: {what}; the file was written by another version of ugvplan: delete "
            "it and run the workflow again"
        )


# --------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class CandidateSpec:
    """Candidate observer posts or areas, drawn anew for every member
    (``observers.candidates``)."""

    file: str
    count: int
    weight_field: str | None = None
    crs: str | None = None

    def load(
        self,
        dem: Dem,
        default_height_m: float = 2.0,
        default_max_range_m: float | None = None,
        file: str | Path | None = None,
    ) -> Candidates:
        """Read the candidates (:func:`ugvplan.models.observers.load_candidates`); ``file``
        replaces the configured path (a rule's declared input, or a copy)."""
        from ugvplan.models.observers import load_candidates

        return load_candidates(
            file or self.file,
            dem,
            self.count,
            self.weight_field,
            self.crs,
            default_height_m=default_height_m,
            default_max_range_m=default_max_range_m,
        )


@dataclass(frozen=True)
class ObserverSettings:
    """Who may watch: fixed observers, candidates drawn per member, and detection.

    Attributes
    ----------
    fixed : str, dict or None
        An observers file, an automatic placement (``{"auto", "count", "band_m"}``), or
        None when only candidates are given.
    height_m : float
        Default observer height above the ground.
    crs : str or None
        CRS of an observers file without one.
    candidates : CandidateSpec or None
    detection : dict
        The ``observers.detection`` block (:class:`ugvplan.models.detection.Detection`).
    max_range_m : float or None
        Default sight range (``visibility.max_range_m``).
    """

    fixed: str | dict | None
    height_m: float
    crs: str | None
    candidates: CandidateSpec | None
    detection: dict
    max_range_m: float | None

    @classmethod
    def from_config(cls, region: Mapping[str, Any]) -> ObserverSettings:
        """The block of a region's (validated) config."""
        obs = region["observers"]
        fixed: str | dict | None
        if "file" in obs:
            fixed = obs["file"]
        elif "auto" not in obs and "candidates" in obs:
            fixed = None
        else:
            fixed = {
                "auto": obs.get("auto", "highest"),
                "count": obs["count"],
                "band_m": obs["band_m"],
            }
        c = obs.get("candidates")
        return cls(
            fixed=freeze(fixed),
            height_m=float(obs["height_m"]),
            crs=obs.get("crs"),
            candidates=CandidateSpec(**c) if c else None,
            detection=freeze(obs["detection"]),
            max_range_m=region["visibility"].get("max_range_m"),
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "observers") -> ObserverSettings:
        d = dict(data)
        if d.get("candidates") is not None:
            d["candidates"] = _from_dict(CandidateSpec, d["candidates"], f"{where}.candidates")
        return _from_dict(cls, d, where)  # type: ignore[no-any-return]

    def to_dict(self) -> dict:
        return _plain(asdict(self))  # type: ignore[no-any-return]

    def load_fixed(
        self,
        dem: Dem,
        region_bounds: tuple[float, float, float, float] | None = None,
        file: str | Path | None = None,
    ) -> pd.DataFrame:
        """The fixed observers (an empty table when only candidates are given); ``file``
        replaces the configured observers file (a rule's declared input)."""
        import pandas as pd

        from ugvplan.models.observers import COLUMNS, load_observers

        if self.fixed is None:
            return pd.DataFrame({c: pd.Series(dtype="float64") for c in COLUMNS})
        return load_observers(
            str(file) if file is not None and isinstance(self.fixed, str) else self.fixed,
            dem,
            region_bounds=region_bounds,
            default_height_m=self.height_m,
            crs=self.crs,
            default_max_range_m=self.max_range_m,
        )

    def load_candidates(self, dem: Dem, file: str | Path | None = None) -> Candidates | None:
        """The candidates with this block's default height and range, or None."""
        if self.candidates is None:
            return None
        return self.candidates.load(dem, self.height_m, self.max_range_m, file=file)

    def detection_model(self) -> Detection:
        from ugvplan.models.detection import Detection

        return Detection.from_config(self.detection)


@dataclass(frozen=True)
class VisibilitySettings:
    """How a cell is seen: the target's height (the vehicle's), Earth curvature, range."""

    target_height_m: float
    curvature: bool = True
    max_range_m: float | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "visibility") -> VisibilitySettings:
        return _from_dict(cls, data, where)  # type: ignore[no-any-return]

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TessellationSettings:
    """What the terrain graph depends on (the soil table's classes, not its coefficients:
    editing coefficients must not re-tessellate, and so re-run the visibility).

    Attributes
    ----------
    region : tuple, str or None
        ``bounds`` (in the DEM CRS), else ``region_file``, else None (the whole DEM).
    spacing_m, connectivity, max_turn_deg
        The lattice.
    soil : dict
        The ``soil`` block without its table.
    soil_classes : tuple of str
        The classes and aliases of the soil table.
    no_go_buffer_m : float
    roads : dict or None
        The ``roads`` block without its file.
    """

    region: tuple | str | None
    spacing_m: float
    connectivity: int
    max_turn_deg: float
    soil: dict
    soil_classes: tuple
    no_go_buffer_m: float = 0.0
    roads: dict | None = None

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], where: str = "tessellation"
    ) -> TessellationSettings:
        return _from_dict(cls, data, where)  # type: ignore[no-any-return]

    def to_dict(self) -> dict:
        return _plain(asdict(self))  # type: ignore[no-any-return]


def _member_from_dict(data: Mapping[str, Any], where: str = "member") -> MemberSettings:
    return _from_dict(MemberSettings, data, where)  # type: ignore[no-any-return]


def _model_params(data: Mapping[str, Any], where: str = "speed_model") -> ModelParams:
    from ugvplan.models.mobility import ModelParams

    return ModelParams.from_config(dict(data))


def _planner_options(data: Mapping[str, Any], where: str = "planner") -> PlannerOptions:
    from ugvplan.plan.planner import PlannerOptions

    return PlannerOptions.from_config(dict(data))


#: Block name → its reader from the dict form (what :func:`job_blocks` rebuilds).
BLOCKS: dict[str, Any] = {
    "member": _member_from_dict,
    "speed_model": _model_params,
    "planner": _planner_options,
    "tessellation": TessellationSettings.from_dict,
    "observers": ObserverSettings.from_dict,
    "visibility": VisibilitySettings.from_dict,
}


def job_blocks(params: Any) -> SimpleNamespace:
    """A job's ``snakemake.params`` with every known block turned into its typed object
    (``member`` → :class:`~ugvplan.models.dem_error.MemberSettings`, ``observers`` →
    :class:`ObserverSettings`, …); other entries are passed through."""
    items = params.items() if hasattr(params, "items") else vars(params).items()
    out = {}
    for key, value in items:
        reader = BLOCKS.get(key)
        out[key] = reader(value, f"params.{key}") if reader and value is not None else value
    return SimpleNamespace(**out)


# --------------------------------------------------------------------------- region

#: ``missions_per_job`` when the config does not set it: a missions file of up to this
#: many stays one job. It does not depend on the machine: every parse of the workflow (a
#: cluster job's too) must group the missions alike.
MISSIONS_PER_JOB = 50


@dataclass(frozen=True)
class RegionSettings:
    """Everything a region's jobs, the command line and the evaluation read of its
    configuration, built once by :func:`ugvplan.workflow.config.check_region`.

    Attributes
    ----------
    name : str
        The region's name (``regions.<name>``).
    dem : str
        The DEM every job reads (the prepared ``results/<region>/dem.tif`` when the
        sources need preparing, else the source raster).
    dem_sources : tuple of str
        The configured DEM files (tiles, expanded globs).
    dem_crs : str or None
        ``dem_crs`` of the config (the prepared DEM's CRS).
    prepared : bool
        Whether ``dem`` is written by the ``prepare_dem`` rule.
    box : tuple of float
        The region's box in the DEM CRS.
    members : int
        Monte Carlo members.
    member : MemberSettings
        DEM error model and the region's seed.
    vehicle, soil_table : str
        The vehicle profile and the soil table.
    tessellation, observers, visibility
        The blocks (see their classes).
    speed_model, planner, evaluation : dict
        The validated config blocks (see :meth:`model_params`, :meth:`planner_options`
        and :meth:`ugvplan.evaluation.settings.EvaluationSettings.for_region`).
    missions : dict
        The ``missions`` of the config: name → :class:`Mission` in the DEM CRS.
    batch : dict
        The missions of ``missions_file`` (planned in groups, :meth:`batch_groups`).
    missions_per_job : int
        The most missions of ``missions_file`` one plan / evaluate / map job holds.
    inputs : dict
        Optional input files by role (``region_file``, ``missions_file``, ``soil_file``,
        ``roads_file``, ``no_go`` (a tuple), ``observers_file``, ``candidates_file``).
    """

    name: str
    dem: str
    dem_sources: tuple
    dem_crs: str | None
    prepared: bool
    box: tuple
    members: int
    member: MemberSettings
    vehicle: str
    soil_table: str
    tessellation: TessellationSettings
    observers: ObserverSettings
    visibility: VisibilitySettings
    speed_model: dict = field(default_factory=dict)
    planner: dict = field(default_factory=dict)
    evaluation: dict = field(default_factory=dict)
    missions: dict = field(default_factory=dict)
    batch: dict = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    missions_per_job: int = MISSIONS_PER_JOB

    # ------------------------------------------------------------------ typed blocks

    def planner_options(self) -> PlannerOptions:
        return _planner_options(self.planner)

    def model_params(self) -> ModelParams:
        return _model_params(self.speed_model)

    def block(self, name: str) -> Any:
        """A block in its plain (dict) form, as a rule passes it in ``params``."""
        value = getattr(self, name)
        if hasattr(value, "to_dict"):  # MemberSettings too
            return value.to_dict()
        return _plain(value)

    def batch_groups(self) -> list[list[str]]:
        """The missions of ``missions_file`` grouped per job: in file order, group g holds
        missions [g·missions_per_job, (g+1)·missions_per_job)."""
        names, n = list(self.batch), self.missions_per_job
        return [names[s : s + n] for s in range(0, len(names), n)]

    # ------------------------------------------------------------------ region.json

    def to_dict(self, base: str | Path | None = None, missions: bool = True) -> dict:
        """The JSON form; with ``base``, file paths are made relative to that folder.

        ``missions=False`` leaves out the missions (the missions file and its grouping
        ``missions_per_job``), which neither the evaluation nor the command line reads:
        ``region.json`` is written without them, so that changing a mission does not
        re-run every evaluation.
        """

        def rel(p: str) -> str:
            return os.path.relpath(os.path.abspath(p), os.path.abspath(base)) if base else p

        d = {f.name: self.block(f.name) for f in fields(self)}
        d["dem"] = rel(self.dem)
        d["vehicle"] = rel(self.vehicle)
        d["soil_table"] = rel(self.soil_table)
        d["dem_sources"] = [rel(p) for p in self.dem_sources]
        d["inputs"] = {
            k: ([rel(p) for p in v] if isinstance(v, list | tuple) else rel(v))
            for k, v in self.inputs.items()
        }
        obs = d["observers"]
        if isinstance(obs["fixed"], str):
            obs["fixed"] = rel(obs["fixed"])
        if obs["candidates"]:
            obs["candidates"]["file"] = rel(obs["candidates"]["file"])
        if not missions:
            d["missions"], d["batch"] = {}, {}
            d["inputs"].pop("missions_file", None)
            d.pop("missions_per_job")
        return {"version": SETTINGS_VERSION, **d}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "region settings") -> RegionSettings:
        d = dict(data)
        version = d.pop("version", None)
        if version != SETTINGS_VERSION:
            raise InputError(
                f"{where}: settings version {version!r}, this ugvplan reads version "
                f"{SETTINGS_VERSION}; delete it and run the workflow again"
            )
        _check_keys(cls, d, where)
        try:
            d["member"] = _member_from_dict(d["member"], f"{where}: member")
            d["tessellation"] = TessellationSettings.from_dict(
                d["tessellation"], f"{where}: tessellation"
            )
            d["observers"] = ObserverSettings.from_dict(d["observers"], f"{where}: observers")
            d["visibility"] = VisibilitySettings.from_dict(d["visibility"], f"{where}: visibility")
            d["missions"] = {k: Mission.from_dict(v) for k, v in d["missions"].items()}
            d["batch"] = {k: Mission.from_dict(v) for k, v in d["batch"].items()}
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputError(
                f"{where}: malformed settings ({exc!r}); delete it and run the workflow again"
            ) from exc
        return _from_dict(cls, d, where)  # type: ignore[no-any-return]

    def write(
        self, path: str | Path, copy_inputs: bool = True, folder: str | Path | None = None
    ) -> None:
        """Write ``region.json`` atomically, with paths relative to its folder and without
        the missions (see :meth:`to_dict`).

        With ``copy_inputs`` the vehicle profile, the soil table and the candidate areas
        are copied into ``inputs/`` beside it (they are small), and the JSON names the
        copies, so that the folder can be moved and still be evaluated.

        ``folder`` is the region folder the paths are made relative to, where ``path`` is
        written elsewhere (default its parent): under a Snakemake storage provider the job
        writes a local copy (``.snakemake/storage/...``) of ``results/<region>/region.json``,
        and the DEM must be named relative to ``results/<region>``, where the file is
        stored, not to the copy.
        """
        from ugvplan.io.files import atomic_dir, write_json

        path = Path(path)
        base = Path(folder) if folder is not None else path.parent
        settings = self
        if copy_inputs:
            with atomic_dir(path.parent / "inputs") as tmp:
                copies = {
                    "vehicle": _copy_input(self.vehicle, tmp, "vehicle"),
                    "soil_table": _copy_input(self.soil_table, tmp, "soil_table"),
                }
                obs = self.observers
                if obs.candidates is not None:
                    cand_file = _copy_input(obs.candidates.file, tmp, "candidates")
                    obs = replace(
                        obs, candidates=replace(obs.candidates, file=str(base / cand_file))
                    )
            settings = replace(
                self,
                vehicle=str(base / copies["vehicle"]),
                soil_table=str(base / copies["soil_table"]),
                observers=obs,
            )
        write_json(settings.to_dict(base=base, missions=False), path)

    @classmethod
    def read(cls, path: str | Path) -> RegionSettings:
        """Read and validate ``region.json``; its relative paths are resolved against its
        folder.

        Raises
        ------
        InputError
            A missing or malformed file (named, with the fix).
        """
        path = Path(path)
        if not path.exists():
            raise InputError(
                f"{path.parent}: no region.json; run the workflow for the region first"
            )
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: not valid JSON ({exc}); delete it and re-run") from exc
        if not isinstance(data, dict):
            raise InputError(f"{path}: not a settings object; delete it and re-run")
        s = cls.from_dict(data, where=str(path))
        folder = path.parent

        def ab(p: str) -> str:
            return p if os.path.isabs(p) else os.path.normpath(folder / p)

        obs: ObserverSettings = s.observers
        if isinstance(obs.fixed, str):
            obs = replace(obs, fixed=ab(obs.fixed))
        if obs.candidates is not None:
            obs = replace(obs, candidates=replace(obs.candidates, file=ab(obs.candidates.file)))
        resolved: RegionSettings = replace(
            s,
            dem=ab(s.dem),
            vehicle=ab(s.vehicle),
            soil_table=ab(s.soil_table),
            dem_sources=tuple(ab(p) for p in s.dem_sources),
            observers=obs,
            inputs={
                k: (tuple(ab(p) for p in v) if isinstance(v, list | tuple) else ab(v))
                for k, v in s.inputs.items()
            },
        )
        return resolved


def _copy_input(path: str, folder: Path, role: str) -> str:
    """Copy an input (and a shapefile's sidecar files) into ``folder``; return its path
    relative to the region folder (``inputs/<role><suffix>``)."""
    src = Path(path)
    if not src.exists():
        # a packaged vehicle or soil table given by name resolves elsewhere
        from ugvplan.models.vehicle import VEHICLE_DIR

        if role == "vehicle" and (VEHICLE_DIR / f"{path}.yaml").exists():
            src = VEHICLE_DIR / f"{path}.yaml"
        else:
            raise InputError(f"{path}: file not found (the region's {role})")
    for sidecar in src.parent.glob(src.stem + ".*") if src.suffix == ".shp" else [src]:
        shutil.copyfile(sidecar, folder / f"{role}{sidecar.suffix}")
    return f"inputs/{role}{src.suffix}"
