"""The speed maneuver function: maximum safe speed and travel time per maneuver.

Implements the speed model documented in ``docs/models/speed.md`` (the sections named
below are that page's): per half-segment the speed is the minimum of the limits of "Speed
limits" (top speed, power, wheel slip, stopping distance, turn by friction and rollover with
adverse side slope) and the half-segment is impassable (``inf``) when a rule of "NO-GO
rules" fires. A maneuver i→j→k under the default ``cell_crossing`` convention is the
crossing of cell j from the midpoint of link i→j to the midpoint of link j→k; both halves
use the soil of cell j and the side slope from the least-squares plane of cell j ("Time
conventions"); a ring-2 half also runs along its flanking cells ("Ring-2 flank piece").

The physics is a scalar kernel compiled with numba; the public functions apply it to whole
arrays (every maneuver of a member, both soil states) in one compiled loop, no Python loop.

Limiting codes are small integers, indices into :data:`LIMIT_NAMES`. Codes below
:data:`FIRST_NOGO` are speed limits of a passable maneuver; codes from :data:`FIRST_NOGO` on
are NO-GO reasons, numbered in their precedence order ("Limiting codes", "NO-GO rules").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from ugvplan.errors import InputError
from ugvplan.models.vehicle import G, Vehicle
from ugvplan.terrain.soils import STATES, SoilTable

#: Name of each limiting code (index = code stored in ``times.parquet``).
LIMIT_NAMES: tuple[str, ...] = (
    "TOP_SPEED",
    "POWER",
    "BRAKING",
    "TURN_SLIDE",
    "TURN_ROLLOVER",
    "TURN_CAP",
    "NOGO_AREA",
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
    NOGO_AREA,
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
) = range(6, 17)
#: Codes ``>= FIRST_NOGO`` mean impassable.
FIRST_NOGO = NOGO_AREA
#: Sentinel "no NO-GO" code used in the per-cell mask.
PASSABLE = -1

CONVENTIONS = ("cell_crossing", "exit_link")


@dataclass(frozen=True)
class ModelParams:
    """Model parameters of the speed model (defaults in brackets).

    Documented in ``docs/models/speed.md``, Model parameters; a region sets them in its
    ``speed_model`` block.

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
        Largest heading change of an admissible maneuver, degrees [90]. Validated but not
        read: the tessellation builds the maneuvers from the region's ``max_turn_deg``;
        pairs above it are not maneuvers (not impassable).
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
        ``"cell_crossing"`` (default) or ``"exit_link"`` (``docs/models/speed.md``, Time
        conventions).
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
            "k_s": (self.k_s > 0, "> 0"),
            "k_lat": (self.k_lat > 0, "> 0"),
            "k_roll": (self.k_roll > 0, "> 0"),
            "d_stop_m": (self.d_stop_m > 0, "> 0 metres"),
            "t_r_s": (self.t_r_s >= 0, ">= 0 seconds"),
            "tau": (0 < self.tau <= 1, "in (0, 1]"),
            "beta_adjacency_max": (0 <= self.beta_adjacency_max <= 180, "in [0, 180] degrees"),
            "a_cap_g": (self.a_cap_g is None or self.a_cap_g > 0, "null or > 0 g"),
            "grade_max": (self.grade_max is None or self.grade_max > 0, "null or > 0"),
            "side_slope_max": (
                self.side_slope_max is None or self.side_slope_max > 0,
                "null or > 0",
            ),
            "v_max_mps": (self.v_max_mps is None or self.v_max_mps > 0, "null or > 0 m/s"),
            "slip_model": (self.slip_model in ("brixius_exp", "none"), "'brixius_exp' or 'none'"),
            "bank_mode": (self.bank_mode == "worst", "'worst' (the only mode implemented)"),
            "convention": (self.convention in CONVENTIONS, " or ".join(CONVENTIONS)),
        }
        for key, (ok, allowed) in checks.items():
            if not ok:
                raise InputError(
                    f"speed_model.{key} = {getattr(self, key)!r} is not allowed; give {allowed}"
                )

    @classmethod
    def from_config(cls, block: dict | None) -> ModelParams:
        """Parameters from a region's ``speed_model`` block (missing keys default).

        Raises
        ------
        InputError
            An unknown key (with the known ones) or a value out of range.
        """
        block = dict(block or {})
        known = sorted(cls.__dataclass_fields__)
        unknown = sorted(set(block) - set(known))
        if unknown:
            raise InputError(f"speed_model: unknown key {unknown[0]!r}; known keys: {known}")
        return cls(**block)


# Columns of TerrainState.geo: a link's horizontal length, and half its length along the
# slope.
_G_LENGTH, _G_HALF = range(2)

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


@nb.njit(cache=True, nogil=True, inline="always")
def _straight(gr, side, mu, fr, soil_nogo, p, vmax):  # type: ignore[no-untyped-def]
    """The limits of a half-segment that do not depend on a turn.

    Returns ``(v, code, a_lat, tcode)``: the speed without the turn limit (0 when NO-GO),
    its limiting (or NO-GO) code, and the lateral acceleration available for a turn (in
    g, the smallest of sliding, rollover and the driver's cap) with its code. ``vmax`` is
    the top speed (the vehicle's, or a road's when lower).
    """
    # a non-finite grade or side slope comes from a missing (NaN) or unusable elevation
    if not (math.isfinite(gr) and math.isfinite(side)):
        return 0.0, NOGO_MISSING_DATA, 0.0, NOGO_MISSING_DATA
    if soil_nogo or not (mu == mu) or not (fr == fr) or fr >= mu:
        return 0.0, NOGO_SOIL, 0.0, NOGO_SOIL
    if gr > p[_P_GMAX] or (p[_P_DOWN] > 0.0 and -gr > p[_P_GMAX]):
        return 0.0, NOGO_GRADE, 0.0, NOGO_GRADE
    if side > p[_P_SMAX]:
        return 0.0, NOGO_SIDE_SLOPE, 0.0, NOGO_SIDE_SLOPE
    d = gr + fr
    if d >= mu:
        return 0.0, NOGO_TRACTION, 0.0, NOGO_TRACTION
    if d <= -mu:
        return 0.0, NOGO_HOLD, 0.0, NOGO_HOLD
    # slip before the static side checks: slip >= 1 is NOGO_TRACTION, which precedes
    # NOGO_SIDE_SLIDE and NOGO_ROLLOVER_STATIC in the NO-GO precedence
    s = 0.0
    if d > 0.0 and p[_P_SLIP] > 0.0:
        s = -math.log(1.0 - d / mu) / p[_P_KS]
        if s >= 1.0:
            return 0.0, NOGO_TRACTION, 0.0, NOGO_TRACTION
    mu_lat = p[_P_KLAT] * math.sqrt(max(0.0, mu * mu - d * d))
    if side >= mu_lat:
        return 0.0, NOGO_SIDE_SLIDE, 0.0, NOGO_SIDE_SLIDE
    big_k = p[_P_K]
    if side >= big_k:
        return 0.0, NOGO_ROLLOVER_STATIC, 0.0, NOGO_ROLLOVER_STATIC
    c = 1.0 / math.sqrt(1.0 + gr * gr)
    sn = gr * c
    bracket = sn + fr * c
    v_p = p[_P_PWR] / (p[_P_W] * bracket) if bracket > 0.0 else np.inf
    if vmax < v_p:
        v = vmax * (1.0 - s)
        code = TOP_SPEED
    else:
        v = v_p * (1.0 - s)
        code = POWER
    a_b = G * ((mu + fr) * c + sn)
    if a_b <= 0.0:
        return 0.0, NOGO_HOLD, 0.0, NOGO_HOLD
    t_r = p[_P_TR]
    if t_r > 0.0:
        v_stop = a_b * (-t_r + math.sqrt(t_r * t_r + 2.0 * p[_P_DSTOP] / a_b))
    else:
        v_stop = math.sqrt(2.0 * a_b * p[_P_DSTOP])
    if v_stop < v:
        v = v_stop
        code = BRAKING
    a_lat = (mu_lat - side) / (1.0 + mu_lat * side)
    tcode = TURN_SLIDE
    a_roll = (big_k - side) / (1.0 + big_k * side)
    if a_roll < a_lat:
        a_lat = a_roll
        tcode = TURN_ROLLOVER
    if p[_P_ACAP] < a_lat:
        a_lat = p[_P_ACAP]
        tcode = TURN_CAP
    return v, code, a_lat, tcode


@nb.njit(cache=True, nogil=True, inline="always")
def _arc_radius(beta, t_t):  # type: ignore[no-untyped-def]
    """Radius of the turning arc of a heading change ``beta`` > 0 (radians) on tangent
    length ``t_t``; 0 for a pivot turn (β = 180°, or no tangent length)."""
    tb = math.tan(0.5 * beta)
    return t_t / tb if tb < 1e15 else 0.0


@nb.njit(cache=True, nogil=True, inline="always")
def _turn(v, code, a_lat, tcode, turning, radius, p):  # type: ignore[no-untyped-def]
    """Apply a turn (``turning``: heading change β > 0) on an arc of ``radius``
    (:func:`_arc_radius`, computed once per maneuver) to a half-segment's straight limits
    (see :func:`_straight`): (speed, code)."""
    if code >= FIRST_NOGO or not turning:
        return v, code
    # a zero-radius arc is a pivot turn: v_turn = 0, not a steady-state speed, so NO-GO
    # even when R_min = 0 (skid steer)
    if radius < p[_P_RMIN] or not radius > 0.0:
        return 0.0, NOGO_TURN_KINEMATIC
    if a_lat <= 0.0:
        return 0.0, NOGO_TURN_DYNAMIC
    v_turn = math.sqrt(a_lat * G * radius)
    if v_turn < v:
        return v_turn, tcode
    return v, code


@nb.njit(cache=True, nogil=True)
def _half(gr, side, beta, t_t, mu, fr, soil_nogo, p):  # type: ignore[no-untyped-def]
    """One half-segment: (speed m/s, limiting code); speed 0 when NO-GO."""
    v, code, a_lat, tcode = _straight(gr, side, mu, fr, soil_nogo, p, p[_P_VMAX])
    turning = beta > 0.0
    return _turn(v, code, a_lat, tcode, turning, _arc_radius(beta, t_t) if turning else 0.0, p)


@nb.njit(cache=True, parallel=True)
def _half_vec(gr, side, beta, t_t, mu, fr, nogo, p):  # type: ignore[no-untyped-def]
    n = gr.size
    v = np.empty(n, dtype=np.float64)
    code = np.empty(n, dtype=np.int8)
    for i in nb.prange(n):
        vi, ci = _half(gr[i], side[i], beta[i], t_t[i], mu[i], fr[i], nogo[i], p)
        v[i] = vi
        code[i] = ci
    return v, code


def half_segment_speed(
    grade: npt.ArrayLike,
    mu: npt.ArrayLike,
    fr: npt.ArrayLike,
    vehicle: Vehicle,
    params: ModelParams | None = None,
    *,
    side: npt.ArrayLike = 0.0,
    beta_deg: npt.ArrayLike = 0.0,
    tangent_m: npt.ArrayLike = 15.0,
    nogo: npt.ArrayLike = False,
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
    # mypy cannot count the list unpacked into the kernel's seven array parameters
    v, code = _half_vec(*flat, pack_params(vehicle, params))  # type: ignore[call-arg]
    return v.reshape(shape), code.reshape(shape)


def cell_nogo_codes(
    z: np.ndarray, soil_code: np.ndarray, soils: SoilTable, no_go: np.ndarray | None = None
) -> np.ndarray:
    """Per-state cell-level NO-GO mask.

    Parameters
    ----------
    z : ndarray of float, shape (n_cells,)
        Elevation per cell (NaN = missing).
    soil_code : ndarray of int, shape (n_cells,)
        Soil class code per cell (negative = missing).
    soils : SoilTable
    no_go : ndarray of bool, shape (n_cells,), optional
        Cells inside a no-go area (``NOGO_AREA``, before every other reason).

    Returns
    -------
    ndarray of int8, shape (2, n_cells)
        Row 0 dry, row 1 wet: ``NOGO_AREA``, ``NOGO_MISSING_DATA``, ``NOGO_SOIL`` or
        :data:`PASSABLE` (-1).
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
        if no_go is not None:
            out[s, np.asarray(no_go, dtype=bool)] = NOGO_AREA
    return out


def _soil_arrays(soils: SoilTable) -> tuple[np.ndarray, np.ndarray]:
    mu = np.stack([np.asarray(soils.mu[s], dtype=np.float64) for s in STATES])
    fr = np.stack([np.asarray(soils.fr[s], dtype=np.float64) for s in STATES])
    return mu, fr


#: Share of a ring-2 half-link that runs along the shared edge of its two flanking cells:
#: a ring-2 link (length √3·s) is inside its end cells for its first and last thirds and on
#: the flanking cells' shared edge for its middle third, so a third of each half.
FLANK_SHARE = 1.0 / 3.0


@nb.njit(cache=True, inline="always")
def _worse(c1, c2):  # type: ignore[no-untyped-def]
    """The NO-GO code of two pieces combined: the earlier one in the precedence order.

    The one rule for combining NO-GO codes, used by every kernel. A passable piece's code
    (below ``FIRST_NOGO``, or ``PASSABLE``) never wins over a NO-GO code; of two passable
    codes the second is returned (callers that combine passable pieces pick the code of
    the slower one themselves, see :func:`_slower`).
    """
    if c1 >= FIRST_NOGO and c2 >= FIRST_NOGO:
        return min(c1, c2)
    if c1 >= FIRST_NOGO:
        return c1
    return c2


@nb.njit(cache=True, inline="always")
def _slower(v1, c1, v2, c2):  # type: ignore[no-untyped-def]
    """Two pieces driven at one speed: the slower one's (speed, code), the first on a tie;
    ``(0, _worse(c1, c2))`` when either is NO-GO."""
    if c1 >= FIRST_NOGO or c2 >= FIRST_NOGO:
        return 0.0, _worse(c1, c2)
    if v2 < v1:
        return v2, c2
    return v1, c1


@nb.njit(cache=True, inline="always")
def _piece(c, s, g, ux, uy, gx, gy, soil, cell_code, mu_tab, fr_tab, p, road_v, road_mu, road_fr):  # type: ignore[no-untyped-def]
    """Straight limits (:func:`_straight`) of travel in cell ``c``, soil state ``s``, along
    a link of grade ``g`` and direction ``(ux, uy)``. On a road link (``road_v > 0``) the
    road's surface replaces the cell's soil and its speed caps the top speed; a no-go area
    still blocks it."""
    if not math.isfinite(g):  # a missing elevation outranks a NO-GO soil
        return 0.0, NOGO_MISSING_DATA, 0.0, NOGO_MISSING_DATA
    cc = cell_code[s, c]
    side = abs(gx[c] * uy - gy[c] * ux)
    if road_v > 0.0:
        if cc == NOGO_AREA:
            return 0.0, NOGO_AREA, 0.0, NOGO_AREA
        return _straight(g, side, road_mu[s], road_fr[s], False, p, min(road_v, p[_P_VMAX]))
    if cc >= 0:
        return 0.0, cc, 0.0, cc
    return _straight(g, side, mu_tab[s, soil[c]], fr_tab[s, soil[c]], False, p, p[_P_VMAX])


@nb.njit(cache=True, parallel=True, nogil=True)
def _link_kernel(  # type: ignore[no-untyped-def]
    l_from, l_to, grade, ux, uy, flanks, no_go, road_v, road_mu, road_fr,
    gx, gy, soil, cell_code, mu_tab, fr_tab, p, states,
):  # fmt: skip
    """Per link and state row, the straight limits of its two halves and of its flank piece.

    ``half[m, k, r]`` for k = 0 the first half of link m (in its from-cell) and k = 1 the
    second (in its to-cell): speed ``v``, code ``c``, lateral acceleration ``a`` and its
    code ``t``; link-major, so that a maneuver finds a link's pieces side by side.
    ``flank_v, flank_c``: straight travel along a ring-2 link's middle third on the slower
    of its two flanking cells (NO-GO when either is; ``inf`` for ring 1 and for road
    links, which carry their own surface). A link crossing a no-go area is
    ``NOGO_AREA`` throughout. Every maneuver through a cell reuses these; only its turn
    is its own.
    """
    n = l_from.size
    n_rows = states.shape[0]
    v = np.empty((n, 2, n_rows))
    c = np.empty((n, 2, n_rows), dtype=np.int8)
    a_lat = np.empty((n, 2, n_rows))
    t = np.empty((n, 2, n_rows), dtype=np.int8)
    flank_v = np.full((n, n_rows), np.inf)
    flank_c = np.full((n, n_rows), PASSABLE, dtype=np.int8)
    for m in nb.prange(n):
        g = grade[m]
        if no_go[m]:
            for k in range(2):
                for r in range(n_rows):
                    v[m, k, r] = 0.0
                    c[m, k, r] = NOGO_AREA
                    a_lat[m, k, r] = 0.0
                    t[m, k, r] = NOGO_AREA
            continue
        rv = road_v[m]
        for k in range(2):
            cell = l_from[m] if k == 0 else l_to[m]
            for r in range(n_rows):
                vv, cc, aa, tt = _piece(
                    cell, states[r, cell], g, ux[m], uy[m], gx, gy, soil, cell_code,
                    mu_tab, fr_tab, p, rv, road_mu, road_fr,
                )  # fmt: skip
                v[m, k, r] = vv
                c[m, k, r] = cc
                a_lat[m, k, r] = aa
                t[m, k, r] = tt
        fa = flanks[m, 0]
        if fa < 0 or rv > 0.0:
            continue
        fb = flanks[m, 1]
        for r in range(n_rows):
            va, ca, _, _ = _piece(
                fa, states[r, fa], g, ux[m], uy[m], gx, gy, soil, cell_code, mu_tab, fr_tab,
                p, 0.0, road_mu, road_fr,
            )  # fmt: skip
            vb, cb, _, _ = _piece(
                fb, states[r, fb], g, ux[m], uy[m], gx, gy, soil, cell_code, mu_tab, fr_tab,
                p, 0.0, road_mu, road_fr,
            )  # fmt: skip
            flank_v[m, r], flank_c[m, r] = _slower(va, ca, vb, cb)
    return v, c, a_lat, t, flank_v, flank_c


@nb.njit(cache=True, inline="always")
def _half_time(length, v_cell, c_cell, v_flank, c_flank, flank):  # type: ignore[no-untyped-def]
    """Time and code of a half-link: in its cell, and on the flanking edge when ring-2.

    The flank piece (a third of a ring-2 half) goes no faster than the cell piece (the
    turn limit of the cell holds along the whole half) nor than straight travel on the
    flanking cells. Returns ``(inf, NO-GO code)`` when a piece is NO-GO.
    """
    if c_cell >= FIRST_NOGO or (flank and c_flank >= FIRST_NOGO):
        return np.inf, _worse(c_cell, c_flank if flank else PASSABLE)
    if not flank or v_flank >= v_cell:
        return length / v_cell, c_cell
    return length * (1.0 - FLANK_SHARE) / v_cell + length * FLANK_SHARE / v_flank, c_flank


@nb.njit(cache=True, inline="always")
def _whole_link_time(length, v0, c0, v1, c1, v_flank, c_flank, flank):  # type: ignore[no-untyped-def]
    """Time and code of a whole link (``exit_link``) at the slower of its two halves'
    speeds (:func:`_slower`), with its flank piece when ring-2 (:func:`_half_time`).

    The one rule of the exit-link maneuver (halves: the turn in j, straight in k) and of
    the exit-link terminal half-link (both straight)."""
    v, c = _slower(v0, c0, v1, c1)
    if c >= FIRST_NOGO:
        return np.inf, c
    return _half_time(length, v, c, v_flank, c_flank, flank)


@nb.njit(cache=True, nogil=True, inline="always")
def maneuver_arc(m, in_link, out_link, turn_deg, geo, flanks, p):  # type: ignore[no-untyped-def]
    """The soil-state independent part of maneuver ``m`` (i→j→k): its links ``a`` (i→j)
    and ``b`` (j→k), whether it turns, the radius of its turning arc, the lengths of its
    two halves along the slope and whether they are ring-2 (have a flank piece).

    Computed once per maneuver for all its samples (:func:`maneuver_sample`)."""
    a = in_link[m]
    b = out_link[m]
    beta = math.radians(turn_deg[m])
    turning = beta > 0.0
    t_t = p[_P_TAU] * 0.5 * min(geo[a, _G_LENGTH], geo[b, _G_LENGTH])
    radius = _arc_radius(beta, t_t) if turning else 0.0
    return (
        a,
        b,
        turning,
        radius,
        geo[a, _G_HALF],
        geo[b, _G_HALF],
        flanks[a, 0] >= 0,
        flanks[b, 0] >= 0,
    )


@nb.njit(cache=True, nogil=True, inline="always")
def maneuver_sample(  # type: ignore[no-untyped-def]
    r, a, b, turning, radius, len_in, len_out, fl_in, fl_out, hv, hc, ha, ht, v_flank,
    c_flank, p, exit_link,
):  # fmt: skip
    """Time and code of a maneuver (its :func:`maneuver_arc`) in soil-state row ``r``:
    the second half of its entry link and the first half of its exit link, both in cell j,
    with the turn; ``exit_link``: the whole exit link at the slower of j (with the turn)
    and k. The one rule of a maneuver's time, for every kernel that times maneuvers."""
    # the exit link's first half (in j, from-cell of b), with the turn
    v_out, c_out = _turn(hv[b, 0, r], hc[b, 0, r], ha[b, 0, r], ht[b, 0, r], turning, radius, p)
    if exit_link:
        # ... and its second half in k, straight
        return _whole_link_time(
            2.0 * len_out, v_out, c_out, hv[b, 1, r], hc[b, 1, r], v_flank[b, r],
            c_flank[b, r], fl_out,
        )  # fmt: skip
    # the entry link's second half (in j, to-cell of a), with the turn
    v_in, c_in = _turn(hv[a, 1, r], hc[a, 1, r], ha[a, 1, r], ht[a, 1, r], turning, radius, p)
    t1, k1 = _half_time(len_in, v_in, c_in, v_flank[a, r], c_flank[a, r], fl_in)
    t2, k2 = _half_time(len_out, v_out, c_out, v_flank[b, r], c_flank[b, r], fl_out)
    if k1 >= FIRST_NOGO or k2 >= FIRST_NOGO:
        return np.inf, _worse(k1, k2)
    # the limit of the slower half
    return t1 + t2, k1 if len_in / t1 <= len_out / t2 else k2


@nb.njit(cache=True, parallel=True, nogil=True)
def _maneuver_kernel(  # type: ignore[no-untyped-def]
    in_link, out_link, turn_deg, geo, flanks, hv, hc, ha, ht, v_flank, c_flank, p,
    exit_link, n_rows,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Time and code of each maneuver in each soil-state row (:func:`maneuver_sample`)."""
    n = in_link.size
    t = np.empty((n_rows, n), dtype=np.float64)
    code = np.empty((n_rows, n), dtype=np.int8)
    for m in nb.prange(n):
        a, b, turning, radius, len_in, len_out, fl_in, fl_out = maneuver_arc(
            m, in_link, out_link, turn_deg, geo, flanks, p
        )
        for r in range(n_rows):
            t[r, m], code[r, m] = maneuver_sample(
                r, a, b, turning, radius, len_in, len_out, fl_in, fl_out, hv, hc, ha, ht,
                v_flank, c_flank, p, exit_link,
            )  # fmt: skip
    return t, code


@nb.njit(cache=True, parallel=True, nogil=True)
def _half_link_kernel(  # type: ignore[no-untyped-def]
    geo, flanks, hv, hc, v_flank, c_flank, exit_link, n_rows
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terminal half-links, straight: the first half of a link (departing the start cell)
    and the second half (arriving in the goal cell); ``exit_link``: the whole link at the
    slower of its two cells, and nothing after the last maneuver."""
    n = geo.shape[0]
    dep = np.empty((n_rows, n), dtype=np.float64)
    arr = np.empty((n_rows, n), dtype=np.float64)
    dep_c = np.empty((n_rows, n), dtype=np.int8)
    arr_c = np.empty((n_rows, n), dtype=np.int8)
    for m in nb.prange(n):
        half_len = geo[m, _G_HALF]
        fl = flanks[m, 0] >= 0
        for r in range(n_rows):
            v0 = hv[m, 0, r]
            cs0 = hc[m, 0, r]
            v1 = hv[m, 1, r]
            cs1 = hc[m, 1, r]
            vf = v_flank[m, r]
            cf = c_flank[m, r]
            if exit_link:
                dep[r, m], dep_c[r, m] = _whole_link_time(
                    2.0 * half_len, v0, cs0, v1, cs1, vf, cf, fl
                )
                arr[r, m] = 0.0
                arr_c[r, m] = TOP_SPEED
            else:
                dep[r, m], dep_c[r, m] = _half_time(half_len, v0, cs0, vf, cf, fl)
                arr[r, m], arr_c[r, m] = _half_time(half_len, v1, cs1, vf, cf, fl)
    return dep, arr, dep_c, arr_c


# --------------------------------------------------------------------------- partials
# The kernels that fold samples into the partial aggregates of
# ugvplan.models.travel_times.TimeAccumulator live here, beside the maneuver rule that the
# fused one inlines: numba's cache=True recompiles a cached kernel only when the file that
# defines it changes, so a kernel that inlined a helper of another file would keep that
# helper's old code after an edit.


@nb.njit(cache=True, inline="always")
def fold_sample(v, code, s, j, t_min, t_max, t_sum, n_inf, limit, nogo):  # type: ignore[no-untyped-def]
    """Fold one sample (time ``v``, limiting or NO-GO ``code``) of soil state ``s`` into
    the partials of row ``j``; returns 1 for a NaN or -inf time (a kernel contract
    violation, not folded), else 0. The one rule of the partial aggregates
    (:class:`ugvplan.models.travel_times.TimeAccumulator`)."""
    if v == np.inf:
        n_inf[s, j] += 1
        if nogo[s, j] < 0:
            nogo[s, j] = code
        return 0
    if not (v == v) or v == -np.inf:
        return 1
    v32 = np.float32(v)
    t_sum[s, j] += v32
    if v32 < t_min[s, j]:
        t_min[s, j] = v32
        limit[s, j] = code
    if v32 > t_max[s, j]:
        t_max[s, j] = v32
    return 0


@nb.njit(cache=True, parallel=True)
def accumulate_samples(t, code, offset, t_min, t_max, t_sum, n_inf, limit, nogo):  # type: ignore[no-untyped-def]
    """Fold samples ``t[r, i]`` (rows in sample order: row r is in state r % 2) into the
    partials ``[state, offset + i]``.

    Returns the number of NaN or -inf times met (a kernel contract violation).
    """
    n_rows, n = t.shape
    bad = 0
    for i in nb.prange(n):
        for r in range(n_rows):
            bad += fold_sample(
                t[r, i], code[r, i], r % 2, offset + i, t_min, t_max, t_sum, n_inf, limit, nogo
            )
    return bad


@nb.njit(cache=True, parallel=True, nogil=True)
def fold_maneuver_times(  # type: ignore[no-untyped-def]
    in_link, out_link, turn_deg, geo, flanks, hv, hc, ha, ht, v_flank, c_flank, p,
    exit_link, n_rows, t_min, t_max, t_sum, n_inf, limit, nogo,
):  # fmt: skip
    """Time every maneuver in each soil-state row (:func:`maneuver_sample`) and fold the
    samples into the partials as they come, without a table of times.

    Returns the NaN or -inf times met (a kernel contract violation) and the maneuvers
    impassable in the first row.
    """
    bad = 0
    blocked = 0
    for m in nb.prange(in_link.size):
        a, b, turning, radius, len_in, len_out, fl_in, fl_out = maneuver_arc(
            m, in_link, out_link, turn_deg, geo, flanks, p
        )
        for r in range(n_rows):
            t, code = maneuver_sample(
                r, a, b, turning, radius, len_in, len_out, fl_in, fl_out, hv, hc, ha, ht,
                v_flank, c_flank, p, exit_link,
            )  # fmt: skip
            bad += fold_sample(t, code, r % 2, m, t_min, t_max, t_sum, n_inf, limit, nogo)
            if r == 0 and t == np.inf:
                blocked += 1
    return bad, blocked


@dataclass(frozen=True)
class LinkGeometry:
    """The member-independent geometry of the links, validated once (:func:`link_geometry`).

    Attributes
    ----------
    l_from, l_to : ndarray of int
        Link end cells.
    length_m : ndarray of float64
        Horizontal length.
    ux, uy : ndarray of float64
        Unit vector of the link.
    flanks : ndarray of int, shape (n_links, 2)
        Flanking cells of ring-2 links, -1 for ring-1 links.
    n_cells : int
    no_go : ndarray of bool
        Links crossing a no-go area (impassable, ``NOGO_AREA``).
    road_speed_mps : ndarray of float64
        Speed of the road a link follows (0 off-road; capped by the top speed in use).
    """

    l_from: np.ndarray
    l_to: np.ndarray
    length_m: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    flanks: np.ndarray
    n_cells: int
    no_go: np.ndarray
    road_speed_mps: np.ndarray

    def grade(self, z: np.ndarray) -> np.ndarray:
        """Grade (rise over horizontal length) of every link for elevations ``z``."""
        with np.errstate(invalid="ignore"):
            g: np.ndarray = (z[self.l_to] - z[self.l_from]) / self.length_m
            return g


def link_geometry(
    link_from: npt.ArrayLike,
    link_to: npt.ArrayLike,
    link_length_m: npt.ArrayLike,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    link_flanks: np.ndarray | None = None,
    no_go: np.ndarray | None = None,
    road_speed_mps: np.ndarray | None = None,
) -> LinkGeometry:
    """Validate the link table and compute its geometry (see :class:`LinkGeometry`).

    ``no_go`` and ``road_speed_mps`` (NaN or 0 off-road) default to no areas and no roads.

    Raises
    ------
    InputError
        A cell id out of range, a non-positive length, flanks of the wrong shape.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    lf = np.asarray(link_from)
    lt = np.asarray(link_to)
    ll = np.asarray(link_length_m, dtype=np.float64)
    _check_ids("links.from_cell", lf, x.size, "cells")
    _check_ids("links.to_cell", lt, x.size, "cells")
    _check_links(ll)
    dx = x[lt] - x[lf]
    dy = y[lt] - y[lf]
    d = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(d > 0, dx / d, 0.0)
        uy = np.where(d > 0, dy / d, 0.0)
    if link_flanks is None:
        flanks = np.full((lf.size, 2), -1, dtype=np.int32)
    else:
        flanks = np.ascontiguousarray(link_flanks)
        if flanks.shape != (lf.size, 2):
            raise InputError(f"links: flanks have shape {flanks.shape}, expected ({lf.size}, 2)")
        _check_ids("links.flank", flanks[flanks >= 0], x.size, "cells")
    blocked = np.zeros(lf.size, bool) if no_go is None else np.asarray(no_go, dtype=bool)
    road = np.zeros(lf.size) if road_speed_mps is None else np.asarray(road_speed_mps, float)
    road = np.where(np.isfinite(road) & (road > 0), road, 0.0)
    if blocked.shape != lf.shape or road.shape != lf.shape:
        raise InputError("links: no_go and road_speed_mps need one value per link")
    return LinkGeometry(lf, lt, ll, ux, uy, flanks, int(x.size), blocked, road)


def _check_ids(name: str, ids: np.ndarray, n: int, what: str) -> None:
    if ids.size and (ids.min() < 0 or ids.max() >= n):
        bad = ids[(ids < 0) | (ids >= n)][0]
        raise InputError(f"{name}: id {int(bad)} outside 0..{n - 1} of the {what}")


def _check_links(ll: np.ndarray) -> None:
    bad = ~(np.isfinite(ll) & (ll > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"links.length_m = {ll[i]!r} at link {i}; lengths must be > 0")


def uniform_states(n_cells: int) -> np.ndarray:
    """The planning samples' soil states: row 0 every cell dry, row 1 every cell wet."""
    return np.repeat(np.arange(len(STATES), dtype=np.int8)[:, None], n_cells, axis=1)


@dataclass(frozen=True)
class TerrainState:
    """What the kernels need of one DEM member on the terrain graph, prepared once.

    Built by :func:`terrain_state` from a member's elevations at the centroids; both
    :func:`maneuver_times` and :func:`half_link_times` (and any number of chunks of
    maneuvers) reuse it.

    Attributes
    ----------
    geo : ndarray of float64, shape (n_links, 2)
        Per link: horizontal length, and half its length along the slope (a half-link's).
    l_from, l_to : ndarray of int
        Link end cells.
    flanks : ndarray of int, shape (n_links, 2)
        Flanking cells of ring-2 links, -1 for ring-1 links.
    n_rows : int
        Soil-state rows (2 for the planning samples: all dry, all wet).
    halves : tuple of ndarray, shape (n_links, 2, n_rows)
        ``(v, code, a_lat, turn code)`` of the straight limits of each link's first half
        (in its from-cell) and second half (in its to-cell), per row.
    v_flank, c_flank : ndarray, shape (n_links, n_rows)
        Straight speed and code along each ring-2 link's flanking edge (``inf`` for ring 1).
    params : ndarray of float64
        The packed vehicle and model parameters.
    exit_link : bool
    """

    geo: np.ndarray
    l_from: np.ndarray
    l_to: np.ndarray
    flanks: np.ndarray
    n_rows: int
    halves: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    v_flank: np.ndarray
    c_flank: np.ndarray
    params: np.ndarray
    exit_link: bool

    def link_tables(self) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
        np.ndarray, np.ndarray, bool, int,
    ]:  # fmt: skip
        """The arguments after the maneuver table of every kernel that times maneuvers
        (:func:`maneuver_arc`, :func:`maneuver_sample`): ``geo, flanks``, the four half
        tables, ``v_flank, c_flank, params, exit_link, n_rows``."""
        return (
            self.geo, self.flanks, *self.halves, self.v_flank, self.c_flank, self.params,
            self.exit_link, self.n_rows,
        )  # fmt: skip


def terrain_state(
    links: LinkGeometry,
    z: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    soil_code: np.ndarray,
    soils: SoilTable,
    vehicle: Vehicle,
    params: ModelParams | None = None,
    *,
    cell_state: np.ndarray | None = None,
    cell_no_go: np.ndarray | None = None,
    road_surface: str = "G",
) -> TerrainState:
    """Prepare the kernels' inputs for one DEM member.

    Parameters
    ----------
    links : LinkGeometry
        The links (:func:`link_geometry`). A ring-2 half runs for a third of its length
        along the shared edge of its two flanking cells: that piece goes no faster than
        straight travel on the slower flank, and is NO-GO when either flank is.
    z : ndarray of float
        This member's elevations at the centroids (NaN = missing).
    gx, gy : ndarray of float
        Cell gradient (plane through the cell and its ring-1 neighbours).
    soil_code : ndarray of int
        Soil class code per cell (see :meth:`SoilTable.codes`; negative = missing).
    soils : SoilTable
    vehicle : Vehicle
    params : ModelParams, optional
    cell_state : ndarray of int, shape (n_rows, n_cells), optional
        Soil state per cell (0 dry, 1 wet) for each output row; default the two uniform
        rows of :func:`uniform_states` (every cell dry, every cell wet).
    cell_no_go : ndarray of bool, shape (n_cells,), optional
        Cells inside a no-go area.
    road_surface : str
        Soil class whose traction and motion resistance road links use (gravel ``G``).

    Returns
    -------
    TerrainState
    """
    params = params or ModelParams()
    z = np.asarray(z, dtype=np.float64)
    soil_code = np.asarray(soil_code, dtype=np.int64)
    n_cells = links.n_cells
    if z.shape != (n_cells,):
        raise InputError(f"member elevations: z has shape {z.shape}, expected ({n_cells},)")
    grade = links.grade(z)
    if cell_state is None:
        states = uniform_states(n_cells)
    else:
        states = np.ascontiguousarray(np.atleast_2d(cell_state), dtype=np.int8)
        if states.shape[1] != n_cells or (states.size and not np.isin(states, (0, 1)).all()):
            raise InputError(
                f"cell_state: need shape (rows, {n_cells}) of 0 (dry) / 1 (wet), got {states.shape}"
            )
    mu_tab, fr_tab = _soil_arrays(soils)
    cells = (
        np.asarray(gx, dtype=np.float64),
        np.asarray(gy, dtype=np.float64),
        np.where(soil_code < 0, 0, soil_code),
        cell_nogo_codes(z, soil_code, soils, cell_no_go),
        mu_tab,
        fr_tab,
    )
    road_mu = np.zeros(2)
    road_fr = np.zeros(2)
    if links.road_speed_mps.any():  # the surface class matters only where there are roads
        surface = soils.code(road_surface)
        road_mu = np.ascontiguousarray(mu_tab[:, surface])
        road_fr = np.ascontiguousarray(fr_tab[:, surface])
    packed = pack_params(vehicle, params)
    hv, hc, ha, ht, v_flank, c_flank = _link_kernel(
        links.l_from, links.l_to, grade, links.ux, links.uy, links.flanks, links.no_go,
        links.road_speed_mps, road_mu, road_fr, *cells, packed, states,
    )  # fmt: skip
    geo = np.empty((grade.size, 2))
    geo[:, _G_LENGTH] = links.length_m
    # half a link's length along the slope: each maneuver drives two such halves
    geo[:, _G_HALF] = 0.5 * links.length_m * np.sqrt(1.0 + grade * grade)
    return TerrainState(
        geo=geo,
        l_from=links.l_from,
        l_to=links.l_to,
        flanks=links.flanks,
        n_rows=int(states.shape[0]),
        halves=(hv, hc, ha, ht),
        v_flank=v_flank,
        c_flank=c_flank,
        params=packed,
        exit_link=params.convention == "exit_link",
    )


def maneuver_times_on(
    terrain: TerrainState,
    in_link: np.ndarray,
    out_link: np.ndarray,
    via_cell: np.ndarray,
    turn_deg: np.ndarray,
    check: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Travel time of maneuvers on a prepared terrain (see :func:`maneuver_times`).

    ``check=False`` skips the id and angle validation (for chunks of a table already
    validated once, :func:`check_maneuvers`).
    """
    in_link = np.asarray(in_link)
    out_link = np.asarray(out_link)
    turn = np.asarray(turn_deg)
    if check:
        check_maneuvers(terrain, in_link, out_link, via_cell, turn)
    return _maneuver_kernel(in_link, out_link, turn, *terrain.link_tables())


def check_maneuvers(
    terrain: TerrainState,
    in_link: np.ndarray,
    out_link: np.ndarray,
    via_cell: np.ndarray,
    turn_deg: np.ndarray,
) -> None:
    """Check a maneuver table against the terrain's links before a kernel reads it.

    Raises
    ------
    InputError
        A link id out of range, a ``via_cell`` that is not where the two links meet, or a
        ``turn_deg`` outside 0..180.
    """
    lf, lt = terrain.l_from, terrain.l_to
    _check_ids("maneuvers.in_link", in_link, lf.size, "links")
    _check_ids("maneuvers.out_link", out_link, lf.size, "links")
    if not (np.array_equal(lt[in_link], via_cell) and np.array_equal(lf[out_link], via_cell)):
        raise InputError(
            "maneuvers: via_cell must be the to_cell of in_link and the from_cell of out_link"
        )
    turn = np.asarray(turn_deg)
    bad = ~(np.isfinite(turn) & (turn >= 0) & (turn <= 180))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"maneuvers.turn_deg = {turn[i]!r} at maneuver {i}; give 0..180")


def half_link_times_on(
    terrain: TerrainState,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terminal half-link times on a prepared terrain (see :func:`half_link_times`)."""
    hv, hc, _, _ = terrain.halves
    return _half_link_kernel(
        terrain.geo,
        terrain.flanks,
        hv,
        hc,
        terrain.v_flank,
        terrain.c_flank,
        terrain.exit_link,
        terrain.n_rows,
    )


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
    *,
    link_flanks: np.ndarray | None = None,
    cell_state: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Travel time of every maneuver in each soil-state row (array interface).

    Parameters
    ----------
    in_link, out_link, via_cell : ndarray of int
        Maneuver i→j→k: entry link, exit link and the crossed cell j.
    turn_deg : ndarray of float
        Absolute heading change β, degrees.
    link_from, link_to, link_length_m, x, y, link_flanks
        The links and cells (:func:`link_geometry`).
    z, gx, gy, soil_code, soils, vehicle, params, cell_state
        See :func:`terrain_state`.

    Returns
    -------
    t : ndarray of float64, shape (n_rows, n)
        Seconds, ``inf`` = impassable; by default row 0 dry, row 1 wet.
    code : ndarray of int8, shape (n_rows, n)
        Limiting code (index into :data:`LIMIT_NAMES`).
    """
    links = link_geometry(link_from, link_to, link_length_m, x, y, link_flanks)
    terrain = terrain_state(
        links, z, gx, gy, soil_code, soils, vehicle, params, cell_state=cell_state
    )
    return maneuver_times_on(terrain, in_link, out_link, via_cell, turn_deg)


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
    *,
    link_flanks: np.ndarray | None = None,
    cell_state: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terminal half-link times (straight, β = 0), in each soil-state row.

    The *depart* half is the first half of the link, inside its ``from`` cell (used when the
    link leaves the start cell); the *arrive* half is the second half, inside its ``to`` cell
    (used when it enters the goal cell); ring-2 halves include their flanking piece. Under
    ``exit_link`` the depart value is the time of the whole link (slowest of its two cells)
    and the arrive value is 0. Parameters as :func:`maneuver_times`.

    Returns
    -------
    depart, arrive : ndarray of float64, shape (n_rows, n_links)
    depart_code, arrive_code : ndarray of int8, shape (n_rows, n_links)
    """
    links = link_geometry(link_from, link_to, link_length_m, x, y, link_flanks)
    terrain = terrain_state(
        links, z, gx, gy, soil_code, soils, vehicle, params, cell_state=cell_state
    )
    return half_link_times_on(terrain)
