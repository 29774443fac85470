"""Held-out evaluation: drive each strategy through terrain realizations the planner never saw.

A plan is judged by what a vehicle following it experiences, not by its own objective.
Each **realization** ``r`` is a terrain drawn from separate random streams
(:data:`ugvplan.models.dem_error.HELD_OUT` for the reported **test** stream,
:data:`~ugvplan.evaluation.settings.HELD_OUT_VALIDATION` for the **validation** stream on
which defaults are chosen): adding planning members never changes it, and it is never one of
them. By default it is drawn from the planner's own models; ``evaluation.truth``
(:mod:`ugvplan.evaluation.truth`) draws it from others, on a DEM window fixed by the region
so that realizations stay paired across truths.

* Its DEM is the DEM plus the error field of stream ``(S, r)``.
* Its soil is dry or wet: uniform soil is stratified over the stream (exactly the expected
  number of wet realizations); ``wetness: patchy`` thresholds a correlated Gaussian field.
* Every planner arc has a realized travel time (the speed kernel on that terrain and soil;
  ``inf`` where it is impassable) and every cell a realized visibility.

**Information model.** The vehicle carries the plan. Where it stands it senses the
realized time and passability of the arcs leaving its node and of every arc whose crossed
cell lies within ``sensing_radius_m`` (:class:`_Sensor`); it never senses being seen.

**Strategies** (:data:`STRATEGIES`): the default ``hyperpath_belief`` (the two soil
states' hyperpaths weighed by a belief over the soil that the vehicle updates from what it
senses, :class:`SoilBelief`), the pooled hyperpath's (``hyperpath_adaptive``,
``hyperpath_by_P``, ``most_likely_route``), the competitors (``priced_route``: one shortest
route on the planner's priced cost with its waiting term; ``replanning_route``: that route
re-planned on the sensed map; ``soil_clairvoyant``: planned knowing the soil), the blind
baselines (``fastest_C``, ``fastest_C_plus_D``) and two oracles (``oracle`` on time,
``oracle_objective`` on time plus the exposure price). A strategy re-plans when its plan
breaks; when its own re-plan finds no way on it takes the last resort
(:data:`LAST_RESORT`), the same for every strategy but for the soil a strategy knows
(``evaluation.last_resort``, :meth:`Evaluator.last_resort_for`). A run that cannot
arrive, or takes more than ``max_time_factor`` times the oracle's time, has failed.

**Metrics** (:func:`summarise`): arrival, the failure-counted time, time, exposure, the
in-view share, P(detected) as a hazard over observer-seconds per detection rate, regret in
time and in the objective, fallbacks and re-plans, each with its standard error, and the
paired comparisons of :mod:`ugvplan.evaluation.statistics`. The model reference is
``docs/models/evaluation.md``.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
import numpy.typing as npt
import pandas as pd
import shapely
from scipy.stats import norm

from ugvplan.engine import index_dtype, sorted_unique
from ugvplan.engine.dstar import RouteRepair
from ugvplan.engine.hyperstar import HyperpathResult, SearchMemory
from ugvplan.engine.shortest import SearchWorkspace, grouped_positions, positions_in_groups
from ugvplan.errors import InputError
from ugvplan.evaluation.settings import EvaluationSettings
from ugvplan.evaluation.statistics import compare, failure_counted_time, stratified_wet
from ugvplan.evaluation.truth import STREAM_TRUTH_OBSERVERS, Truth
from ugvplan.io.files import free_large_arrays_at_once, release_table_memory
from ugvplan.io.memory import ResidentPeak
from ugvplan.io.raster import Dem, bilinear
from ugvplan.models.dem_error import (
    HELD_OUT,
    STREAM_OBSERVERS,
    MemberSettings,
    error_field,
    stream_rng,
)
from ugvplan.models.detection import Detection
from ugvplan.models.mobility import FLANK_SHARE, ModelParams, half_link_times_on
from ugvplan.models.observers import Candidates, member_observers
from ugvplan.models.travel_times import (
    GRAPH_COLUMNS,
    STATES,
    GraphArrays,
    maneuver_times_into,
    maneuver_times_of,
    member_terrain,
)
from ugvplan.models.vehicle import Vehicle
from ugvplan.models.visibility import HMMWV_HEIGHT_M, exposure
from ugvplan.plan.legs import join_leg_runs
from ugvplan.plan.planner import (
    BELIEF_EPS,
    KIND_ARRIVE,
    KIND_DEPART,
    KIND_MANEUVER,
    BeliefPrices,
    Plan,
    Planner,
    PlannerOptions,
    PlanningGraph,
    RegionData,
    RoutesToGoal,
    StateCosts,
    arc_costs,
    cost_factor,
    most_likely_route,
)
from ugvplan.terrain.soils import SoilTable

if TYPE_CHECKING:
    from ugvplan.settings import Mission, RegionSettings

log = logging.getLogger(__name__)

#: ``progress(done, total, seconds)``, called after each realization.
Progress = Callable[[int, int, float], object]

#: The strategies driven through every realization, then the two oracles (the fastest
#: route on the realized times, and the route of least realized objective: time plus the
#: exposure price), which know every realized time.
STRATEGIES = (
    "hyperpath_belief",
    "hyperpath_spatial",
    "hyperpath_adaptive",
    "hyperpath_by_P",
    "most_likely_route",
    "priced_route",
    "replanning_route",
    "soil_clairvoyant",
    "fastest_C",
    "fastest_C_plus_D",
    "oracle_objective",
    "oracle",
)
#: The oracles (not driven: planned on the realization itself).
ORACLES = ("oracle_objective", "oracle")
#: Driven strategies.
DRIVEN = tuple(s for s in STRATEGIES if s not in ORACLES)
#: The fallback of every strategy whose own re-plan finds no way on: the fastest route on
#: C over every arc of the map, without the arcs found blocked (of the soil the strategy
#: knows, with ``evaluation.last_resort: soil_state``, :meth:`Evaluator.last_resort_for`).
LAST_RESORTS_SAID = {
    "pooled": "fastest route on C over every arc, without the arcs found blocked",
    "soil_state": (
        "fastest route on C over every arc, without the arcs found blocked; for a strategy "
        "that knows the soil, over the arcs passable in some sample of that soil, on its C"
    ),
}
LAST_RESORT = LAST_RESORTS_SAID["pooled"]
#: ``replanning_route`` plans again when its route may be this much (relative) costlier
#: than the cheapest on the sensed map (:class:`_ReplanningPolicy`).
REPLAN_TOLERANCE = 0.05
#: ``hyperpath_belief``'s likelihood model (:class:`SoilBelief`): every blocking
#: probability is kept within [ε, 1 − ε]; a passable time is a mixture of (1 − ε) × uniform
#: on the state's range [C·(1 − κ), (C + D)·(1 + κ)] and ε × uniform on [0, the larger
#: state's (C + D)·(1 + κ)] (a time neither state explains says nothing about the state);
#: a belief within ε of 0 or 1 is taken as certain (``BELIEF_EPS``, the planner's).
BELIEF_MARGIN = 0.02
#: ``hyperpath_spatial`` (:class:`SpatialSoilBelief`) plans again when P(wet) on an arc
#: carrying flow in its hyperpath has moved this much since the plan.
SPATIAL_REPLAN_SHIFT = 0.5
#: Evidence is spread to cells within this many correlation lengths (ρ = e^-9 beyond 3).
SPATIAL_REACH = 3.0
#: Stream sub-keys of a realization: (HELD_OUT, r) DEM error, (HELD_OUT, r, k) others.
_SOIL, _CHOICE = 2, 3
#: Spawn key of the soil strata offset of a stream (no realization index reaches it).
_STRATA = 2**32
#: Bootstrap resamples for the standard errors of quantile metrics.
BOOTSTRAP = 200
#: Most bytes of realized arc times the held-out trade-off holds at once: its
#: realizations are taken in groups that fit (on the 100 km² square 11 of the 20, 47 MB
#: each), every λ planned again per group or every realization drawn again per λ,
#: whichever costs less (:func:`_tradeoff_runs`).
TRADEOFF_HELD_BYTES = 512 * 2**20
#: Bytes per arc of the mission's graph that each thread of the held-out trade-off after
#: the first holds beside its group of realizations (8 bytes per arc each): a λ's plan
#: and its evaluator's priced costs, a planner workspace, the drives' search arrays.
#: Measured as the second thread's addition to the trade-off's peak resident memory
#: (``bench/tradeoff_order.py``): 3.77 GB on the whole tile's west–east mission (44.2 M
#: arcs, groups of one realization), 77 bytes per arc; 0.97–1.01 GB on the 100 km²
#: square (5.85 M arcs, groups of 11), 78–84; raised by 10 %.
TRADEOFF_THREAD_BYTES_PER_ARC = 92


@dataclass
class Realization:
    """One held-out terrain: realized arc times, and what :meth:`TerrainWorld.detect`
    needs to tell who sees the vehicle."""

    index: int
    t_arc: np.ndarray
    wet_share: float
    field: np.ndarray | None = None
    state: np.ndarray | None = None
    stream_root: int = HELD_OUT


@numba.njit(cache=True, nogil=True)
def _put_taken(out, at, values, where):  # type: ignore[no-untyped-def]
    """``out[at] = values[where]`` without the temporary ``values[where]`` (an array over
    every maneuver arc of a realization, on a big region a third of a gigabyte)."""
    for k in range(at.size):
        out[at[k]] = values[where[k]]


@dataclass
class TerrainWorld:
    """Held-out realizations of a region's terrain: the DEM, the graph and the models.

    Any object with the same :meth:`realize`, :meth:`detect`, :meth:`map_times`,
    ``link_flanks``, ``link_length_m`` and (for a sensing radius) ``cell_xy`` can stand in
    for it (the tests drive hand-made networks so).
    """

    dem: Dem
    arrays: GraphArrays
    member: MemberSettings
    vehicle: Vehicle
    soils: SoilTable
    observers: pd.DataFrame | None
    params: ModelParams | None = None
    target_height_m: float = HMMWV_HEIGHT_M
    curvature: bool = True
    candidates: Candidates | None = None
    detection: Detection | None = None
    truth: Truth = field(default_factory=Truth)
    _union_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _map_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _lock: threading.Lock = field(
        default_factory=threading.Lock, init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        # Realizations are drawn on the part of the DEM that matters: the cells, the
        # observers and the candidate areas (every sight line lies in their bounding box).
        # The field's statistics do not depend on the window, and a small region of a
        # large DEM draws much less.
        xs: list[npt.ArrayLike] = [
            self.arrays.x,
            np.asarray(self.observers["x"]) if self.observers is not None else [],
        ]
        ys: list[npt.ArrayLike] = [
            self.arrays.y,
            np.asarray(self.observers["y"]) if self.observers is not None else [],
        ]
        if self.candidates is not None:
            b = shapely.total_bounds(self.candidates.geoms)
            xs.append(b[[0, 2]])
            ys.append(b[[1, 3]])
        x = np.concatenate([np.asarray(v, float) for v in xs])
        y = np.concatenate([np.asarray(v, float) for v in ys])
        pad = 2 * max(self.dem.res)
        self.dem = self.dem.window((x.min() - pad, y.min() - pad, x.max() + pad, y.max() + pad))
        # The window above is fixed by the region (its cells, the planner's observers and
        # candidates), whatever the truth: the same realization index is the same terrain
        # under every truth. The truth only changes what is drawn on it.
        self.map_params = self.params
        t = self.truth
        self.true_member = (
            MemberSettings(**{**asdict(self.member), **t.dem_error}) if t.dem_error else self.member
        )
        if t.speed_model:
            base = {} if self.params is None else asdict(self.params)
            self.params = ModelParams.from_config({**base, **t.speed_model})
        self.extra_observers = self._extra_observers()

    def _extra_observers(self) -> pd.DataFrame | None:
        """Observers the truth adds and the planner does not know (fixed per region)."""
        extra = self.truth.observers.extra
        if not extra:
            return None
        from ugvplan.models.observers import load_observers

        b = self.dem.bounds
        known = self.observers if self.observers is not None else pd.DataFrame({"x": [], "y": []})
        count = int(extra["count"])
        spec = {**extra, "count": count + len(known)}
        placed = load_observers(spec, self.dem, region_bounds=b)
        if len(known):
            d = np.hypot(
                placed["x"].to_numpy()[:, None] - known["x"].to_numpy()[None, :],
                placed["y"].to_numpy()[:, None] - known["y"].to_numpy()[None, :],
            ).min(axis=1)
            placed = placed[d > 2 * max(self.dem.res)]
        return placed.head(count).reset_index(drop=True)

    @property
    def link_flanks(self) -> np.ndarray:
        return self.arrays.flanks

    @property
    def cell_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Centroids of the cells (what the sensing radius is measured to)."""
        return np.asarray(self.arrays.x), np.asarray(self.arrays.y)

    @property
    def link_length_m(self) -> np.ndarray:
        return self.arrays.length_m

    def realize(self, graph: PlanningGraph, r: int, settings: EvaluationSettings) -> Realization:
        """Realized time of every planner arc in realization ``r`` (from its seeds)."""
        return self.realize_many([graph], r, settings)[0]

    def realize_many(self, graphs: list, r: int, settings: EvaluationSettings) -> list[Realization]:
        """Realization ``r`` for several planning graphs of the region, the terrain and the
        speed of every maneuver any of them uses computed once."""
        key = (settings.stream_root, int(r))
        fld = self.true_member.field(self.dem, key)
        a = self.arrays
        z = self.true_member.at_points(self.dem, key, a.x, a.y, field=fld)
        state = self._soil_state(r, settings)
        times = self._arc_times(graphs, z, state, self.params)
        return [
            Realization(
                index=int(r),
                t_arc=t_arc,
                wet_share=float(state.mean()),
                field=fld,
                state=state,
                stream_root=settings.stream_root,
            )
            for t_arc in times
        ]

    def _arc_times(
        self, graphs: list, z: np.ndarray, state: np.ndarray, params: ModelParams | None
    ) -> list[np.ndarray]:
        """Per graph, the time of every planner arc on elevations ``z`` (at the cells) and
        soil ``state`` (per cell, 0 dry / 1 wet)."""
        a = self.arrays
        terrain = member_terrain(a, z, self.vehicle, self.soils, params, cell_state=state[None, :])
        rows, where = self._maneuvers_of(graphs)
        dep, arr, _, _ = half_link_times_on(terrain)
        # one graph: each maneuver's time written to its arc; several: every maneuver any
        # of them uses computed once, then taken by each
        t_union = maneuver_times_of(terrain, a, rows) if len(graphs) > 1 else None
        out = []
        for g, pos in zip(graphs, where, strict=True):
            arcs = g.arcs_by_kind
            t_arc = np.empty(g.n_arcs)
            if t_union is None:
                maneuver_times_into(t_arc, arcs[KIND_MANEUVER], terrain, a, rows, pos)
            else:
                _put_taken(t_arc, arcs[KIND_MANEUVER], t_union, pos)
            t_arc[arcs[KIND_DEPART]] = dep[0][g.ref[arcs[KIND_DEPART]]]
            t_arc[arcs[KIND_ARRIVE]] = arr[0][g.ref[arcs[KIND_ARRIVE]]]
            out.append(t_arc)
        return out

    def map_times(self, graph: PlanningGraph, state: np.ndarray) -> np.ndarray:
        """The time of every planner arc on the map's own DEM (no error) in soil ``state``,
        with the planner's speed model: what a vehicle that knew the soil, but not the
        DEM's error, would expect (``soil_clairvoyant``). Kept per (graph, soil)."""
        key = (id(graph), state.tobytes())
        hit = self._map_cache.get(key)
        if hit is not None and hit[0] is graph:
            return hit[1]  # type: ignore[no-any-return]
        a = self.arrays
        z = bilinear(self.dem.z, self.dem.transform, a.x, a.y)
        t = self._arc_times([graph], z, state, self.map_params)[0]
        with self._lock:
            if len(self._map_cache) > 8:
                self._map_cache.clear()
            self._map_cache[key] = (graph, t)
        return t

    def _maneuvers_of(self, graphs: list) -> tuple[np.ndarray, list[np.ndarray]]:
        """The rows in the world's arrays of the maneuvers the planning graphs use (not
        those never passable in planning, nor through the goal), each once in id order, and
        per graph where its maneuver arcs are in that list. The same for every
        realization, so computed once per set of graphs."""
        key = tuple(id(g) for g in graphs)
        with self._lock:
            hit = self._union_cache.get(key)
            if hit is not None and all(a is b for a, b in zip(hit[0], graphs, strict=True)):
                return hit[1], hit[2]
        refs = [g.maneuver_ids for g in graphs]
        union = sorted_unique(np.concatenate(refs))
        where = [np.searchsorted(union, ref).astype(index_dtype(union.size)) for ref in refs]
        rows = self.arrays.maneuver_rows(union)
        with self._lock:
            self._union_cache[key] = (list(graphs), rows, where)
        return rows, where

    def _soil_state(self, r: int, s: EvaluationSettings) -> np.ndarray:
        """The soil of realization ``r`` per cell (0 dry, 1 wet): uniform soil stratified
        over the stream (exactly the expected number of wet realizations, see
        :class:`EvaluationSettings`), patchy soil a thresholded Gaussian field."""
        a = self.arrays
        n = a.x.size
        p, wetness, corr = s.soil
        root = s.stream_root
        if wetness == "uniform" or p in (0.0, 1.0):
            u = stream_rng(s.seed, (root, _STRATA)).random()
            wet = bool(stratified_wet(int(r) + 1, p, u)[int(r)])
            return np.full(n, 1 if wet else 0, dtype=np.int8)
        res = 0.5 * (self.dem.res[0] + self.dem.res[1])
        f = error_field(
            self.dem.shape, res, 1.0, corr, "gaussian", s.seed, key=(root, int(r), _SOIL)
        )
        col, row = ~self.dem.transform @ (a.x, a.y)
        rr = np.clip(np.floor(row).astype(np.int64), 0, self.dem.shape[0] - 1)
        cc = np.clip(np.floor(col).astype(np.int64), 0, self.dem.shape[1] - 1)
        return np.asarray(f[rr, cc] > norm.ppf(1.0 - p), dtype=np.int8)

    def true_observers(self, r: int, settings: EvaluationSettings) -> pd.DataFrame | None:
        """The fixed observers of realization ``r`` under the truth: the planner's, moved,
        turned and thinned by their own stream, and the truth's extra observers."""
        obs, t = self.observers, self.truth.observers
        if obs is None or not t.changes_anything:
            return obs
        rng = stream_rng(settings.seed, (settings.stream_root, int(r), STREAM_TRUTH_OBSERVERS))
        x0, y0, x1, y1 = self.dem.bounds
        inset = max(self.dem.res)  # a pixel inside the window: on the DEM, never off it
        dem = self.dem

        def on_ground(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            col, row = ~dem.transform @ (x, y)
            r = np.clip(np.floor(row).astype(np.int64), 0, dem.shape[0] - 1)
            c = np.clip(np.floor(col).astype(np.int64), 0, dem.shape[1] - 1)
            ok: np.ndarray = np.isfinite(dem.z[r, c])
            return ok

        window = (x0 + inset, y0 + inset, x1 - inset, y1 - inset)
        moved = t.perturb(obs, rng, window, valid=on_ground)
        if self.extra_observers is not None and len(self.extra_observers):
            moved = pd.concat([moved, self.extra_observers], ignore_index=True)
        return moved

    def detect(
        self, real: Realization, cells: np.ndarray, settings: EvaluationSettings
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per cell, the probability that some observer detects the vehicle and the
        expected number of observers detecting it, on realization ``real``: the fixed
        observers and the realization's own draw of candidates."""
        root = real.stream_root
        fixed = self.true_observers(real.index, settings)
        observers = member_observers(
            fixed, self.candidates, settings.seed, (root, real.index, STREAM_OBSERVERS)
        )
        assert real.field is not None
        _, p_det, n_det = exposure(
            self.dem.z + real.field, self.dem.transform, observers, self.arrays.x[cells],
            self.arrays.y[cells], self.target_height_m, self.curvature, detection=self.detection,
        )  # fmt: skip
        return p_det, n_det


@dataclass
class Run:
    """One strategy driven through one realization."""

    arcs: list[int] = field(default_factory=list)
    replans: int = 0
    backtracks: int = 0
    arrived: bool = False
    time_s: float = 0.0
    fell_back: bool = False


class Evaluator:
    """Drive the strategies of one plan through held-out realizations.

    Parameters
    ----------
    plan : Plan
        A planned mission (:func:`ugvplan.plan.planner.plan_mission`).
    world : TerrainWorld
        Where the realizations come from.
    settings : EvaluationSettings
    like : Evaluator, optional
        An evaluator of another plan of the same graph (the held-out trade-off's λ)
        whose graph-only parts this one shares: the trees of routes on C and C + D, the
        sensor, the arc pieces and the bound to the goal.
    """

    def __init__(
        self,
        plan: Plan,
        world: TerrainWorld,
        settings: EvaluationSettings,
        like: Evaluator | None = None,
    ) -> None:
        self.plan = plan
        self.world = world
        self.settings = settings
        g = plan.graph
        self.graph = g
        self.planner = plan.planner
        self.paths = plan.planner.paths
        self.lam = plan.options.exposure_weight if plan.options.risk_model == "exposure" else 0.0
        # realized-cost multiplier per arc, consistent with the planner's costs
        costs = arc_costs(g, plan.options)
        self.cost_factor = cost_factor(g.C, costs)
        # the planner's own cost of a single route: the priced cost plus the
        # Spiess-Florian waiting term 1/F of the arc (what a hyperpath of one arc per node
        # would charge), in one array (the evaluation's memory is counted in arcs)
        self.priced = np.divide(1.0, plan.F, out=np.full(g.n_arcs, np.inf), where=plan.F > 0)
        self.priced += costs
        self.priced[~g.allowed] = np.inf
        del costs
        # the route strategies re-plan on trees of cheapest routes to the goal, built on
        # first use (:meth:`tree`); the trees on C and C + D and what else depends on the
        # graph alone are shared with ``like``, an evaluator of another plan of the graph
        self._trees: dict[str, RoutesToGoal] = {}
        self._lock: threading.Lock
        self._graph_trees: dict[str, RoutesToGoal]
        self.to_goal: np.ndarray | None
        self._pieces: _ArcPieces
        self.sensor: _Sensor
        if like is not None:
            if like.graph is not g:
                raise ValueError("an evaluator shares only with one of the same graph")
            self._lock = like._lock
            self._graph_trees = like._graph_trees
            self.to_goal = like.to_goal
            self._pieces = like._pieces
            self.sensor = like.sensor
        else:
            self._lock = threading.Lock()
            self._graph_trees = {}
            self.to_goal = g.bound_from(g.destination) if g.h_scale > 0 else None
            self._pieces = _ArcPieces(g, world.link_flanks, world.link_length_m)
            radius = settings.sensing_radius_m
            cx, cy = world.cell_xy if radius > 0 else (np.zeros(0), np.zeros(0))
            self.sensor = _Sensor(g, self.paths, np.asarray(cx), np.asarray(cy), radius)

    def exposure_priced(self, t: np.ndarray, arcs: np.ndarray | None = None) -> np.ndarray:
        """Times ``t`` of ``arcs`` (default every arc) priced by their exposure, ``t·(1 +
        λ·p)``: the objective of the objective oracle, and the cost of an arc sensed
        passable (its block price and wait are known); ``inf`` where ``t`` is. Computed
        when asked, not kept (an array over every arc: on the whole tile 0.35 GB)."""
        p = self.graph.p if arcs is None else self.graph.p[arcs]
        out: np.ndarray = p.astype(np.float64)
        out *= self.lam
        out += 1.0
        out *= t
        return out

    #: The trees of :meth:`tree` that depend on the graph alone (not on the plan's λ).
    GRAPH_TREES = ("fastest_C", "fastest_C_plus_D", *(f"last_resort_{s}" for s in STATES))

    def tree(self, name: str) -> RoutesToGoal | None:
        """The tree of cheapest routes to the goal that route strategy ``name`` re-plans
        on (None for one without: ``most_likely_route``), built on first use and shared
        by this evaluator's clones: ``fastest_C`` on C over every arc (also every
        strategy's last resort, :class:`_Policy`), ``fastest_C_plus_D`` on C + D over the
        arcs the planner allows, ``priced_route`` on the priced cost; and
        ``last_resort_dry`` / ``last_resort_wet``, on a soil state's C over the arcs
        passable in some sample of it (:meth:`last_resort_for`; a graph with per-state
        costs)."""
        if name not in (*self.GRAPH_TREES, "priced_route"):
            return None
        trees = self._graph_trees if name in self.GRAPH_TREES else self._trees
        with self._lock:
            hit = trees.get(name)
            if hit is None:
                g = self.graph
                if name == "fastest_C":
                    weight = g.C
                elif name == "fastest_C_plus_D":
                    weight = np.where(g.allowed, g.C + g.D, np.inf)
                elif name.startswith("last_resort_"):
                    assert g.states is not None
                    weight = g.states.C[STATES.index(name.removeprefix("last_resort_"))]
                else:
                    weight = self.priced
                hit = trees[name] = self.planner.route_to_goal(weight)
        return hit

    @property
    def priced_tree(self) -> RoutesToGoal:
        """The tree of cheapest priced routes (``priced_route``'s, and where
        ``replanning_route`` starts)."""
        tree = self.tree("priced_route")
        assert tree is not None
        return tree

    @property
    def last_resort(self) -> RoutesToGoal:
        """The tree every strategy falls back to (:data:`LAST_RESORT`)."""
        tree = self.tree("fastest_C")
        assert tree is not None
        return tree

    def last_resort_for(self, soil: int | np.ndarray | None) -> RoutesToGoal:
        """The tree a strategy that knows the soil ``soil`` falls back to: with
        ``evaluation.last_resort: soil_state`` the fastest routes on C over the arcs
        passable in some planning sample of that soil (``soil``: the state of the whole
        region, 0 dry or 1 wet, or one per cell, an arc taking its crossed cell's), on the
        state's own C; else, or without a known soil or per-state costs, the pooled
        :attr:`last_resort`. The trees of one state for the whole region are kept
        (:meth:`tree`)."""
        g = self.graph
        if soil is None or self.settings.last_resort == "pooled" or g.states is None:
            return self.last_resort
        if np.ndim(soil) == 0:
            tree = self.tree(f"last_resort_{STATES[int(soil)]}")
            assert tree is not None
            return tree
        C = g.states.C
        wet = np.asarray(soil)[g.via_cell] > 0
        return self.planner.route_to_goal(np.where(wet, C[1], C[0]))

    # ------------------------------------------------------------------ realizations

    def realization(self, r: int) -> Realization:
        """Realized arc times of realization ``r`` (reproducible from the seed)."""
        return self.world.realize(self.graph, r, self.settings)

    # ------------------------------------------------------------------ strategies

    def drive(self, name: str, real: Realization, oracle_time: float) -> Run:
        """Simulate one strategy (a name of :data:`DRIVEN`) through a realization.

        At every node the vehicle senses the arcs leaving it and every arc whose crossed
        cell lies within ``sensing_radius_m`` (:class:`_Sensor`); the blocked ones are
        remembered. The strategy re-plans from the node, without the arcs it knows are
        blocked, when it has no passable arc to take, when an arc of its plan ahead is
        sensed blocked, and (``replanning_route``) when sensing changes the cost of an arc
        by more than :data:`REPLAN_TOLERANCE`. When the strategy's own re-plan finds no
        way on, it takes for the rest of the run the last resort (:data:`LAST_RESORT`, the
        same for every strategy); when no route is left from the node (a dead end: every
        way on is blocked, and maneuvers never turn back) it backs out along the arc it
        came by, in the same realized time, avoids that arc from then on and re-plans from
        there. The run fails when no route is left from the start or the time exceeds
        ``max_time_factor`` × the oracle's.
        """
        g, t = self.graph, real.t_arc
        budget = self.settings.max_time_factor * oracle_time
        policy = self._policy(name, real)
        run = Run()
        blocked = np.zeros(g.n_arcs, dtype=bool)
        trail: list[int] = []
        node = g.origin
        replanned_at = -1  # a re-plan that leaves no arc to take here is no way on
        while node != g.destination:
            sensed = self.sensor.at(node)
            hit = sensed[~np.isfinite(t[sensed])]
            new = hit[~blocked[hit]]
            blocked[new] = True
            policy.sense(node, sensed, new, t)
            a = policy.next(node, t, blocked)
            if a is None:
                run.replans += 1
                if replanned_at != node and policy.replan(node, blocked):
                    replanned_at = node
                    continue
                if not trail:
                    run.fell_back = policy.in_last_resort
                    return run  # no route left from the start
                back = trail.pop()
                blocked[back] = True
                run.backtracks += 1
                run.arcs.append(back)
                run.time_s += float(t[back])
                node = int(g.tail[back])
                policy.invalidate()
            else:
                run.arcs.append(a)
                trail.append(a)
                run.time_s += float(t[a])
                node = int(g.head[a])
                replanned_at = -1
            if run.time_s > budget:
                run.fell_back = policy.in_last_resort
                return run
        run.arrived = True
        run.fell_back = policy.in_last_resort
        return run

    def _policy(self, name: str, real: Realization) -> _Policy:
        if name == "hyperpath_belief":
            return _BeliefPolicy(self)
        if name == "hyperpath_spatial":
            return _SpatialBeliefPolicy(self)
        if name in ("hyperpath_adaptive", "hyperpath_by_P"):
            rng = stream_rng(self.settings.seed, (real.stream_root, real.index, _CHOICE))
            return _HyperpathPolicy(self, by_p=name == "hyperpath_by_P", rng=rng)
        if name == "replanning_route":
            return _ReplanningPolicy(self)
        if name == "soil_clairvoyant":
            assert real.state is not None
            # the map's times in the realization's soil, priced like a sensed arc
            weight = self.exposure_priced(self.world.map_times(self.graph, real.state))
            state = np.asarray(real.state)
            soil = int(state[0]) if (state == state[0]).all() else state
            return _RoutePolicy(self, name, tree=self.planner.route_to_goal(weight), soil=soil)
        return _RoutePolicy(self, name)

    def _cheapest(self, weight: np.ndarray) -> tuple[np.ndarray, float]:
        """Arcs and cost of the cheapest route from the start to the goal on ``weight``
        (an empty route and ``inf`` when there is none)."""
        g = self.graph
        cost, arcs, _ = self.paths.search(weight, g.origin, g.destination, heuristic=self.to_goal)
        return np.asarray(arcs, dtype=np.int64), float(cost)

    def _oracle_objective(self, real: Realization) -> Run:
        """The route of least realized objective Σ t·(1 + λ·p): the bound of regret in
        the planner's own terms."""
        arcs, cost = self._cheapest(self.exposure_priced(real.t_arc))
        if not np.isfinite(cost):
            return Run()
        time_s = float(np.sum(real.t_arc[arcs]))
        return Run(arcs=[int(a) for a in arcs], arrived=True, time_s=time_s)

    def _oracle(self, real: Realization) -> Run:
        arcs, cost = self._cheapest(real.t_arc)
        if not np.isfinite(cost):
            return Run()
        return Run(arcs=[int(a) for a in arcs], arrived=True, time_s=cost)

    # ------------------------------------------------------------------ evaluation

    def evaluate(
        self, progress: Progress | None = None, workers: int | None = None
    ) -> tuple[pd.DataFrame, dict]:
        """Every strategy in every realization.

        Parameters
        ----------
        progress : callable, optional
            ``progress(done, total, seconds)`` after each realization.
        workers : int, optional
            Realizations evaluated at once, in threads (default: numba's thread count,
            i.e. the job's threads); each thread's kernels then run on one core. The
            result does not depend on it: a realization depends only on its index.

        Returns
        -------
        runs : DataFrame
            One row per realization × strategy: ``realization, strategy, arrived,
            time_s, oracle_time_s, regret_s, objective_s, regret_objective_s, exposure_s,
            observer_seconds, in_view_share, replans, backtracks, fell_back, steps,
            wet_share`` (NaN for failed runs).
        metrics : dict
            :func:`summarise` of the runs.
        """
        return evaluate_together([self], progress, workers)[0]

    def on_stream(self, settings: EvaluationSettings) -> Evaluator:
        """This evaluator on ``settings`` that differ from its own in the stream and the
        number of realizations only (the held-out trade-off's validation stream): its
        trees, arrays and planner shared, so it is queried in this one's thread.

        Raises
        ------
        ValueError
            ``settings`` differ in anything else.
        """
        mine = self.settings
        if replace(settings, stream=mine.stream, realizations=mine.realizations) != mine:
            raise ValueError("another stream of the same evaluation settings only")
        other = copy.copy(self)
        other.settings = settings
        return other

    def _clone(self) -> Evaluator:
        """An evaluator sharing everything read-only, with a planner workspace of its own."""
        other = copy.copy(self)
        other.planner = self.planner.clone()
        return other

    def _one(
        self,
        r: int,
        real: Realization | None = None,
        strategies: tuple = STRATEGIES,
        oracle: Run | None = None,
    ) -> list[dict]:
        """The rows of realization ``r``: one per strategy and the oracles'. Given the
        realization's ``oracle`` run (the same for every plan of the graph), it is not
        searched again, and the objective oracle is left out (its row, and the
        ``regret_objective_s`` it gives, with it)."""
        real = self.realization(r) if real is None else real
        if oracle is None:
            oracle = self._oracle(real)
            runs = {"oracle": oracle, "oracle_objective": self._oracle_objective(real)}
        else:
            runs = {"oracle": oracle}
        driven = [n for n in strategies if n in DRIVEN]
        if oracle.arrived:
            for name in driven:
                runs[name] = self.drive(name, real, oracle.time_s)
        else:
            runs.update({name: Run() for name in driven})
        exposure = self._exposure(real, runs)
        objective = {
            name: float(np.sum(self.exposure_priced(real.t_arc[idx], idx)))
            for name, run in runs.items()
            for idx in [np.asarray(run.arcs, dtype=np.int64)]
        }
        rows = []
        for name in [n for n in STRATEGIES if n in runs]:
            run = runs[name]
            ex, obs_s = exposure[name]
            ok = run.arrived
            rows.append(
                {
                    "realization": r,
                    "strategy": name,
                    "arrived": ok,
                    "time_s": run.time_s if ok else np.nan,
                    "oracle_time_s": oracle.time_s if oracle.arrived else np.nan,
                    "regret_s": run.time_s - oracle.time_s if ok else np.nan,
                    "objective_s": objective[name] if ok else np.nan,
                    "regret_objective_s": (
                        objective[name] - objective["oracle_objective"]
                        if ok and "oracle_objective" in runs and runs["oracle_objective"].arrived
                        else np.nan
                    ),
                    "exposure_s": ex if ok else np.nan,
                    "observer_seconds": obs_s if ok else np.nan,
                    "in_view_share": ex / run.time_s if ok and run.time_s > 0 else np.nan,
                    "replans": run.replans,
                    "backtracks": run.backtracks,
                    "fell_back": run.fell_back,
                    "steps": len(run.arcs),
                    "wet_share": real.wet_share,
                }
            )
        return rows

    def _exposure(self, real: Realization, runs: dict[str, Run]) -> dict[str, tuple]:
        """Per run: seconds in view (weighted by detection) and observer-seconds Σ t·n (n
        the expected number of observers detecting), from which P(detected) at a rate r
        per observer-second is 1 − exp(−r·Σ t·n) (:func:`summarise`). Visibility is
        computed only for the cells driven through (:meth:`TerrainWorld.detect`)."""
        arcs = np.unique(
            np.concatenate([np.asarray(r.arcs, dtype=np.int64) for r in runs.values()])
        )
        out = {name: (0.0, 0.0) for name in runs}
        if arcs.size == 0:
            return out
        cells, weights = self._pieces.of(arcs)
        uniq, inv = np.unique(cells[cells >= 0], return_inverse=True)
        p_det, n_det = self.world.detect(real, uniq, self.settings)
        pd_cell = np.zeros(cells.shape)
        nd_cell = np.zeros(cells.shape)
        pd_cell[cells >= 0] = p_det[inv]
        nd_cell[cells >= 0] = n_det[inv]
        # pieces: 0 the main cell, (1, 2) flanks of the entry half, (3, 4) of the exit half;
        # a flanking edge is in view as much as the more visible of its two cells
        p_in = np.maximum(pd_cell[:, 1], pd_cell[:, 2])
        p_out = np.maximum(pd_cell[:, 3], pd_cell[:, 4])
        seen_share = pd_cell[:, 0] * weights[:, 0] + p_in * weights[:, 1] + p_out * weights[:, 2]
        n_in = np.maximum(nd_cell[:, 1], nd_cell[:, 2])
        n_out = np.maximum(nd_cell[:, 3], nd_cell[:, 4])
        obs_share = nd_cell[:, 0] * weights[:, 0] + n_in * weights[:, 1] + n_out * weights[:, 2]
        pos = {int(a): i for i, a in enumerate(arcs)}
        for name, run in runs.items():
            if not run.arcs:
                continue
            idx = np.fromiter((pos[a] for a in run.arcs), dtype=np.int64, count=len(run.arcs))
            t = real.t_arc[np.asarray(run.arcs, dtype=np.int64)]
            out[name] = (float(np.sum(t * seen_share[idx])), float(np.sum(t * obs_share[idx])))
        return out


def evaluate_together(
    evaluators: list[Evaluator],
    progress: Progress | None = None,
    workers: int | None = None,
    strategies: tuple = STRATEGIES,
) -> list[tuple[pd.DataFrame, dict]]:
    """Evaluate several plans of one region on the same realizations.

    Each realization's terrain (its DEM, soil, the speed of every maneuver any of the plans
    uses) is computed once and shared by the plans (:meth:`TerrainWorld.realize_many`);
    realizations run ``workers`` at a time in threads (see :meth:`Evaluator.evaluate`).
    The evaluators must share their world and settings. ``strategies`` limits the
    strategies driven (the oracles always run).

    Returns
    -------
    list of (runs, metrics)
        One per evaluator, as :meth:`Evaluator.evaluate` returns.
    """
    if not evaluators:
        return []
    world, settings = evaluators[0].world, evaluators[0].settings
    n = settings.realizations
    workers = numba.get_num_threads() if workers is None else max(1, int(workers))
    results: list[list[list[dict]]] = [[[] for _ in range(n)] for _ in evaluators]

    def one(evs: list[Evaluator], r: int) -> list[list[dict]]:
        if len(evs) == 1:
            return [evs[0]._one(r, strategies=strategies)]
        reals = world.realize_many([ev.graph for ev in evs], r, settings)
        return [ev._one(r, real, strategies) for ev, real in zip(evs, reals, strict=True)]

    if workers <= 1 or n <= 1:
        for r in range(n):
            t0 = time.perf_counter()
            for k, rows in enumerate(one(evaluators, r)):
                results[k][r] = rows
            if progress is not None:
                progress(r + 1, n, time.perf_counter() - t0)
    else:
        local = threading.local()

        def job(r: int) -> tuple[int, list[list[dict]], float]:
            if not hasattr(local, "evs"):
                numba.set_num_threads(1)  # thread-local: one core per worker
                local.evs = [ev._clone() for ev in evaluators]
            t0 = time.perf_counter()
            return r, one(local.evs, r), time.perf_counter() - t0

        with ThreadPoolExecutor(max_workers=workers) as pool:
            for done, fut in enumerate(as_completed([pool.submit(job, r) for r in range(n)])):
                r, parts, seconds = fut.result()
                for k, part in enumerate(parts):
                    results[k][r] = part
                if progress is not None:
                    progress(done + 1, n, seconds)
    out = []
    for per_r in results:
        table = pd.DataFrame([row for rows in per_r for row in rows])
        if len(table):
            table["strategy"] = pd.Categorical(table["strategy"], categories=STRATEGIES)
        out.append(
            (
                table,
                summarise(
                    table, settings.seed, settings.max_time_factor, settings.detection_rates_per_s
                ),
            )
        )
    return out


def heldout_tradeoff(
    evaluators: Evaluator | list[Evaluator],
    redraw: bool | None = None,
    workers: int | None = None,
    memory_mb: float | None = None,
) -> dict:
    """The trade-off sweep of an evaluator's plan judged on held-out axes.

    Each λ of the plan's ``tradeoff_weights`` is planned again and its
    ``hyperpath_adaptive`` strategy driven through ``tradeoff_realizations`` realizations
    of the **validation** stream (never the reported test stream), beside the plan's
    ``fastest_C`` and ``priced_route`` on the same realizations (paired). A mission's
    legs (a list of evaluators, one per leg) are each planned at the λ and their runs
    joined (:func:`ugvplan.plan.legs.join_leg_runs`); a λ unplannable on some leg is left
    out. The plan's evaluators lend their trees and arrays (:meth:`Evaluator.on_stream`),
    and are queried in this thread.

    Parameters
    ----------
    evaluators : Evaluator or list of Evaluator
        The plan's evaluator, or one per leg of a mission.
    redraw : bool, optional
        Where the realizations do not fit in memory together (more than one group of
        :data:`TRADEOFF_HELD_BYTES`): True plans each λ once and draws every realization
        again for each λ, False draws each realization once and plans every λ again for
        each group; None (default) takes whichever costs less by the times of the first
        group (:func:`_tradeoff_runs`). The points do not depend on it.
    workers : int, optional
        Threads the sweep runs in after its first plan (default numba's thread count: the
        job's threads), each holding one λ's plan or one group of realizations at a time
        (:func:`_tradeoff_runs`). The points do not depend on it.
    memory_mb : float, optional
        The memory the job may take, MB (default the machine's): the threads after the
        first are those whose share of it fits (:func:`_tradeoff_threads`).

    Returns
    -------
    dict
        ``points``: per λ the failure-counted mean time, the mean exposure (arrived runs),
        their standard errors, the arrival rate and whether another λ is at least as good
        on both axes and better on one (``dominated``); ``baselines``: the same for
        ``fastest_C`` and ``priced_route``; ``realizations`` and ``stream``. Empty (no
        ``points``) under the thesis model, without a sweep, or with
        ``tradeoff_realizations: 0``.
    """

    leg_evaluators = [evaluators] if isinstance(evaluators, Evaluator) else evaluators
    settings = leg_evaluators[0].settings
    options = leg_evaluators[0].plan.options
    n = settings.tradeoff_realizations
    out: dict = {"realizations": n, "stream": "validation", "points": [], "baselines": {}}
    if n == 0 or options.risk_model != "exposure" or not options.tradeoff_weights:
        return out
    val = replace(settings, stream="validation", realizations=n)
    workers = numba.get_num_threads() if workers is None else max(1, int(workers))
    if memory_mb is None:
        from ugvplan.workflow.resources import memory_limit_mb

        memory_mb = memory_limit_mb()
    memory_bytes = memory_mb * 1e6
    weights = sorted(set(options.tradeoff_weights))
    per_leg: list[dict[object, pd.DataFrame]] = []
    for leg_ev in leg_evaluators:
        rows_of = _tradeoff_runs(leg_ev, val, weights, redraw, workers, memory_bytes)
        per_leg.append({key: pd.DataFrame(rows) for key, rows in rows_of.items()})
    rows = {
        key: join_leg_runs([t[key] for t in per_leg])
        for key in per_leg[0]
        if all(key in t for t in per_leg)
    }

    def point(table: pd.DataFrame, name: str) -> dict:
        t = table[table["strategy"] == name]
        fc = failure_counted_time(t, settings.max_time_factor).to_numpy(np.float64)
        fc = fc[np.isfinite(fc)]
        ex = t.loc[t["arrived"], "exposure_s"].to_numpy(np.float64)
        return {
            "time_failure_counted_mean_s": float(fc.mean()) if fc.size else None,
            "time_failure_counted_mean_s_se": _se_mean(fc) if fc.size else None,
            "exposure_mean_s": float(ex.mean()) if ex.size else None,
            "exposure_mean_s_se": _se_mean(ex) if ex.size else None,
            "arrived_fraction": float(t["arrived"].mean()) if len(t) else None,
        }

    points = [
        {"exposure_weight": key, **point(rows[key], "hyperpath_adaptive")}
        for key in rows
        if key != "baselines"
    ]
    for pt in points:
        a, b = pt["time_failure_counted_mean_s"], pt["exposure_mean_s"]
        pt["dominated"] = (
            a is None
            or b is None
            or any(
                q is not pt
                and q["time_failure_counted_mean_s"] is not None
                and q["exposure_mean_s"] is not None
                and q["time_failure_counted_mean_s"] <= a
                and q["exposure_mean_s"] <= b
                and (q["time_failure_counted_mean_s"] < a or q["exposure_mean_s"] < b)
                for q in points
            )
        )
    table = rows["baselines"]
    out["points"] = points
    out["baselines"] = {name: point(table, name) for name in ("fastest_C", "priced_route")}
    return out


def _tradeoff_runs(
    base: Evaluator,
    val: EvaluationSettings,
    weights: list[float],
    redraw: bool | None,
    workers: int = 1,
    memory_bytes: float = math.inf,
) -> dict[object, list[dict]]:
    """The held-out trade-off's runs on one leg (:func:`heldout_tradeoff`): per λ of
    ``weights`` that can be planned, ``hyperpath_adaptive``'s rows, and under
    ``"baselines"`` those of ``fastest_C`` and ``priced_route``, each in realization order.

    The realizations are held in groups of at most :data:`TRADEOFF_HELD_BYTES` (8 bytes per
    arc each). With one group, it is drawn once and every λ planned once. With G > 1
    groups, either each group is drawn once and every λ planned again for it (``redraw``
    False: G·L plans of the L weights, n draws of the n realizations), or each λ is
    planned once and every realization drawn again for it (True: L plans, L·n draws).
    None takes the cheaper by the times of the first group's draws and the first λ's
    plan: the second when (L − 1)·n draws cost less than (G − 1)·L plans. On the 100
    km² square the first (2 groups; 8 plans of about a second against 140 draws of
    half a second); on the whole tile's west–east mission (44 M arcs, one realization per
    group) the second (152 plans of about 22 s against 140 draws of 5–8 s).

    The first λ on the first group is run in this thread (it times the two and measures
    the memory they take). The rest runs in up to ``workers`` threads, as many as fit in
    ``memory_bytes`` (:func:`_tradeoff_threads`), each with a planner workspace of its own,
    in units that each hold one group or one λ's plan: a λ over every group (redraw), a
    group over every λ (the other order), or a share of the weights on the one group.
    Each thread thus holds what the one thread does. The planner and the draws are
    deterministic, a realization's oracle and baselines are computed once (by the first
    thread to reach its group) and the rows are put in realization order, so the rows
    are the same in any order and any number of threads."""
    from ugvplan.plan.planner import plan_graph

    leg, world = base.plan, base.world
    base = base.on_stream(val)
    n = val.realizations
    group = max(1, TRADEOFF_HELD_BYTES // (8 * leg.graph.n_arcs))
    groups = [range(first, min(n, first + group)) for first in range(0, n, group)]
    rows: dict[tuple[object, int], list[dict]] = {}  # (λ or "baselines", r) → its rows
    oracles: dict[int, Run] = {}  # of a realization, the same for every λ (the same graph)
    group_locks = {indices.start: threading.Lock() for indices in groups}
    unplannable: set[float] = set()
    baselines = ("fastest_C", "priced_route")
    draw_s: list[float] = []  # the first group's seconds per draw (no oracle search)
    local = threading.local()

    def mine() -> Evaluator:
        """This thread's evaluator of the plan: ``base`` in the calling thread and the
        first lane, a clone with a planner workspace of its own in the others."""
        return getattr(local, "base", base)

    def drawn(indices: range) -> list[Realization]:
        """The realizations ``indices``; the first time, their oracles and baselines."""
        clock = time.perf_counter()
        reals = [world.realize(leg.graph, r, val) for r in indices]
        if not draw_s:
            draw_s.append((time.perf_counter() - clock) / len(reals))
        with group_locks[indices.start]:
            if indices.start not in oracles:
                ev = mine()
                for r, real in zip(indices, reals, strict=True):
                    oracles[r] = ev._oracle(real)
                drive(ev, "baselines", baselines, indices, reals)
        return reals

    def at(lam: float) -> Evaluator | None:
        """λ's evaluator: this thread's planner at λ (its search structures, no soil-state
        plans, which the strategy judged does not use, the graph's baseline routes);
        None when no hyperpath reaches the goal at λ."""
        if lam in unplannable:
            return None
        ev = mine()
        planner = ev.planner.at_weight(lam)
        try:
            p = plan_graph(
                leg.graph, planner.options, sweep=False, planner=planner, states=False,
                baselines=leg.baselines, keep_search=True,
            )  # fmt: skip
        except InputError:
            unplannable.add(lam)
            return None
        return Evaluator(p, world, val, like=ev)

    def drive(ev: Evaluator, key: object, names: tuple, indices: range, reals: list) -> None:
        # the objective oracle, which depends on λ, judges no point and is not searched
        for r, real in zip(indices, reals, strict=True):
            rows[key, r] = ev._one(r, real, names, oracles[r])

    def judge(lam: float, ev: Evaluator | None, indices: range, reals: list) -> None:
        if ev is not None:
            drive(ev, lam, ("hyperpath_adaptive",), indices, reals)

    def each_group(lam: float, ev: Evaluator | None, among: list[range]) -> None:
        """λ (planned as ``ev``, or now) on every group of ``among``, each drawn."""
        ev = at(lam) if ev is None else ev
        if ev is None:
            return
        for indices in among:
            reals = drawn(indices)
            judge(lam, ev, indices, reals)
            del reals

    def each_weight(lams: list[float], indices: range, reals: list | None) -> None:
        """Every λ of ``lams`` on the group ``indices`` (drawn now unless given)."""
        reals = drawn(indices) if reals is None else reals
        for lam in lams:
            judge(lam, at(lam), indices, reals)

    with ResidentPeak() as one_thread:  # what one thread's group, λ plan and drives hold
        first = drawn(groups[0])
        clock = time.perf_counter()
        ev = at(weights[0])
        plan_s = time.perf_counter() - clock
        judge(weights[0], ev, groups[0], first)
    if len(groups) > 1 and redraw is None:
        redraw = (len(weights) - 1) * n * draw_s[0] < (len(groups) - 1) * len(weights) * plan_s
        log.info(
            "held-out trade-off: %d groups of %d realizations, %s (a draw %.1f s, a plan "
            "%.1f s)", len(groups), group,
            "each λ planned once, the realizations drawn again for each"
            if redraw else "each group drawn once, every λ planned again for it",
            draw_s[0], plan_s,
        )  # fmt: skip
    # the units of work left, each holding one group or one λ's plan; the first is run by
    # this thread's evaluator (it may drive the first λ's plan, which shares its workspace)
    units: list[Callable[[], None]] = []
    if len(groups) > 1 and redraw:
        units.append(partial(each_group, weights[0], ev, groups[1:]))
        units += [partial(each_group, lam, None, groups) for lam in weights[1:]]
    elif len(groups) > 1:
        units.append(partial(each_weight, weights[1:], groups[0], first))
        units += [partial(each_weight, weights, g, None) for g in groups[1:]]
    else:  # one group, held: the weights shared out among the threads
        shares = min(max(1, workers), len(weights) - 1)
        units += [
            partial(each_weight, weights[1 + k :: shares], groups[0], first) for k in range(shares)
        ]
    del ev, first  # held by the units that use them, and by no one else
    per_thread = (TRADEOFF_THREAD_BYTES_PER_ARC + 8 * min(group, n)) * leg.graph.n_arcs
    threads = _tradeoff_threads(min(workers, len(units)), one_thread.peak, per_thread, memory_bytes)
    lanes = [base, *(base._clone() for _ in range(threads - 1))]
    if len(lanes) == 1:
        while units:
            units.pop(0)()  # each unit's plan and realizations gone after it
    else:
        first_unit, queue = units[0], units[1:]
        queue_lock = threading.Lock()
        del units

        def lane(evaluator: Evaluator, unit: Callable[[], None] | None) -> None:
            """Run ``unit`` (when given), then units from the queue until it is empty."""
            numba.set_num_threads(1)  # thread-local: one core per lane
            local.base = evaluator
            while True:
                if unit is None:
                    with queue_lock:
                        if not queue:
                            return
                        unit = queue.pop(0)
                try:
                    unit()
                except BaseException:
                    with queue_lock:
                        queue.clear()  # the other lanes stop after their unit
                    raise
                unit = None  # its plan and realizations go with it

        with ThreadPoolExecutor(max_workers=len(lanes)) as pool:
            futures = [pool.submit(lane, lanes[0], first_unit)]
            futures += [pool.submit(lane, e, None) for e in lanes[1:]]
            del lanes, first_unit
            for fut in as_completed(futures):
                fut.result()
    rows_of: dict[object, list[dict]] = {}
    for key in ("baselines", *weights):
        if any((key, r) in rows for r in range(n)):
            rows_of[key] = [row for r in range(n) for row in rows.get((key, r), [])]
    return rows_of


def _tradeoff_threads(workers: int, one_thread: int | None, per_thread: int, budget: float) -> int:
    """How many of ``workers`` threads the held-out trade-off runs in: with k threads it
    holds about ``one_thread`` (this process's resident bytes at the peak of the first
    λ on the first group) + (k − 1) × ``per_thread`` (a further thread's group of
    realizations and :data:`TRADEOFF_THREAD_BYTES_PER_ARC`), which must stay within
    ``budget`` bytes. One where the system does not tell the resident memory."""
    if workers <= 1 or one_thread is None:
        return 1
    k = workers
    while k > 1 and one_thread + (k - 1) * per_thread > budget:
        k -= 1
    log.info(
        "held-out trade-off in %d of %d threads (%d would hold about %.1f GB of the job's "
        "%.1f GB)", k, workers, workers, (one_thread + (workers - 1) * per_thread) / 1e9,
        budget / 1e9,
    )  # fmt: skip
    return k


class _Policy:
    """How a strategy picks its next arc and re-plans (see :meth:`Evaluator.drive`).

    A strategy whose own re-plan finds no way on falls back, for the rest of the run, to
    the last resort (:data:`LAST_RESORT`): the fastest route on C over every arc passable
    in some sample (the maneuvers the plan left out included), re-planned on the tree of
    such routes. The subclasses say how the strategy picks its arcs (``_next``), what it
    makes of what it senses (``sense``) and how it re-plans (``_replan``).
    """

    def __init__(self, ev: Evaluator) -> None:
        self.ev = ev
        self.route = np.empty(0, np.int64)
        self.k = 0
        self.in_last_resort = False
        self.stale = False
        self._last_resort: RoutesToGoal | None = None  # taken when first needed
        self._workspace: SearchWorkspace | None = None

    def sense(self, node: int, sensed: np.ndarray, new_blocked: np.ndarray, t: np.ndarray) -> None:
        """What the vehicle sensed at ``node``: every arc of ``sensed`` (realized times
        ``t``), of which ``new_blocked`` were found blocked just now."""
        if new_blocked.size and self.route.size > self.k:
            ahead = self.route[self.k :]
            if np.isin(new_blocked, ahead).any():
                self.stale = True

    def next(self, node: int, t: np.ndarray, blocked: np.ndarray) -> int | None:
        """The arc to take from ``node`` (passable now), or None to re-plan."""
        if self.stale:
            self.stale = False
            return None
        return self._follow(node, t) if self.in_last_resort else self._next(node, t)

    def replan(self, node: int, blocked: np.ndarray) -> bool:
        """Plan again from ``node`` without ``blocked`` arcs; False if no route is left."""
        if not self.in_last_resort and self._replan(node, blocked):
            return True
        self.in_last_resort = True
        if self._last_resort is None:
            self._last_resort = self.ev.last_resort_for(self.known_soil())
        return self._set_route(self._last_resort.route(node, blocked, self.workspace))

    @property
    def workspace(self) -> SearchWorkspace:
        """The run's arrays for its route searches (:meth:`RoutesToGoal.route`), made on
        first use: a run that feels its way out of closed ground re-plans hundreds of
        times, each search settling a few hundred nodes of millions."""
        if self._workspace is None:
            self._workspace = self.ev.paths.workspace()
        return self._workspace

    def invalidate(self) -> None:
        """Forget the current plan (the vehicle backed out of a dead end)."""
        self._set_route(np.empty(0, np.int64))

    def known_soil(self) -> int | np.ndarray | None:
        """The soil the strategy knows when it falls back (:meth:`Evaluator.last_resort_for`):
        None, it does not."""
        return None

    def _next(self, node: int, t: np.ndarray) -> int | None:
        return self._follow(node, t)

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        raise NotImplementedError

    def _set_route(self, route: np.ndarray) -> bool:
        self.route = np.asarray(route, dtype=np.int64)
        self.k = 0
        return self.route.size > 0

    def _follow(self, node: int, t: np.ndarray) -> int | None:
        if self.k >= self.route.size:
            return None
        a = int(self.route[self.k])
        if self.ev.graph.tail[a] != node or not np.isfinite(t[a]):
            return None
        self.k += 1
        return a


class _Searches:
    """The hyperpath searches of one planner in one run, each a repair of the last
    (:meth:`Planner.hyperpath_again`) where that can be: the same hyperpath as a search
    afresh, for the work of what changed. What changed since the last search are the
    arcs found blocked and, on a graph priced otherwise (the spatial belief's prices),
    the arcs the caller says were priced again.

    Parameters
    ----------
    planner : Planner
    first : HyperpathResult, optional
        The plan's hyperpath (from the start, nothing blocked), whose search the first
        re-plan repairs when it was kept.
    """

    #: Re-plans reuse the labels of the last search (False: each is a search afresh,
    #: the same hyperpaths; for comparing the two).
    reuse = True
    #: A re-plan on the planner's costs first walks forward from the vehicle's node over
    #: the links the search could use, up to this many nodes: when the goal cannot be
    #: reached it is told so without the search (which would label all the goal's side of
    #: the graph before it gave up), and the last search stays the one the next repairs.
    CUT_OFF_NODES = 200_000

    def __init__(self, planner: Planner, first: HyperpathResult | None) -> None:
        self.planner = planner
        self.memory: SearchMemory | None = None if first is None else first.search
        n_arcs = planner.graph.n_arcs
        self._blocked = np.packbits(np.zeros(n_arcs, dtype=bool))  # left out by it, 1 bit each

    def search(
        self,
        node: int,
        blocked: np.ndarray,
        priced: tuple[PlanningGraph, np.ndarray] | None = None,
        repriced: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> HyperpathResult:
        """The hyperpath from ``node`` without ``blocked``, on the planner's costs or on
        ``priced`` (a graph priced otherwise and its costs); ``repriced``: the arcs
        priced again on it since the last search, with the least cost each had (None:
        not known, so a search afresh)."""
        planner = self.planner
        if self.memory is not None and self.reuse and priced is None:
            hs = planner.hyperstar
            cut = planner.paths.cut_off(
                node, planner.graph.destination, hs.C, hs.F, blocked, self.CUT_OFF_NODES
            )
            if cut:
                # no way on: the last search and what it left out stay the ones the next
                # re-plan repairs (its bound counts every arc blocked since)
                return _cut_off_result()
        memory, self.memory = self.memory, None
        costs = None if priced is None else priced[1]
        if memory is None or not self.reuse or (priced is not None and repriced is None):
            if priced is None:
                res = planner.hyperpath(origin=node, blocked=blocked, keep_search=True)
            else:
                res = planner.hyperpath_on(
                    priced[0], origin=node, blocked=blocked, costs=costs, keep_search=True
                )
        else:
            below = self._reuse_bound(memory, blocked, costs, repriced)
            res = planner.hyperpath_again(memory, node, blocked, below, costs)
        self.memory = res.search
        self._blocked = np.packbits(blocked)
        return res

    def _reuse_bound(
        self,
        memory: SearchMemory,
        blocked: np.ndarray,
        costs: np.ndarray | None,
        repriced: tuple[np.ndarray, np.ndarray] | None,
    ) -> float:
        """:meth:`Planner.reuse_bound` of what changed since the last search: the arcs
        found blocked since (at their cost) and the arcs ``repriced``."""
        planner = self.planner
        before = np.unpackbits(self._blocked, count=blocked.size).view(bool)
        newly = np.flatnonzero(blocked & ~before)
        del before
        at = planner.hyperstar.C if costs is None else costs
        below = planner.reuse_bound(memory, newly, at[newly])
        if repriced is not None:
            below = min(below, planner.reuse_bound(memory, *repriced))
        return below


def _cut_off_result() -> HyperpathResult:
    """The hyperpath of a query whose origin cannot reach the goal (:meth:`_Searches.search`):
    status ``unreachable``, no labels, flows or accepted links kept."""
    none = np.empty(0)
    return HyperpathResult(
        status="unreachable", origin_cost=np.inf, u=none, y=none,
        accepted=np.empty(0, dtype=bool), P=none, F=none,
        route_nodes=np.empty(0, np.int64), route_links=np.empty(0, np.int64),
        links_scanned=0, search=None,
    )  # fmt: skip


class _HyperpathPolicy(_Policy):
    """``hyperpath_adaptive`` (best realized cost + label) or ``hyperpath_by_P``.

    With a sensing radius, a block sensed ahead on an attractive arc that carries flow
    (not one leaving the current node, which the choice at the node handles) makes the
    hyperpath stale: its labels counted on that arc, so it is planned again.
    """

    def __init__(self, ev: Evaluator, by_p: bool, rng: np.random.Generator) -> None:
        super().__init__(ev)
        self.by_p = by_p
        self.rng = rng
        self.res: HyperpathResult | None = ev.plan.result
        self.acc = _AcceptedArcs(ev.graph, self.res)
        self.searches = _Searches(ev.planner, self.res)

    def sense(self, node: int, sensed: np.ndarray, new_blocked: np.ndarray, t: np.ndarray) -> None:
        if self.in_last_resort:
            super().sense(node, sensed, new_blocked, t)
            return
        if new_blocked.size and self.res is not None:
            ahead = new_blocked[self.ev.graph.tail[new_blocked] != node]
            if ahead.size and (self.res.accepted[ahead] & (self.res.P[ahead] > 0)).any():
                self.stale = True

    def _next(self, node: int, t: np.ndarray) -> int | None:
        if self.res is None:
            return None
        cand = self.acc.out(node)
        if self.by_p:
            cand = cand[self.res.P[cand] > 0]
        ok = cand[np.isfinite(t[cand])]
        if ok.size == 0:
            return None
        if self.by_p:
            w = self.res.P[ok]
            return int(ok[self.rng.choice(ok.size, p=w / w.sum())])
        g = self.ev.graph
        score = t[ok] * self._cost_factor(ok) + self.res.u[g.head[ok]]
        return int(ok[np.argmin(score)])

    def _cost_factor(self, arcs: np.ndarray) -> np.ndarray:
        """The price per second of ``arcs`` the hyperpath was planned on."""
        factor: np.ndarray = self.ev.cost_factor[arcs]
        return factor

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        self.res = None  # let go of the last hyperpath (arrays over every arc) first
        res = self.searches.search(node, blocked)
        if res.status != "ok":
            return False
        self.res = res
        self.acc = _AcceptedArcs(self.ev.graph, res)
        return True

    def invalidate(self) -> None:
        super().invalidate()
        self.res = None


class SoilBelief:
    """The vehicle's belief b = P(wet) over a soil state shared by the whole region, and
    its Bayesian update from sensed arcs (``docs/models/belief.md``).

    For a sensed arc with per-state blocking probability p_s (kept in [ε, 1 − ε],
    :data:`BELIEF_EPS`) and per-state range of passable times [C_s, C_s + D_s] over the
    planning samples, the likelihood of what is sensed is p_s when it is blocked, and
    (1 − p_s)·f_s(t) when it passes in time t, f_s a mixture of (1 − ε) × uniform on the
    range widened by κ (:data:`BELIEF_MARGIN`) and ε × a uniform density common to both
    states. Arcs are independent given the state, so the log-odds add:
    log(b/(1 − b)) += Σ log L_wet − log L_dry.

    Parameters
    ----------
    states : StateCosts
        The planner's per-state costs.
    prior : float
        P(wet) before anything is sensed (``planner.wet_probability``).
    """

    def __init__(self, states: StateCosts, prior: float) -> None:
        self.states = states
        self.b = float(prior)
        self.seen = np.zeros(states.C.shape[1], dtype=bool)

    @property
    def weights(self) -> tuple[float, float]:
        """(P(dry), P(wet)), a state within :data:`BELIEF_EPS` of 0 taken as ruled out."""
        b = self.b
        if b <= BELIEF_EPS:
            return (1.0, 0.0)
        if b >= 1.0 - BELIEF_EPS:
            return (0.0, 1.0)
        return (1.0 - b, b)

    def log_likelihood(self, arcs: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Per state (rows dry, wet), log L of realized times ``t`` (``inf`` = blocked) on
        ``arcs``, summed over the arcs."""
        out: np.ndarray = self.arc_log_likelihood(arcs, t).sum(axis=1)
        return out

    def arc_log_likelihood(self, arcs: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Per state (rows dry, wet) and arc (columns), log L of the realized time ``t``
        (``inf`` = blocked) of each of ``arcs``."""
        st = self.states
        eps = BELIEF_EPS
        p = np.clip(st.p_block[:, arcs].astype(np.float64), eps, 1.0 - eps)
        blocked = ~np.isfinite(t)
        C = st.C[:, arcs].astype(np.float64)
        lo = C * (1.0 - BELIEF_MARGIN)
        hi = (C + st.D[:, arcs]) * (1.0 + BELIEF_MARGIN)
        finite = np.isfinite(hi)
        top = np.where(finite, hi, 0.0).max(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            inside = finite & (lo <= t) & (t <= hi)
            width = np.where(finite, hi - lo, 1.0)
            floor = eps / np.where(top > 0, top, 1.0)
            f = np.where(inside, (1.0 - eps) / width, 0.0) + floor
            ll: np.ndarray = np.where(blocked, np.log(p), np.log1p(-p) + np.log(f))
        return ll

    def update(self, arcs: np.ndarray, t: np.ndarray) -> float:
        """Fold in the arcs sensed for the first time among ``arcs`` (realized times ``t``
        of every arc); return the new P(wet)."""
        fresh = arcs[~self.seen[arcs]]
        if fresh.size == 0 or self.b in (0.0, 1.0):
            self.seen[fresh] = True
            return self.b
        self.seen[fresh] = True
        ll = self.log_likelihood(fresh, np.asarray(t[fresh], dtype=np.float64))
        log_odds = math.log(self.b) - math.log1p(-self.b) + float(ll[1] - ll[0])
        self.b = 1.0 / (1.0 + math.exp(-log_odds)) if log_odds > -700 else 0.0
        return self.b


class _BeliefPolicy(_Policy):
    """``hyperpath_belief``: the hyperpaths of both soil states, weighed by the belief.

    The vehicle keeps a belief over the soil state (:class:`SoilBelief`, starting at the
    planner's ``wet_probability``) and updates it with every arc it senses. At a node it
    takes, among the arcs leaving it that are passable, the one of least
    Σ_s b_s·(t·k_s + u_s(head)) (QMDP): its realized time priced as each state's planner
    prices it (k_s the cost per second of the state's arc cost) plus the state's hyperpath
    label. Once the belief is certain this is that state's hyperpath strategy
    (``hyperpath_adaptive`` on the state's costs); with one state only (a plan without
    per-state costs, or P(wet) 0 or 1) it is ``hyperpath_adaptive``.

    It re-plans (both states' hyperpaths from where it stands, without the arcs found
    blocked) when no arc leaving its node has a label in every state it still believes
    in, or when a block is sensed ahead on an arc carrying flow in the hyperpath of the
    state it believes more likely.
    """

    def __init__(self, ev: Evaluator) -> None:
        super().__init__(ev)
        plan = ev.plan
        g = ev.graph
        states = g.states if plan.states else None
        self.belief = None if states is None else SoilBelief(states, g.wet_probability)
        if self.belief is None:
            self.planners = [ev.planner]
            self.res: list[HyperpathResult | None] = [plan.result]
            self.factors = [ev.cost_factor]
        else:
            if any(sp.result is None for sp in plan.states.values()):
                raise RuntimeError(
                    "the plan keeps its soil states' routes alone (keep_states=False); plan "
                    "it with its states' hyperpaths to evaluate it"
                )
            self.planners = [ev.planner.in_state(s) for s in (0, 1)]
            self.res = [plan.states[n].result if n in plan.states else None for n in ("dry", "wet")]
            self.factors = [
                cost_factor(p.graph.C, arc_costs(p.graph, plan.options)) for p in self.planners
            ]
        self.searches = [_Searches(p, r) for p, r in zip(self.planners, self.res, strict=True)]
        self.acc: list[_AcceptedArcs | None] = [
            _AcceptedArcs(g, r) if r is not None else None for r in self.res
        ]

    def _weights(self) -> tuple[float, ...]:
        return (1.0,) if self.belief is None else self.belief.weights

    def known_soil(self) -> int | None:
        """The soil state once the belief is certain of it."""
        w = self._weights()
        return w.index(1.0) if len(w) > 1 and 1.0 in w else None

    def sense(self, node: int, sensed: np.ndarray, new_blocked: np.ndarray, t: np.ndarray) -> None:
        if self.belief is not None:
            self.belief.update(sensed, t)
        if self.in_last_resort:
            super().sense(node, sensed, new_blocked, t)
            return
        w = self._weights()
        s = int(np.argmax(w))
        res = self.res[s]
        if new_blocked.size and res is not None:
            ahead = new_blocked[self.ev.graph.tail[new_blocked] != node]
            if ahead.size and (res.accepted[ahead] & (res.P[ahead] > 0)).any():
                self.stale = True

    def _believed(self) -> list[tuple[int, float]]:
        """(state, weight) of the states believed possible that have a hyperpath; when none
        has, every state that has one, weighed equally (the belief ruled out the only
        states with a way on: it was wrong)."""
        w = self._weights()
        out = [(s, w[s]) for s in range(len(w)) if w[s] > 0 and self.res[s] is not None]
        return out or [(s, 1.0) for s in range(len(w)) if self.res[s] is not None]

    def _next(self, node: int, t: np.ndarray) -> int | None:
        g = self.ev.graph
        believed = self._believed()
        if not believed:
            return None
        # the attractive arcs of the believed states' hyperpaths, passable now
        parts = [a.out(node) for s, _ in believed if (a := self.acc[s]) is not None]
        cand = np.unique(np.concatenate(parts)) if parts else np.empty(0, np.int64)
        cand = cand[np.isfinite(t[cand])]
        if cand.size == 0:
            return None
        score = np.zeros(cand.size)
        for s, w in believed:
            res = self.res[s]
            assert res is not None
            score += w * (t[cand] * self.factors[s][cand] + res.u[g.head[cand]])
        ok = np.isfinite(score)
        if not ok.any():
            return None
        return int(cand[ok][np.argmin(score[ok])])

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        """Plan the believed states again; if none has a way on, the others too."""
        w = self._weights()
        believed = [s for s in range(len(w)) if w[s] > 0]
        rest = [s for s in range(len(w)) if w[s] == 0]
        if self._plan_states(believed, node, blocked):
            for s in rest:
                self.res[s] = self.acc[s] = None  # ruled out: not planned again
            return True
        return self._plan_states(rest, node, blocked)

    def _plan_states(self, states: list[int], node: int, blocked: np.ndarray) -> bool:
        """Each state's hyperpath from ``node`` without ``blocked``; True if one has a way on."""
        found = False
        for s in states:
            self.res[s] = self.acc[s] = None  # let go of the last hyperpath first
            res = self.searches[s].search(node, blocked)
            ok = res.status == "ok"
            self.res[s] = res if ok else None
            self.acc[s] = _AcceptedArcs(self.ev.graph, res) if ok else None
            found |= ok
        return found

    def invalidate(self) -> None:
        super().invalidate()
        self.res = [None] * len(self.res)
        self.acc = [None] * len(self.acc)


class SpatialSoilBelief:
    """The vehicle's belief P(wet) per cell for patchy soil (``docs/models/belief.md``).

    Each sensed arc gives the log-likelihood ratio ℓ = log L_wet − log L_dry of what was
    sensed (:meth:`SoilBelief.arc_log_likelihood`), located at the cell the arc crosses.
    The log-odds of wet at a cell x is the prior's plus the evidence of every sensed cell
    c weighed by the correlation of the soil field between them,
    logit P(wet at x) = logit p + Σ_c ρ(|x − c|) ℓ_c, with ρ(h) = exp(−(h / L)²) the
    correlation of the Gaussian field the patchy truth thresholds and L its correlation
    length. At ρ = 1 everywhere (L → ∞: one soil state for the region) this is exactly
    :class:`SoilBelief`'s update; at L → 0 every cell learns from itself only. In between
    it is an approximation (evidence from one patch is not discounted for being
    correlated), spread only within :data:`SPATIAL_REACH` correlation lengths.

    Parameters
    ----------
    states : StateCosts
        The planner's per-state costs.
    prior : float
        P(wet) of every cell before anything is sensed.
    arc_cell : ndarray of int
        Per arc, the cell it crosses (its ``via_cell``).
    cell_x, cell_y : ndarray of float
        Cell centres.
    corr_length_m : float
        L, the soil field's correlation length.

    Notes
    -----
    The log-odds field is kept for every cell and updated as evidence arrives: a sensed
    cell's new ℓ is added once, weighed by ρ, to the cells within reach of it, so that a
    query is a lookup and the cost of the belief grows with what is sensed, not with how
    often it is asked. The cells within reach are found on a grid of square buckets as
    wide as the reach (:class:`_CellBuckets`), built at the first evidence.
    """

    def __init__(
        self,
        states: StateCosts,
        prior: float,
        arc_cell: np.ndarray,
        cell_x: np.ndarray,
        cell_y: np.ndarray,
        corr_length_m: float,
    ) -> None:
        self.likelihood = SoilBelief(states, prior)
        self.prior = float(prior)
        self.arc_cell = np.asarray(arc_cell)  # the graph's own via_cell (int32)
        self.x, self.y = np.asarray(cell_x, np.float64), np.asarray(cell_y, np.float64)
        self.corr = float(corr_length_m)
        self._buckets: _CellBuckets | None = None
        self.seen = np.zeros(states.C.shape[1], dtype=bool)
        certain = self.prior in (0.0, 1.0)
        self.logit = np.full(
            self.x.size, 0.0 if certain else math.log(self.prior) - math.log1p(-self.prior)
        )
        self._changed = np.ones(self.x.size, dtype=bool)  # cells changed since asked

    def update(self, arcs: np.ndarray, t: np.ndarray) -> None:
        """Fold in the arcs sensed for the first time among ``arcs`` (realized times ``t``
        of every arc)."""
        fresh = arcs[~self.seen[arcs]]
        self.seen[fresh] = True
        if fresh.size == 0 or self.prior in (0.0, 1.0):
            return
        ll = self.likelihood.arc_log_likelihood(fresh, np.asarray(t[fresh], dtype=np.float64))
        cells, at = np.unique(self.arc_cell[fresh], return_inverse=True)
        evidence = np.bincount(at, weights=ll[1] - ll[0], minlength=cells.size)
        cells, evidence = cells[evidence != 0], evidence[evidence != 0]
        if cells.size == 0:
            return
        if self._buckets is None:
            self._buckets = _CellBuckets(self.x, self.y, SPATIAL_REACH * self.corr)
        source, around, d2 = self._buckets.within(cells)
        weighed = np.exp(-d2 / (self.corr * self.corr)) * evidence[source]
        _add_evidence(self.logit, self._changed, around, weighed)

    def wet_probability(self, cells: np.ndarray) -> np.ndarray:
        """P(wet) at ``cells``."""
        cells = np.asarray(cells, dtype=np.int64)
        if self.prior in (0.0, 1.0):
            return np.full(cells.size, self.prior)
        with np.errstate(over="ignore"):
            out: np.ndarray = 1.0 / (1.0 + np.exp(-np.clip(self.logit[cells], -700, 700)))
        return out

    def changed_cells(self) -> np.ndarray:
        """The cells whose P(wet) may have changed since the last call (every cell on the
        first)."""
        cells = np.flatnonzero(self._changed)
        self._changed[:] = False
        return cells

    def arc_wet_probability(self, arcs: np.ndarray) -> np.ndarray:
        """P(wet) at the cells ``arcs`` cross."""
        return self.wet_probability(self.arc_cell[arcs])


class _CellBuckets:
    """The cells within a distance of given cells, found on a grid of square buckets.

    Parameters
    ----------
    x, y : ndarray of float
        Cell centres.
    reach : float
        The distance (metres); a cell at exactly ``reach`` is within it.

    Notes
    -----
    The buckets are at least ``reach`` wide, so that the cells within reach of a cell lie
    in its bucket and the eight around it; at most :data:`_MAX_BUCKETS_ACROSS` across
    the cells' extent, so that a small reach on a large region does not make a grid
    larger than the cells. Kept: the cells in bucket order (int32 below 2³¹ cells) and
    each bucket's first position.
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, reach: float) -> None:
        self.x, self.y = x, y
        self.reach = float(reach)
        self.x0, self.y0 = float(x.min()), float(y.min())
        extent = max(float(x.max()) - self.x0, float(y.max()) - self.y0)
        # a hair over the reach: a cell within reach is never two buckets away by rounding
        self.size = max(self.reach * (1.0 + 1e-9), extent / _MAX_BUCKETS_ACROSS, 1e-9)
        self.nx = int((float(x.max()) - self.x0) / self.size) + 1
        self.ny = int((float(y.max()) - self.y0) / self.size) + 1
        bx = ((x - self.x0) / self.size).astype(np.int64)
        by = ((y - self.y0) / self.size).astype(np.int64)
        self.members, self.start = grouped_positions(bx * self.ny + by, self.nx * self.ny)

    def within(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each of ``cells`` in turn, the cells within reach of it.

        Returns
        -------
        (source, around, d2)
            Per pair: the position in ``cells`` of the cell reached from, the cell within
            reach and their squared distance (dx² + dy²), grouped by ``source`` in the
            order of ``cells``.
        """
        source, around, d2 = _cells_within(
            np.asarray(cells, dtype=np.int64), self.x, self.y, self.reach * self.reach,
            self.x0, self.y0, self.size, self.nx, self.ny, self.start, self.members,
        )  # fmt: skip
        return source, around, d2


#: :class:`_CellBuckets` has at most this many buckets across the cells' extent.
_MAX_BUCKETS_ACROSS = 2048


@numba.njit(cache=True, nogil=True)
def _cells_within(cells, x, y, reach2, x0, y0, size, nx, ny, start, members):  # type: ignore[no-untyped-def]
    """:meth:`_CellBuckets.within`: two passes over the buckets around each cell, the
    first counting the pairs, the second writing them."""
    total = 0
    source = np.empty(0, np.int64)
    around = np.empty(0, np.int64)
    d2 = np.empty(0)
    for write in range(2):
        if write:
            source = np.empty(total, np.int64)
            around = np.empty(total, np.int64)
            d2 = np.empty(total)
            total = 0
        for k in range(cells.size):
            cx, cy = x[cells[k]], y[cells[k]]
            bx, by = int((cx - x0) / size), int((cy - y0) / size)
            for i in range(max(bx - 1, 0), min(bx + 2, nx)):
                for j in range(max(by - 1, 0), min(by + 2, ny)):
                    b = i * ny + j
                    for q in range(start[b], start[b + 1]):
                        v = members[q]
                        dx = x[v] - cx
                        dy = y[v] - cy
                        d = dx * dx + dy * dy
                        if d <= reach2:
                            if write:
                                source[total] = k
                                around[total] = v
                                d2[total] = d
                            total += 1
    return source, around, d2


@numba.njit(cache=True, nogil=True)
def _add_evidence(logit, changed, around, weighed):  # type: ignore[no-untyped-def]
    """``logit[around] += weighed`` one pair after the other (a cell reached twice gets
    both, in order) and ``changed[around] = True``."""
    for k in range(around.size):
        logit[around[k]] += weighed[k]
        changed[around[k]] = True


class _SpatialBeliefPolicy(_HyperpathPolicy):
    """``hyperpath_spatial``: a hyperpath re-priced under a belief over patchy soil.

    The vehicle keeps P(wet) per cell (:class:`SpatialSoilBelief`, from the planner's
    ``wet_probability`` and the evaluation's soil correlation length). It drives the
    hyperpath as ``hyperpath_adaptive`` does, and plans it again from where it stands,
    on the arcs priced under the belief (:meth:`PlanningGraph.under_belief`; the preference
    between arcs, the Spiess–Florian waiting term, stays the plan's), when P(wet) on an
    arc carrying flow has moved by :data:`SPATIAL_REPLAN_SHIFT` since the last plan, when
    a block is sensed ahead on such an arc, or when no arc of the hyperpath leaving its
    node is passable. Without per-state costs it is ``hyperpath_adaptive``.
    """

    def __init__(self, ev: Evaluator) -> None:
        super().__init__(ev, by_p=False, rng=np.random.default_rng(0))  # by_p: no draws
        g = ev.graph
        self.belief: SpatialSoilBelief | None = None
        self.prices: BeliefPrices | None = None  # the arcs priced under it (first re-plan)
        if g.states is not None and ev.plan.states:
            cx, cy = ev.world.cell_xy
            corr = ev.settings.soil[2]
            self.belief = SpatialSoilBelief(g.states, g.wet_probability, g.via_cell, cx, cy, corr)
        self._mark_flow()

    def _mark_flow(self) -> None:
        """The arcs carrying flow in the current hyperpath and P(wet) on them now."""
        res = self.res
        self.flow = np.flatnonzero(res.accepted & (res.P > 0)) if res is not None else None
        if self.belief is not None and self.flow is not None:
            self.flow_wet = self.belief.arc_wet_probability(self.flow)

    def sense(self, node: int, sensed: np.ndarray, new_blocked: np.ndarray, t: np.ndarray) -> None:
        super().sense(node, sensed, new_blocked, t)
        if self.in_last_resort or self.belief is None or not sensed.size:
            return
        # the evidence is kept even where no hyperpath is held (after backing out of a
        # dead end): the next plan is priced under it
        self.belief.update(sensed, t)
        if self.res is not None and self.flow is not None:
            now = self.belief.arc_wet_probability(self.flow)
            if np.abs(now - self.flow_wet).max(initial=0.0) >= SPATIAL_REPLAN_SHIFT:
                self.stale = True

    def _priced(self) -> tuple[BeliefPrices, tuple[np.ndarray, np.ndarray] | None]:
        """The arcs priced under the belief now: priced afresh on the first plan, then
        again only where the belief changed since; and the arcs whose cost changed since
        the last search with the least cost each had (None: not known)."""
        belief = self.belief
        assert belief is not None
        cells = belief.changed_cells()
        if self.prices is None:
            wet = belief.wet_probability(np.arange(belief.x.size))
            prices = self.prices = BeliefPrices(
                self.ev.graph, self.ev.plan.options, wet, belief.arc_cell,
                self.ev.sensor.arcs_by_cell(belief.x.size),
            )  # fmt: skip
            prices.take_changes()  # from here on, the prices record what they re-price
            # the last search was the plan's, on the planner's own costs
            planned = self.ev.planner.hyperstar.C
            differ = np.flatnonzero(planned != prices.costs)
            return prices, (differ, np.minimum(planned[differ], prices.costs[differ]))
        if cells.size:
            self.prices.update(cells, belief.wet_probability(cells))
        return self.prices, self.prices.take_changes()

    def _cost_factor(self, arcs: np.ndarray) -> np.ndarray:
        if self.prices is None:  # the plan's own hyperpath
            return super()._cost_factor(arcs)
        return self.prices.cost_factor(arcs)

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        ev = self.ev
        if self.belief is None:
            return super()._replan(node, blocked)
        prices, repriced = self._priced()
        g = prices.graph
        self.res = None  # let go of the last hyperpath (arrays over every arc) first
        res = self.searches.search(node, blocked | ~g.allowed, (g, prices.costs), repriced)
        if res.status != "ok":
            return False
        self.res = res
        self.acc = _AcceptedArcs(ev.graph, res)
        self._mark_flow()
        return True


class _RoutePolicy(_Policy):
    """A route followed until it breaks: ``most_likely_route``, ``priced_route``,
    ``soil_clairvoyant``, ``fastest_C``, ``fastest_C_plus_D``.

    ``most_likely_route`` re-plans a hyperpath and takes its most likely route; the others
    re-plan on their trees of cheapest routes to the goal (``tree``: given, or the
    evaluator's tree of that name).
    """

    def __init__(
        self,
        ev: Evaluator,
        name: str,
        tree: RoutesToGoal | None = None,
        soil: int | np.ndarray | None = None,
    ) -> None:
        super().__init__(ev)
        self.soil = soil
        self.tree = tree if tree is not None else ev.tree(name)
        if self.tree is None:
            self._set_route(ev.plan.route_arcs)
        else:
            self._set_route(self.tree.route(ev.graph.origin))

    def known_soil(self) -> int | np.ndarray | None:
        """The soil it was given (``soil_clairvoyant``'s)."""
        return self.soil

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        if self.tree is not None:
            return self._set_route(self.tree.route(node, blocked, self.workspace))
        res = self.ev.planner.hyperpath(origin=node, blocked=blocked)
        if res.status != "ok":
            return False
        return self._set_route(most_likely_route(self.ev.graph, res, origin=node))


class _ReplanningPolicy(_Policy):
    """``replanning_route``: the robotics baseline. A shortest route on the planner's
    priced cost (plus the waiting term), whose map is updated with every sensed arc (its
    realized time priced by its exposure, ``inf`` when blocked), and which plans again
    from where it stands as soon as its route may be more than :data:`REPLAN_TOLERANCE`
    costlier than the cheapest route on the updated map.

    The test is a bound, so no search is needed to make it: since the last plan, every
    route from here got cheaper by at most Δ, the sum of the cost decreases of the arcs
    sensed off the route (each arc is used once), while the route got costlier by the sum
    of the increases on it. The route is thus within (increases + Δ) of the cheapest, and
    the vehicle plans again when that exceeds the tolerance × the route's cost (at once
    when an arc of the route is blocked). A plan is the cheapest route on the map, exact;
    it is repaired by D* Lite (:class:`ugvplan.engine.dstar.RouteRepair`) from the tree
    of cheapest routes it started with and the arcs sensed or found blocked since the last
    plan, instead of a search afresh.
    """

    def __init__(self, ev: Evaluator) -> None:
        super().__init__(ev)
        # the map: an arc sensed (seen) costs its realized time priced by its exposure,
        # any other its priced cost (:meth:`weight`; not a copy of the priced costs per
        # run, 0.6 GB on the whole tile)
        self.seen = np.zeros(ev.graph.n_arcs, dtype=bool)
        self._t = np.empty(0)  # the realization's times, as sensed
        self._set_route(ev.priced_tree.route(ev.graph.origin))
        self.on_route = np.zeros(ev.graph.n_arcs, dtype=bool)
        self._mark_route()
        self._repair: RouteRepair | None = None  # built on the first re-plan
        self._sensed: list[np.ndarray] = []  # arcs sensed since the last re-plan
        self._known_blocked = np.zeros(ev.graph.n_arcs, dtype=bool)  # as the repair knows

    def _mark_route(self) -> None:
        self.on_route[:] = False
        self.on_route[self.route[self.k :]] = True
        self.slack = 0.0  # increases on the route + decreases off it, since the plan

    def sense(self, node: int, sensed: np.ndarray, new_blocked: np.ndarray, t: np.ndarray) -> None:
        if self.in_last_resort:
            super().sense(node, sensed, new_blocked, t)
            return
        self._t = t
        fresh = sensed[~self.seen[sensed]]
        if fresh.size == 0:
            return
        old = self.weight(fresh)
        self.seen[fresh] = True
        self._sensed.append(fresh)
        new = self.weight(fresh)  # inf where blocked
        on = self.on_route[fresh]
        if not np.isfinite(new[on]).all():
            self.stale = True
            return
        with np.errstate(invalid="ignore"):
            up = np.maximum(new[on] - old[on], 0.0)
            down = np.maximum(old[~on] - new[~on], 0.0)
        self.slack += float(np.sum(up[np.isfinite(up)]) + np.sum(down[np.isfinite(down)]))
        ahead = self.route[self.k :]
        cost = float(np.sum(self.weight(ahead))) if ahead.size else 0.0
        if self.slack > REPLAN_TOLERANCE * cost:
            self.stale = True

    def weight(self, arcs: np.ndarray) -> np.ndarray:
        """The cost of ``arcs`` on the map as sensed so far."""
        ev = self.ev
        seen = self.seen[arcs]
        out: np.ndarray = ev.priced[arcs]
        out[seen] = ev.exposure_priced(self._t[arcs[seen]], arcs[seen])
        return out

    def _replan(self, node: int, blocked: np.ndarray) -> bool:
        ev = self.ev
        g = ev.graph
        if self._repair is None:
            tree = ev.priced_tree
            self._repair = RouteRepair(
                ev.paths, ev.planner.backward_paths, tree.weight, tree.to_goal,
                g.destination, g.link_xy, g.h_scale,
            )  # fmt: skip
        # what changed since the last plan: the arcs sensed, and those found blocked
        # (sensed blocked, or backed out of)
        newly = np.flatnonzero(blocked & ~self._known_blocked)
        self._known_blocked[newly] = True
        changed = np.unique(np.concatenate([*self._sensed, newly]))
        self._sensed = []
        w = np.where(self._known_blocked[changed], np.inf, self.weight(changed))
        cost, arcs = self._repair.route(node, changed, w)
        ok = self._set_route(arcs if np.isfinite(cost) else np.empty(0, np.int64))
        self._mark_route()
        return ok


class _Sensor:
    """Which arcs the vehicle senses where it stands (``evaluation.sensing_radius_m``).

    At node n (a hex link, or the start or goal) the vehicle senses the arcs leaving n and
    every arc whose crossed cell (a maneuver's via cell; a departure's start cell, an
    arrival's goal cell) lies within the radius of n's position (the link's midpoint). The
    set depends on the node only, so it is computed once per node and kept.
    """

    def __init__(
        self,
        graph: PlanningGraph,
        paths: Any,
        cell_x: np.ndarray,
        cell_y: np.ndarray,
        radius_m: float,
    ) -> None:
        self.g = graph
        self.paths = paths
        self.radius = float(radius_m)
        self._cache: dict[int, np.ndarray] = {}
        self._lock = threading.Lock()
        self._by_cell: tuple[np.ndarray, np.ndarray] | None = None
        if self.radius > 0:
            from scipy.spatial import cKDTree

            self.tree = cKDTree(np.column_stack([cell_x, cell_y]))
            self.arcs_by_cell(cell_x.size)

    def arcs_by_cell(self, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
        """The arcs grouped by the cell they cross, ``(positions, starts)`` of
        :func:`grouped_positions` (cell c's are ``positions[starts[c]:starts[c + 1]]``):
        built once, on first use, and shared by every evaluator of the graph."""
        with self._lock:
            if self._by_cell is None:
                self._by_cell = grouped_positions(self.g.via_cell, n_cells)
            return self._by_cell

    def at(self, node: int) -> np.ndarray:
        """The arcs sensed at ``node`` (sorted, unique)."""
        hit = self._cache.get(node)
        if hit is not None:
            return hit
        out = np.asarray(self.paths.out_arcs(node), dtype=np.int64)
        if self.radius > 0:
            cells = np.asarray(
                self.tree.query_ball_point(self.g.link_xy[node], self.radius), dtype=np.int64
            )
            if cells.size:
                assert self._by_cell is not None
                around = positions_in_groups(*self._by_cell, cells)
                out = np.unique(np.concatenate([out, around]))
        with self._lock:
            self._cache[node] = out
        return out


class _AcceptedArcs:
    """The attractive (accepted) arcs of a hyperpath, grouped by tail node."""

    def __init__(self, graph: PlanningGraph, result: HyperpathResult) -> None:
        acc = np.flatnonzero(result.accepted)
        order = np.argsort(graph.tail[acc], kind="stable")
        self.arcs = acc[order]
        # int64, as the node ids looked up: a narrower array would be cast on every lookup
        self.tails = graph.tail[self.arcs].astype(np.int64)

    def out(self, node: int) -> np.ndarray:
        node = int(node)
        a = np.searchsorted(self.tails, node, side="left")
        b = np.searchsorted(self.tails, node, side="right")
        return self.arcs[a:b]


class _ArcPieces:
    """Per planner arc, the cells of its pieces and their shares of its length.

    Columns of ``cells``: the main cell (the crossed cell of a maneuver, the start or goal
    cell of a terminal half-link), the two flanking cells of the entry half and of the
    exit half (-1 where the half is ring 1 or absent). ``weights``: the length shares of
    the main cell, the entry flank edge and the exit flank edge.
    """

    def __init__(self, graph: PlanningGraph, flanks: np.ndarray, length_m: np.ndarray) -> None:
        self.g = graph
        self.fa = flanks[:, 0]
        self.fb = flanks[:, 1]
        self.length = np.asarray(length_m, dtype=np.float64)
        self.n_links = int(self.length.size)

    def of(self, arcs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.g
        n = arcs.size
        cells = np.full((n, 5), -1, dtype=np.int64)
        weights = np.zeros((n, 3))
        tail, head = g.tail[arcs], g.head[arcs]
        in_link = np.where(tail < self.n_links, tail, -1)
        out_link = np.where(head < self.n_links, head, -1)
        cells[:, 0] = np.where(g.kind[arcs] == KIND_MANEUVER, g.via_cell[arcs], -1)
        depart = g.kind[arcs] == KIND_DEPART
        arrive = g.kind[arcs] == KIND_ARRIVE
        cells[depart, 0] = g.start_cell
        cells[arrive, 0] = g.via_cell[arcs[arrive]]  # the goal it enters
        # the half of each link the arc covers: entry half = second half of its in-link
        # (maneuvers and arrivals), exit half = first half of its out-link (maneuvers,
        # departures)
        l_in = np.where(in_link >= 0, 0.5 * self.length[np.maximum(in_link, 0)], 0.0)
        l_out = np.where(out_link >= 0, 0.5 * self.length[np.maximum(out_link, 0)], 0.0)
        total = l_in + l_out
        for col, link, length in ((1, in_link, l_in), (3, out_link, l_out)):
            ok = link >= 0
            fa = np.where(ok, self.fa[np.maximum(link, 0)], -1)
            fb = np.where(ok, self.fb[np.maximum(link, 0)], -1)
            ring2 = fa >= 0
            cells[:, col] = np.where(ring2, fa, -1)
            cells[:, col + 1] = np.where(ring2, fb, -1)
            weights[:, 1 if col == 1 else 2] = np.where(ring2, FLANK_SHARE * length / total, 0.0)
        weights[:, 0] = 1.0 - weights[:, 1] - weights[:, 2]
        return cells, weights


# --------------------------------------------------------------------------- metrics


def _se_mean(v: np.ndarray) -> float:
    return float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")


def _cvar(v: np.ndarray, q: float = 0.9) -> float:
    """Mean of the worst (largest) 1 − q share of the values (at least one value)."""
    s = np.sort(v)
    k = max(1, math.ceil((1 - q) * s.size))
    return float(s[-k:].mean())


def _bootstrap_se(
    v: np.ndarray, stat: Callable[[np.ndarray], float], rng: np.random.Generator
) -> float:
    if v.size < 2:
        return float("nan")
    idx = rng.integers(0, v.size, size=(BOOTSTRAP, v.size))
    return float(np.std([stat(v[i]) for i in idx], ddof=1))


def summarise(
    runs: pd.DataFrame,
    seed: int = 0,
    max_time_factor: float = 5.0,
    rates: tuple = (1 / 600, 1 / 300, 1 / 60, 1 / 30),
) -> dict:
    """The metrics of every strategy (module docstring), each with ``<name>_se``, and
    under ``paired`` its paired comparisons against ``fastest_C`` and ``priced_route``
    (:func:`ugvplan.evaluation.statistics.compare`).

    Time, exposure, observer-seconds, P(detected), the in-view share and regret are over
    the arrived runs; ``time_failure_counted_mean_s`` over the realizations where a route
    exists (a failed run counts ``max_time_factor`` × the oracle's time);
    ``arrived_fraction``, ``fell_back_fraction`` and ``replans_mean`` over all runs. A
    metric without runs is ``None``.
    """
    out = {}
    rng = np.random.default_rng(seed)
    fc = failure_counted_time(runs, max_time_factor) if len(runs) else pd.Series(dtype=float)
    for name in STRATEGIES:
        r = runs[runs["strategy"] == name] if len(runs) else runs
        n = len(r)
        if n == 0:
            continue
        ok = r[r["arrived"]]
        m: dict = {"runs": n}
        p = float(ok.shape[0] / n)
        m["arrived_fraction"] = p
        m["arrived_fraction_se"] = math.sqrt(p * (1 - p) / n)
        t = ok["time_s"].to_numpy(np.float64)
        for key, col in (
            ("time_mean_s", "time_s"),
            ("exposure_mean_s", "exposure_s"),
            ("in_view_share_mean", "in_view_share"),
            ("observer_seconds_mean", "observer_seconds"),
            ("regret_mean_s", "regret_s"),
            ("objective_mean_s", "objective_s"),
            ("regret_objective_mean_s", "regret_objective_s"),
        ):
            v = ok[col].to_numpy(np.float64) if col in ok else np.zeros(0)
            v = v[np.isfinite(v)]
            m[key] = float(v.mean()) if v.size else None
            m[f"{key}_se"] = _se_mean(v) if v.size else None
        f = fc[r.index].to_numpy(np.float64)
        f = f[np.isfinite(f)]
        m["time_failure_counted_mean_s"] = float(f.mean()) if f.size else None
        m["time_failure_counted_mean_s_se"] = _se_mean(f) if f.size else None
        m["time_p95_s"] = float(np.percentile(t, 95)) if t.size else None
        m["time_p95_s_se"] = (
            _bootstrap_se(t, lambda v: np.percentile(v, 95), rng) if t.size else None
        )
        m["time_cvar90_s"] = _cvar(t) if t.size else None
        m["time_cvar90_s_se"] = _bootstrap_se(t, _cvar, rng) if t.size else None
        os_ = ok["observer_seconds"].to_numpy(np.float64)
        m["p_detected"] = {}
        for rate in rates:
            pdet = 1.0 - np.exp(-rate * os_)
            m["p_detected"][f"{rate:.6g}"] = {
                "rate_per_s": rate,
                "mean": float(pdet.mean()) if pdet.size else None,
                "se": _se_mean(pdet) if pdet.size else None,
            }
        fb = r["fell_back"].to_numpy(np.float64) if "fell_back" in r else np.zeros(0)
        m["fell_back_fraction"] = float(fb.mean()) if fb.size else None
        rp = r["replans"].to_numpy(np.float64)
        m["replans_mean"] = float(rp.mean()) if rp.size else None
        m["replans_mean_se"] = _se_mean(rp) if rp.size else None
        out[name] = m
    if len(runs):
        for name, block in compare(runs, factor=max_time_factor, seed=seed).items():
            if name in out:
                out[name]["paired"] = block
    return out


# --------------------------------------------------------------------------- files


@dataclass(frozen=True)
class PlanSummary:
    """What a plan folder's ``summary.json`` says its plan was made from: the mission,
    the planner's options and each leg's Spiess–Florian objective (``sf_costs``), to
    re-plan it exactly (:func:`replan_from_summary`)."""

    folder: Path
    mission: Mission
    options: PlannerOptions
    sf_costs: list[float]

    @classmethod
    def read(cls, summary_path: str | Path) -> PlanSummary:
        """Read a plan folder's ``summary.json``.

        Raises
        ------
        InputError
            The folder lacks ``hyperpath.parquet`` or ``summary.json``.
        """
        from ugvplan.settings import Mission

        summary_path = Path(summary_path)
        folder = summary_path.parent
        for name in ("hyperpath.parquet", "summary.json"):
            if not (folder / name).exists():
                raise InputError(
                    f"{folder}: no {name}; give a plan folder written by `ugvplan plan` or "
                    "the workflow (results/<region>/plans/<mission>)"
                )
        s = json.loads(summary_path.read_text())
        goals = s["goal_any_xy"] if "goal_any_xy" in s else [s["goal_xy"]]
        mission = Mission.from_dict(
            {"start": s["start_xy"], "via": s.get("via_xy", []), "goal_any": goals}
        )
        options = PlannerOptions.from_config(s["planner"])
        return cls(folder, mission, options, [leg["sf_cost"] for leg in s.get("legs", [s])])

    def graphs(self, data: RegionData, v_max_mps: float) -> list[PlanningGraph]:
        """The planning graph of each leg (:func:`ugvplan.plan.mission.leg_graphs`)."""
        from ugvplan.plan.mission import leg_graphs

        return leg_graphs(data, self.mission, v_max_mps, self.options)

    def replan(self, graphs: list[PlanningGraph]) -> list[Plan]:
        """The plan of each leg on its graph (:meth:`graphs`), checked against the
        stored objective.

        Raises
        ------
        InputError
            The region's results changed since the plan (another objective).
        """
        from ugvplan.plan.planner import plan_graph

        legs = []
        for graph, sf_cost in zip(graphs, self.sf_costs, strict=True):
            plan = plan_graph(graph, self.options, sweep=False, keep_search=True)
            if not math.isclose(plan.result.origin_cost, sf_cost, rel_tol=1e-9, abs_tol=1e-9):
                raise InputError(
                    f"{self.folder}: the region's results changed since this plan was made "
                    f"(objective {plan.result.origin_cost:.6g} s, the plan says "
                    f"{sf_cost:.6g} s); plan again"
                )
            legs.append(plan)
        return legs


def replan_from_summary(data: RegionData, summary_path: str | Path, v_max_mps: float) -> list[Plan]:
    """Rebuild the plan that a ``summary.json`` describes, on the region's results: one
    plan per leg of the mission (:func:`ugvplan.plan.mission.plan_legs`).

    The planner is deterministic, so the same results and options give the same
    hyperpaths; each leg's Spiess–Florian objective is compared with the stored one to
    make sure.

    Raises
    ------
    InputError
        The plan folder lacks its files, or the region's results changed since the plan.
    """
    summary = PlanSummary.read(summary_path)
    return summary.replan(summary.graphs(data, v_max_mps))


def load_world(
    region_dir: str | Path,
    settings: RegionSettings,
    dem: str | Path | None = None,
    truth: Truth | None = None,
    maneuvers: np.ndarray | None = None,
) -> TerrainWorld:
    """The terrain world of a computed region from its settings.

    Parameters
    ----------
    region_dir : path
        ``results/<region>`` (its ``grid/`` and ``observers.parquet`` are read).
    settings : RegionSettings
        The region's settings (:meth:`RegionSettings.read` of its ``region.json``).
    dem : path, optional
        The DEM to read (a rule's declared input); default the settings' DEM.
    truth : Truth, optional
        What the realizations are drawn from where it differs from the planner's models
        (default: the planner's own).
    maneuvers : ndarray of int, optional
        The maneuvers the world will time (the planning graphs' maneuver arcs' ``ref``;
        :meth:`GraphArrays.from_graph`); default all of the region's.
    """
    from ugvplan.io.raster import read_dem
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.terrain.grid import read_graph
    from ugvplan.terrain.soils import load_soil_table

    region_dir = Path(region_dir)
    dem_path = Path(dem) if dem is not None else Path(settings.dem)
    if not dem_path.exists():
        raise InputError(
            f"{region_dir}: the region's DEM {dem_path} is not there (region.json names it "
            "relative to the region folder); give the DEM's path (ugvplan evaluate --dem)"
        )
    grid = read_dem(dem_path)
    soils = load_soil_table(settings.soil_table)
    arrays = GraphArrays.from_graph(
        read_graph(region_dir / "grid", geometry=False, columns=GRAPH_COLUMNS), soils, maneuvers
    )
    # the columns left out or copied were Arrow's memory (on the whole tile 0.8 GB
    # with every maneuver kept, 1.2 GB with the mission's)
    release_table_memory()
    return TerrainWorld(
        dem=grid,
        arrays=arrays,
        member=settings.member,
        vehicle=load_vehicle(settings.vehicle),
        soils=soils,
        observers=pd.read_parquet(region_dir / "observers.parquet"),
        params=settings.model_params(),
        target_height_m=settings.visibility.target_height_m,
        curvature=settings.visibility.curvature,
        candidates=settings.observers.load_candidates(grid),
        detection=settings.observers.detection_model(),
        truth=truth if truth is not None else Truth(),
    )


def mission_evaluators(
    region_dir: str | Path,
    plan_dirs: dict[str, str | Path],
    overrides: dict | None = None,
    dem: str | Path | None = None,
) -> tuple[EvaluationSettings, dict[str, list[Evaluator]]]:
    """The evaluation settings of a computed region and, per plan folder, one
    :class:`Evaluator` per leg: each leg re-planned exactly from the folder's
    ``summary.json``, all on one terrain world of held-out realizations (what
    :func:`evaluate_plans` drives; the benchmarks drive them too).

    Parameters are those of :func:`evaluate_plans`.

    Raises
    ------
    InputError
        ``realizations`` 0, a missing folder or file, a bad setting.
    """
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.plan.mission import read_region
    from ugvplan.settings import RegionSettings

    region_dir = Path(region_dir)
    region = RegionSettings.read(region_dir / "region.json")
    settings = EvaluationSettings.for_region(region, **(overrides or {}))
    if settings.realizations == 0:
        # 0 is the config's "do not evaluate": the workflow never gets here with it
        raise InputError(
            "evaluation.realizations = 0: nothing to evaluate; give a number of held-out "
            "realizations >= 1"
        )
    summaries = {name: PlanSummary.read(Path(d) / "summary.json") for name, d in plan_dirs.items()}
    data = read_region(region_dir)
    v_max = load_vehicle(region.vehicle).v_max_mps
    graphs = {name: s.graphs(data, v_max) for name, s in summaries.items()}
    # the region's tables are the largest part of the memory, and planning needs only the
    # graphs: dropped before planning and before the world is read
    del data
    release_table_memory()
    plans = {name: summaries[name].replan(graphs.pop(name)) for name in summaries}
    # the world's arrays over the maneuvers the graphs use only (on the whole tile 44 M
    # of 74 M)
    maneuvers = np.concatenate([leg.graph.maneuver_ids for legs in plans.values() for leg in legs])
    world = load_world(region_dir, region, dem, settings.truth, maneuvers=maneuvers)
    del maneuvers
    by_mission = {
        name: [Evaluator(leg, world, settings) for leg in legs] for name, legs in plans.items()
    }
    return settings, by_mission


def evaluate_plans(
    region_dir: str | Path,
    plan_dirs: dict[str, str | Path],
    out_dirs: dict[str, str | Path] | None = None,
    overrides: dict | None = None,
    progress: Progress | None = None,
    dem: str | Path | None = None,
    workers: int | None = None,
    memory_mb: float | None = None,
) -> dict[str, dict]:
    """Evaluate plan folders of one computed region on shared realizations, and write each
    plan's ``evaluation.json``, ``evaluation.parquet`` and ``evaluation.png``.

    Parameters
    ----------
    region_dir : path
        ``results/<region>`` (with ``region.json``).
    plan_dirs : dict
        Name → plan folder (``plans/<mission>`` or one written by ``ugvplan plan``).
    out_dirs : dict, optional
        Name → where its outputs go (default its plan folder).
    overrides : dict, optional
        Keys of :class:`EvaluationSettings` replacing the region's (e.g. ``realizations``).
    progress : callable, optional
        ``progress(done, total, seconds)`` after each realization.
    dem : path, optional
        The region's DEM (a rule's declared input); default the one ``region.json`` names.
    workers : int, optional
        Realizations evaluated at once, in threads (default numba's thread count: the
        job's threads); the held-out trade-off's threads too.
    memory_mb : float, optional
        The memory the job may take, MB (a rule's ``mem_mb``; default the machine's):
        the held-out trade-off runs in as many of the threads as fit in it
        (:func:`heldout_tradeoff`).

    Returns
    -------
    dict
        Name → the metrics per strategy.

    Raises
    ------
    InputError
        A missing folder or file (named, with the fix), a bad setting.
    """
    region_dir = Path(region_dir)
    # the threads' arrays of a few megabytes go back to the system when freed (a job's
    # setting: the evaluation is what runs in it)
    free_large_arrays_at_once()
    settings, by_mission = mission_evaluators(region_dir, plan_dirs, overrides, dem)
    # each mission's held-out trade-off first, in threads of its own: it holds its
    # validation realizations (in groups of TRADEOFF_HELD_BYTES) and one λ's plan per
    # thread, so it runs before the test realizations' workspaces exist
    tradeoffs = {
        name: heldout_tradeoff(legs, workers=workers, memory_mb=memory_mb)
        for name, legs in by_mission.items()
    }
    # every leg of every mission on the same realizations, then each mission's legs
    # joined into its runs (driven one after the other)
    evaluators = [ev for legs in by_mission.values() for ev in legs]
    results = iter(evaluate_together(evaluators, progress, workers))
    out_dirs = out_dirs or plan_dirs
    metrics = {}
    for name, leg_evaluators in by_mission.items():
        parts = [next(results) for _ in leg_evaluators]
        if len(parts) == 1:  # summarised already
            runs, m = parts[0]
        else:
            runs = join_leg_runs([t for t, _ in parts])
            m = summarise(
                runs, settings.seed, settings.max_time_factor, settings.detection_rates_per_s
            )
        tradeoff = tradeoffs[name]
        summary = json.loads((Path(plan_dirs[name]) / "summary.json").read_text())
        tradeoff["in_sample"] = summary.get("tradeoff", [])
        write_evaluation(runs, m, settings, out_dirs[name], f"{region_dir.name} / {name}", tradeoff)
        metrics[name] = m
    return metrics


def evaluate_plan(
    region_dir: str | Path,
    plan_dir: str | Path,
    out_dir: str | Path,
    overrides: dict | None = None,
    progress: Progress | None = None,
    dem: str | Path | None = None,
    workers: int | None = None,
    memory_mb: float | None = None,
) -> dict:
    """Evaluate one plan folder (see :func:`evaluate_plans`); returns its metrics."""
    name = Path(plan_dir).name
    one = evaluate_plans(
        region_dir, {name: plan_dir}, {name: out_dir}, overrides, progress, dem, workers,
        memory_mb,
    )  # fmt: skip
    return one[name]


def log_metrics(metrics: dict, log: logging.Logger) -> None:
    """One log line per strategy: arrival, mean time, exposure and re-plans."""

    def rounded(v: float | None, digits: int) -> float | None:
        return None if v is None else round(v, digits)

    for name, m in metrics.items():
        log.info(
            "%-18s arrived %.2f, time %s s, exposure %s s, replans %s",
            name,
            m["arrived_fraction"],
            rounded(m["time_mean_s"], 1),
            rounded(m["exposure_mean_s"], 1),
            rounded(m["replans_mean"], 2),
        )


def write_evaluation(
    runs: pd.DataFrame,
    metrics: dict,
    settings: EvaluationSettings,
    out_dir: str | Path,
    title: str,
    tradeoff: dict | None = None,
) -> None:
    """Write ``evaluation.json``, ``evaluation.parquet`` and ``evaluation.png`` together.

    The three go to temporary names first (the figure too) and are renamed only when all
    are written, so a failure leaves the folder's earlier evaluation (or none) as it was.
    """
    from ugvplan.figures.evaluation import evaluation_figure
    from ugvplan.io.files import atomic_paths, write_json, write_table

    out = Path(out_dir)
    names = ("evaluation.parquet", "evaluation.json", "evaluation.png")
    with atomic_paths([out / name for name in names]) as (table, summary, figure):
        write_table(runs, table)
        write_json(
            {
                "realizations": settings.realizations,
                "seed": settings.seed,
                "stream": settings.stream,
                "truth": "the plan's own models" if settings.truth.is_plan else "overridden",
                "last_resort": LAST_RESORTS_SAID[settings.last_resort],
                "settings": settings.as_dict(),
                "strategies": metrics,
                "tradeoff_heldout": tradeoff or {},
            },
            summary,
        )
        evaluation_figure(runs, metrics, title, figure, tradeoff)
