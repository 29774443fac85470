"""Mission planning on the terrain graph: the modified Hyperstar, its trade-off and baselines.

Words used everywhere (summary keys, map labels, GIS layers): a **link** is a hex link
i→j between two cells; a **maneuver** (or planner **arc**) is a pair of consecutive links
i→j→k, i.e. the crossing of cell j. The planner's nodes are the directed hex links ("at
the midpoint of link i→j"); its arcs are the maneuvers, plus a virtual origin feeding
every link that leaves the start cell (the first half-link) and every link into the goal
cell feeding a virtual destination (the last half-link).

Per arc: ``C`` the undelayed time, ``D`` the maximum delay over the samples in which it is
passable, ``p_block`` the share of samples in which it is impassable, ``p`` the arc's
probability of being seen (the risk measure of the cells it crosses, weighted by the
length it runs in each: the crossed cell, and for a ring-2 half the flanking edge, which
takes the larger risk of its two flanking cells) and ``R_max`` the largest risk of those
cells.

Two risk models (``planner.risk_model``):

* ``exposure`` (the default): the cost of an arc is ``C · (1 + λ · p + β · p_block)``,
  where ``C · p`` is the expected number of seconds in view, λ (``exposure_weight``) the
  seconds of travel the user accepts to avoid one second in view and β (``block_price``)
  the price of the chance of finding the arc blocked; the link preference
  comes from the delay and the blocking probability alone,
  ``F = (1 − p_block) / W(D)``.
* ``thesis``: the cost is ``C · (1 + β · p_block)`` and
  ``F = (1 − p_block) · (1 − R)^w_risk / W(D)`` with ``R = R_max`` of the arc (the
  thesis' ``(1 − R)/D`` when nothing is blocked), kept to reproduce the thesis.

``W(D) = D_ref · (max(D, floor) / D_ref)^w_delay`` is the Spiess–Florian "waiting" term of
an arc in seconds (``D_ref``: ``delay_ref_s``; it is ``max(D, floor)`` when ``w_delay = 1``),
so that the plan does not depend on the time unit.

Sometimes-impassable maneuvers (``sometimes_impassable``): ``block_probability`` (the
default) plans through them with the preference falling as ``p_block`` rises and forbids
those with ``p_block > max_block_probability``; ``forbid`` forbids every maneuver that is
impassable in some sample (the thesis' "D = ∞ → F = 0").

Other policies owned here: the terminal half-links' own cells (start and goal) carry no
risk (they are not a choice); the vehicle stops at the goal (maneuvers that continue
through the goal cell are left out); the heuristic is the straight-line distance from the
start to a link's midpoint over the vehicle's top speed, a lower bound of ``C`` and so of
every arc cost, hence admissible and consistent.

Reference of these models and of every ``summary.json`` key: ``docs/models/planner.md``.
"""

from __future__ import annotations

import copy
import functools
import logging
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING

import numba as nb
import numpy as np
import numpy.typing as npt
import pandas as pd

from ugvplan.engine import index_dtype, search_floats
from ugvplan.engine.hyperstar import HyperpathResult, HyperstarGraph, SearchMemory
from ugvplan.engine.shortest import (
    SearchWorkspace,
    ShortestPaths,
    grouped_positions,
    positions_in_groups,
)
from ugvplan.errors import InputError
from ugvplan.models.mobility import FLANK_SHARE
from ugvplan.models.risk import PROBABILITY_MEASURES
from ugvplan.terrain.grid import TerrainGraph

if TYPE_CHECKING:
    from pyproj import CRS

log = logging.getLogger(__name__)

KIND_MANEUVER, KIND_DEPART, KIND_ARRIVE = 0, 1, 2
KIND_NAMES = ("maneuver", "depart", "arrive")

RISK_MODELS = ("exposure", "thesis")
POLICIES = ("block_probability", "forbid")

#: Default trade-off sweep of the exposure weight λ (seconds of travel per second in view).
DEFAULT_SWEEP = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)

#: Relative slack on the heuristic so that float32 costs can never make it exceed a cost.
H_SLACK = 1.0 - 1e-6
#: A belief P(wet) within ε of 0 or 1 is taken as certain (:meth:`PlanningGraph.under_belief`,
#: and the evaluation's beliefs over the soil).
BELIEF_EPS = 0.01


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings (the ``planner`` block of a region's configuration).

    Attributes
    ----------
    risk_model : {"exposure", "thesis"}
        How visibility enters the plan (module docstring).
    risk_measure : str
        The per-cell risk column that feeds the planner (``p_any``: the probability of
        being seen by at least one observer).
    exposure_weight : float
        λ ≥ 0 of the exposure model: seconds of travel accepted to avoid one second in view.
    tradeoff_weights : tuple of float
        The λ of the time–exposure sweep (must contain 0, no repeats, each ≥ 0; empty:
        no sweep).
    sometimes_impassable : {"block_probability", "forbid"}
        How maneuvers impassable in some samples are planned.
    max_block_probability : float
        Maneuvers with a larger ``p_block`` are forbidden (in (0, 1]).
    block_price : float
        β ≥ 0: a maneuver's cost grows by ``β · p_block · C``, the expected extra time of
        a maneuver that has to be made good when it turns out blocked, counted as β of
        its own time (blocking is correlated: the soil is wet everywhere at once, so a
        strategy that leans on sometimes-impassable maneuvers meets many at once).
    delay_floor_s : float
        Every D below this is raised to it in the waiting term (> 0 under
        ``block_probability``: a maneuver passable in a single sample has D = 0).
    delay_ref_s : float
        Reference delay of the waiting term (matters only when ``w_delay != 1``).
    w_risk, w_delay : float
        Exponents of ``(1 − R)`` (thesis model only) and of the delay.
    heuristic : {"euclidean", "none"}
        A* guidance: straight-line distance / top speed, or none (plain Spiess–Florian).
    wet_probability : float
        The prior P(wet) of the soil, in [0, 1]: the weight of the wet state in the pooled
        costs (``maneuver_costs.parquet``), the belief the vehicle starts with, and the
        default of the evaluation's ``wet_probability``.
    """

    risk_model: str = "exposure"
    risk_measure: str = "p_any"
    exposure_weight: float = 1.0
    tradeoff_weights: tuple[float, ...] = DEFAULT_SWEEP
    sometimes_impassable: str = "block_probability"
    max_block_probability: float = 0.5
    block_price: float = 16.0
    delay_floor_s: float = 0.05
    delay_ref_s: float = 1.0
    w_risk: float = 1.0
    w_delay: float = 1.0
    heuristic: str = "euclidean"
    wet_probability: float = 0.5

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> InputError:
            return InputError(f"planner.{key} = {getattr(self, key)!r}: {why}")

        if self.risk_model not in RISK_MODELS:
            raise bad("risk_model", "use 'exposure' or 'thesis'")
        if self.heuristic not in ("euclidean", "none"):
            raise bad("heuristic", "use 'euclidean' or 'none'")
        if self.sometimes_impassable not in POLICIES:
            raise bad("sometimes_impassable", "use 'block_probability' or 'forbid'")
        for key in ("exposure_weight", "block_price", "w_risk", "w_delay", "delay_floor_s"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise bad(key, "give a finite number >= 0")
        if not (math.isfinite(self.delay_ref_s) and self.delay_ref_s > 0):
            raise bad("delay_ref_s", "give a finite number of seconds > 0")
        if not (isinstance(self.wet_probability, int | float) and 0 <= self.wet_probability <= 1):
            raise bad("wet_probability", "give a probability in [0, 1]")
        p = self.max_block_probability
        if not (isinstance(p, int | float) and 0 < p <= 1):
            raise bad("max_block_probability", "it must be in (0, 1]")
        if self.sometimes_impassable == "block_probability" and self.delay_floor_s <= 0:
            raise bad(
                "delay_floor_s",
                "under sometimes_impassable: block_probability a maneuver passable in a "
                "single sample has D = 0 and would get an infinite preference; give a floor "
                "> 0 (e.g. 0.05 s)",
            )
        sweep = tuple(float(w) for w in self.tradeoff_weights)
        object.__setattr__(self, "tradeoff_weights", sweep)
        if sweep:
            if any(not (math.isfinite(w) and w >= 0) for w in sweep):
                raise bad("tradeoff_weights", "every weight must be a finite number >= 0")
            if 0.0 not in sweep:
                raise bad("tradeoff_weights", "the sweep must contain 0 (the fastest strategy)")
            if len(set(sweep)) != len(sweep):
                raise bad("tradeoff_weights", "the sweep repeats a value; list each λ once")

    @classmethod
    def from_config(cls, block: dict | None) -> PlannerOptions:
        """Options from a (schema-validated) ``planner`` block; missing keys default."""
        block = dict(block or {})
        if "tradeoff_weights" in block and block["tradeoff_weights"] is not None:
            block["tradeoff_weights"] = tuple(block["tradeoff_weights"])
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(block) - known)
        if unknown:
            raise InputError(f"planner: unknown key {unknown[0]!r}; known keys: {sorted(known)}")
        return cls(**block)

    def as_dict(self) -> dict:
        """The options as plain JSON values (for ``summary.json``)."""
        d = asdict(self)
        d["tradeoff_weights"] = list(self.tradeoff_weights)
        return d


@dataclass
class RegionData:
    """What planning needs of a region's results (the columns of
    :data:`ugvplan.plan.mission.REGION_FILES`, read by :func:`ugvplan.plan.mission.read_region`).

    Attributes
    ----------
    graph : TerrainGraph
        The terrain graph: cells ``cell, q, r, x, y``, links ``link, from_cell, to_cell,
        length_m, flank_a, flank_b`` (and ``road_speed_mps``), maneuvers ``in_link,
        out_link, via_cell``; ids equal row numbers.
    costs : DataFrame
        Per maneuver (row = maneuver id), the per-state ``C_dry_s, D_dry_s, p_block_dry,
        mean_dry_s`` and the same for ``wet`` (what :func:`ugvplan.plan.mission.read_region`
        reads), or ``C_s, D_s, p_block`` alone for a network given without states.
    half_costs : DataFrame
        The same per terminal half-link (row = link id): ``C_depart_dry_s``, …, and the
        same for ``arrive``.
    risk : DataFrame
        ``cell`` and the risk measures.
    """

    graph: TerrainGraph
    costs: pd.DataFrame
    half_costs: pd.DataFrame
    risk: pd.DataFrame
    #: Set by :meth:`release_arc_tables`.
    arc_tables_released: bool = False

    def release_arc_tables(self) -> None:
        """Drop what only building planning graphs reads (the costs of every maneuver and
        terminal half-link, the maneuver table), the largest part of a region's data,
        once every graph the caller needs is built; what is left (cells, links, risk)
        serves writing the plans. Building a graph afterwards is an error."""
        from ugvplan.io.files import release_table_memory

        self.costs = self.costs.iloc[:0].copy()
        self.half_costs = self.half_costs.iloc[:0].copy()
        self.graph = replace(self.graph, maneuvers=self.graph.maneuvers.iloc[:0].copy())
        self.arc_tables_released = True
        release_table_memory()

    @property
    def cells(self) -> pd.DataFrame:
        cells: pd.DataFrame = self.graph.cells
        return cells

    @property
    def links(self) -> pd.DataFrame:
        return self.graph.links

    @property
    def maneuvers(self) -> pd.DataFrame:
        return self.graph.maneuvers

    @property
    def crs(self) -> CRS | None:
        """The CRS of the cells."""
        return self.graph.crs

    def cell_risk(self, measure: str) -> np.ndarray:
        """The risk measure per cell id (every cell must have one)."""
        if measure not in self.risk.columns:
            raise InputError(
                f"planner.risk_measure = {measure!r}: the risk table has no such column; "
                f"use one of {[c for c in self.risk.columns if c not in ('cell', 'n_members')]}"
            )
        cell = self.risk["cell"].to_numpy()
        v = self.risk[measure].to_numpy(np.float64)
        bad = ~np.isfinite(v) | (v < 0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"risk: {measure} = {v[i]!r} at cell {cell[i]}; it must be >= 0")
        out = np.full(len(self.cells), np.nan)
        if cell.size and (cell.min() < 0 or cell.max() >= out.size):
            raise InputError("risk: cell ids outside the terrain graph's cells")
        out[cell] = v
        if np.isnan(out).any():
            k = int(np.flatnonzero(np.isnan(out))[0])
            raise InputError(f"risk: no {measure!r} for cell {k}; risk must cover every cell")
        return out


#: The per-state costs the planner keeps per arc (columns ``C_dry_s``, ``mean_wet_s``, …).
STATE_COSTS = ("C", "D", "p_block", "mean")


def state_costs_read(end: str = "") -> list[str]:
    """The per-state cost columns planning reads (of a half-link ``end``)."""
    from ugvplan.models.costs import state_column
    from ugvplan.models.travel_times import STATES

    return [state_column(k, state, end) for k in STATE_COSTS for state in STATES]


@dataclass
class StateCosts:
    """Per arc and soil state (row 0 dry, row 1 wet; :data:`ugvplan.models.travel_times.
    STATES`): ``C``, ``D``, ``p_block`` and the mean passable time ``mean`` [s], float32
    arrays of shape (2, n_arcs), over that state's Monte Carlo samples (``inf`` C, D and
    mean where the arc is impassable in every one of them)."""

    C: np.ndarray
    D: np.ndarray
    p_block: np.ndarray
    mean: np.ndarray


@dataclass
class PlanningGraph:
    """The arcs of the planner for one (start, goal) pair.

    Attributes
    ----------
    tail, head : ndarray of int32
        Planner nodes: hex link ids, ``origin`` = n_links, ``destination`` = n_links + 1.
    C, D, p_block : ndarray of float32
        Undelayed time [s], delay over the passable samples [s], blocking probability.
    p, R_max : ndarray of float32
        Length-weighted and largest risk of the cells the arc crosses (0 for the start and
        goal cells themselves).
    kind : ndarray of int8
        :data:`KIND_MANEUVER`, :data:`KIND_DEPART` or :data:`KIND_ARRIVE`.
    ref : ndarray of int32
        Maneuver id for maneuver arcs, hex link id for terminal arcs.
    length_m : ndarray of float32
        Horizontal length of the arc (half of each link it spans).
    from_cell, via_cell, to_cell : ndarray of int32
        Cells of the arc (for a departure: start, start, next; for an arrival:
        previous, goal, goal).
    allowed : ndarray of bool
        Arcs the planner may use (the policy on sometimes-impassable maneuvers, and
        ``R_max < 1`` under the thesis model); the others get ``F = 0``.
    origin, destination, n_nodes, start_cell, goal_cell : int
        ``goal_cell`` is the first of ``goal_cells``.
    goal_cells : ndarray of int64
        The cells whose entry arrives: one goal, or the candidates of ``goal_any`` (the
        destination node is then a virtual goal behind them all; an arrival arc's
        ``via_cell`` is the goal it enters).
    heuristic : ndarray of float64
        Per node, a lower bound of ``C`` from the start (0 = none).
    heuristic_kind : str
        ``"euclidean"``, or ``"none"`` when not asked for or inconsistent.
    link_xy : ndarray of float64, shape (n_links + 2, 2)
        Position of each planner node (link midpoint; origin: start, destination: goal).
    h_scale : float
        Seconds per metre of straight line in the heuristic (slack / top speed; 0 = none).
    states : StateCosts, optional
        The costs per soil state (None for a network given without them: both states
        then cost the same).
    wet_probability : float
        The prior P(wet) that pooled ``C``, ``D`` and ``p_block``.
    """

    tail: np.ndarray
    head: np.ndarray
    C: np.ndarray
    D: np.ndarray
    p_block: np.ndarray
    p: np.ndarray
    R_max: np.ndarray
    kind: np.ndarray
    ref: np.ndarray
    length_m: np.ndarray
    from_cell: np.ndarray
    via_cell: np.ndarray
    to_cell: np.ndarray
    allowed: np.ndarray
    origin: int
    destination: int
    n_nodes: int
    start_cell: int
    goal_cell: int
    heuristic: np.ndarray
    link_xy: np.ndarray
    heuristic_kind: str = "none"
    h_scale: float = 0.0
    states: StateCosts | None = None
    wet_probability: float = 0.5
    goal_cells: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    goal_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        if self.goal_cells.size == 0:
            self.goal_cells = np.array([self.goal_cell], np.int64)
            self.goal_xy = self.link_xy[[self.destination]]

    @property
    def n_arcs(self) -> int:
        return int(self.tail.size)

    def of_arcs(self, arcs: np.ndarray) -> PlanningGraph:
        """The same nodes with the arcs ``arcs`` alone, in that order (arc i is arc
        ``arcs[i]`` here), without per-state costs; the node arrays are shared."""
        fields = ("tail", "head", "C", "D", "p_block", "p", "R_max", "kind", "ref",
                  "length_m", "from_cell", "via_cell", "to_cell", "allowed")  # fmt: skip
        return replace(self, states=None, **{f: getattr(self, f)[arcs] for f in fields})

    @functools.cached_property
    def arcs_by_kind(self) -> dict[int, np.ndarray]:
        """Arc positions of each kind (:data:`KIND_MANEUVER`, …), int32 below 2³¹ arcs."""
        dtype = index_dtype(self.n_arcs)
        return {
            k: np.flatnonzero(self.kind == k).astype(dtype)
            for k in (KIND_MANEUVER, KIND_DEPART, KIND_ARRIVE)
        }

    @property
    def maneuver_ids(self) -> np.ndarray:
        """The region's maneuver behind each maneuver arc, in :attr:`arcs_by_kind` order
        (a new array each time: on a big graph tens of millions of ids)."""
        ids: np.ndarray = self.ref[self.arcs_by_kind[KIND_MANEUVER]]
        return ids

    def bound_from(self, node: int) -> np.ndarray:
        """Straight-line lower bound of the time from ``node`` to every node (from the
        destination: to the nearest of the goals)."""
        xy = self.link_xy
        if node == self.destination:
            d = np.full(xy.shape[0], np.inf)
            for gx, gy in self.goal_xy:
                d = np.minimum(d, np.hypot(xy[:, 0] - gx, xy[:, 1] - gy))
        else:
            line: np.ndarray = _straight_line_bound(
                xy, int(node), self.destination, self.goal_xy, self.h_scale
            )
            return line
        bound: np.ndarray = d * self.h_scale
        return bound

    def in_state(self, state: int, options: PlannerOptions) -> PlanningGraph:
        """The same arcs with the costs of soil state ``state`` (0 dry, 1 wet): what the
        planner plans on once it knows the soil (:meth:`under_belief` at a certain
        belief)."""
        if self.states is None:
            return self
        certain = self._priced_in_state(state, options)
        return replace(certain, states=None, wet_probability=float(state))

    def under_belief(self, wet: np.ndarray, options: PlannerOptions) -> PlanningGraph:
        """The same arcs priced under a P(wet) per arc ``wet``: the blocking probability
        (1 − w)·p_dry + w·p_wet, C the least and C + D the largest over the states of
        weight above ε (:data:`BELIEF_EPS`: a weight within ε of 0 or 1 is taken as
        certain; a belief certain of one state everywhere gives exactly that state's
        costs), and the arcs the planner may use under them.
        Arcs impassable in every believed state are not allowed (their C is kept finite,
        the pooled one, for the search structures; they are never used). Arrays it does
        not change are shared."""
        if self.states is None:
            return self
        wet = np.asarray(wet, dtype=np.float64)
        if not _mixes_states(wet):  # one state everywhere: that state's own arrays
            return self._priced_in_state(int(bool((wet > BELIEF_EPS).any())), options)
        st = self.states
        # one pass over the arcs (a re-plan under a spatial belief prices them all)
        C, D, p_block, passable = _price_under_belief(
            wet, BELIEF_EPS, st.C, st.D, st.p_block, self.C
        )
        return self._priced(C, D, p_block, passable, options)

    def _priced_in_state(self, s: int, options: PlannerOptions) -> PlanningGraph:
        """:meth:`under_belief` certain of soil state ``s`` everywhere, without a belief
        over every arc: that state's own arrays, the pooled ``C`` where it is impassable."""
        assert self.states is not None
        st = self.states
        C, D, p_block = st.C[s], st.D[s], st.p_block[s]
        passable = np.isfinite(C)
        D = np.where(passable, D, np.inf)
        C = np.where(passable, C, self.C).astype(np.float32, copy=False)
        return self._priced(C, D, p_block, passable, options)

    def _priced(
        self,
        C: np.ndarray,
        D: np.ndarray,
        p_block: np.ndarray,
        passable: np.ndarray,
        options: PlannerOptions,
    ) -> PlanningGraph:
        """These arcs at the costs given, the arcs allowed under them."""
        return replace(
            self,
            C=C,
            D=D.astype(np.float32, copy=False),
            p_block=p_block,
            allowed=allowed_arcs(p_block, self.R_max, options) & passable,
        )


def _mixes_states(wet: np.ndarray) -> bool:
    """Whether a belief P(wet) per arc weighs both soil states somewhere
    (:meth:`PlanningGraph.under_belief` prices it arc by arc; else it gives the one
    state's own arrays)."""
    return bool((wet > BELIEF_EPS).any()) and bool((wet < 1.0 - BELIEF_EPS).any())


class BeliefPrices:
    """The prices of a planning graph's arcs under a belief P(wet) per place that changes
    in places (the evaluation's spatial belief, per cell): ``graph``, the arcs priced as
    :meth:`PlanningGraph.under_belief` prices them at their place's P(wet) (C, D, p_block,
    the allowed arcs), and ``costs``, their :func:`arc_costs`, to the last bit.
    :meth:`update` re-prices only the arcs whose place's belief changed.

    Parameters
    ----------
    graph : PlanningGraph
        A graph with per-state costs.
    options : PlannerOptions
        The planner's options (its exposure weight and policy on blocking).
    wet : ndarray of float
        P(wet) per place (copied).
    place : ndarray of int
        Per arc, the index into ``wet`` of its place (the cell it crosses: the graph's
        ``via_cell``; ``arange(n_arcs)`` for a belief per arc). The belief is kept per
        place, not per arc: on a big graph that is tens of megabytes less per thread.
    by_place : (ndarray, ndarray), optional
        The arcs grouped by place, ``grouped_positions(place, wet.size)`` (an evaluator's,
        shared by its realizations); computed here when not given.
    """

    def __init__(
        self,
        graph: PlanningGraph,
        options: PlannerOptions,
        wet: np.ndarray,
        place: np.ndarray,
        by_place: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if graph.states is None:
            raise ValueError("prices under a belief need a graph with per-state costs")
        self.base = graph
        self.options = options
        self.wet = np.array(wet, dtype=np.float64)
        self.place = np.asarray(place)
        if self.place.shape != graph.C.shape:
            raise ValueError(f"place must give one index per arc ({graph.C.size})")
        if by_place is None:
            by_place = grouped_positions(self.place, self.wet.size)
        self.by_place = by_place
        # the places some arc is priced at: whether the belief mixes the states is asked
        # of them only (what under_belief sees)
        self._priced_places = np.flatnonzero(np.diff(self.by_place[1]))  # groups not empty
        self._changes: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._price_all()

    def _price_all(self) -> None:
        self._changes = None  # every arc priced again
        b = self.base
        g = b.under_belief(self.wet[self.place], self.options)
        # arrays of its own, as update writes into them: a copy of those under_belief
        # shares with the base graph (the rest are new; on a big graph a copy of each
        # would be tens of megabytes per thread)
        assert b.states is not None
        shared = (b.C, b.D, b.p_block, b.allowed, b.states.C, b.states.D, b.states.p_block)

        def own(a: np.ndarray) -> np.ndarray:
            return a.copy() if any(np.may_share_memory(a, s) for s in shared) else a

        self.graph = replace(
            g, C=own(g.C), D=own(g.D), p_block=own(g.p_block), allowed=own(g.allowed)
        )
        costs = arc_costs(self.graph, self.options)
        self.costs = costs.copy() if np.may_share_memory(costs, self.graph.C) else costs
        self._mixed = self._mixes()

    def _mixes(self) -> bool:
        return _mixes_states(self.wet[self._priced_places])

    def update(self, places: np.ndarray, wet: np.ndarray) -> np.ndarray | slice:
        """Set P(wet) of ``places`` (unique) to ``wet`` and price their arcs again; every
        arc when the belief starts or stops weighing both states (under_belief prices a
        certain belief by the state's own arrays). Returns the arcs priced, place by
        place (``slice(None)``: all)."""
        self.wet[places] = wet
        if not (self._mixed and self._mixes()):
            self._price_all()
            return slice(None)
        arcs = positions_in_groups(*self.by_place, places)
        b, st, g = self.base, self.base.states, self.graph
        assert st is not None
        before = self.costs[arcs]
        passable = _reprice_under_belief(
            arcs, self.wet, self.place, BELIEF_EPS, st.C, st.D, st.p_block, b.C, g.C, g.D,
            g.p_block,
        )  # fmt: skip
        C, p_block = g.C[arcs], g.p_block[arcs]
        g.allowed[arcs] = allowed_arcs(p_block, b.R_max[arcs], self.options) & passable
        self.costs[arcs] = priced_costs(C, b.p[arcs], p_block, self.options)
        if self._changes is not None:  # int32 positions where they fit: it is kept a while
            at = arcs.astype(index_dtype(self.costs.size))
            self._changes.append((at, np.minimum(before, self.costs[arcs])))
        return arcs

    def take_changes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The arcs priced again since the last call (or since the prices were made) and,
        per arc, the least cost it had in between (repeats possible), for a search that
        reuses the labels of one on the prices before (:meth:`Planner.hyperpath_again`);
        ``None`` when every arc was priced again. Starts the record afresh."""
        changes, self._changes = self._changes, []
        if changes is None:
            return None
        if not changes:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        arcs, floors = zip(*changes, strict=True)
        return np.concatenate(arcs), np.concatenate(floors)

    def cost_factor(self, arcs: np.ndarray) -> np.ndarray:
        """:func:`cost_factor` of ``arcs`` under the belief now, computed for the arcs
        asked (not held for every arc)."""
        return cost_factor(self.graph.C[arcs], self.costs[arcs])


def cost_factor(C: np.ndarray, costs: np.ndarray) -> np.ndarray:
    """The planner's cost per second of arcs of undelayed time ``C`` and planner costs
    ``costs`` (``costs / C``; 1 where C = 0), float32; element by element, so the same
    on any subset of arcs."""
    with np.errstate(divide="ignore", invalid="ignore"):
        f: np.ndarray = costs / np.where(C > 0, C, 1)
        f = f.astype(np.float32)
    f[C <= 0] = 1.0
    return f


@nb.njit(cache=True, nogil=True)
def _straight_line_bound(xy, node, dest, goal_xy, scale):  # type: ignore[no-untyped-def]
    """:meth:`PlanningGraph.bound_from` a node other than the destination: ``scale`` times
    the distance from it to every node (to the destination: to the nearest goal)."""
    x0, y0 = xy[node, 0], xy[node, 1]
    out = np.empty(xy.shape[0])
    for v in range(xy.shape[0]):
        out[v] = math.hypot(xy[v, 0] - x0, xy[v, 1] - y0) * scale
    near = np.inf
    for k in range(goal_xy.shape[0]):
        near = min(near, math.hypot(goal_xy[k, 0] - x0, goal_xy[k, 1] - y0))
    out[dest] = near * scale
    return out


@nb.njit(cache=True, nogil=True)
def _raise_to_landmarks(h, node, slack, from_start, to_goal):  # type: ignore[no-untyped-def]
    """:meth:`Planner.replan_bound`: raise the bound ``h`` from ``node`` to ``slack`` times
    ``d_g(node) − d_g(v)`` and ``d_s(v) − d_s(node)`` where those are known, then give
    every node the start cannot reach the largest value and ``node`` itself 0."""
    n = h.size
    g0, s0 = to_goal[node], from_start[node]
    use_goal, use_start = g0 < np.inf, s0 < np.inf
    top = -np.inf
    for v in range(n):
        if use_goal:  # -inf (no bound) at a node that cannot reach the goal
            b = slack * (g0 - to_goal[v])
            if b > h[v]:
                h[v] = b
        if use_start and from_start[v] < np.inf:
            b = slack * (from_start[v] - s0)
            if b > h[v]:
                h[v] = b
            if h[v] > top:
                top = h[v]
    if use_start:
        # nodes the start cannot reach cannot be reached from here either: any value
        # bounds them, and the largest keeps the bound consistent on every arc (an arc
        # from such a node may lead to one that is reached)
        for v in range(n):
            if not from_start[v] < np.inf:
                h[v] = top
    h[node] = 0.0


@nb.njit(cache=True, nogil=True)
def _price_under_belief(wet, eps, C, D, p_block, C_pooled):  # type: ignore[no-untyped-def]
    """:meth:`PlanningGraph.under_belief` where the belief mixes the states: per arc, the
    weight w of wet (``wet``, 0 within ``eps`` of 0 and 1 within ``eps`` of 1), the
    blocking probability (1 − w)·p_dry + w·p_wet, C the least and C + D the largest over
    the states of weight above 0, each rounded once to float32 as the same expressions
    in numpy arrays are (C + D is summed in the input's precision). An arc impassable in
    every such state keeps its pooled C, an ``inf`` D and is not passable.

    Returns
    -------
    (C, D, p_block, passable)
    """
    n = wet.size
    C_out = np.empty(n, np.float32)
    D_out = np.empty(n, np.float32)
    p_out = np.empty(n, np.float32)
    passable = np.empty(n, np.bool_)
    for a in range(n):
        C_out[a], D_out[a], p_out[a], passable[a] = _price_arc(
            a, wet[a], eps, C, D, p_block, C_pooled
        )
    return C_out, D_out, p_out, passable


@nb.njit(cache=True, nogil=True)
def _reprice_under_belief(  # type: ignore[no-untyped-def]
    arcs, wet, place, eps, C, D, p_block, C_pooled, C_out, D_out, p_out
):
    """:func:`_price_under_belief` of ``arcs`` only, at P(wet) ``wet[place[arc]]``,
    written into ``C_out``, ``D_out`` and ``p_out`` at the arcs (arrays over every arc).
    Returns whether each of ``arcs`` is passable."""
    passable = np.empty(arcs.size, np.bool_)
    for q in range(arcs.size):
        a = arcs[q]
        C_out[a], D_out[a], p_out[a], passable[q] = _price_arc(
            a, wet[place[a]], eps, C, D, p_block, C_pooled
        )
    return passable


@nb.njit(cache=True, nogil=True)
def _price_arc(a, wa, eps, C, D, p_block, C_pooled):  # type: ignore[no-untyped-def]
    """Arc ``a`` priced at P(wet) ``wa`` (:func:`_price_under_belief`): its C, D,
    p_block and whether it is passable."""
    inf = np.inf
    if wa <= eps:
        wa = 0.0
    elif wa >= 1.0 - eps:
        wa = 1.0
    p = (1.0 - wa) * np.float64(p_block[0, a]) + wa * np.float64(p_block[1, a])
    c = inf
    top = -inf
    for k in range(2):
        if (wa < 1.0) if k == 0 else (wa > 0.0):
            ck = C[k, a]
            if ck < c:
                c = ck
            if ck < inf:
                t = ck + D[k, a]  # in the input's precision, as numpy sums it
                if t > top:
                    top = t
    if c < inf:
        # exact float32 values: one rounding, as in float32
        return c, top - c, p, True
    return C_pooled[a], inf, p, False


def allowed_arcs(p_block: np.ndarray, R_max: np.ndarray, options: PlannerOptions) -> np.ndarray:
    """The arcs the planner may use with these blocking probabilities (the policy on
    sometimes-impassable maneuvers; ``R_max < 1`` under the thesis model)."""
    if options.sometimes_impassable == "forbid":
        allowed = p_block == 0
    else:
        allowed = p_block <= options.max_block_probability
    if options.risk_model == "thesis":
        allowed &= R_max < 1
    out: np.ndarray = allowed
    return out


def _piece_risk(links: pd.DataFrame, cell_risk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per link: the larger risk of its two flanking cells (0 for ring-1 links), and
    whether it is ring 2."""
    fa = links["flank_a"].to_numpy() if "flank_a" in links else np.full(len(links), -1)
    fb = links["flank_b"].to_numpy() if "flank_b" in links else np.full(len(links), -1)
    ring2 = fa >= 0
    r = np.zeros(len(links))
    r[ring2] = np.maximum(cell_risk[fa[ring2]], cell_risk[fb[ring2]])
    return r, ring2


def build_planning_graph(
    data: RegionData,
    cell_risk: np.ndarray,
    start_cell: int,
    goal_cell: int | Sequence[int],
    v_max_mps: float,
    options: PlannerOptions | None = None,
    release_tables: bool = False,
) -> PlanningGraph:
    """Assemble the planner's arcs for one mission (one leg).

    Parameters
    ----------
    data : RegionData
        The terrain graph and its costs (row i has id i).
    cell_risk : ndarray of float
        The risk measure per cell (``options.risk_measure``).
    start_cell : int
    goal_cell : int or sequence of int
        The goal, or several (``goal_any``): the arcs entering any of them arrive at
        one virtual destination, so the hyperpath goes to the cheapest.
    v_max_mps : float
        Vehicle top speed, for the heuristic.
    options : PlannerOptions, optional
    release_tables : bool
        This is the last graph built from ``data``: drop the region's maneuver tables
        (:meth:`RegionData.release_arc_tables`) as the build goes, each cost column once
        its arcs' values are gathered and the maneuver table once the arcs are made, so
        that the build never holds both the tables and the graph (on the whole tile 2.4 GB
        of cost columns against the graph's 1.4 GB of per-state costs). The graph is the
        same.

    Returns
    -------
    PlanningGraph

    Raises
    ------
    InputError
        Start and goal in one cell, an impassable start or goal cell, a thesis-model risk
        outside [0, 1] (``data`` is then left whole).
    """
    if data.arc_tables_released:
        raise RuntimeError(
            "the region's maneuver tables were released once its planning graphs were "
            "built (RegionData.release_arc_tables); read the region again to build another"
        )
    options = options or PlannerOptions()
    given = np.atleast_1d(np.asarray(goal_cell, dtype=np.int64))
    goals = given[np.sort(np.unique(given, return_index=True)[1])]  # unique, in given order
    if goals.size == 0:
        raise InputError("no goal given; give a goal or at least one goal_any point")
    if start_cell in goals:
        raise InputError("the start and the goal are in the same cell; move one of them")
    if options.risk_model == "thesis" and cell_risk.size and cell_risk.max() > 1:
        raise InputError(
            f"planner.risk_measure = {options.risk_measure!r} reaches {cell_risk.max():.3g}; "
            f"risk_model: thesis needs a measure in [0, 1] ({', '.join(PROBABILITY_MEASURES)})"
        )
    links, man = data.links, data.maneuvers
    n_links = len(links)
    origin, destination = n_links, n_links + 1
    lf = links["from_cell"].to_numpy()
    lt = links["to_cell"].to_numpy()
    llen = links["length_m"].to_numpy(np.float64)
    m_in = man["in_link"].to_numpy()
    m_out = man["out_link"].to_numpy()
    m_via = man["via_cell"].to_numpy()
    costs, hc = pooled_costs(data, options.wet_probability)
    mc = costs["C_s"]
    # a vehicle entering a goal cell has arrived: no maneuver leaves it
    keep = np.isfinite(mc) & ~np.isin(lt[m_in], goals)
    mid = np.flatnonzero(keep)
    c_dep = hc["C_depart_s"]
    c_arr = hc["C_arrive_s"]
    dep = np.flatnonzero((lf == start_cell) & np.isfinite(c_dep))
    arr = np.flatnonzero(np.isin(lt, goals) & np.isfinite(c_arr))
    if dep.size == 0:
        raise InputError(
            "the start cell is impassable: no link can leave it in any Monte Carlo sample "
            "(NO-GO soil, missing data or too steep); move the start"
        )
    if arr.size == 0:
        raise InputError(
            "the goal cell is impassable: no link can enter it in any Monte Carlo sample; "
            "move the goal"
        )
    n_m, n_d, n_a = mid.size, dep.size, arr.size

    def cat(
        a: npt.ArrayLike, b: npt.ArrayLike, c: npt.ArrayLike, dtype: npt.DTypeLike = np.float32
    ) -> np.ndarray:
        return np.concatenate([np.asarray(a, dtype), np.asarray(b, dtype), np.asarray(c, dtype)])

    tail = cat(m_in[mid], np.full(n_d, origin), arr, np.int32)
    head = cat(m_out[mid], dep, np.full(n_a, destination), np.int32)
    C = cat(mc[mid], c_dep[dep], c_arr[arr])
    D = cat(costs["D_s"][mid], hc["D_depart_s"][dep], hc["D_arrive_s"][arr])
    p_block = cat(costs["p_block"][mid], hc["p_block_depart"][dep], hc["p_block_arrive"][arr])
    del costs, mc, keep  # the pooled costs of every maneuver (0.9 GB on the whole tile)
    if release_tables:  # first, so that the cost columns go before the arcs' are made
        states = _state_costs(data, mid, dep, arr, cat, release=True)

    # risk of each piece: the crossed cell, and the flanking edge of ring-2 halves
    flank_r, ring2 = _piece_risk(links, cell_risk)
    share = np.where(ring2, FLANK_SHARE, 0.0)
    arcs = _maneuver_arcs(mid, man, links, cell_risk, share, flank_r)
    # terminal halves: their start/goal cell carries no risk, their flanking edge does
    p = cat(arcs["p"], share[dep] * flank_r[dep], share[arr] * flank_r[arr])
    R_max = cat(arcs["R_max"], flank_r[dep], flank_r[arr])
    kind = cat(np.full(n_m, KIND_MANEUVER), np.full(n_d, KIND_DEPART),
               np.full(n_a, KIND_ARRIVE), np.int8)  # fmt: skip
    ref = cat(mid, dep, arr, index_dtype(max(n_links, mid.size)))
    length = cat(arcs["length_m"], 0.5 * llen[dep], 0.5 * llen[arr])
    from_cell = cat(arcs["from_cell"], np.full(n_d, start_cell), lf[arr], np.int32)
    via_cell = cat(m_via[mid], np.full(n_d, start_cell), lt[arr], np.int32)
    to_cell = cat(arcs["to_cell"], lt[dep], lt[arr], np.int32)
    del arcs
    if release_tables:
        del man, m_in, m_out, m_via  # the last views of the maneuver table
        data.release_arc_tables()

    if not release_tables:  # last, beside the fewest of the build's temporaries
        states = _state_costs(data, mid, dep, arr, cat)
    allowed = allowed_arcs(p_block, R_max, options)

    x = data.cells["x"].to_numpy(np.float64)
    y = data.cells["y"].to_numpy(np.float64)
    link_xy = np.empty((n_links + 2, 2))
    link_xy[:n_links, 0] = (x[lf] + x[lt]) / 2
    link_xy[:n_links, 1] = (y[lf] + y[lt]) / 2
    link_xy[origin] = (x[start_cell], y[start_cell])
    goal_xy = np.column_stack([x[goals], y[goals]])
    # the virtual destination sits at the goal nearest the start: the straight-line bound
    # from the start to it is then a lower bound to every goal
    nearest = int(np.argmin(np.hypot(*(goal_xy - link_xy[origin]).T)))
    link_xy[destination] = goal_xy[nearest]
    h = np.zeros(n_links + 2)
    kind_h = options.heuristic
    h_scale = H_SLACK / v_max_mps if kind_h == "euclidean" else 0.0
    if kind_h == "euclidean":
        h = np.hypot(*(link_xy - link_xy[origin]).T) * h_scale
        # The bound holds when every passable half-segment takes at least its horizontal
        # length over v_max (the speed model's top speed). Check it on every arc (O(m));
        # an inconsistent bound would change P, so fall back to none.
        bad = _inconsistent_arcs(h, tail, head, C)
        if bad:
            log.warning(
                "straight-line heuristic inconsistent on %d arcs (time below distance / "
                "top speed %.3f m/s); planning without a heuristic",
                bad,
                v_max_mps,
            )
            h = np.zeros(n_links + 2)
            kind_h = "none"
            h_scale = 0.0
    return PlanningGraph(
        tail=tail,
        head=head,
        C=C,
        D=D,
        p_block=p_block,
        p=p,
        R_max=R_max,
        kind=kind,
        ref=ref,
        length_m=length,
        from_cell=from_cell,
        via_cell=via_cell,
        to_cell=to_cell,
        allowed=allowed,
        origin=origin,
        destination=destination,
        n_nodes=n_links + 2,
        start_cell=int(start_cell),
        goal_cell=int(goals[0]),
        heuristic=h,
        link_xy=link_xy,
        heuristic_kind=kind_h,
        h_scale=h_scale,
        states=states,
        wet_probability=options.wet_probability,
        goal_cells=goals,
        goal_xy=goal_xy,
    )


#: Arcs or maneuvers whose columns are computed at a time where a step over every one at
#: once would hold float64 temporaries over all of them (on the whole tile's 44 M arcs
#: 0.35 GB each): :func:`_maneuver_arcs`, :func:`_inconsistent_arcs`,
#: :func:`_pool_in_chunks`. The values are the same, element by element.
CHUNK_ROWS = 1 << 22


def _chunks(n: int) -> Iterator[slice]:
    """Slices of :data:`CHUNK_ROWS` covering ``range(n)``."""
    for start in range(0, n, CHUNK_ROWS):
        yield slice(start, min(start + CHUNK_ROWS, n))


def _maneuver_arcs(
    mid: np.ndarray,
    maneuvers: pd.DataFrame,
    links: pd.DataFrame,
    cell_risk: np.ndarray,
    share: np.ndarray,
    flank_r: np.ndarray,
) -> dict[str, np.ndarray]:
    """The columns of the maneuver arcs ``mid`` that combine their two half-links: the
    length-weighted exposure ``p`` of the via cell and of the flanking edges (each
    half-link's ``share`` on its flank), the largest risk ``R_max``, the horizontal length
    (half of each link) and the cells they come from and go to; float32 and int32, chunk by
    chunk (:data:`CHUNK_ROWS`)."""
    m_in = maneuvers["in_link"].to_numpy()
    m_out = maneuvers["out_link"].to_numpy()
    m_via = maneuvers["via_cell"].to_numpy()
    lf = links["from_cell"].to_numpy()
    lt = links["to_cell"].to_numpy()
    llen = links["length_m"].to_numpy(np.float64)
    n = mid.size
    out = {
        "p": np.empty(n, np.float32),
        "R_max": np.empty(n, np.float32),
        "length_m": np.empty(n, np.float32),
        "from_cell": np.empty(n, np.int32),
        "to_cell": np.empty(n, np.int32),
    }
    for part in _chunks(n):
        ids = mid[part]
        a_in, a_out = m_in[ids], m_out[ids]
        l_in, l_out = 0.5 * llen[a_in], 0.5 * llen[a_out]
        rj = cell_risk[m_via[ids]]
        out["p"][part] = (
            l_in * ((1 - share[a_in]) * rj + share[a_in] * flank_r[a_in])
            + l_out * ((1 - share[a_out]) * rj + share[a_out] * flank_r[a_out])
        ) / (l_in + l_out)
        out["R_max"][part] = np.maximum(rj, np.maximum(flank_r[a_in], flank_r[a_out]))
        out["length_m"][part] = l_in + l_out
        out["from_cell"][part] = lf[a_in]
        out["to_cell"][part] = lt[a_out]
    return out


def _inconsistent_arcs(h: np.ndarray, tail: np.ndarray, head: np.ndarray, C: np.ndarray) -> int:
    """How many arcs break the straight-line bound's consistency, h(tail) + C < h(head)
    (less a 10⁻⁹ relative tolerance), chunk by chunk (:data:`CHUNK_ROWS`)."""
    bad = 0
    for part in _chunks(tail.size):
        c = C[part]
        bad += int(np.count_nonzero(h[tail[part]] + c < h[head[part]] - 1e-9 * np.maximum(c, 1.0)))
    return bad


def pooled_costs(data: RegionData, wet_probability: float) -> tuple[dict, dict]:
    """The pooled C, D and p_block of the maneuvers (``C_s``, ``D_s``, ``p_block``) and of
    the half-links (``C_depart_s``, …) at the prior ``wet_probability``, from the per-state
    columns (:func:`ugvplan.models.costs.pool_states`); the tables' own pooled columns for
    tables without states (hand-made networks)."""
    from ugvplan.models.costs import pool_states, state_column

    if state_column("C", "dry") not in data.costs.columns:
        man = {k: data.costs[k].to_numpy() for k in ("C_s", "D_s", "p_block")}
        half = {
            f"{k}_{end}{u}": data.half_costs[f"{k}_{end}{u}"].to_numpy()
            for end in ("depart", "arrive")
            for k, u in (("C", "_s"), ("D", "_s"), ("p_block", ""))
        }
        return man, half
    man = _pool_in_chunks(data.costs, wet_probability)
    half = {
        **pool_states(data.half_costs, wet_probability, "depart"),
        **pool_states(data.half_costs, wet_probability, "arrive"),
    }
    return man, half


def _pool_in_chunks(costs: pd.DataFrame, wet_probability: float) -> dict:
    """:func:`ugvplan.models.costs.pool_states` of the maneuver costs, chunk by chunk
    (:data:`CHUNK_ROWS`), into arrays over every maneuver: the same values (it works row
    by row), without its float64 temporaries over every maneuver at once."""
    from ugvplan.models.costs import pool_states

    columns = {c: costs[c].to_numpy() for c in costs.columns}
    out: dict[str, np.ndarray] = {}
    for part in _chunks(len(costs)):
        pooled = pool_states({c: v[part] for c, v in columns.items()}, wet_probability)
        if not out:
            out = {k: np.empty(len(costs), dtype=v.dtype) for k, v in pooled.items()}
        for k, v in pooled.items():
            out[k][part] = v
    return out or pool_states(costs, wet_probability)


def _state_costs(
    data: RegionData,
    mid: np.ndarray,
    dep: np.ndarray,
    arr: np.ndarray,
    cat: Callable,
    release: bool = False,
) -> StateCosts | None:
    """The per-state costs of the planner's arcs, when the cost tables have them; with
    ``release``, each column is dropped from the tables once gathered (and its memory
    handed back)."""
    from ugvplan.io.files import release_table_memory
    from ugvplan.models.costs import state_column
    from ugvplan.models.travel_times import STATES

    if state_column("C", "dry") not in data.costs.columns:
        return None

    def gather(table: pd.DataFrame, column: str, rows: np.ndarray) -> np.ndarray:
        values: np.ndarray = (table.pop(column) if release else table[column]).to_numpy()[rows]
        if release:
            release_table_memory()
        return values

    out = {}
    for k in STATE_COSTS:
        out[k] = np.stack(
            [
                cat(
                    gather(data.costs, state_column(k, st), mid),
                    gather(data.half_costs, state_column(k, st, "depart"), dep),
                    gather(data.half_costs, state_column(k, st, "arrive"), arr),
                )
                for st in STATES
            ]
        )
    return StateCosts(**out)


# --------------------------------------------------------------------------- costs and F


def arc_costs(
    graph: PlanningGraph, options: PlannerOptions, weight: float | None = None
) -> np.ndarray:
    """Planner cost per arc: ``C · (1 + λ · p + β · p_block)`` (exposure model; λ the
    exposure weight, β the block price) or ``C · (1 + β · p_block)`` (thesis)."""
    return priced_costs(graph.C, graph.p, graph.p_block, options, weight)


def priced_costs(
    C: np.ndarray,
    p: np.ndarray,
    p_block: np.ndarray,
    options: PlannerOptions,
    weight: float | None = None,
) -> np.ndarray:
    """:func:`arc_costs` of arcs given by their C, exposure p and p_block (any subset of
    a graph's arcs: the same values, element by element)."""
    beta = options.block_price
    if options.risk_model == "thesis":
        return C * (1.0 + beta * p_block) if beta else C
    lam = options.exposure_weight if weight is None else float(weight)
    cost: np.ndarray = C * (1.0 + lam * p + beta * p_block)
    return cost


def least_arc_costs(graph: PlanningGraph, options: PlannerOptions, weight: float) -> np.ndarray:
    """The least :func:`arc_costs` at exposure weight ``weight`` an arc can have in any
    plan of ``graph`` (float64, ``inf`` where it is impassable in every state): its costs
    at the least C and the least blocking probability of the pooled costs and of every
    soil state. Every belief prices an arc at least there (:meth:`PlanningGraph.under_belief`:
    C the least of the believed states, p_block a mixture of theirs), and a larger weight
    only adds exposure, so this bounds every cost searched at ``weight`` or above
    (float32 rounding is monotone, so the bound holds to the last bit)."""
    C, p_block = graph.C, graph.p_block
    if graph.states is not None:
        C = np.fmin(C, graph.states.C.min(axis=0))
        p_block = np.fmin(p_block, graph.states.p_block.min(axis=0))
    return np.asarray(priced_costs(C, graph.p, p_block, options, weight), dtype=np.float64)


def waiting_time(D: np.ndarray, options: PlannerOptions) -> np.ndarray:
    """The Spiess–Florian waiting term ``W(D)`` of an arc, in seconds (module docstring)."""
    d = np.maximum(np.asarray(D, dtype=np.float64), options.delay_floor_s)
    if options.w_delay == 1.0:
        return d
    ref = options.delay_ref_s
    with np.errstate(divide="ignore", over="ignore"):
        return ref * np.power(d / ref, options.w_delay)


def preference(graph: PlanningGraph, options: PlannerOptions) -> np.ndarray:
    """Link preference ``F`` per arc (module docstring); 0 for arcs not allowed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        F = (1.0 - graph.p_block) / waiting_time(graph.D, options)
        if options.risk_model == "thesis":
            F = F * np.power(1.0 - np.minimum(graph.R_max, 1.0), options.w_risk)
    F = np.where(graph.allowed & np.isfinite(graph.D), F, 0.0)
    F[np.isnan(F)] = 0.0
    return F


# --------------------------------------------------------------------------- strategy


@nb.njit(cache=True)
def _clean_arrival(order, tail, head, P, y, clean, origin, dest):  # type: ignore[no-untyped-def]
    """Probability of reaching each node through clean arcs only (arcs in topological
    order of the hyperpath)."""
    w = np.zeros(y.size)
    w[origin] = 1.0
    for a in order:
        i = tail[a]
        if w[i] == 0.0 or not clean[a] or y[i] <= 0.0:
            continue
        w[head[a]] += w[i] * P[a] / y[i]
    return w[dest]


def flow_order(graph: PlanningGraph, result: HyperpathResult) -> np.ndarray:
    """The arcs with flow (P > 0) in a topological order of the hyperpath: by decreasing
    label of their tail (ties in arc order)."""
    flow = np.flatnonzero(result.P > 0)
    order: np.ndarray = flow[np.argsort(-result.u[graph.tail[flow]], kind="stable")]
    return order


def strategy_stats(
    graph: PlanningGraph, result: HyperpathResult, n_links: int | None = None
) -> dict:
    """What the strategy (the vehicle following the hyperpath) costs on average.

    Returns
    -------
    dict
        ``expected_time_s`` (Σ P·C, the mean undelayed time of the strategy),
        ``expected_delay_s`` (Σ P·D), ``expected_exposure_s`` (Σ P·C·p, the mean seconds
        in view), ``p_uses_sometimes_impassable`` (the probability that the strategy uses
        a maneuver impassable in some sample), ``arcs_with_flow`` (planner arcs with
        P > 0) and ``links_with_flow`` (hex links entered with P > 0).
    """
    P = result.P
    flow = P > 0
    Pf = P[flow]
    clean = graph.p_block == 0
    order = flow_order(graph, result)
    p_clean = _clean_arrival(
        order, graph.tail, graph.head, P, result.y, clean, graph.origin, graph.destination
    )
    n_links = graph.n_nodes - 2 if n_links is None else n_links
    heads = graph.head[flow]
    return {
        "expected_time_s": float(np.sum(Pf * graph.C[flow])),
        "expected_delay_s": float(np.sum(Pf * graph.D[flow])),
        "expected_exposure_s": float(np.sum(Pf * graph.C[flow] * graph.p[flow])),
        "p_uses_sometimes_impassable": float(min(max(1.0 - p_clean, 0.0), 1.0)),
        "arcs_with_flow": int(flow.sum()),
        "links_with_flow": int(np.unique(heads[heads < n_links]).size),
    }


def route_probability(graph: PlanningGraph, result: HyperpathResult, arcs: np.ndarray) -> float:
    """Probability that a vehicle following the strategy drives exactly these arcs."""
    arcs = np.asarray(arcs, dtype=np.int64)
    if arcs.size == 0:
        return 0.0
    y = result.y[graph.tail[arcs]]
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(y > 0, result.P[arcs] / y, 0.0)
    return float(np.exp(np.sum(np.log(np.maximum(share, 1e-300))))) if (share > 0).all() else 0.0


def route_goal(graph: PlanningGraph, arcs: np.ndarray) -> int:
    """The goal cell a route ends in (its arrival arc's cell; of several goals, the one
    it reaches)."""
    last = int(arcs[-1])
    return int(graph.via_cell[last]) if graph.head[last] == graph.destination else graph.goal_cell


def goal_probabilities(graph: PlanningGraph, result: HyperpathResult) -> dict[int, float]:
    """Per goal cell, the probability that the strategy arrives there (Σ P of the
    arrival arcs into it; they sum to 1)."""
    arrive = np.flatnonzero((graph.head == graph.destination) & (result.P > 0))
    cells = graph.via_cell[arrive]
    return {int(c): float(result.P[arrive][cells == c].sum()) for c in graph.goal_cells}


def route_stats(graph: PlanningGraph, arcs: np.ndarray) -> dict:
    """Length, times, risk and exposure of a route given as planner arc ids.

    Returns
    -------
    dict
        ``cells`` (start..goal), ``length_m``, ``time_s`` (Σ C), ``worst_time_s`` (Σ C + D,
        over the samples in which each arc passes), ``exposure_s`` (Σ C·p, the expected
        seconds in view), ``risk_max`` (largest R_max), ``arcs_sometimes_impassable``,
        ``max_p_block`` and ``p_blocked`` (1 − Π (1 − p_block): the chance that some arc is
        blocked if arcs failed independently). Empty when there is no route.
    """
    arcs = np.asarray(arcs, dtype=np.int64)
    if arcs.size == 0:
        return {}
    cells = [int(graph.start_cell)] + [int(c) for c in graph.to_cell[arcs[:-1]]]
    cells.append(route_goal(graph, arcs))
    cells = [c for i, c in enumerate(cells) if i == 0 or c != cells[i - 1]]
    pb = graph.p_block[arcs]
    return {
        "cells": cells,
        "length_m": float(np.sum(graph.length_m[arcs])),
        "time_s": float(np.sum(graph.C[arcs])),
        "worst_time_s": float(np.sum(graph.C[arcs] + graph.D[arcs])),
        "exposure_s": float(np.sum(graph.C[arcs] * graph.p[arcs])),
        "risk_max": float(graph.R_max[arcs].max()),
        "arcs_sometimes_impassable": int(np.count_nonzero(pb > 0)),
        "max_p_block": float(pb.max()),
        "p_blocked": float(1.0 - np.prod(1.0 - pb)),
    }


# --------------------------------------------------------------------------- planner


class Planner:
    """The hyperpath engine and the shortest-path engine of one mission, built once.

    Re-running with other costs (a trade-off sweep) or with arcs found blocked (the
    evaluation's re-plans) reuses the search structures.
    """

    def __init__(
        self, graph: PlanningGraph, options: PlannerOptions, base: Planner | None = None
    ) -> None:
        self.graph = graph
        self.options = options
        self.F = preference(graph, options)
        # a soil state's planner searches in its base's workspace (one thread queries
        # both one after the other): the same results, one workspace's memory
        self.hyperstar: HyperstarGraph = HyperstarGraph.from_preference(
            graph.tail, graph.head, arc_costs(graph, options), self.F, graph.n_nodes,
            share_with=base.hyperstar if base is not None else None,
        )  # fmt: skip
        self._paths: ShortestPaths | None = None
        self._backward: ShortestPaths | None = None
        self._states: dict[int, Planner] = {}
        self._base = base  # a state's planner: the adjacency and workspace are the base's
        # the re-plans' landmark bounds (:meth:`landmarks`), computed once and shared by
        # every clone (a holder that copy.copy shares)
        self._landmarks: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._landmarks_lock = threading.Lock()

    def clone(self) -> Planner:
        """A planner sharing this one's graph and search structures, with a workspace of
        its own (for another thread)."""
        other = copy.copy(self)
        other.hyperstar = self.hyperstar.clone()
        other._states = {}
        for s, p in self._states.items():
            state = copy.copy(p)
            state.hyperstar = copy.copy(p.hyperstar)
            state.hyperstar.share_workspace(other.hyperstar)
            other._states[s] = state
        return other

    def release_search(self) -> None:
        """Drop what only further searches use: the Hyperstar search structure and
        workspace, the shortest-path engines, the soil states' planners and the landmark
        bounds. Its graph, preference ``F`` and priced costs (``hyperstar.C``) stay: what
        writing its plan reads. A hyperpath search afterwards raises."""
        self.hyperstar.release_search()
        self._paths = self._backward = None
        self._states = {}
        self._landmarks = {}

    def release_paths(self) -> None:
        """Drop the forward shortest-path engine (:attr:`paths`: rebuilt if used again),
        for a planner whose route searches are done."""
        self._paths = None

    def at_weight(self, weight: float) -> Planner:
        """This planner at exposure weight ``weight``: the same graph, preference and
        search structures (the Hyperstar adjacency and workspace, the shortest-path
        engines, the landmarks), the costs at that weight. What a trade-off weight is
        judged with (:func:`ugvplan.evaluation.evaluate.heldout_tradeoff`): its
        hyperpaths are exactly those of a planner built afresh at that weight, for the
        memory of one cost array. It shares this planner's workspace, so the two are
        queried in one thread."""
        other = copy.copy(self)
        other.options = replace(self.options, exposure_weight=float(weight))
        other.hyperstar = self.hyperstar.with_costs(arc_costs(self.graph, other.options))
        other._states = {}
        return other

    def in_state(self, state: int, keep: bool = True) -> Planner:
        """The planner of the same arcs in soil state ``state`` (0 dry, 1 wet;
        :meth:`PlanningGraph.in_state`), built once and kept (``keep``: for a caller that
        queries it once, built, or taken from those kept, and not kept); it shares this
        planner's adjacency."""
        if self.graph.states is None:
            return self
        hit = self._states.get(state)
        if hit is None:
            hit = Planner(self.graph.in_state(state, self.options), self.options, base=self)
            if keep:
                self._states[state] = hit
        return hit

    @property
    def paths(self) -> ShortestPaths:
        """Forward adjacency of every arc (built on first use)."""
        if self._base is not None:
            return self._base.paths
        if self._paths is None:
            self._paths = ShortestPaths(self.graph.tail, self.graph.head, self.graph.n_nodes)
        return self._paths

    def hyperpath(
        self,
        weight: float | None = None,
        origin: int | None = None,
        blocked: np.ndarray | None = None,
        keep_search: bool = False,
    ) -> HyperpathResult:
        """The hyperpath for exposure weight ``weight`` (default the options'), from
        ``origin`` (default the mission's), leaving out ``blocked`` arcs; with
        ``keep_search``, its search kept for :meth:`hyperpath_again`."""
        g = self.graph
        o = g.origin if origin is None else int(origin)
        costs = None
        if weight is not None and self.options.risk_model == "exposure":
            costs = arc_costs(g, self.options, weight)
        return self.hyperstar.run(
            o,
            g.destination,
            heuristic=self._heuristic(o, weight),
            costs=costs,
            blocked=blocked,
            keep_search=keep_search,
        )

    def reuse_bound(
        self, previous: SearchMemory, changed: np.ndarray, cost_floor: np.ndarray
    ) -> float:
        """The label below which a re-plan may keep the labels of the search ``previous``
        after the arcs ``changed`` changed their cost or blocking (``cost_floor``: per
        entry, at most its cost in either search): :meth:`HyperstarGraph.reuse_bound`
        with the landmarks' least cost to the goal as the labels' lower bound."""
        _, to_goal = self.landmarks()
        return self.hyperstar.reuse_bound(previous, changed, cost_floor, to_goal)

    def hyperpath_again(
        self,
        previous: SearchMemory,
        origin: int,
        blocked: np.ndarray,
        below: float,
        costs: np.ndarray | None = None,
    ) -> HyperpathResult:
        """The hyperpath from ``origin`` at the options' exposure weight, leaving out
        ``blocked``, on ``costs`` (default the planner's), keeping the labels of the
        search ``previous`` below ``below`` (the least :meth:`reuse_bound` of what
        changed since): the hyperpath a search afresh gives
        (:meth:`HyperstarGraph.repair`)."""
        o = int(origin)
        return self.hyperstar.repair(
            previous, o, below, heuristic=self._heuristic(o), costs=costs, blocked=blocked
        )

    def _heuristic(self, origin: int, weight: float | None = None) -> np.ndarray | None:
        """The A* bound of a search from ``origin`` on the costs at exposure weight
        ``weight`` (default the options'; None without a heuristic): from the start the
        straight-line bound; from any other node (the evaluation's re-plans) the larger of
        the straight-line and the landmark bounds (:meth:`replan_bound`)."""
        g = self.graph
        if g.heuristic_kind == "none":
            return None
        if origin == g.origin:
            h = g.heuristic
            h[origin] = 0.0
            return h
        return self.replan_bound(origin, weight)

    def landmarks(self, weight: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The least planner cost at exposure weight ``weight`` (default the options')
        from the start to every node and from every node to the goal, over every arc at
        the least C and the least blocking probability of any soil state (``inf`` where
        there is no way): the landmarks of :meth:`replan_bound`. Two searches per weight,
        run once for the planner, its states, its clones and its other weights
        (:meth:`at_weight`)."""
        base = self._base if self._base is not None else self
        w = self._weight(weight)
        with base._landmarks_lock:
            hit = base._landmarks.get(w)
            if hit is None:
                g = base.graph
                cost = least_arc_costs(g, self.options, w)
                from_start, _ = base.paths.tree(cost, g.origin)
                to_goal, _ = base.backward_paths.tree(cost, g.destination)
                hit = base._landmarks[w] = (from_start, to_goal)
        return hit

    def _weight(self, weight: float | None) -> float:
        """The exposure weight the costs of a search are at (0 under the thesis model,
        whose costs have none)."""
        if self.options.risk_model != "exposure":
            return 0.0
        return float(self.options.exposure_weight if weight is None else weight)

    def replan_bound(self, node: int, weight: float | None = None) -> np.ndarray:
        """A consistent lower bound of the planner cost at exposure weight ``weight``
        (default the options') from ``node`` to every node: the largest of the
        straight-line bound, ``d_s(v) − d_s(node)`` and ``d_g(node) − d_g(v)`` (``d_s``,
        ``d_g``: the :meth:`landmarks` at that weight, least costs from the start and to
        the goal), each a bound by the triangle inequality on the least cost of every arc,
        so on every cost the planner searches at that weight or a larger one (a soil
        state's, a belief's, without arcs found blocked: all at least that cost). The
        straight line alone ignores the terrain and the exposure; the landmarks know both,
        so a re-plan's search settles fewer nodes, with exactly the same result
        (``docs/models/planner.md``, The heuristic)."""
        g = self.graph
        from_start, to_goal = self.landmarks(weight)
        node = int(node)
        h = g.bound_from(node)
        _raise_to_landmarks(h, node, H_SLACK, from_start, to_goal)
        return h

    def hyperpath_on(
        self,
        graph: PlanningGraph,
        origin: int | None = None,
        blocked: np.ndarray | None = None,
        costs: np.ndarray | None = None,
        keep_search: bool = False,
    ) -> HyperpathResult:
        """The hyperpath on the costs of ``graph``, the same arcs priced otherwise (C, D,
        p_block of another belief about the soil), from ``origin``, leaving out
        ``blocked``; ``costs`` are its :func:`arc_costs` when the caller has them. The
        search structures, and so the preference between arcs (the Spiess–Florian
        waiting term), stay this planner's. With ``keep_search``, its search is kept for
        :meth:`hyperpath_again`."""
        o = self.graph.origin if origin is None else int(origin)
        if costs is None:
            costs = arc_costs(graph, self.options)
        return self.hyperstar.run(
            o,
            graph.destination,
            heuristic=self._heuristic(o),
            costs=costs,
            blocked=blocked,
            keep_search=keep_search,
        )

    def route_to_goal(self, weight: np.ndarray) -> RoutesToGoal:
        """Cheapest routes from every node to the goal for ``weight`` (computed once), for
        re-planning many times with arcs found blocked (:meth:`RoutesToGoal.route`)."""
        return RoutesToGoal(self, weight)

    @property
    def backward_paths(self) -> ShortestPaths:
        """Adjacency of the reversed arcs (built on first use)."""
        if self._base is not None:
            return self._base.backward_paths
        if self._backward is None:
            self._backward = ShortestPaths(self.graph.head, self.graph.tail, self.graph.n_nodes)
        return self._backward

    def shortest(
        self, weight: np.ndarray, origin: int | None = None, blocked: np.ndarray | None = None
    ) -> np.ndarray:
        """Arcs of the cheapest path from ``origin`` (default the mission's) to the goal.

        ``weight`` must be at least ``C`` on every arc (a time: C, C + D, realized times) for
        the straight-line A* bound to hold; ``inf`` leaves an arc out.
        """
        g = self.graph
        o = g.origin if origin is None else int(origin)
        h = g.bound_from(g.destination) if g.heuristic_kind != "none" else None
        cost, arcs, _ = self.paths.search(weight, o, g.destination, heuristic=h, blocked=blocked)
        return arcs if np.isfinite(cost) else np.empty(0, dtype=np.int64)


class RoutesToGoal:
    """The tree of cheapest routes to the goal for one weight, and re-plans that use it.

    A route from a node follows the tree while none of its arcs is blocked (it is then
    still the cheapest); otherwise an A* search runs with the tree's costs to the goal as
    its bound, which is exact without the blocked arcs and a lower bound with them, so the
    search settles few nodes.
    """

    def __init__(self, planner: Planner, weight: np.ndarray) -> None:
        g = planner.graph
        self.graph = g
        # float32 weights (C, C + D) are kept as they are: the search adds them in float64
        self.weight = search_floats(weight)
        self.paths = planner.paths
        self.to_goal, self.next_arc = planner.backward_paths.tree(self.weight, g.destination)
        self.to_goal_h = np.where(np.isfinite(self.to_goal), self.to_goal, 0.0)

    def tree_route(self, node: int, blocked: np.ndarray | None = None) -> np.ndarray | None:
        """Arcs of the tree's route from ``node`` to the goal (empty when the tree has
        none), or None when an arc of it is ``blocked``: while it is clear it is the
        cheapest route without the blocked arcs."""
        g = self.graph
        arcs = []
        i = int(node)
        while i != g.destination:
            a = int(self.next_arc[i])
            if a < 0:
                return np.empty(0, dtype=np.int64)
            if blocked is not None and blocked[a]:
                return None
            arcs.append(a)
            i = int(g.head[a])
        return np.asarray(arcs, dtype=np.int64)

    def route(
        self,
        node: int,
        blocked: np.ndarray | None = None,
        workspace: SearchWorkspace | None = None,
    ) -> np.ndarray:
        """Arcs of the cheapest route from ``node`` to the goal without ``blocked`` arcs
        (empty when none is left), searched in ``workspace`` if given
        (:meth:`ShortestPaths.workspace` of :attr:`paths`: a caller that re-plans many
        times then pays for the nodes each search settles, often a few hundred, not for
        arrays over every node)."""
        g = self.graph
        clear = self.tree_route(node, blocked)
        if clear is not None:
            return clear
        # unreachable nodes keep a zero bound: any value is a bound where no path exists
        cost, found, _ = self.paths.search(
            self.weight, int(node), g.destination, heuristic=self.to_goal_h, blocked=blocked,
            workspace=workspace,
        )  # fmt: skip
        return found if np.isfinite(cost) else np.empty(0, dtype=np.int64)


def _why_unreachable(planner: Planner) -> str:
    """Name what cuts the start from the goal."""
    g = planner.graph
    if planner.shortest(g.C).size == 0:
        return "no passable path connects them; move the start or the goal"
    o = planner.options
    cut = []
    if o.sometimes_impassable == "forbid":
        cut.append("maneuvers impassable in some Monte Carlo sample (sometimes_impassable: forbid)")
    else:
        cut.append(
            f"maneuvers impassable in more than {o.max_block_probability:g} of the samples "
            "(max_block_probability)"
        )
    if o.risk_model == "thesis":
        cut.append("cells with risk 1 (risk_model: thesis)")
    return (
        f"every path is cut by {' and '.join(cut)}; move the start or the goal, or allow "
        "more (planner.sometimes_impassable: block_probability, a larger "
        "planner.max_block_probability, or risk_model: exposure)"
    )


@dataclass
class StatePlan:
    """The plan for one soil state (the contingency plan): its hyperpath and most likely
    route on the state's costs (:meth:`Planner.in_state`), whose graph it is planned
    on."""

    state: str
    graph: PlanningGraph
    #: None once the plan kept its most likely route alone (:meth:`route_only`)
    result: HyperpathResult | None
    route_arcs: np.ndarray

    def route_only(self) -> StatePlan:
        """This plan's most likely route on a graph of its arcs alone, without the
        hyperpath: what writing the contingency reads (its route's export). A plan that
        is route-only already is returned as it is."""
        if self.result is None:
            return self
        return StatePlan(
            self.state, self.graph.of_arcs(self.route_arcs), None, np.arange(self.route_arcs.size)
        )


@dataclass
class Plan:
    """A planned mission: the hyperpath, its most-likely route, trade-off and baselines,
    and the per-soil-state contingency plans (``states``: empty without per-state costs,
    a state without a route left out)."""

    graph: PlanningGraph
    options: PlannerOptions
    planner: Planner
    result: HyperpathResult
    route_arcs: np.ndarray
    baselines: dict[str, np.ndarray]
    tradeoff: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    states: dict[str, StatePlan] = field(default_factory=dict)

    @property
    def F(self) -> np.ndarray:
        return self.planner.F

    def release_search(self) -> None:
        """Keep what writing the plan reads (:func:`ugvplan.plan.mission.write_plan`): its
        graph, hyperpath, routes, priced costs, preference and summary, and of each soil
        state's plan its most likely route (:meth:`StatePlan.route_only`). For a plan made
        to be written, once it is made: on the whole tile's 44 M arcs the searches'
        structures and the states' hyperpaths and costs are about 3.5 GB. Searching with
        its planner afterwards raises."""
        self.planner.release_search()
        self.states = {name: sp.route_only() for name, sp in self.states.items()}


def tradeoff_sweep(
    planner: Planner, n_links: int, known: dict[float, HyperpathResult] | None = None
) -> list[dict]:
    """Plan once per λ of the sweep: expected time and exposure of each strategy.

    Empty under the thesis model (λ does not enter it). ``known`` holds results already
    computed (the plan's own λ). Along the sweep the expected exposure never increases
    (the optimal value is a minimum of lines in λ, hence concave, and its slope is the
    optimal strategy's exposure).
    """
    if planner.options.risk_model != "exposure":
        return []
    out = []
    known = known or {}
    for lam in sorted(planner.options.tradeoff_weights):
        res = known[lam] if lam in known else planner.hyperpath(lam)
        if res.status != "ok":
            continue
        s = strategy_stats(planner.graph, res, n_links)
        out.append(
            {
                "exposure_weight": lam,
                "expected_time_s": s["expected_time_s"],
                "expected_exposure_s": s["expected_exposure_s"],
                "links_with_flow": s["links_with_flow"],
                "sf_cost": float(res.origin_cost),
            }
        )
    return out


def road_share(graph: PlanningGraph, links: pd.DataFrame, arcs: np.ndarray) -> float:
    """Share of a route's length on links that follow a road (0 without roads)."""
    arcs = np.asarray(arcs, dtype=np.int64)
    if arcs.size == 0 or "road_speed_mps" not in links.columns:
        return 0.0
    road = np.append(np.isfinite(links["road_speed_mps"].to_numpy()) &
                     (links["road_speed_mps"].to_numpy() > 0), [False, False])  # fmt: skip
    llen = np.append(links["length_m"].to_numpy(np.float64), [0.0, 0.0])
    n_links = len(links)
    t, h = graph.tail[arcs], graph.head[arcs]
    # each arc covers the second half of its entry link and the first half of its exit link
    on = 0.5 * (llen[t] * road[t] * (t < n_links) + llen[h] * road[h] * (h < n_links))
    total = float(np.sum(graph.length_m[arcs]))
    return float(on.sum() / total) if total > 0 else 0.0


def likely_routes(
    graph: PlanningGraph, result: HyperpathResult, k: int = 3, origin: int | None = None
) -> list[tuple]:
    """The ``k`` routes a vehicle following the strategy is most likely to drive.

    Parameters
    ----------
    graph : PlanningGraph
    result : HyperpathResult
    k : int
    origin : int, optional
        The node the strategy starts from (``result``'s origin; default the graph's).

    Returns
    -------
    list of (probability, arcs)
        Most likely first; the first is the most-likely route (:func:`most_likely_route`).
        Computed exactly over the hyperpath (a DAG ordered by the labels): each node keeps
        its ``k`` most probable routes from the origin.
    """
    origin = graph.origin if origin is None else int(origin)
    P, y = result.P, result.y
    order = flow_order(graph, result)
    best: dict[int, list[tuple[float, tuple]]] = {origin: [(1.0, ())]}
    for a in order:
        i, j = int(graph.tail[a]), int(graph.head[a])
        if i not in best or y[i] <= 0:
            continue
        share = P[a] / y[i]
        cand = best.setdefault(j, [])
        cand.extend((p * share, (*arcs, int(a))) for p, arcs in best[i])
        cand.sort(key=lambda e: -e[0])
        del cand[k:]
    return [(p, np.asarray(arcs, dtype=np.int64)) for p, arcs in best.get(graph.destination, [])]


@nb.njit(cache=True, nogil=True)
def _most_probable_kernel(order, tail, head, log_share, origin, n_nodes):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Per node, the last arc of its most probable route from ``origin`` (-1: none), over
    the arcs ``order`` (in topological order) whose log shares ``log_share`` are given
    in the same order."""
    best = np.full(n_nodes, -np.inf)
    pred = np.full(n_nodes, -1, dtype=np.int64)
    best[origin] = 0.0
    for k in range(order.size):
        a = order[k]
        i, j = tail[a], head[a]
        v = best[i] + log_share[k]
        if v > best[j]:
            best[j] = v
            pred[j] = a
    return pred


def most_likely_route(
    graph: PlanningGraph, result: HyperpathResult, origin: int | None = None
) -> np.ndarray:
    """The route a vehicle following the strategy is most likely to drive (arc ids).

    The route of largest probability Π P(a)/y(tail a) from ``origin`` (default the graph's)
    to the destination, exact over the hyperpath (a DAG in the order of decreasing label):
    the same route as the first of :func:`likely_routes`, in O(arcs with flow). Empty when
    the strategy does not reach the destination.
    """
    origin = graph.origin if origin is None else int(origin)
    order = flow_order(graph, result)
    if order.size == 0:
        return np.empty(0, np.int64)
    # the log share P(a)/y(tail a) of the arcs with flow only, in their order
    y = result.y[graph.tail[order]]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_share = np.where(y > 0, np.log(result.P[order] / np.where(y > 0, y, 1.0)), -np.inf)
    pred = _most_probable_kernel(order, graph.tail, graph.head, log_share, origin, graph.n_nodes)
    route = []
    node = graph.destination
    while node != origin:
        a = int(pred[node])
        if a < 0:
            return np.empty(0, np.int64)
        route.append(a)
        node = int(graph.tail[a])
    return np.asarray(route[::-1], dtype=np.int64)


def mission_graph(
    data: RegionData,
    start_cell: int,
    goal_cell: int | Sequence[int],
    v_max_mps: float,
    options: PlannerOptions,
    release_tables: bool = False,
) -> PlanningGraph:
    """The planning graph of a mission from ``start_cell`` to ``goal_cell`` (or the
    candidates of ``goal_any``), with the risk measure ``options`` name: what
    :func:`plan_mission` plans (:func:`build_planning_graph`, which ``release_tables``
    is passed to).

    Raises
    ------
    InputError
        As :func:`build_planning_graph`.
    """
    cell_risk = data.cell_risk(options.risk_measure)
    return build_planning_graph(
        data, cell_risk, start_cell, goal_cell, v_max_mps, options, release_tables
    )


def plan_mission(
    data: RegionData,
    start_cell: int,
    goal_cell: int | Sequence[int],
    v_max_mps: float,
    options: PlannerOptions | None = None,
    sweep: bool = True,
) -> Plan:
    """Plan one mission (one leg): hyperpath, most-likely route, trade-off sweep and
    baselines.

    Parameters
    ----------
    data : RegionData
    start_cell : int
    goal_cell : int or sequence of int
        The goal, or the candidates of ``goal_any`` (see :func:`build_planning_graph`).
    v_max_mps : float
    options : PlannerOptions, optional
    sweep : bool
        Run the trade-off sweep (``options.tradeoff_weights``).

    Returns
    -------
    Plan

    Raises
    ------
    InputError
        Start or goal impassable, or the goal unreachable from the start.
    """
    options = options or PlannerOptions()
    graph = mission_graph(data, start_cell, goal_cell, v_max_mps, options)
    return plan_on_graph(graph, data.links, options, sweep)


def plan_on_graph(
    graph: PlanningGraph,
    links: pd.DataFrame,
    options: PlannerOptions,
    sweep: bool = True,
    keep_states: bool = True,
) -> Plan:
    """:func:`plan_mission` on a graph built before (:func:`mission_graph`): the plan
    and its summary, with the road share of its routes (from the region's ``links``);
    ``keep_states`` as in :func:`plan_graph`.

    Raises
    ------
    InputError
        The goal is unreachable from the start.
    """
    plan = plan_graph(graph, options, sweep, keep_states=keep_states)
    s = plan.summary
    s["most_likely_route"]["road_share"] = road_share(graph, links, plan.route_arcs)
    for name, arcs in plan.baselines.items():
        if s["baselines"][name]:
            s["baselines"][name]["road_share"] = road_share(graph, links, arcs)
    return plan


def plan_graph(
    graph: PlanningGraph,
    options: PlannerOptions,
    sweep: bool = True,
    planner: Planner | None = None,
    states: bool = True,
    baselines: dict[str, np.ndarray] | None = None,
    keep_search: bool = False,
    keep_states: bool = True,
) -> Plan:
    """Plan on an assembled planning graph (see :func:`plan_mission`).

    Parameters
    ----------
    graph : PlanningGraph
    options : PlannerOptions
    sweep : bool
        Plan the trade-off sweep too.
    planner : Planner, optional
        The planner of ``graph`` and ``options`` to plan with (e.g. one planner's
        :meth:`Planner.at_weight`); default one built here.
    states : bool
        Plan the soil states' hyperpaths and the contingency too (when the graph has
        per-state costs).
    baselines : dict, optional
        The baseline routes of ``graph`` (``Plan.baselines`` of another plan of it: they
        depend on the graph alone), instead of searching them again.
    keep_search : bool
        Keep the hyperpath's search in ``result.search``, for re-plans that reuse it
        (the evaluation's, :meth:`Planner.hyperpath_again`).
    keep_states : bool
        Keep each soil state's hyperpath in ``Plan.states`` (what the evaluation's
        strategies start from); without it a state keeps its most likely route alone
        (:meth:`StatePlan.route_only`) once the contingency has its figures, before the
        next state is planned, and once the states are planned ``graph`` lets go of its
        per-state costs (``graph.states`` is None afterwards; nothing after reads them):
        for a graph planned once, to be written (on the whole tile 1 GB less while the
        wet state is planned and 1.3 GB less from there on).

    Raises
    ------
    InputError
        The goal is unreachable from the start (naming what cuts them).
    """
    if planner is None:
        planner = Planner(graph, options)
    if baselines is None:
        baselines = baseline_routes(planner)
        if not keep_search:  # the routes' forward adjacency: the search's alone from here
            planner.release_paths()
    # the soil states before the hyperpath, so that no state's plan sits beside the plan's
    # hyperpath (with the per-state costs dropped after them, the whole tile's plan job
    # peaks 1 GB lower); none when no allowed arc leads to the goal, whose hyperpath is
    # then unreachable too
    contingencies: list[StateContingency] = []
    planned: dict[str, StatePlan] = {}
    if states and baselines["fastest_C_allowed"].size and graph.states is not None:
        for name, sp in state_plans(planner, keep_search):
            contingencies.append(StateContingency.of(graph, name, sp))
            if sp is not None:
                planned[name] = sp if keep_states else sp.route_only()
            del sp
        if not keep_states:
            graph.states = None
    result = planner.hyperpath(keep_search=keep_search)
    if result.status != "ok":
        raise InputError(f"the goal is unreachable from the start: {_why_unreachable(planner)}")
    route = most_likely_route(graph, result)
    n_links = graph.n_nodes - 2
    chosen = {options.exposure_weight: result} if options.risk_model == "exposure" else {}
    tradeoff = tradeoff_sweep(planner, n_links, chosen) if sweep else []
    plan = Plan(
        graph=graph,
        options=options,
        planner=planner,
        result=result,
        route_arcs=route,
        baselines=baselines,
        tradeoff=tradeoff,
        states=planned,
    )
    most_likely = route_stats(graph, route)
    most_likely["probability"] = route_probability(graph, result, route)
    plan.summary = {
        "status": result.status,
        "start_cell": int(graph.start_cell),
        "goal_cell": most_likely["cells"][-1],
        "planner": options.as_dict(),
        "sf_cost": float(result.origin_cost),
        "strategy": strategy_stats(graph, result, n_links),
        "most_likely_route": most_likely,
        "baselines": {name: route_stats(graph, arcs) for name, arcs in baselines.items()},
        "tradeoff": tradeoff,
        "work": {
            "arcs": graph.n_arcs,
            "arcs_allowed": int(graph.allowed.sum()),
            "arcs_accepted": int(np.count_nonzero(result.accepted)),
            "arcs_scanned": int(result.links_scanned),
            "heuristic": graph.heuristic_kind,
        },
    }
    if plan.states:
        advice: dict = {"wet_probability": graph.wet_probability}
        main = [int(a) for a in route]
        for c in contingencies:
            advice.update(c.against(graph, main))
        plan.summary["contingency"] = advice
    return plan


def baseline_routes(planner: Planner) -> dict[str, np.ndarray]:
    """The baseline routes of a planner's graph (``Plan.baselines``): the fastest on C
    over the allowed arcs, on C + D over them, and on C over every arc (arcs; empty
    where none reaches the goal)."""
    graph = planner.graph
    allowed_C = np.where(graph.allowed, graph.C, np.inf)
    return {
        "fastest_C_allowed": planner.shortest(allowed_C),
        "fastest_C_plus_D": planner.shortest(allowed_C + graph.D),
        "fastest_C": planner.shortest(graph.C),
    }


def state_plans(
    planner: Planner, keep_search: bool = False
) -> Iterator[tuple[str, StatePlan | None]]:
    """The hyperpath and most likely route of each soil state, one state after the other
    (``None`` for a state without a route from the start to the goal; nothing for a graph
    without per-state costs); with ``keep_search``, each hyperpath's search kept
    (:meth:`Planner.hyperpath_again`) and each state's planner kept by ``planner`` for
    those re-plans (:meth:`Planner.in_state`). Without it a state's planner (its
    preference, costs and search structure: 0.7 GB on the whole tile) goes once its state
    is planned, and a caller that keeps less of a state's plan (:meth:`StatePlan.
    route_only`) has it gone before the next state's is built."""
    from ugvplan.models.travel_times import STATES

    if planner.graph.states is None:
        return
    for s, name in enumerate(STATES):
        sp = planner.in_state(s, keep=keep_search)
        res = sp.hyperpath(keep_search=keep_search)
        ok = res.status == "ok"
        plan = StatePlan(name, sp.graph, res, most_likely_route(sp.graph, res)) if ok else None
        del sp, res
        yield name, plan
        del plan


@dataclass
class StateContingency:
    """What to do when the soil turns out ``state`` (``summary.json``'s ``contingency``
    holds one per state): the state's plan's figures on that state's costs, taken while
    its hyperpath is there (:meth:`of`), and, against the plan's most likely route once
    that is planned, the advice (:meth:`against`)."""

    state: str
    #: the state's most likely route (arcs of the plan's graph); None without a route
    route: list[int] | None
    #: ``status``, ``sf_cost``, ``strategy`` and ``most_likely_route`` on its costs
    figures: dict

    @classmethod
    def of(cls, graph: PlanningGraph, name: str, sp: StatePlan | None) -> StateContingency:
        """The contingency of state ``name`` from its plan ``sp`` on ``graph`` (``None``
        for a state without a route)."""
        from ugvplan.models.travel_times import STATES

        if sp is None:
            return cls(name, None, {"status": "unreachable"})
        if sp.result is None:
            raise RuntimeError("contingency: the state plan's hyperpath was released")
        stats = route_stats(sp.graph, sp.route_arcs)
        if graph.states is not None:
            mean = graph.states.mean[STATES.index(name)]
            stats["mean_time_s"] = float(np.sum(mean[sp.route_arcs]))
        figures = {
            "status": "ok",
            "sf_cost": float(sp.result.origin_cost),
            "strategy": strategy_stats(sp.graph, sp.result, graph.n_nodes - 2),
            "most_likely_route": stats,
        }
        return cls(name, [int(a) for a in sp.route_arcs], figures)

    def against(self, graph: PlanningGraph, main: list[int]) -> dict:
        """The summary's entries of this state (``<state>``, and ``if_<state>``: one
        sentence of advice), with where its route leaves ``main``, the plan's most likely
        route (arcs of ``graph``)."""
        name = self.state
        if self.route is None:
            return {
                name: dict(self.figures),
                f"if_{name}": (
                    f"if the soil turns out {name}: no route reaches the goal in any {name} "
                    "Monte Carlo sample; turn back or wait"
                ),
            }
        route = self.route
        shared = 0
        while shared < min(len(route), len(main)) and route[shared] == main[shared]:
            shared += 1
        along = float(np.sum(graph.length_m[route[:shared]])) if shared else 0.0
        stats = self.figures["most_likely_route"]
        entry = {**self.figures, "same_as_plan": route == main, "shared_from_start_m": along}
        if route == main:
            how = "keep to the plan's most likely route"
        elif shared:
            how = (
                f"follow the plan's most likely route for its first {along:.0f} m, then "
                f"take the {name} route ({stats['length_m']:.0f} m, about "
                f"{stats['time_s']:.0f} s in all)"
            )
        else:
            how = (
                f"take the {name} route from the start ({stats['length_m']:.0f} m, about "
                f"{stats['time_s']:.0f} s)"
            )
        return {name: entry, f"if_{name}": f"if the soil turns out {name}: {how}"}


# --------------------------------------------------------------------------- tables


def link_flow(plan: Plan, links: pd.DataFrame) -> pd.DataFrame:
    """Flow through each hex link under the hyperpath strategy (links with flow only).

    Returns
    -------
    DataFrame
        ``link, from_cell, to_cell, P`` (probability that the vehicle drives the link), and
        the P-weighted mean ``C_s, D_s, p_block, p_seen`` of the arcs ending on the link (the
        expected step into it), and ``on_route`` (on the most-likely route).
    """
    g = plan.graph
    P = plan.result.P
    n_links = len(links)
    into_link = (g.head < n_links) & (P > 0)
    heads = g.head[into_link]
    w = P[into_link]
    flow = np.bincount(heads, weights=w, minlength=n_links)
    has = np.flatnonzero(flow > 0)

    def wmean(v: np.ndarray) -> np.ndarray:
        s = np.bincount(heads, weights=v[into_link] * w, minlength=n_links)
        return s[has] / flow[has]

    return pd.DataFrame(
        {
            "link": has.astype(np.int32),
            "from_cell": links["from_cell"].to_numpy()[has],
            "to_cell": links["to_cell"].to_numpy()[has],
            "P": flow[has],
            "C_s": wmean(g.C),
            "D_s": wmean(g.D),
            "p_block": wmean(g.p_block),
            "p_seen": wmean(g.p),
            "on_route": np.isin(has, g.head[plan.route_arcs]),
        }
    )


def hyperpath_table(plan: Plan) -> pd.DataFrame:
    """The accepted arcs of the hyperpath (the ``hyperpath.parquet`` contract).

    Returns
    -------
    DataFrame
        One row per accepted arc (or arc with P > 0): ``maneuver`` (nullable; NA for the
        terminal half-links), ``kind``, ``in_link``, ``out_link`` (nullable at the
        virtual origin / destination), ``from_cell``, ``via_cell``, ``to_cell``, ``P``,
        ``C_s``, ``D_s``, ``p_block``, ``p_seen`` (the arc's ``p``), ``cost_s`` (the
        planner's arc cost), ``F``,
        ``u_head_s`` (the label of the arc's head: expected cost from there to the goal),
        ``accepted``, ``on_route``.
    """
    g = plan.graph
    res = plan.result
    sel = np.flatnonzero(res.accepted | (res.P > 0))
    kind = g.kind[sel]
    is_m = kind == KIND_MANEUVER
    maneuver = pd.array(np.where(is_m, g.ref[sel], 0), dtype="Int64")
    maneuver[~is_m] = pd.NA
    n_links = g.n_nodes - 2
    in_link = pd.array(np.where(g.tail[sel] < n_links, g.tail[sel], 0), dtype="Int64")
    in_link[g.tail[sel] >= n_links] = pd.NA
    out_link = pd.array(np.where(g.head[sel] < n_links, g.head[sel], 0), dtype="Int64")
    out_link[g.head[sel] >= n_links] = pd.NA
    return pd.DataFrame(
        {
            "maneuver": maneuver,
            # pandas-stubs want the categories as an Index; pandas takes any list-like
            "kind": pd.Categorical.from_codes(kind, KIND_NAMES),  # type: ignore[call-overload]
            "in_link": in_link,
            "out_link": out_link,
            "from_cell": g.from_cell[sel],
            "via_cell": g.via_cell[sel],
            "to_cell": g.to_cell[sel],
            "P": res.P[sel],
            "C_s": g.C[sel],
            "D_s": g.D[sel],
            "p_block": g.p_block[sel],
            "p_seen": g.p[sel],
            "cost_s": plan.planner.hyperstar.C[sel].astype(np.float64),
            "F": plan.F[sel],
            "u_head_s": res.u[g.head[sel]],
            "accepted": res.accepted[sel],
            "on_route": np.isin(sel, plan.route_arcs),
        }
    )
