"""Travel times of every maneuver on each Monte Carlo member, reduced batch by batch.

A member's travel times are computed by the speed kernel of :mod:`ugvplan.models.mobility` on its
elevations at the centroids (link grades, cell gradients, side slopes), in both soil
states. Each member gives two *samples* per maneuver (dry, wet); sample ``2·k + s`` is
member ``k`` in state ``s``.

Storing every sample would cost 8 bytes per maneuver and sample (1.9 GB per 10 members on
100 km² at 30 m). The aggregation that the planner needs is associative, so each batch of
members is reduced to a *partial aggregate* per maneuver and soil state
(:class:`TimeAccumulator`; the states are kept apart, :data:`STATES`):

* ``t_min`` — the smallest time over the state's passable samples (``inf`` when none);
* ``t_max`` — the largest time over them (``-inf`` when none: the maximum of an empty set);
* ``t_sum`` — the sum of the passable times (float64; for the state's mean time);
* ``n_inf`` — the number of the state's impassable samples;
* ``limit`` — the limiting code of the sample that gave ``t_min`` (the earliest such
  sample on a tie);
* ``nogo`` — the NO-GO reason of the state's earliest impassable sample (-1 when none).

A partial file names them ``t_min_dry_s``, ``t_min_wet_s``, … (:func:`partial_columns`).
Times are compared and kept as float32 (a relative precision of 6·10⁻⁸, far below the
model's), so merging batches in member order gives the same minima, maxima and counts
whatever the batch size (the sums agree to float64 rounding).
:mod:`ugvplan.models.costs` merges the batches into C, D and the blocking probability per
state, and pools the states.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ugvplan.engine import index_dtype, sorted_unique
from ugvplan.errors import InputError
from ugvplan.io.files import RERUN, atomic_path, check_table
from ugvplan.io.raster import Dem
from ugvplan.models.dem_error import MemberSettings
from ugvplan.models.mobility import (
    LinkGeometry,
    ModelParams,
    TerrainState,
    accumulate_samples,
    check_maneuvers,
    fold_maneuver_times,
    half_link_times_on,
    link_geometry,
    maneuver_times_on,
    terrain_state,
)
from ugvplan.models.vehicle import Vehicle
from ugvplan.terrain.gradient import neighbour_table, plane_gradient
from ugvplan.terrain.grid import TerrainGraph
from ugvplan.terrain.soils import SoilTable

log = logging.getLogger(__name__)

#: Maneuvers timed per kernel call: bounds the working memory to ~16 bytes × 2 states ×
#: CHUNK (64 MB) whatever the region's size.
CHUNK = 2_000_000
#: The graph columns the speed kernel reads (for :func:`ugvplan.terrain.grid.read_graph`).
GRAPH_COLUMNS = {
    "cells": ["cell", "x", "y", "soil", "no_go"],
    "links": [
        "link",
        "from_cell",
        "to_cell",
        "length_m",
        "ring",
        "flank_a",
        "flank_b",
        "no_go",
        "road_speed_mps",
    ],
    "maneuvers": ["maneuver", "in_link", "out_link", "via_cell", "turn_deg"],
}
#: Rows per Parquet row group of the partial aggregates and the cost tables.
ROW_GROUP = 1 << 20
#: Key of the sample count in the Parquet schema metadata of a partial aggregate.
META_KEY = b"ugvplan.partial"
#: Most samples a partial's int16 counter holds (16,383 members × 2 states).
MAX_SAMPLES = int(np.iinfo(np.int16).max)

#: The soil states, in the order of a member's two samples (sample ``2·k + s``).
STATES = ("dry", "wet")
#: The partial aggregates kept per maneuver and state (see the module docstring).
PARTIAL_COLUMNS = ("t_min", "t_max", "t_sum", "n_inf", "limit", "nogo")
#: Units of the time columns in a file's names (``t_min_dry_s``).
_TIME_COLUMNS = ("t_min", "t_max", "t_sum")


def partial_columns(prefix: str = "") -> list[str]:
    """The column names of a partial file: ``{prefix}t_min_dry_s``, …, ``{prefix}nogo_wet``."""
    return [
        f"{prefix}{k}_{state}{'_s' if k in _TIME_COLUMNS else ''}"
        for k in PARTIAL_COLUMNS
        for state in STATES
    ]


# --------------------------------------------------------------------------- one member


def soil_codes(cells: pd.DataFrame, soils: SoilTable) -> np.ndarray:
    """Class code per cell; -1 (→ ``NOGO_MISSING_DATA``) where the soil is missing.

    Raises
    ------
    InputError
        A class the soil table does not know (named).
    """
    if "soil" not in cells.columns:
        raise InputError(f"cells: column 'soil' is missing; columns are {list(cells.columns)}")
    names = pd.Series(cells["soil"].to_numpy(), dtype="object")
    missing = names.isna().to_numpy() | (names.astype(str).str.strip() == "").to_numpy()
    out = np.full(len(names), -1, dtype=np.int64)
    if (~missing).any():
        out[~missing] = soils.codes(names[~missing])
    return out


@dataclass
class GraphArrays:
    """The columns of the terrain graph that the speed kernel reads, as numpy arrays.

    Built once per job by :meth:`from_graph`; ids must equal row numbers. Restricted to
    some maneuvers (``maneuver_ids``), row ``k`` of the maneuver columns is maneuver
    ``maneuver_ids[k]``; look rows up with :meth:`maneuver_rows`.
    """

    x: np.ndarray
    y: np.ndarray
    soil: np.ndarray
    links: LinkGeometry
    ring1: np.ndarray
    cell_no_go: np.ndarray
    road_surface: str
    in_link: np.ndarray
    out_link: np.ndarray
    via_cell: np.ndarray
    turn_deg: np.ndarray
    neighbours: np.ndarray = field(repr=False)
    maneuver_ids: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def from_graph(
        cls, graph: TerrainGraph, soils: SoilTable, maneuvers: np.ndarray | None = None
    ) -> GraphArrays:
        """Validate the graph's ids and extract the kernel's columns.

        Parameters
        ----------
        graph : TerrainGraph
        soils : SoilTable
        maneuvers : ndarray of int, optional
            Keep only these maneuvers (ids, any order, repeats allowed): what a job that
            times a planner's arcs needs, on a big region a fraction of the maneuvers.
            Default all.
        """
        for df, key, what in (
            (graph.cells, "cell", "cells"),
            (graph.links, "link", "links"),
            (graph.maneuvers, "maneuver", "maneuvers"),
        ):
            ids = _column(df, key, what)
            if ids.size and not (ids[0] == 0 and ids[-1] == ids.size - 1):
                raise InputError(f"{what}: column {key!r} must equal the row number 0..n-1")
        cells, links, man = graph.cells, graph.links, graph.maneuvers
        lf = _column(links, "from_cell", "links")
        lt = _column(links, "to_cell", "links")
        ll = _column(links, "length_m", "links").astype(np.float64)
        if "ring" in links.columns:
            ring1 = links["ring"].to_numpy() == 1
        else:
            ring1 = ll < 1.2 * ll.min() if ll.size else np.zeros(0, bool)
        if "flank_a" in links.columns:
            flanks = np.ascontiguousarray(
                np.stack([links["flank_a"].to_numpy(), links["flank_b"].to_numpy()], 1)
            )
        else:
            flanks = np.full((ll.size, 2), -1, dtype=np.int32)
        n_cells = len(cells)
        x = _column(cells, "x", "cells").astype(np.float64)
        y = _column(cells, "y", "cells").astype(np.float64)
        link_no_go = links["no_go"].to_numpy(bool) if "no_go" in links.columns else None
        road = links["road_speed_mps"].to_numpy() if "road_speed_mps" in links.columns else None
        columns = {k: _column(man, k, "maneuvers") for k in ("in_link", "out_link", "via_cell")}
        columns["turn_deg"] = _column(man, "turn_deg", "maneuvers")
        kept = None
        if maneuvers is not None:
            kept = sorted_unique(np.asarray(maneuvers))
            if kept.size and (kept[0] < 0 or kept[-1] >= len(man)):
                raise ValueError(
                    f"maneuvers to keep: ids {kept[0]}..{kept[-1]} outside 0..{len(man) - 1}"
                )
            kept = kept.astype(index_dtype(len(man)))
            # fresh arrays: the table's column block is let go
            columns = {k: v[kept] for k, v in columns.items()}
        return cls(
            x=x,
            y=y,
            soil=soil_codes(cells, soils),
            links=link_geometry(lf, lt, ll, x, y, flanks, link_no_go, road),
            ring1=ring1,
            cell_no_go=(
                cells["no_go"].to_numpy(bool)
                if "no_go" in cells.columns
                else np.zeros(x.size, bool)
            ),
            road_surface=getattr(graph, "road_surface", "G"),
            **columns,
            neighbours=neighbour_table(lf[ring1], lt[ring1], n_cells),
            maneuver_ids=kept,
        )

    @property
    def n_maneuvers(self) -> int:
        """Rows of the maneuver columns (the maneuvers kept)."""
        return int(self.in_link.size)

    def maneuver_rows(self, ids: np.ndarray) -> np.ndarray:
        """The rows of maneuvers ``ids`` in the maneuver columns.

        Raises
        ------
        ValueError
            A maneuver the arrays were not restricted to (:meth:`from_graph`).
        """
        if self.maneuver_ids is None:
            return ids
        rows = np.searchsorted(self.maneuver_ids, ids)
        inside = rows < self.maneuver_ids.size
        if not (inside.all() and (self.maneuver_ids[rows] == ids).all()):
            missing = ids[~inside] if not inside.all() else ids[self.maneuver_ids[rows] != ids]
            raise ValueError(
                f"maneuver {int(missing[0])} is not among the {self.maneuver_ids.size} the "
                "terrain arrays were restricted to; build them with every graph's maneuvers"
            )
        return rows.astype(index_dtype(self.maneuver_ids.size))

    @property
    def n_links(self) -> int:
        return int(self.links.l_from.size)

    @property
    def flanks(self) -> np.ndarray:
        return self.links.flanks

    @property
    def length_m(self) -> np.ndarray:
        return self.links.length_m


def _column(df: pd.DataFrame, name: str, what: str) -> np.ndarray:
    if name not in df.columns:
        raise InputError(f"{what}: column {name!r} is missing; columns are {list(df.columns)}")
    return df[name].to_numpy()


def member_terrain(
    arrays: GraphArrays,
    z: np.ndarray,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
    cell_state: np.ndarray | None = None,
) -> TerrainState:
    """The speed kernel's inputs for one member: gradients of its elevations, link grades.

    Parameters
    ----------
    arrays : GraphArrays
    z : ndarray of float, shape (n_cells,)
        The member's elevation at the centroids (NaN → ``NOGO_MISSING_DATA``).
    vehicle, soils, params
        The speed model.
    cell_state : ndarray of int8, shape (rows, n_cells), optional
        Soil state per cell for each output row (default: all dry, all wet).
    """
    z = np.asarray(z, dtype=np.float64)
    if z.shape != arrays.x.shape:
        raise InputError(f"member elevations: z has shape {z.shape}, expected {arrays.x.shape}")
    gx, gy, _ = plane_gradient(arrays.x, arrays.y, z, arrays.neighbours)
    return terrain_state(
        arrays.links, z, gx, gy, arrays.soil, soils, vehicle, params, cell_state=cell_state,
        cell_no_go=arrays.cell_no_go, road_surface=arrays.road_surface,
    )  # fmt: skip


def maneuver_times_chunked(
    terrain: TerrainState, arrays: GraphArrays, chunk: int = CHUNK
) -> tuple[np.ndarray, np.ndarray]:
    """Times and codes of every maneuver on one terrain, ``chunk`` maneuvers per kernel call.

    Returns
    -------
    t : ndarray of float32, shape (rows, n_maneuvers)
    code : ndarray of int8, shape (rows, n_maneuvers)
    """
    n = arrays.n_maneuvers
    rows = terrain.n_rows
    t = np.empty((rows, n), dtype=np.float32)
    code = np.empty((rows, n), dtype=np.int8)
    for a, b, tt, cc in iter_maneuver_times(terrain, arrays, chunk):
        t[:, a:b] = tt
        code[:, a:b] = cc
    return t, code


def iter_maneuver_times(
    terrain: TerrainState, arrays: GraphArrays, chunk: int = CHUNK, check: bool = True
) -> Iterator[tuple[int, int, np.ndarray, np.ndarray]]:
    """Yield ``(start, stop, t, code)`` per chunk of maneuvers (float64 times).

    ``check`` validates the maneuver table when it fits one chunk (a table already used
    once need not be checked again).
    """
    n = arrays.n_maneuvers
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        t, code = maneuver_times_on(
            terrain,
            arrays.in_link[a:b],
            arrays.out_link[a:b],
            arrays.via_cell[a:b],
            arrays.turn_deg[a:b],
            check=check and a == 0 and b == n,
        )
        yield a, b, t, code


def maneuver_times_of(
    terrain: TerrainState, arrays: GraphArrays, ids: np.ndarray, chunk: int = CHUNK
) -> np.ndarray:
    """Times of the maneuvers ``ids`` in the first soil-state row (float64, in ids' order).

    For a realization that needs only some maneuvers (e.g. a planner's arcs).
    """
    out = np.empty(ids.size)
    for a in range(0, ids.size, chunk):
        sel = ids[a : a + chunk]
        out[a : a + sel.size] = _first_row_times(terrain, arrays, sel)
    return out


def maneuver_times_into(
    out: np.ndarray,
    at: np.ndarray,
    terrain: TerrainState,
    arrays: GraphArrays,
    ids: np.ndarray,
    pick: np.ndarray,
    chunk: int = CHUNK,
) -> None:
    """``out[at[k]]`` = the time of maneuver ``ids[pick[k]]`` in the first soil-state row,
    chunk by chunk: the times of :func:`maneuver_times_of` (``ids[pick]``) written where
    they go, with no array of them beside ``out`` (on the whole tile a realization's 44 M
    maneuvers take 0.35 GB)."""
    for a in range(0, pick.size, chunk):
        sel = ids[pick[a : a + chunk]]
        out[at[a : a + sel.size]] = _first_row_times(terrain, arrays, sel)


def _first_row_times(terrain: TerrainState, arrays: GraphArrays, sel: np.ndarray) -> np.ndarray:
    t, _ = maneuver_times_on(
        terrain,
        arrays.in_link[sel],
        arrays.out_link[sel],
        arrays.via_cell[sel],
        arrays.turn_deg[sel],
        check=False,
    )
    first: np.ndarray = t[0]
    return first


def member_times(
    graph: TerrainGraph,
    z: np.ndarray,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Dry and wet travel time of every maneuver and terminal half-link for one member.

    Parameters
    ----------
    graph : TerrainGraph
        Cells (``cell, x, y, soil``), links (``link, from_cell, to_cell, length_m, ring,
        flank_a, flank_b``) and maneuvers (``maneuver, in_link, out_link, via_cell,
        turn_deg``); ids equal row numbers.
    z : ndarray of float, shape (n_cells,)
        The member's elevation at the centroids.
    vehicle, soils, params
        The speed model.

    Returns
    -------
    times : DataFrame
        ``maneuver``, ``t_dry_s``, ``t_wet_s`` (float32, ``inf`` = impassable),
        ``limit_dry``, ``limit_wet`` (int8 codes into :data:`ugvplan.models.mobility.LIMIT_NAMES`).
    half_times : DataFrame
        ``link``, ``t_depart_dry_s``, ``t_depart_wet_s``, ``t_arrive_dry_s``,
        ``t_arrive_wet_s`` (float32), ``limit_depart_dry``, ``limit_depart_wet``,
        ``limit_arrive_dry``, ``limit_arrive_wet``.
    """
    arrays = GraphArrays.from_graph(graph, soils)
    terrain = member_terrain(arrays, z, vehicle, soils, params)
    t, code = maneuver_times_chunked(terrain, arrays)
    times = pd.DataFrame(
        {
            "maneuver": np.arange(arrays.n_maneuvers, dtype=np.int32),
            "t_dry_s": t[0],
            "t_wet_s": t[1],
            "limit_dry": code[0],
            "limit_wet": code[1],
        }
    )
    dep, arr, dep_c, arr_c = half_link_times_on(terrain)
    half = pd.DataFrame(
        {
            "link": np.arange(arrays.n_links, dtype=np.int32),
            "t_depart_dry_s": dep[0].astype(np.float32),
            "t_depart_wet_s": dep[1].astype(np.float32),
            "t_arrive_dry_s": arr[0].astype(np.float32),
            "t_arrive_wet_s": arr[1].astype(np.float32),
            "limit_depart_dry": dep_c[0],
            "limit_depart_wet": dep_c[1],
            "limit_arrive_dry": arr_c[0],
            "limit_arrive_wet": arr_c[1],
        }
    )
    return times, half


# --------------------------------------------------------------------------- partials


@dataclass
class TimeAccumulator:
    """Partial aggregates of the travel times of ``n`` maneuvers (or half-links), per soil
    state: every array has shape (2, n), row 0 dry, row 1 wet (:data:`STATES`).

    Attributes
    ----------
    t_min, t_max : ndarray of float32
        Smallest and largest time over the passable samples (``inf`` / ``-inf`` when none).
    t_sum : ndarray of float64
        Sum of the passable samples' times.
    n_inf : ndarray of int16
        Impassable samples.
    limit : ndarray of int8
        Limiting code of the sample giving ``t_min`` (earliest on a tie; -1 when none).
    nogo : ndarray of int8
        NO-GO reason of the earliest impassable sample (-1 when none).
    n_samples : int
        Samples folded in (both states: a member gives two).
    """

    t_min: np.ndarray
    t_max: np.ndarray
    t_sum: np.ndarray
    n_inf: np.ndarray
    limit: np.ndarray
    nogo: np.ndarray
    n_samples: int = 0

    @classmethod
    def empty(cls, n: int) -> TimeAccumulator:
        """An accumulator of ``n`` rows with no sample yet."""
        shape = (len(STATES), n)
        return cls(
            t_min=np.full(shape, np.inf, dtype=np.float32),
            t_max=np.full(shape, -np.inf, dtype=np.float32),
            t_sum=np.zeros(shape, dtype=np.float64),
            n_inf=np.zeros(shape, dtype=np.int16),
            limit=np.full(shape, -1, dtype=np.int8),
            nogo=np.full(shape, -1, dtype=np.int8),
        )

    def __len__(self) -> int:
        return int(self.t_min.shape[1])

    @property
    def samples_per_state(self) -> int:
        """Samples folded in per soil state."""
        return self.n_samples // len(STATES)

    def add(
        self, t: np.ndarray, code: np.ndarray, offset: int = 0, samples: int | None = None
    ) -> None:
        """Fold samples (``t``, ``code`` of shape (samples, rows)) into rows offset...

        The samples come in (dry, wet) pairs, as members give them. ``samples`` (default
        ``t.shape[0]``) is added to :attr:`n_samples` by the caller once per sample set
        (pass 0 for the further chunks of the same samples).
        """
        t = np.atleast_2d(t)
        code = np.atleast_2d(code)
        if t.shape[0] % len(STATES):
            raise InputError(
                f"{t.shape[0]} samples: the samples of a member come in (dry, wet) pairs"
            )
        bad = accumulate_samples(
            t, code, offset, self.t_min, self.t_max, self.t_sum, self.n_inf, self.limit,
            self.nogo,
        )  # fmt: skip
        if bad:
            raise InputError("travel times contain NaN or -inf; impassable must be +inf")
        self.n_samples += t.shape[0] if samples is None else samples
        self._check_count()

    def add_maneuver_times(self, terrain: TerrainState, arrays: GraphArrays) -> int:
        """Time every maneuver of ``arrays`` on ``terrain`` and fold the samples in as they
        come (one per soil-state row, in (dry, wet) pairs), with no table of times: the
        same partials as :meth:`add` of :func:`iter_maneuver_times`'s chunks.

        Returns the number of maneuvers impassable in the terrain's first row. The table
        is not checked again (:func:`ugvplan.models.mobility.check_maneuvers`).
        """
        if len(self) != arrays.n_maneuvers or terrain.n_rows % len(STATES):
            raise InputError(
                f"{arrays.n_maneuvers} maneuvers in {terrain.n_rows} rows do not fold into "
                f"partials of {len(self)} maneuvers in (dry, wet) pairs"
            )
        bad, blocked = fold_maneuver_times(
            arrays.in_link, arrays.out_link, arrays.turn_deg, *terrain.link_tables(),
            self.t_min, self.t_max, self.t_sum, self.n_inf, self.limit, self.nogo,
        )  # fmt: skip
        if bad:
            raise InputError("travel times contain NaN or -inf; impassable must be +inf")
        self.n_samples += terrain.n_rows
        self._check_count()
        return int(blocked)

    def _check_count(self) -> None:
        if self.samples_per_state > MAX_SAMPLES:
            raise InputError(
                f"{self.n_samples} samples per maneuver exceed the {2 * MAX_SAMPLES} that "
                "the int16 counters hold; use fewer members"
            )

    def merge(self, later: TimeAccumulator) -> None:
        """Fold in the partials of samples that come after this accumulator's."""
        if len(later) != len(self):
            raise InputError(
                f"partial aggregates differ in length ({len(later)} vs {len(self)}); every "
                "batch must time the same maneuvers"
            )
        merge_arrays(self, later)
        self.n_samples += later.n_samples
        self._check_count()

    def table(self, prefix: str = "") -> pa.Table:
        """The partials as an Arrow table (columns :func:`partial_columns`)."""
        arrays = [getattr(self, k)[s] for k in PARTIAL_COLUMNS for s in range(len(STATES))]
        return pa.table(dict(zip(partial_columns(prefix), arrays, strict=True)))

    @classmethod
    def from_columns(cls, columns: dict, n_samples: int, prefix: str = "") -> TimeAccumulator:
        """An accumulator from columns named as :func:`partial_columns` (copied)."""
        names = iter(partial_columns(prefix))
        dtypes = (np.float32, np.float32, np.float64, np.int16, np.int8, np.int8)
        arrays = {
            k: np.stack([np.asarray(columns[next(names)], dtype=dt) for _ in STATES])
            for k, dt in zip(PARTIAL_COLUMNS, dtypes, strict=True)
        }
        return cls(**arrays, n_samples=int(n_samples))


def merge_arrays(first: TimeAccumulator, later: TimeAccumulator) -> None:
    """Merge ``later`` into ``first`` in place (arrays only; vectorised)."""
    take = later.t_min < first.t_min
    first.t_min[take] = later.t_min[take]
    first.limit[take] = later.limit[take]
    np.maximum(first.t_max, later.t_max, out=first.t_max)
    first.t_sum += later.t_sum
    first.n_inf += later.n_inf
    fill = first.nogo < 0
    first.nogo[fill] = later.nogo[fill]


@dataclass
class BatchPartials:
    """The partial aggregates of one batch of members."""

    maneuvers: TimeAccumulator
    depart: TimeAccumulator
    arrive: TimeAccumulator
    members: list[int]


def batch_partials(
    dem: Dem,
    graph: TerrainGraph,
    members: Sequence[int],
    settings: MemberSettings,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> BatchPartials:
    """Time every maneuver and half-link on each member of a batch and reduce them.

    The member's elevation at a centroid is the bilinear DEM plus the error of the
    containing pixel (:meth:`ugvplan.models.dem_error.MemberSettings.at_points`). The
    maneuvers' times are folded into the partials as they are computed
    (:meth:`TimeAccumulator.add_maneuver_times`), so working memory is the graph's arrays,
    the partials (40 bytes per maneuver: 20 per state) and one member's link tables.
    """
    arrays = GraphArrays.from_graph(graph, soils)
    man = TimeAccumulator.empty(arrays.n_maneuvers)
    dep = TimeAccumulator.empty(arrays.n_links)
    arr = TimeAccumulator.empty(arrays.n_links)
    for i, k in enumerate(members):
        t0 = time.perf_counter()
        z = settings.at_points(dem, k, arrays.x, arrays.y)
        terrain = member_terrain(arrays, z, vehicle, soils, params)
        if i == 0:
            check_maneuvers(
                terrain, arrays.in_link, arrays.out_link, arrays.via_cell, arrays.turn_deg
            )
        n_inf_dry = man.add_maneuver_times(terrain, arrays)
        d, r, d_c, r_c = half_link_times_on(terrain)
        dep.add(d, d_c)
        arr.add(r, r_c)
        log.info(
            "member %d (%d/%d): %d maneuvers timed in %.2f s, %d impassable when dry",
            k,
            i + 1,
            len(members),
            arrays.n_maneuvers,
            time.perf_counter() - t0,
            n_inf_dry,
        )
        # let this member's tables go before the next member's are built beside them
        del z, terrain, d, r, d_c, r_c
    return BatchPartials(maneuvers=man, depart=dep, arrive=arr, members=list(members))


# --------------------------------------------------------------------------- files


def write_partial(acc: TimeAccumulator, path: str | Path, members: Sequence[int]) -> None:
    """Write one partial aggregate as Parquet (row groups of :data:`ROW_GROUP` rows)."""
    table = acc.table()
    meta = {META_KEY: json.dumps({"n_samples": acc.n_samples, "members": list(members)}).encode()}
    table = table.replace_schema_metadata(meta)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, row_group_size=ROW_GROUP, compression="zstd")


def partial_samples(path: str | Path) -> tuple[int, list[int]]:
    """(number of samples, members) of a partial aggregate file.

    Raises
    ------
    InputError
        Not a Parquet file, or not a partial aggregate (:func:`samples_in`).
    """
    with check_table(path) as pf:
        return samples_in(pf.schema_arrow.metadata, path)


def samples_in(meta: dict | None, path: str | Path) -> tuple[int, list[int]]:
    """(number of samples, members) from the schema metadata of a partial file at ``path``.

    Raises
    ------
    InputError
        The metadata is absent or unreadable (naming the file and the fix).
    """
    try:
        info = json.loads((meta or {})[META_KEY])
        return int(info["n_samples"]), [int(m) for m in info["members"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{path}: not a partial aggregate of travel times (no readable {META_KEY!r} "
            f"metadata); {RERUN}"
        ) from exc


def write_batch(partials: BatchPartials, maneuvers_path: str | Path, half_path: str | Path) -> None:
    """Write a batch's partials: one file for the maneuvers, one for the half-links (the
    half-link columns prefixed ``depart_`` and ``arrive_``)."""
    write_partial(partials.maneuvers, maneuvers_path, partials.members)
    columns: dict[str, pa.ChunkedArray] = {}
    for prefix, acc in (("depart_", partials.depart), ("arrive_", partials.arrive)):
        table = acc.table(prefix)
        columns.update(zip(table.column_names, table.columns, strict=True))
    meta = {
        META_KEY: json.dumps(
            {"n_samples": partials.depart.n_samples, "members": partials.members}
        ).encode()
    }
    with atomic_path(half_path) as tmp:
        pq.write_table(pa.table(columns).replace_schema_metadata(meta), tmp, compression="zstd")


def times_table(
    dem: Dem,
    graph: TerrainGraph,
    members: Sequence[int],
    settings: MemberSettings,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> pd.DataFrame:
    """The raw per-member maneuver times of a batch (opt-in ``keep_member_times``).

    Returns
    -------
    DataFrame
        ``member`` (int32) followed by the :func:`member_times` ``times`` columns.
    """
    x = graph.cells["x"].to_numpy(np.float64)
    y = graph.cells["y"].to_numpy(np.float64)
    frames = []
    for k in members:
        t, _ = member_times(graph, settings.at_points(dem, k, x, y), vehicle, soils, params)
        t.insert(0, "member", np.int32(k))
        frames.append(t)
    return pd.concat(frames, ignore_index=True)
