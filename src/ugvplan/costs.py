"""Per-member travel times and their aggregation into C (undelayed time) and D (max delay).

* :func:`member_times` — one DEM member: elevations at the centroids → link grades, cell
  gradients and side slopes → ``t_dry_s``, ``t_wet_s`` and the limiting code per maneuver
  (``members/{seed}/times.parquet``), plus the terminal half-links.
* :func:`aggregate_costs` / :func:`aggregate_half_costs` — over members and both soil
  states (speed-model spec §4): ``C = min``, ``D = max − min``; ``D = inf`` when some but not
  all samples are impassable; ``C = D = inf`` and ``passable_any = False`` when all are. No
  ``inf − inf``, no NaN.
* :func:`attach_risk` — joins the risk of the crossed cell (``maneuver_costs.parquet``).

Memory of the aggregation: the inputs are processed in blocks of maneuvers; for each block
the ``2 × n_members`` samples are stacked (float64), so the working memory is
``16 × n_members × block`` bytes (≈ 128 MB for 40 members and the default block of 2·10⁵),
independent of the number of maneuvers; the outputs take ≈ 40 bytes per maneuver. The 95th
percentile sorts the finite samples of each maneuver (``percentiles=False`` skips it).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from pathlib import Path

import numba as nb
import numpy as np
import pandas as pd

from ugvplan.dem_error import MemberSettings
from ugvplan.errors import InputError
from ugvplan.gradient import neighbour_table, plane_gradient
from ugvplan.mobility import (
    ModelParams,
    cell_nogo_codes,
    half_link_times,
    maneuver_times,
)
from ugvplan.raster import Dem
from ugvplan.soils import SoilTable
from ugvplan.vehicle import Vehicle

log = logging.getLogger(__name__)

#: Rows per block in the aggregation.
BLOCK = 200_000
#: Most samples per maneuver the int16 counters (``n_inf``, ``n_samples``, ``argmin_sample``,
#: ``argmax_sample``) can hold: 16,383 members. The workflow caps members at 10,000.
MAX_SAMPLES = int(np.iinfo(np.int16).max)


def _column(df: pd.DataFrame, name: str, what: str) -> np.ndarray:
    if name not in df.columns:
        raise InputError(f"{what}: column {name!r} is missing; columns are {list(df.columns)}")
    return df[name].to_numpy()


def _check_index(df: pd.DataFrame, key: str, what: str) -> None:
    ids = _column(df, key, what)
    if ids.size and not (ids[0] == 0 and ids[-1] == ids.size - 1 and np.all(np.diff(ids) == 1)):
        raise InputError(f"{what}: column {key!r} must equal the row number 0..n-1")


def _soil_codes(cells: pd.DataFrame, soils: SoilTable) -> np.ndarray:
    """Class code per cell; -1 (→ ``NOGO_MISSING_DATA``) where the soil is missing."""
    names = pd.Series(_column(cells, "soil", "cells"), dtype="object")
    missing = names.isna().to_numpy() | (names.astype(str).str.strip() == "").to_numpy()
    out = np.full(len(names), -1, dtype=np.int64)
    if (~missing).any():
        out[~missing] = soils.codes(names[~missing])
    return out


def cell_nogo(cells: pd.DataFrame, z: np.ndarray, soils: SoilTable) -> pd.DataFrame:
    """Cell-level NO-GO mask per state (for maps of impassable cells).

    Parameters
    ----------
    cells : DataFrame
        ``cell``, ``soil``.
    z : ndarray of float
        Elevation per cell (NaN = missing).
    soils : SoilTable

    Returns
    -------
    DataFrame
        ``cell``, ``nogo_dry``, ``nogo_wet`` (int8: ``NOGO_SOIL``, ``NOGO_MISSING_DATA`` or
        -1 when the cell itself is passable; names in :data:`ugvplan.mobility.LIMIT_NAMES`).
    """
    codes = cell_nogo_codes(np.asarray(z, dtype=np.float64), _soil_codes(cells, soils), soils)
    return pd.DataFrame(
        {"cell": _column(cells, "cell", "cells"), "nogo_dry": codes[0], "nogo_wet": codes[1]}
    )


def member_times(
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    z: np.ndarray,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Travel times of every maneuver and terminal half-link for one DEM member.

    Parameters
    ----------
    cells : DataFrame
        ``cell`` (== row 0..n-1), ``x``, ``y``, ``soil`` (class id or USCS group).
    links : DataFrame
        ``link`` (== row), ``from_cell``, ``to_cell``, ``length_m``, and ``ring`` (1 for the
        first-ring links used for the cell gradient; without it, links shorter than 1.2 × the
        shortest link are taken as ring 1).
    maneuvers : DataFrame
        ``maneuver`` (== row), ``in_link``, ``out_link``, ``via_cell``, ``turn_deg``.
    z : ndarray of float, shape (n_cells,)
        This member's elevation at the centroids (NaN → ``NOGO_MISSING_DATA``; a missing
        soil class does the same, an unknown class raises).
    vehicle : Vehicle
    soils : SoilTable
    params : ModelParams, optional

    Returns
    -------
    times : DataFrame
        ``maneuver``, ``t_dry_s``, ``t_wet_s`` (float64, ``inf`` = impassable),
        ``limit_dry``, ``limit_wet`` (int8 codes into :data:`ugvplan.mobility.LIMIT_NAMES`).
    half_times : DataFrame
        ``link``, ``t_depart_dry_s``, ``t_depart_wet_s``, ``t_arrive_dry_s``,
        ``t_arrive_wet_s``, ``limit_depart_dry``, ``limit_depart_wet``,
        ``limit_arrive_dry``, ``limit_arrive_wet``.

    Raises
    ------
    InputError
        Missing column, ids not equal to the row numbers, unknown soil class, wrong length
        of ``z``.
    """
    params = params or ModelParams()
    for df, key, what in (
        (cells, "cell", "cells"),
        (links, "link", "links"),
        (maneuvers, "maneuver", "maneuvers"),
    ):
        _check_index(df, key, what)
    n_cells = len(cells)
    z = np.asarray(z, dtype=np.float64)
    if z.shape != (n_cells,):
        raise InputError(f"member elevations: z has shape {z.shape}, expected ({n_cells},)")
    x = _column(cells, "x", "cells").astype(np.float64)
    y = _column(cells, "y", "cells").astype(np.float64)
    soil_code = _soil_codes(cells, soils)
    lf = _column(links, "from_cell", "links").astype(np.int64)
    lt = _column(links, "to_cell", "links").astype(np.int64)
    ll = _column(links, "length_m", "links").astype(np.float64)
    if "ring" in links.columns:
        ring1 = links["ring"].to_numpy() == 1
    else:
        ring1 = ll < 1.2 * ll.min() if ll.size else np.zeros(0, bool)
    table = neighbour_table(lf[ring1], lt[ring1], n_cells)
    gx, gy, _valid = plane_gradient(x, y, z, table)
    t, code = maneuver_times(
        _column(maneuvers, "in_link", "maneuvers"),
        _column(maneuvers, "out_link", "maneuvers"),
        _column(maneuvers, "via_cell", "maneuvers"),
        _column(maneuvers, "turn_deg", "maneuvers"),
        lf,
        lt,
        ll,
        x,
        y,
        z,
        gx,
        gy,
        soil_code,
        soils,
        vehicle,
        params,
    )
    times = pd.DataFrame(
        {
            "maneuver": np.arange(len(maneuvers), dtype=np.int64),
            "t_dry_s": t[0],
            "t_wet_s": t[1],
            "limit_dry": code[0],
            "limit_wet": code[1],
        }
    )
    dep, arr, dep_c, arr_c = half_link_times(
        lf, lt, ll, x, y, z, gx, gy, soil_code, soils, vehicle, params
    )
    half = pd.DataFrame(
        {
            "link": np.arange(len(links), dtype=np.int64),
            "t_depart_dry_s": dep[0],
            "t_depart_wet_s": dep[1],
            "t_arrive_dry_s": arr[0],
            "t_arrive_wet_s": arr[1],
            "limit_depart_dry": dep_c[0],
            "limit_depart_wet": dep_c[1],
            "limit_arrive_dry": arr_c[0],
            "limit_arrive_wet": arr_c[1],
        }
    )
    return times, half


def _frames(items: Sequence[pd.DataFrame | str | Path], columns: list[str]) -> list[pd.DataFrame]:
    out = []
    for item in items:
        if isinstance(item, str | Path):
            item = pd.read_parquet(item, columns=columns)
        out.append(item)
    if not out:
        raise InputError("aggregation: no member times given")
    return out


@nb.njit(cache=True, parallel=True)
def _stats_kernel(stack, percentiles):
    """Statistics over axis 0 of a (samples, rows) block; inf = impassable."""
    n_s, n = stack.shape
    c = np.empty(n)
    d = np.empty(n)
    d_fin = np.empty(n)
    mean = np.empty(n)
    p95 = np.empty(n)
    n_inf = np.empty(n, dtype=np.int16)
    amin = np.empty(n, dtype=np.int16)
    amax = np.empty(n, dtype=np.int16)
    bad = np.zeros(n, dtype=np.bool_)
    chunk = 2048
    for ch in nb.prange((n + chunk - 1) // chunk):
        buf = np.empty(n_s)
        for j in range(ch * chunk, min(n, (ch + 1) * chunk)):
            lo_v = np.inf
            hi_v = -np.inf
            hi_fin = -np.inf
            i_lo = 0
            i_hi = 0
            k = 0
            total = 0.0
            for r in range(n_s):
                v = stack[r, j]
                if not (v == v) or v == -np.inf:
                    bad[j] = True
                    continue
                if v < lo_v:
                    lo_v = v
                    i_lo = r
                if v > hi_v:
                    hi_v = v
                    i_hi = r
                if v < np.inf:
                    buf[k] = v
                    k += 1
                    total += v
                    if v > hi_fin:
                        hi_fin = v
            c[j] = lo_v
            n_inf[j] = n_s - k
            amin[j] = i_lo
            amax[j] = i_hi
            d[j] = hi_v - lo_v if k == n_s else np.inf
            d_fin[j] = hi_fin - lo_v if k > 0 else np.inf
            if k == 0:
                mean[j] = np.inf
                p95[j] = np.inf
                continue
            mean[j] = total / k
            if percentiles:
                f = np.sort(buf[:k])
                pos = 0.95 * (k - 1)
                lo = int(pos)  # pos >= 0: truncation is floor
                hi = min(lo + 1, k - 1)
                t = pos - lo
                a = f[lo]
                b = f[hi]
                p95[j] = b - (b - a) * (1.0 - t) if t >= 0.5 else a + (b - a) * t
            else:
                p95[j] = np.inf
    return c, d, d_fin, n_inf, mean, p95, amin, amax, bad


def _stats(stack: np.ndarray, percentiles: bool) -> dict[str, np.ndarray]:
    """Statistics over axis 0 of a (samples, rows) block; inf = impassable, never NaN."""
    c, d, d_fin, n_inf, mean, p95, amin, amax, bad = _stats_kernel(stack, percentiles)
    if bad.any():
        raise InputError("aggregation: times contain NaN or -inf; impassable must be +inf")
    out = {
        "C": c,
        "D": d,
        "D_finite": d_fin,
        "n_inf": n_inf,
        "mean": mean,
        "argmin": amin,
        "argmax": amax,
    }
    if percentiles:
        out["p95"] = p95
    return out


def _aggregate(
    frames: list[pd.DataFrame], key: str, cols: list[str], percentiles: bool, block: int
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    ids = _column(frames[0], key, "member times")
    n = ids.size
    for i, f in enumerate(frames[1:], start=1):
        other = _column(f, key, f"member times #{i}")
        if other.size != n or not np.array_equal(other, ids):
            raise InputError(
                f"member times #{i}: column {key!r} differs from member #0; all members must "
                "list the same rows in the same order"
            )
    if len(frames) * len(cols) > MAX_SAMPLES:
        raise InputError(
            f"aggregation: {len(frames)} members give {len(frames) * len(cols)} samples per "
            f"row; at most {MAX_SAMPLES} fit the int16 counters ({MAX_SAMPLES // len(cols)} "
            "members)"
        )
    arrays = [
        np.asarray(_column(f, c, f"member times #{i}"), dtype=np.float64)
        for i, f in enumerate(frames)
        for c in cols
    ]
    result: dict[str, np.ndarray] = {}
    for a in range(0, max(n, 1), block):
        b = min(n, a + block)
        stack = np.empty((len(arrays), b - a), dtype=np.float64)
        for r, arr in enumerate(arrays):
            stack[r] = arr[a:b]
        part = _stats(stack, percentiles)
        for name, vals in part.items():
            if name not in result:
                result[name] = np.empty(n, dtype=vals.dtype)
            result[name][a:b] = vals
    return ids, result


def aggregate_costs(
    times: Sequence[pd.DataFrame | str | Path],
    *,
    percentiles: bool = True,
    block: int = BLOCK,
) -> pd.DataFrame:
    """C and D per maneuver over all members and both soil states (spec §4).

    Parameters
    ----------
    times : sequence of DataFrame or path
        One :func:`member_times` ``times`` frame (or its Parquet file) per member, all with
        the same ``maneuver`` column.
    percentiles : bool
        Compute ``p95_s`` (a sort per block). When False the column is omitted.
    block : int
        Maneuvers per block (working memory ``16 × 2 × n_members × block`` bytes).

    Returns
    -------
    DataFrame
        ``maneuver``, ``C_s``, ``D_s``, ``D_finite_s`` (max − min over the finite samples
        only: the delay if the samples where the maneuver is impassable are left out;
        ``inf`` if none is finite), ``n_inf``, ``n_samples``, ``passable_any``,
        ``mean_s``, ``p95_s`` (of the finite samples; ``inf`` if none), ``argmin_sample``,
        ``argmax_sample`` (sample index = 2 × member + state, state 0 dry / 1 wet).
    """
    cols = ["t_dry_s", "t_wet_s"]
    frames = _frames(times, ["maneuver", *cols])
    ids, r = _aggregate(frames, "maneuver", cols, percentiles, block)
    n_samples = 2 * len(frames)
    out = {
        "maneuver": ids,
        "C_s": r["C"],
        "D_s": r["D"],
        "D_finite_s": r["D_finite"],
        "n_inf": r["n_inf"],
        "n_samples": np.full(ids.size, n_samples, dtype=np.int16),
        "passable_any": r["n_inf"] < n_samples,
        "mean_s": r["mean"],
    }
    if percentiles:
        out["p95_s"] = r["p95"]
    out["argmin_sample"] = r["argmin"]
    out["argmax_sample"] = r["argmax"]
    return pd.DataFrame(out)


def aggregate_half_costs(
    half_times: Sequence[pd.DataFrame | str | Path], *, block: int = BLOCK
) -> pd.DataFrame:
    """C and D of the terminal half-links over all members and both soil states.

    Parameters
    ----------
    half_times : sequence of DataFrame or path
        One :func:`member_times` ``half_times`` frame per member.
    block : int
        Links per block.

    Returns
    -------
    DataFrame
        ``link``, ``C_depart_s``, ``D_depart_s``, ``C_arrive_s``, ``D_arrive_s``,
        ``D_finite_depart_s``, ``D_finite_arrive_s``, ``n_inf_depart``, ``n_inf_arrive``,
        ``passable_any_depart``, ``passable_any_arrive``
        — same rules as :func:`aggregate_costs`.
    """
    dep_cols = ["t_depart_dry_s", "t_depart_wet_s"]
    arr_cols = ["t_arrive_dry_s", "t_arrive_wet_s"]
    frames = _frames(half_times, ["link", *dep_cols, *arr_cols])
    ids, dep = _aggregate(frames, "link", dep_cols, False, block)
    _, arr = _aggregate(frames, "link", arr_cols, False, block)
    n_samples = 2 * len(frames)
    return pd.DataFrame(
        {
            "link": ids,
            "C_depart_s": dep["C"],
            "D_depart_s": dep["D"],
            "C_arrive_s": arr["C"],
            "D_arrive_s": arr["D"],
            "D_finite_depart_s": dep["D_finite"],
            "D_finite_arrive_s": arr["D_finite"],
            "n_inf_depart": dep["n_inf"],
            "n_inf_arrive": arr["n_inf"],
            "passable_any_depart": dep["n_inf"] < n_samples,
            "passable_any_arrive": arr["n_inf"] < n_samples,
        }
    )


def attach_risk(
    costs: pd.DataFrame, maneuvers: pd.DataFrame, risk: pd.DataFrame, column: str = "R"
) -> pd.DataFrame:
    """Add the risk of each maneuver's crossed cell (``maneuver_costs.parquet``).

    Parameters
    ----------
    costs : DataFrame
        Output of :func:`aggregate_costs` (column ``maneuver``).
    maneuvers : DataFrame
        ``maneuver`` (== row), ``via_cell``.
    risk : DataFrame
        ``cell`` and ``column`` (plus e.g. ``p_mean``, ``p_any``).
    column : str
        Risk column to attach as ``R``.

    Returns
    -------
    DataFrame
        A copy of ``costs`` with column ``R`` (float64 in [0, 1]) after ``D_s``.

    Raises
    ------
    InputError
        Missing column, a crossed cell without risk, or a risk outside [0, 1] / NaN.
    """
    via = _column(maneuvers, "via_cell", "maneuvers").astype(np.int64)
    _check_index(maneuvers, "maneuver", "maneuvers")
    cell = _column(risk, "cell", "risk").astype(np.int64)
    r = _column(risk, column, "risk").astype(np.float64)
    # a negative id would silently index the lookup table from its end
    for ids, what in ((cell, "risk: cell"), (via, "maneuvers: via_cell")):
        if ids.size and ids.min() < 0:
            raise InputError(f"{what} id {int(ids.min())} is negative; ids are 0..n-1")
    bad = ~(np.isfinite(r) & (r >= 0) & (r <= 1))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"risk: column {column!r} = {r[i]!r} at cell {cell[i]}; risk must be in [0, 1]"
        )
    n_cells = max(int(cell.max(initial=-1)), int(via.max(initial=-1))) + 1
    lut = np.full(n_cells, np.nan)
    lut[cell] = r
    m = _column(costs, "maneuver", "costs").astype(np.int64)
    if m.size and (m.min() < 0 or m.max() >= via.size):
        raise InputError("costs: maneuver ids outside the maneuver table")
    values = lut[via[m]]
    if np.isnan(values).any():
        k = int(via[m][np.isnan(values)][0])
        raise InputError(f"risk: no {column!r} for crossed cell {k}; risk must cover every cell")
    out = costs.copy()
    pos = list(out.columns).index("D_s") + 1 if "D_s" in out.columns else len(out.columns)
    out.insert(pos, "R", values)
    return out


def times_batch(
    dem: Dem,
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    members: Sequence[int],
    settings: MemberSettings,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Dry and wet travel times of every maneuver and half-link, for each member of a batch.

    The member's elevation at a centroid is the bilinear DEM plus the error of the
    containing pixel (:meth:`ugvplan.dem_error.MemberSettings.at_points`).

    Returns
    -------
    times, half_times : DataFrame
        :func:`ugvplan.costs.member_times` tables with a leading ``member`` column.
    """
    x = cells["x"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    times, halves = [], []
    for i, k in enumerate(members):
        t0 = time.perf_counter()
        z = settings.at_points(dem, k, x, y)
        t, h = member_times(cells, links, maneuvers, z, vehicle, soils, params)
        t.insert(0, "member", np.int32(k))
        h.insert(0, "member", np.int32(k))
        times.append(t)
        halves.append(h)
        n_inf = int(np.count_nonzero(~np.isfinite(t["t_dry_s"].to_numpy())))
        log.info(
            "member %d (%d/%d): %d maneuvers timed in %.2f s, %d impassable when dry",
            k,
            i + 1,
            len(members),
            len(t),
            time.perf_counter() - t0,
            n_inf,
        )
    return pd.concat(times, ignore_index=True), pd.concat(halves, ignore_index=True)


def split_members(table: pd.DataFrame) -> list[pd.DataFrame]:
    """Split a batch table back into one table per member (member order kept)."""
    return [
        g.drop(columns="member").reset_index(drop=True)
        for _, g in table.groupby("member", sort=True)
    ]
