"""DEM error members: Gaussian error fields, member seeds and perturbed DEMs.

Member ``k`` of a region is the DEM plus a zero-mean Gaussian error field ``e_k`` with
standard deviation ``rmse`` and correlation ``rho(h)`` at a distance ``h``:

* ``"exponential"`` ``rho(h) = exp(-h / L)`` (the default),
* ``"gaussian"``    ``rho(h) = exp(-(h / L)**2)``,
* ``"spherical"``   ``rho(h) = 1 - 1.5 h/L + 0.5 (h/L)**3`` for ``h < L``, 0 beyond,

where ``L`` is the correlation length in metres. ``L = 0`` gives independent noise per
pixel (the thesis' reading of the DEM's RMSE).

Correlated fields are simulated by the spectral (circulant embedding) method: the grid is
padded (by ``6 L`` for the exponential model, ``3 L`` for the Gaussian one and ``L`` for the
spherical one), the covariance is laid on the torus of the padded grid, the square root of
its real FFT (negative eigenvalues clipped to 0, then rescaled so the variance stays 1) is
computed once per grid and model, and a
field is ``irfft2(rfft2(white noise) * sqrt(eigenvalues))`` cropped to the DEM. This is
``O(n log n)`` per member.

Member streams depend only on ``(root_seed, member)``: :func:`member_rng` builds the
generator of ``numpy.random.SeedSequence(root_seed).spawn(k + 1)[k]`` directly, so member
``k`` has the same field whatever the number of members drawn, and the same seed gives
the same bits.

Reference of the model, the default correlation length and the random streams:
``docs/models/dem-error.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import fft as sfft

from ugvplan.errors import InputError
from ugvplan.io.raster import Dem, bilinear

MODELS = ("exponential", "gaussian", "spherical")

# Padding of the simulation grid, in correlation lengths, per model: beyond it the
# correlation is negligible (exp(-6) = 0.0025, exp(-9) ~ 1e-4, 0 for the spherical model),
# so the torus does not wrap correlated values onto each other.
_PAD_L = {"exponential": 6.0, "gaussian": 3.0, "spherical": 1.0}


def correlation(
    h: np.ndarray | float, corr_length_m: float, model: str = "exponential"
) -> np.ndarray:
    """Model correlation ``rho(h)`` at distance(s) ``h`` (metres).

    Parameters
    ----------
    h : array_like
        Distances in metres (>= 0).
    corr_length_m : float
        Correlation length ``L`` in metres; ``L = 0`` gives 1 at ``h = 0`` and 0 elsewhere.
    model : {"exponential", "gaussian", "spherical"}

    Returns
    -------
    ndarray of float64
    """
    _check_model(model)
    h = np.asarray(h, dtype=np.float64)
    if corr_length_m == 0:
        return np.asarray(h == 0, dtype=np.float64)
    u = h / corr_length_m
    if model == "exponential":
        return np.exp(-u)
    if model == "gaussian":
        return np.exp(-(u**2))
    return np.where(u < 1.0, 1.0 - 1.5 * u + 0.5 * u**3, 0.0)


#: Sub-stream of a planning member that draws its observers (``(member, STREAM_OBSERVERS)``).
STREAM_OBSERVERS = 1
#: First key of the held-out evaluation realizations (``(HELD_OUT, r, ...)``): no planning
#: member's key starts with it, so realizations never coincide with planning members.
HELD_OUT = 0x4556414C


def stream_rng(root_seed: int, key: tuple[int, ...]) -> np.random.Generator:
    """The random generator of one stream, a function of ``(root_seed, key)`` only.

    Streams with different keys are independent (``numpy.random.SeedSequence`` with
    ``spawn_key=key``). The workflow's keys: ``(k,)`` for the DEM error of planning member
    ``k``, ``(k, STREAM_OBSERVERS)`` for its observer draw, ``(HELD_OUT, r, ...)`` for the
    held-out evaluation realization ``r``.

    Parameters
    ----------
    root_seed : int
        The region's root seed (>= 0).
    key : tuple of int
        The stream's key (each >= 0).

    Returns
    -------
    numpy.random.Generator
        A PCG64 generator.

    Raises
    ------
    InputError
        A negative or non-integer seed or key entry.
    """
    for name, value in (("root_seed", root_seed), *((f"key[{i}]", v) for i, v in enumerate(key))):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise InputError(f"dem_error: {name} = {value!r}; it must be an integer >= 0")
    seq = np.random.SeedSequence(int(root_seed), spawn_key=tuple(int(k) for k in key))
    return np.random.Generator(np.random.PCG64(seq))


def member_rng(root_seed: int, member: int) -> np.random.Generator:
    """The random generator of one member, a function of ``(root_seed, member)`` only.

    It equals the generator built from ``numpy.random.SeedSequence(root_seed).spawn(n)
    [member]`` for any ``n > member``, so adding members never changes existing ones.

    Parameters
    ----------
    root_seed : int
        The region's root seed (>= 0).
    member : int
        The member index (>= 0).

    Returns
    -------
    numpy.random.Generator
        A PCG64 generator.

    Raises
    ------
    InputError
        A negative or non-integer seed or member.
    """
    if isinstance(member, bool) or not isinstance(member, int | np.integer) or member < 0:
        raise InputError(f"dem_error: member = {member!r}; it must be an integer >= 0")
    return stream_rng(root_seed, (int(member),))


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise InputError(
            f"dem_error: unknown correlation model {model!r}; use one of {', '.join(MODELS)}"
        )


def _check_params(rmse: float, corr_length_m: float, model: str) -> None:
    if not (isinstance(rmse, int | float | np.floating | np.integer) and math.isfinite(rmse)):
        raise InputError(f"dem_error: rmse = {rmse!r}; it must be a finite number of metres > 0")
    if rmse <= 0:
        raise InputError(f"dem_error: rmse = {rmse!r}; it must be > 0 (metres, e.g. 0.30)")
    if not math.isfinite(corr_length_m) or corr_length_m < 0:
        raise InputError(
            f"dem_error: corr_length_m = {corr_length_m!r}; it must be >= 0 metres "
            f"(0 = independent noise per pixel)"
        )
    _check_model(model)


@lru_cache(maxsize=4)
def _sqrt_spectrum(
    shape: tuple[int, int], res_m: float, corr_length_m: float, model: str
) -> np.ndarray:
    """sqrt of the real FFT of the unit-variance covariance on the padded torus."""
    rows, cols = shape
    pad = math.ceil(_PAD_L[model] * corr_length_m / res_m)
    n_r = sfft.next_fast_len(rows + pad, real=True)
    n_c = sfft.next_fast_len(cols + pad, real=True)
    ir = np.arange(n_r, dtype=np.float64)
    ic = np.arange(n_c, dtype=np.float64)
    dr = np.minimum(ir, n_r - ir) * res_m
    dc = np.minimum(ic, n_c - ic) * res_m
    h = np.hypot(dr[:, None], dc[None, :])
    cov = correlation(h, corr_length_m, model)
    lam = sfft.rfft2(cov).real
    if (lam < 0).any():
        # Clipping the negative eigenvalues adds their mass to the variance (up to a few
        # per cent when L is large against the grid): rescale so that the field's variance,
        # the lag-0 covariance of the clipped spectrum, is exactly 1 again (std = RMSE).
        np.clip(lam, 0.0, None, out=lam)
        lam /= sfft.irfft2(lam, s=(n_r, n_c))[0, 0]
    out: np.ndarray = np.sqrt(lam)
    out.flags.writeable = False
    return out


def error_field(
    shape: tuple[int, int],
    res_m: float,
    rmse: float,
    corr_length_m: float = 0.0,
    model: str = "exponential",
    root_seed: int = 0,
    member: int = 0,
    key: tuple[int, ...] | None = None,
) -> np.ndarray:
    """Draw the error field of one member.

    Parameters
    ----------
    shape : tuple of int
        (rows, cols) of the DEM.
    res_m : float
        Pixel size in metres (square pixels assumed; use the mean of x and y otherwise).
    rmse : float
        Standard deviation of the error in metres (> 0), e.g. 0.30.
    corr_length_m : float, default 0
        Correlation length ``L`` in metres; 0 = independent per pixel.
    model : {"exponential", "gaussian", "spherical"}, default "exponential"
    root_seed, member : int
        The field depends only on these two (see :func:`member_rng`).
    key : tuple of int, optional
        Another stream instead of member ``member``'s (see :func:`stream_rng`), e.g. a
        held-out realization's.

    Returns
    -------
    ndarray of float64, shape ``shape``

    Raises
    ------
    InputError
        ``rmse <= 0``, ``corr_length_m < 0``, an unknown model, a bad shape or resolution.
    """
    _check_params(rmse, corr_length_m, model)
    rows, cols = (int(s) for s in shape)
    if rows < 1 or cols < 1:
        raise InputError(f"dem_error: shape = {shape!r}; both sizes must be >= 1")
    if not math.isfinite(res_m) or res_m <= 0:
        raise InputError(f"dem_error: res_m = {res_m!r}; the pixel size must be > 0 metres")
    rng = member_rng(root_seed, member) if key is None else stream_rng(root_seed, key)
    if corr_length_m == 0:
        return rng.standard_normal((rows, cols)) * float(rmse)
    sq = _sqrt_spectrum((rows, cols), float(res_m), float(corr_length_m), model)
    n_r = sq.shape[0]
    n_c = _padded_cols(cols, float(res_m), float(corr_length_m), model)
    white = rng.standard_normal((n_r, n_c))
    spec = sfft.rfft2(white)
    spec *= sq
    field = sfft.irfft2(spec, s=(n_r, n_c))
    out = field[:rows, :cols] * float(rmse)
    return np.ascontiguousarray(out)


def _padded_cols(cols: int, res_m: float, corr_length_m: float, model: str) -> int:
    pad = math.ceil(_PAD_L[model] * corr_length_m / res_m)
    return sfft.next_fast_len(cols + pad, real=True)


def perturb_dem(
    dem: Dem,
    rmse: float,
    corr_length_m: float = 0.0,
    model: str = "exponential",
    root_seed: int = 0,
    member: int = 0,
) -> np.ndarray:
    """Member ``member`` of a DEM: ``z + e`` with ``e`` from :func:`error_field`.

    Parameters
    ----------
    dem : Dem
        The DEM (its pixel size is the mean of the x and y sizes).
    rmse, corr_length_m, model, root_seed, member
        As in :func:`error_field`.

    Returns
    -------
    ndarray of float64
        The perturbed elevations; NaN (nodata) stays NaN.
    """
    res = 0.5 * (dem.res[0] + dem.res[1])
    e = error_field(dem.shape, res, rmse, corr_length_m, model, root_seed, member)
    z: np.ndarray = dem.z + e
    return z


@dataclass(frozen=True)
class MemberSettings:
    """What defines member k besides k: the DEM error model and the region's seed."""

    rmse_m: float
    corr_length_m: float = 0.0
    model: str = "exponential"
    seed: int = 0

    def field(self, dem: Dem, member: int | tuple[int, ...]) -> np.ndarray:
        """The error field of member ``member`` (an index, or a stream key as in
        :func:`stream_rng`, e.g. a held-out realization's)."""
        key = (int(member),) if isinstance(member, int | np.integer) else tuple(member)
        res = 0.5 * (dem.res[0] + dem.res[1])
        return error_field(
            dem.shape, res, self.rmse_m, self.corr_length_m, self.model, self.seed, key=key
        )

    def perturbed(self, dem: Dem, member: int | tuple[int, ...]) -> np.ndarray:
        """Elevations of member ``member`` (NaN where the DEM has nodata)."""
        z: np.ndarray = dem.z + self.field(dem, member)
        return z

    def at_points(
        self,
        dem: Dem,
        member: int | tuple[int, ...],
        x: np.ndarray,
        y: np.ndarray,
        field: np.ndarray | None = None,
    ) -> np.ndarray:
        """Elevations of member ``member`` at points: the bilinear DEM plus the error of the
        pixel containing each point (``field``: that member's error field, if already drawn).

        Interpolating the error field too would shrink independent per-pixel noise
        (L = 0) to as little as half its std between pixel centres; taking the pixel's
        error keeps std = RMSE at every point, and the base elevation equals the
        tessellation's bilinear z exactly.
        """
        e = self.field(dem, member) if field is None else field
        col, row = ~dem.transform @ (np.asarray(x, float), np.asarray(y, float))
        rows, cols = dem.shape
        r = np.clip(np.floor(np.asarray(row)).astype(np.int64), 0, rows - 1)
        c = np.clip(np.floor(np.asarray(col)).astype(np.int64), 0, cols - 1)
        z: np.ndarray = bilinear(dem.z, dem.transform, x, y) + e[r, c]
        return z
