"""The speed maneuver function: maximum safe speed and travel time per maneuver.

Implements the speed-model specification (``design/speed-model.md``): per half-segment the
speed is the minimum of the limits of §1.4 (top speed, power, wheel slip, stopping distance,
turn by friction and rollover with adverse side slope) and the half-segment is impassable
(``inf``) when a NO-GO rule of §1.5 fires. A maneuver i→j→k under the default
``cell_crossing`` convention is the crossing of cell j from the midpoint of link i→j to the
midpoint of link j→k; both halves use the soil of cell j and the side slope from the
least-squares plane of cell j.

The physics is a scalar kernel compiled with numba; the public functions apply it to whole
arrays (every maneuver of a member, both soil states) in one compiled loop, no Python loop.

Limiting codes are small integers, indices into :data:`LIMIT_NAMES`. Codes below
:data:`FIRST_NOGO` are speed limits of a passable maneuver; codes from :data:`FIRST_NOGO` on
are NO-GO reasons, numbered in the precedence order of §1.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ugvplan.errors import InputError
from ugvplan.soils import SoilTable
from ugvplan.vehicle import G, Vehicle

#: Name of each limiting code (index = code stored in ``times.parquet``).
LIMIT_NAMES: tuple[str, ...] = (
    "TOP_SPEED",
    "POWER",
    "BRAKING",
    "TURN_SLIDE",
    "TURN_ROLLOVER",
    "TURN_CAP",
    "NOGO_MISSING_DATA",
    "NOGO_SOIL",
    "NOGO_GRADE",
    "NOGO_SIDE_SLOPE",
    "NOGO_TRACTION",
    "NOGO_HOLD",
    "NOGO_SIDE_SLIDE",
    "NOGO_ROLLOVER_STATIC",
    "NOGO_TURN_KINEMATIC",
    "NOGO_TURN_DYNAMIC",
)
#: Code → name and name → code.
LIMIT_CODES: dict[str, int] = {name: i for i, name in enumerate(LIMIT_NAMES)}

TOP_SPEED, POWER, BRAKING, TURN_SLIDE, TURN_ROLLOVER, TURN_CAP = range(6)
(
    NOGO_MISSING_DATA,
    NOGO_SOIL,
    NOGO_GRADE,
    NOGO_SIDE_SLOPE,
    NOGO_TRACTION,
    NOGO_HOLD,
    NOGO_SIDE_SLIDE,
    NOGO_ROLLOVER_STATIC,
    NOGO_TURN_KINEMATIC,
    NOGO_TURN_DYNAMIC,
) = range(6, 16)
#: Codes ``>= FIRST_NOGO`` mean impassable.
FIRST_NOGO = NOGO_MISSING_DATA
#: Sentinel "no NO-GO" code used in the per-cell mask.
PASSABLE = -1

CONVENTIONS = ("cell_crossing", "exit_link")
STATES = ("dry", "wet")


@dataclass(frozen=True)
class ModelParams:
    """Model parameters of the speed-model specification §1.7 (defaults in brackets).

    Attributes
    ----------
    k_s : float
        Slip-curve shape, Brixius bias-ply exponent [7.5].
    slip_model : str
        ``"brixius_exp"`` or ``"none"`` (no slip reduction) ["brixius_exp"].
    k_lat : float
        Lateral / longitudinal friction ratio [1.0].
    k_roll : float
        Rollover safety multiplier on the static stability factor [1.0].
    a_cap_g : float or None
        Driver lateral-acceleration cap in g; ``None`` = no cap [None].
    d_stop_m : float
        Distance within which the vehicle must be able to stop [30 m].
    t_r_s : float
        Reaction time before braking [0 s].
    tau : float
        Fraction of the half-link usable by the turning arc [1.0].
    beta_adjacency_max : float
        Largest heading change of an admissible maneuver, degrees [90]. Used by the
        tessellation; maneuvers above it are not maneuvers (not impassable).
    grade_max : float or None
        Gradeability as a tangent; ``None`` = the vehicle's value (0.60 for the HMMWV).
    side_slope_max : float or None
        Side-slope limit as a tangent; ``None`` = the vehicle's value (0.40 for the HMMWV).
    v_max_mps : float or None
        Planning top speed override; ``None`` = the vehicle's value.
    grade_limit_downhill : bool
        Apply the gradeability limit to descents too [True].
    bank_mode : str
        ``"worst"``: the side slope always falls toward the outside of the turn [worst].
    convention : str
        ``"cell_crossing"`` (default) or ``"exit_link"`` (§1.2).
    """

    k_s: float = 7.5
    slip_model: str = "brixius_exp"
    k_lat: float = 1.0
    k_roll: float = 1.0
    a_cap_g: float | None = None
    d_stop_m: float = 30.0
    t_r_s: float = 0.0
    tau: float = 1.0
    beta_adjacency_max: float = 90.0
    grade_max: float | None = None
    side_slope_max: float | None = None
    v_max_mps: float | None = None
    grade_limit_downhill: bool = True
    bank_mode: str = "worst"
    convention: str = "cell_crossing"

    def __post_init__(self) -> None:
        checks = {
            "k_s": self.k_s > 0,
            "k_lat": self.k_lat > 0,
            "k_roll": self.k_roll > 0,
            "d_stop_m": self.d_stop_m > 0,
            "t_r_s": self.t_r_s >= 0,
            "tau": 0 < self.tau <= 1,
            "beta_adjacency_max": 0 <= self.beta_adjacency_max <= 180,
            "a_cap_g": self.a_cap_g is None or self.a_cap_g > 0,
            "grade_max": self.grade_max is None or self.grade_max > 0,
            "side_slope_max": self.side_slope_max is None or self.side_slope_max > 0,
            "v_max_mps": self.v_max_mps is None or self.v_max_mps > 0,
            "slip_model": self.slip_model in ("brixius_exp", "none"),
            "bank_mode": self.bank_mode == "worst",
            "convention": self.convention in CONVENTIONS,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(f"ModelParams.{key} = {getattr(self, key)!r} is not allowed")


# Layout of the packed parameter vector handed to the kernels.
_P_VMAX, _P_PWR, _P_W, _P_GMAX, _P_SMAX, _P_DOWN, _P_KS, _P_SLIP = range(8)
_P_KLAT, _P_K, _P_ACAP, _P_DSTOP, _P_TR, _P_RMIN, _P_TAU, _P_SSF = range(8, 16)


def pack_params(vehicle: Vehicle, params: ModelParams | None = None) -> np.ndarray:
    """Pack vehicle and model parameters into the float64 vector used by the kernels.

    Parameters
    ----------
    vehicle : Vehicle
    params : ModelParams, optional

    Returns
    -------
    ndarray of float64, shape (16,)
    """
    p = params or ModelParams()
    out = np.empty(16, dtype=np.float64)
    out[_P_VMAX] = p.v_max_mps if p.v_max_mps is not None else vehicle.v_max_mps
    out[_P_PWR] = vehicle.wheel_power_w
    out[_P_W] = vehicle.weight_n
    out[_P_GMAX] = p.grade_max if p.grade_max is not None else vehicle.grade_max
    out[_P_SMAX] = p.side_slope_max if p.side_slope_max is not None else vehicle.side_slope_max
    out[_P_DOWN] = 1.0 if p.grade_limit_downhill else 0.0
    out[_P_KS] = p.k_s
    out[_P_SLIP] = 1.0 if p.slip_model == "brixius_exp" else 0.0
    out[_P_KLAT] = p.k_lat
    out[_P_K] = p.k_roll * vehicle.ssf
    out[_P_ACAP] = p.a_cap_g if p.a_cap_g is not None else np.inf
    out[_P_DSTOP] = p.d_stop_m
    out[_P_TR] = p.t_r_s
    out[_P_RMIN] = vehicle.r_min_m
    out[_P_TAU] = p.tau
    out[_P_SSF] = vehicle.ssf
    return out


@nb.njit(cache=True, nogil=True)
def _half(gr, side, beta, t_t, mu, fr, soil_nogo, p):
    """One half-segment: (speed m/s, limiting code); speed 0 when NO-GO."""
    # a non-finite grade or side slope comes from a missing (NaN) or unusable elevation
    if not (math.isfinite(gr) and math.isfinite(side)):
        return 0.0, NOGO_MISSING_DATA
    if soil_nogo or not (mu == mu) or not (fr == fr) or fr >= mu:
        return 0.0, NOGO_SOIL
    if gr > p[_P_GMAX] or (p[_P_DOWN] > 0.0 and -gr > p[_P_GMAX]):
        return 0.0, NOGO_GRADE
    if side > p[_P_SMAX]:
        return 0.0, NOGO_SIDE_SLOPE
    d = gr + fr
    if d >= mu:
        return 0.0, NOGO_TRACTION
    if d <= -mu:
        return 0.0, NOGO_HOLD
    # slip before the static side checks: slip >= 1 is NOGO_TRACTION, which precedes
    # NOGO_SIDE_SLIDE and NOGO_ROLLOVER_STATIC in the order of §1.5
    s = 0.0
    if d > 0.0 and p[_P_SLIP] > 0.0:
        s = -math.log(1.0 - d / mu) / p[_P_KS]
        if s >= 1.0:
            return 0.0, NOGO_TRACTION
    mu_lat = p[_P_KLAT] * math.sqrt(max(0.0, mu * mu - d * d))
    if side >= mu_lat:
        return 0.0, NOGO_SIDE_SLIDE
    big_k = p[_P_K]
    if side >= big_k:
        return 0.0, NOGO_ROLLOVER_STATIC
    c = 1.0 / math.sqrt(1.0 + gr * gr)
    sn = gr * c
    bracket = sn + fr * c
    v_p = p[_P_PWR] / (p[_P_W] * bracket) if bracket > 0.0 else np.inf
    if p[_P_VMAX] < v_p:
        v = p[_P_VMAX] * (1.0 - s)
        code = TOP_SPEED
    else:
        v = v_p * (1.0 - s)
        code = POWER
    a_b = G * ((mu + fr) * c + sn)
    if a_b <= 0.0:
        return 0.0, NOGO_HOLD
    t_r = p[_P_TR]
    if t_r > 0.0:
        v_stop = a_b * (-t_r + math.sqrt(t_r * t_r + 2.0 * p[_P_DSTOP] / a_b))
    else:
        v_stop = math.sqrt(2.0 * a_b * p[_P_DSTOP])
    if v_stop < v:
        v = v_stop
        code = BRAKING
    if beta > 0.0:
        tb = math.tan(0.5 * beta)
        radius = t_t / tb if tb < 1e15 else 0.0
        # a zero-radius arc (β = 180°, or no tangent length) is a pivot turn: v_turn = 0,
        # not a steady-state speed, so NO-GO even when R_min = 0 (skid steer)
        if radius < p[_P_RMIN] or not radius > 0.0:
            return 0.0, NOGO_TURN_KINEMATIC
        a_lat = (mu_lat - side) / (1.0 + mu_lat * side)
        tcode = TURN_SLIDE
        a_roll = (big_k - side) / (1.0 + big_k * side)
        if a_roll < a_lat:
            a_lat = a_roll
            tcode = TURN_ROLLOVER
        if p[_P_ACAP] < a_lat:
            a_lat = p[_P_ACAP]
            tcode = TURN_CAP
        if a_lat <= 0.0:
            return 0.0, NOGO_TURN_DYNAMIC
        v_turn = math.sqrt(a_lat * G * radius)
        if v_turn < v:
            v = v_turn
            code = tcode
    return v, code


@nb.njit(cache=True, parallel=True)
def _half_vec(gr, side, beta, t_t, mu, fr, nogo, p):
    n = gr.size
    v = np.empty(n, dtype=np.float64)
    code = np.empty(n, dtype=np.int8)
    for i in nb.prange(n):
        vi, ci = _half(gr[i], side[i], beta[i], t_t[i], mu[i], fr[i], nogo[i], p)
        v[i] = vi
        code[i] = ci
    return v, code


def half_segment_speed(
    grade,
    mu,
    fr,
    vehicle: Vehicle,
    params: ModelParams | None = None,
    *,
    side=0.0,
    beta_deg=0.0,
    tangent_m=15.0,
    nogo=False,
) -> tuple[np.ndarray, np.ndarray]:
    """Speed of one half-segment (vectorised over broadcastable arrays).

    Parameters
    ----------
    grade : array_like
        Signed grade along travel (tangent, + uphill).
    mu, fr : array_like
        Traction coefficient and motion resistance of the soil (NaN = NO-GO class).
    vehicle : Vehicle
    params : ModelParams, optional
    side : array_like
        Side slope (tangent, ≥ 0).
    beta_deg : array_like
        Heading change of the maneuver, degrees (0 = straight, no turn limit).
    tangent_m : array_like
        Tangent length T_t of the turning arc, m (``tau * min(l_in, l_out) / 2``).
    nogo : array_like of bool
        Soil class flagged NO-GO for the state.

    Returns
    -------
    speed : ndarray of float64
        m/s, 0 where impassable.
    code : ndarray of int8
        Limiting code (index into :data:`LIMIT_NAMES`).
    """
    arrs = np.broadcast_arrays(
        np.asarray(grade, dtype=np.float64),
        np.asarray(side, dtype=np.float64),
        np.radians(np.asarray(beta_deg, dtype=np.float64)),
        np.asarray(tangent_m, dtype=np.float64),
        np.asarray(mu, dtype=np.float64),
        np.asarray(fr, dtype=np.float64),
        np.asarray(nogo, dtype=np.bool_),
    )
    shape = arrs[0].shape
    flat = [np.ascontiguousarray(a).ravel() for a in arrs]
    v, code = _half_vec(*flat, pack_params(vehicle, params))
    return v.reshape(shape), code.reshape(shape)


def cell_nogo_codes(z: np.ndarray, soil_code: np.ndarray, soils: SoilTable) -> np.ndarray:
    """Per-state cell-level NO-GO mask (§1.5).

    Parameters
    ----------
    z : ndarray of float, shape (n_cells,)
        Elevation per cell (NaN = missing).
    soil_code : ndarray of int, shape (n_cells,)
        Soil class code per cell (negative = missing).
    soils : SoilTable

    Returns
    -------
    ndarray of int8, shape (2, n_cells)
        Row 0 dry, row 1 wet: ``NOGO_MISSING_DATA``, ``NOGO_SOIL`` or :data:`PASSABLE` (-1).
    """
    z = np.asarray(z, dtype=np.float64)
    soil_code = np.asarray(soil_code, dtype=np.int64)
    missing = ~np.isfinite(z) | (soil_code < 0) | (soil_code >= len(soils.classes))
    safe = np.where(missing, 0, soil_code)
    out = np.full((2, z.size), PASSABLE, dtype=np.int8)
    for s, state in enumerate(STATES):
        mu = soils.mu[state][safe]
        fr = soils.fr[state][safe]
        bad = soils.nogo[state][safe] | ~(np.isfinite(mu) & np.isfinite(fr)) | (fr >= mu)
        out[s, bad] = NOGO_SOIL
        out[s, missing] = NOGO_MISSING_DATA
    return out


def _soil_arrays(soils: SoilTable) -> tuple[np.ndarray, np.ndarray]:
    mu = np.stack([np.asarray(soils.mu[s], dtype=np.float64) for s in STATES])
    fr = np.stack([np.asarray(soils.fr[s], dtype=np.float64) for s in STATES])
    return mu, fr


@nb.njit(cache=True, parallel=True)
def _maneuver_kernel(
    in_link,
    out_link,
    via,
    beta,
    geo,
    l_to,
    gx,
    gy,
    soil,
    cell_code,
    mu_tab,
    fr_tab,
    p,
    exit_link,
):
    n = in_link.size
    t = np.empty((2, n), dtype=np.float64)
    code = np.empty((2, n), dtype=np.int8)
    tau = p[_P_TAU]
    for m in nb.prange(n):
        a = in_link[m]
        b = out_link[m]
        j = via[m]
        l_in = geo[a, 0]
        g_in = geo[a, 1]
        l_out = geo[b, 0]
        g_out = geo[b, 1]
        ux_b = geo[b, 2]
        uy_b = geo[b, 3]
        s_in = abs(gx[j] * geo[a, 3] - gy[j] * geo[a, 2])
        s_out = abs(gx[j] * uy_b - gy[j] * ux_b)
        t_t = tau * 0.5 * min(l_in, l_out)
        len_in = 0.5 * l_in * math.sqrt(1.0 + g_in * g_in)
        len_out = 0.5 * l_out * math.sqrt(1.0 + g_out * g_out)
        cls = soil[j]
        k = l_to[b]
        # a missing elevation at a link end outranks a NO-GO soil of the crossed cell
        miss = not math.isfinite(g_out) or (not exit_link and not math.isfinite(g_in))
        for s in range(2):
            cc = cell_code[s, j]
            if cc >= 0:
                t[s, m] = np.inf
                code[s, m] = NOGO_MISSING_DATA if miss else cc
                continue
            mu = mu_tab[s, cls]
            fr = fr_tab[s, cls]
            v_out, c_out = _half(g_out, s_out, beta[m], t_t, mu, fr, False, p)
            if exit_link:
                ck = cell_code[s, k]
                if ck >= 0:
                    v_k, c_k = 0.0, ck
                else:
                    s_k = abs(gx[k] * uy_b - gy[k] * ux_b)
                    v_k, c_k = _half(
                        g_out, s_k, 0.0, t_t, mu_tab[s, soil[k]], fr_tab[s, soil[k]], False, p
                    )
                if c_out >= FIRST_NOGO or c_k >= FIRST_NOGO:
                    t[s, m] = np.inf
                    if c_out >= FIRST_NOGO and c_k >= FIRST_NOGO:
                        code[s, m] = min(c_out, c_k)
                    else:
                        code[s, m] = c_out if c_out >= FIRST_NOGO else c_k
                else:
                    if v_k < v_out:
                        v_out = v_k
                        c_out = c_k
                    t[s, m] = 2.0 * len_out / v_out
                    code[s, m] = c_out
                continue
            v_in, c_in = _half(g_in, s_in, beta[m], t_t, mu, fr, False, p)
            if c_in >= FIRST_NOGO or c_out >= FIRST_NOGO:
                t[s, m] = np.inf
                if c_in >= FIRST_NOGO and c_out >= FIRST_NOGO:
                    code[s, m] = min(c_in, c_out)
                else:
                    code[s, m] = c_in if c_in >= FIRST_NOGO else c_out
            else:
                t[s, m] = len_in / v_in + len_out / v_out
                code[s, m] = c_in if v_in <= v_out else c_out
    return t, code


@nb.njit(cache=True, parallel=True)
def _half_link_kernel(
    l_from, l_to, l_len, l_grade, l_ux, l_uy, gx, gy, soil, cell_code, mu_tab, fr_tab, p, exit_link
):
    n = l_from.size
    dep = np.empty((2, n), dtype=np.float64)
    arr = np.empty((2, n), dtype=np.float64)
    dep_c = np.empty((2, n), dtype=np.int8)
    arr_c = np.empty((2, n), dtype=np.int8)
    for m in nb.prange(n):
        g = l_grade[m]
        half_len = 0.5 * l_len[m] * math.sqrt(1.0 + g * g)
        for s in range(2):
            c0 = l_from[m]
            c1 = l_to[m]
            cs0 = cell_code[s, c0]
            cs1 = cell_code[s, c1]
            if not math.isfinite(g):  # missing elevation outranks a NO-GO soil
                cs0 = NOGO_MISSING_DATA
                cs1 = NOGO_MISSING_DATA
            v0 = 0.0
            v1 = 0.0
            if cs0 < 0:
                side0 = abs(gx[c0] * l_uy[m] - gy[c0] * l_ux[m])
                v0, cs0 = _half(
                    g, side0, 0.0, 1.0, mu_tab[s, soil[c0]], fr_tab[s, soil[c0]], False, p
                )
            if cs1 < 0:
                side1 = abs(gx[c1] * l_uy[m] - gy[c1] * l_ux[m])
                v1, cs1 = _half(
                    g, side1, 0.0, 1.0, mu_tab[s, soil[c1]], fr_tab[s, soil[c1]], False, p
                )
            if exit_link:
                # the whole start link, slowest of its two cells; nothing after the last
                # maneuver (its exit link already ends in the goal cell)
                if cs0 >= FIRST_NOGO or cs1 >= FIRST_NOGO:
                    dep[s, m] = np.inf
                    dep_c[s, m] = cs0 if cs0 >= FIRST_NOGO else cs1
                else:
                    if v0 <= v1:
                        dep[s, m] = 2.0 * half_len / v0
                        dep_c[s, m] = cs0
                    else:
                        dep[s, m] = 2.0 * half_len / v1
                        dep_c[s, m] = cs1
                arr[s, m] = 0.0
                arr_c[s, m] = TOP_SPEED
            else:
                dep[s, m] = half_len / v0 if cs0 < FIRST_NOGO else np.inf
                dep_c[s, m] = cs0
                arr[s, m] = half_len / v1 if cs1 < FIRST_NOGO else np.inf
                arr_c[s, m] = cs1
    return dep, arr, dep_c, arr_c


def _link_geometry(l_from, l_to, l_len, x, y, z):
    l_from = np.asarray(l_from, dtype=np.int64)
    l_to = np.asarray(l_to, dtype=np.int64)
    l_len = np.asarray(l_len, dtype=np.float64)
    _check_ids("links.from_cell", l_from, x.size, "cells")
    _check_ids("links.to_cell", l_to, x.size, "cells")
    dx = x[l_to] - x[l_from]
    dy = y[l_to] - y[l_from]
    d = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(d > 0, dx / d, 0.0)
        uy = np.where(d > 0, dy / d, 0.0)
        grade = (z[l_to] - z[l_from]) / l_len
    return l_from, l_to, l_len, grade, ux, uy


def _check_ids(name: str, ids: np.ndarray, n: int, what: str) -> None:
    if ids.size and (ids.min() < 0 or ids.max() >= n):
        bad = ids[(ids < 0) | (ids >= n)][0]
        raise InputError(f"{name}: id {int(bad)} outside 0..{n - 1} of the {what}")


def _check_links(ll: np.ndarray) -> None:
    bad = ~(np.isfinite(ll) & (ll > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"links.length_m = {ll[i]!r} at link {i}; lengths must be > 0")


def _prepare(link_from, link_to, link_length_m, x, y, z, gx, gy, soil_code, soils):
    """Validated link geometry and the per-cell kernel inputs shared by both kernels.

    Returns ``(lf, lt, ll, grade, ux, uy, cells)`` with ``cells = (gx, gy, soil index,
    cell NO-GO codes, mu table, f_r table)`` in the kernels' argument order.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    soil_code = np.asarray(soil_code, dtype=np.int64)
    lf, lt, ll, grade, ux, uy = _link_geometry(link_from, link_to, link_length_m, x, y, z)
    _check_links(ll)
    mu_tab, fr_tab = _soil_arrays(soils)
    cells = (
        np.asarray(gx, dtype=np.float64),
        np.asarray(gy, dtype=np.float64),
        np.where(soil_code < 0, 0, soil_code),
        cell_nogo_codes(z, soil_code, soils),
        mu_tab,
        fr_tab,
    )
    return lf, lt, ll, grade, ux, uy, cells


def maneuver_times(
    in_link: np.ndarray,
    out_link: np.ndarray,
    via_cell: np.ndarray,
    turn_deg: np.ndarray,
    link_from: np.ndarray,
    link_to: np.ndarray,
    link_length_m: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    soil_code: np.ndarray,
    soils: SoilTable,
    vehicle: Vehicle,
    params: ModelParams | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Travel time of every maneuver in both soil states (array interface).

    Parameters
    ----------
    in_link, out_link, via_cell : ndarray of int
        Maneuver i→j→k: entry link, exit link and the crossed cell j.
    turn_deg : ndarray of float
        Absolute heading change β, degrees.
    link_from, link_to, link_length_m : ndarray
        Link table (horizontal length in m).
    x, y, z : ndarray of float
        Cell centroids and this member's elevations (NaN = missing).
    gx, gy : ndarray of float
        Cell gradient (plane through the cell and its ring-1 neighbours).
    soil_code : ndarray of int
        Soil class code per cell (see :meth:`SoilTable.codes`).
    soils : SoilTable
    vehicle : Vehicle
    params : ModelParams, optional

    Returns
    -------
    t : ndarray of float64, shape (2, n)
        Seconds, row 0 dry, row 1 wet, ``inf`` = impassable.
    code : ndarray of int8, shape (2, n)
        Limiting code (index into :data:`LIMIT_NAMES`).
    """
    params = params or ModelParams()
    lf, lt, ll, grade, ux, uy, cells = _prepare(
        link_from, link_to, link_length_m, x, y, z, gx, gy, soil_code, soils
    )
    in_link = np.asarray(in_link, dtype=np.int64)
    out_link = np.asarray(out_link, dtype=np.int64)
    via_cell = np.asarray(via_cell, dtype=np.int64)
    turn = np.asarray(turn_deg, dtype=np.float64)
    _check_ids("maneuvers.in_link", in_link, lf.size, "links")
    _check_ids("maneuvers.out_link", out_link, lf.size, "links")
    if not (np.array_equal(lt[in_link], via_cell) and np.array_equal(lf[out_link], via_cell)):
        raise InputError(
            "maneuvers: via_cell must be the to_cell of in_link and the from_cell of out_link"
        )
    bad = ~(np.isfinite(turn) & (turn >= 0) & (turn <= 180))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"maneuvers.turn_deg = {turn[i]!r} at maneuver {i}; give 0..180")
    return _maneuver_kernel(
        in_link,
        out_link,
        via_cell,
        np.radians(turn),
        np.ascontiguousarray(np.stack([ll, grade, ux, uy], axis=1)),
        lt,
        *cells,
        pack_params(vehicle, params),
        params.convention == "exit_link",
    )


def half_link_times(
    link_from: np.ndarray,
    link_to: np.ndarray,
    link_length_m: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    soil_code: np.ndarray,
    soils: SoilTable,
    vehicle: Vehicle,
    params: ModelParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terminal half-link times (straight, β = 0), both soil states.

    The *depart* half is the first half of the link, inside its ``from`` cell (used when the
    link leaves the start cell); the *arrive* half is the second half, inside its ``to`` cell
    (used when it enters the goal cell). Under ``exit_link`` the depart value is the time of
    the whole link (slowest of its two cells) and the arrive value is 0.

    Returns
    -------
    depart, arrive : ndarray of float64, shape (2, n_links)
    depart_code, arrive_code : ndarray of int8, shape (2, n_links)
    """
    params = params or ModelParams()
    lf, lt, ll, grade, ux, uy, cells = _prepare(
        link_from, link_to, link_length_m, x, y, z, gx, gy, soil_code, soils
    )
    return _half_link_kernel(
        lf,
        lt,
        ll,
        grade,
        ux,
        uy,
        *cells,
        pack_params(vehicle, params),
        params.convention == "exit_link",
    )
