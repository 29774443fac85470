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

:data:`PRESETS` hold the published vertical accuracy of common DEM products
(``dem_error.source``, applied by :func:`resolve_dem_error`), and
:func:`sample_variogram` with :func:`fit_correlation` estimate ``rmse`` and ``L`` of a
DEM from its difference with a better reference (``ugvplan dem-error``).

Reference of the model, the default correlation length, the presets and the random
streams: ``docs/models/dem-error.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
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
        rho = np.exp(-u)
    elif model == "gaussian":
        rho = np.exp(-(u**2))
    else:
        rho = np.where(u < 1.0, 1.0 - 1.5 * u + 0.5 * u**3, 0.0)
    return np.asarray(rho, dtype=np.float64)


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
    """What defines member k besides k: the DEM error model and the region's seed.

    ``source`` names the :data:`PRESETS` entry the values came from (``dem_error.source``),
    for the record only: the fields use ``rmse_m`` and ``corr_length_m``, already
    resolved. It is left out of :meth:`to_dict` when None, so settings written before
    presets existed are unchanged.
    """

    rmse_m: float
    corr_length_m: float = 0.0
    model: str = "exponential"
    seed: int = 0
    source: str | None = None

    def to_dict(self) -> dict:
        """The plain form (``region.json``'s ``member``, a rule's ``params.member``)."""
        d = asdict(self)
        if d["source"] is None:
            del d["source"]
        return d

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


# --------------------------------------------------------------------------- presets

#: σ of the DEM error when the config gives neither ``rmse_m`` nor ``source``.
DEFAULT_RMSE_M = 0.30

#: Ratio of the 90 % linear error (LE90) to the RMSE of a zero-mean normal error.
LE90_PER_RMSE = 1.6449


@dataclass(frozen=True)
class Preset:
    """Published vertical accuracy of a DEM product (``dem_error.source``).

    Attributes
    ----------
    name : str
        The key of :data:`PRESETS` (``dem_error.source``).
    product : str
        What the preset describes.
    rmse_m : float
        σ of the error, metres.
    corr_length_m : float
        Correlation length of the exponential model, metres.
    rmse_basis : str
        Where ``rmse_m`` comes from (citation, the figure, and the conversion if any).
    corr_basis : str
        Where ``corr_length_m`` comes from (a judgement unless a citation is given).
    """

    name: str
    product: str
    rmse_m: float
    corr_length_m: float
    rmse_basis: str
    corr_basis: str


def _le90(le90_m: float) -> float:
    """RMSE of a zero-mean normal error with this LE90, rounded to cm."""
    return round(le90_m / LE90_PER_RMSE, 2)


_SRTM_RMSE = (
    "Rodríguez et al. (2006), 'A global assessment of the SRTM performance', PE&RS 72(3), "
    "and Farr et al. (2007), 'The Shuttle Radar Topography Mission', Rev. Geophys. 45: "
    "absolute height error 9.0 m LE90 over North America (5.6-9.0 m by continent, "
    "mission specification 16 m); RMSE = LE90 / 1.645 (normal errors)"
)
_SRTM_CORR = (
    "judgement: SRTM error is correlated over a few pixels (filtered interferometric "
    "phase) and over tens to hundreds of kilometres (residual baseline roll); 300 m, "
    "10 pixels of 1 arc-second, stands for the short-range part"
)

#: ``dem_error.source`` name → :class:`Preset`. Every RMSE is a published figure (or its
#: LE90 converted); every correlation length is a documented judgement
#: (``docs/models/dem-error.md``, Presets by source).
PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "srtm_1arcsec",
            "SRTM 1 arc-second (~30 m), void-filled (SRTM GL1, NASADEM-like)",
            _le90(9.0),
            300.0,
            _SRTM_RMSE,
            _SRTM_CORR,
        ),
        Preset(
            "srtm_3arcsec",
            "SRTM 3 arc-second (~90 m), averaged from the 1 arc-second data (SRTM GL3)",
            _le90(9.0),
            300.0,
            _SRTM_RMSE + "; the 1 arc-second figure, the 3 arc-second product being its "
            "3x3 average (averaging does not remove the correlated error)",
            "judgement: the same radar error as srtm_1arcsec (300 m, above 3 pixels of 90 m)",
        ),
        Preset(
            "copernicus_glo30",
            "Copernicus DEM GLO-30 (~30 m, from TanDEM-X)",
            _le90(4.0),
            150.0,
            "AIRBUS (2020), 'Copernicus DEM Product Handbook' / Copernicus DEM validation "
            "report: absolute vertical accuracy < 4 m LE90 (the product's specification; "
            "measured accuracy is usually better); RMSE = LE90 / 1.645 (normal errors)",
            "judgement: TanDEM-X error is correlated over a few of its 12 m postings; "
            "150 m, 5 pixels of the 30 m product",
        ),
        Preset(
            "usgs_3dep_1_3arcsec",
            "USGS 3DEP (National Elevation Dataset) 1/3 arc-second (~10 m)",
            1.55,
            100.0,
            "Gesch, Oimoen & Evans (2014), 'Accuracy assessment of the U.S. Geological "
            "Survey National Elevation Dataset, and comparison with other large-area "
            "elevation datasets: SRTM and ASTER', USGS Open-File Report 2014-1008: RMSE "
            "1.55 m against NGS geodetic control points (conterminous US)",
            "judgement: 100 m, 10 pixels; the error follows the source surveys (lidar, "
            "photogrammetry, contours) that the mosaic was compiled from",
        ),
        Preset(
            "usgs_3dep_1arcsec",
            "USGS 3DEP (National Elevation Dataset) 1 arc-second (~30 m)",
            2.44,
            300.0,
            "Gesch (2007), 'The National Elevation Dataset', in Maune (ed.), Digital "
            "Elevation Model Technologies and Applications: The DEM Users Manual, 2nd ed., "
            "ASPRS (the USGS NED accuracy assessment): RMSE 2.44 m against >13,000 NGS "
            "geodetic control points (the NED of the 1 arc-second era; the 1/3 arc-second "
            "figure of 2014 is 1.55 m)",
            "judgement: 300 m, 10 pixels of 1 arc-second, as srtm_1arcsec",
        ),
        Preset(
            "lidar",
            "airborne lidar bare-earth DEM, USGS 3DEP quality level 2 (0.5-2 m)",
            0.10,
            10.0,
            "Heidemann (2018), 'Lidar base specification', USGS Techniques and Methods "
            "11-B4, v1.3: quality level 2 non-vegetated vertical accuracy RMSEz <= 10 cm "
            "(19.6 cm at 95 %); a specification limit, larger under vegetation "
            "(vegetated vertical accuracy <= 30 cm at the 95th percentile)",
            "judgement: 10 m, the project's default on its 1 m lidar example (ground "
            "classification and interpolation errors span metres to tens of metres)",
        ),
    )
}


def preset(name: str) -> Preset:
    """The :class:`Preset` named ``name`` (a key of :data:`PRESETS`).

    Raises
    ------
    InputError
        An unknown name (the message lists the known ones).
    """
    if not isinstance(name, str) or name not in PRESETS:
        raise InputError(
            f"dem_error.source = {name!r}: unknown DEM product; use one of "
            f"{', '.join(PRESETS)} (docs/models/dem-error.md, Presets by source), or give "
            "rmse_m and corr_length_m instead"
        )
    return PRESETS[name]


def resolve_dem_error(block: dict) -> dict:
    """A config's ``dem_error`` block with the preset of ``source`` applied.

    ``rmse_m`` and ``corr_length_m`` given in the block win over the preset's; without
    ``source``, ``rmse_m`` defaults to :data:`DEFAULT_RMSE_M` and ``corr_length_m`` to
    ``None`` (the workflow's default length), as before presets existed.

    Parameters
    ----------
    block : dict
        The ``dem_error`` block (keys ``source``, ``rmse_m``, ``corr_length_m``,
        ``model``, all optional).

    Returns
    -------
    dict
        ``rmse_m``, ``corr_length_m`` (None = the workflow's default), ``model``, and
        ``source`` when given; other keys are kept. Resolving it again gives the same.

    Raises
    ------
    InputError
        An unknown ``source`` (listing the known names).
    """
    out = dict(block)
    out.setdefault("model", "exponential")
    source = out.get("source")
    if source is None:
        out.pop("source", None)
        if out.get("rmse_m") is None:
            out["rmse_m"] = DEFAULT_RMSE_M
        out.setdefault("corr_length_m", None)
        return out
    p = preset(source)
    if out.get("rmse_m") is None:
        out["rmse_m"] = p.rmse_m
    if out.get("corr_length_m") is None:
        out["corr_length_m"] = p.corr_length_m
    return out


# --------------------------------------------------------------------------- estimation


@dataclass(frozen=True)
class Variogram:
    """An empirical semivariogram: ``gamma(h) = 0.5 * mean((d(p) - d(q))**2)`` over
    sampled pixel pairs ``(p, q)`` at distance ``h``, binned by distance.

    Attributes
    ----------
    lag_m : ndarray
        Mean distance of the pairs of each bin, metres.
    gamma : ndarray
        Semivariance of each bin, m².
    pairs : ndarray of int
        Pairs in each bin.
    """

    lag_m: np.ndarray
    gamma: np.ndarray
    pairs: np.ndarray


def sample_variogram(
    d: np.ndarray,
    res_m: tuple[float, float],
    max_lag_m: float | None = None,
    n_bins: int = 30,
    pairs_per_bin: int = 20000,
    seed: int = 0,
) -> Variogram:
    """Empirical variogram of a gridded field from randomly sampled pixel pairs.

    For each of ``n_bins`` distance bins (log-spaced from one pixel to ``max_lag_m``),
    ``pairs_per_bin`` first pixels are drawn uniformly among the valid ones, each with a
    second pixel at a distance uniform in the bin and a uniform direction (the offset
    rounded to whole pixels); pairs leaving the grid or hitting NaN are dropped, and every
    kept pair is binned by its exact distance. The cost depends on the number of pairs,
    not on the grid's size.

    Parameters
    ----------
    d : ndarray of float, shape (rows, cols)
        The field (NaN = no data), e.g. DEM minus reference.
    res_m : tuple of float
        (x, y) pixel size, metres.
    max_lag_m : float, optional
        Largest distance; default a third of the grid's smaller side.
    n_bins, pairs_per_bin : int
        Bins and pairs drawn per bin.
    seed : int
        Seed of the draw (the same seed gives the same variogram).

    Returns
    -------
    Variogram
        Bins without pairs are left out.

    Raises
    ------
    InputError
        Fewer than two valid pixels, or a grid too small for a lag of one pixel.
    """
    rows, cols = d.shape
    rx, ry = float(res_m[0]), float(res_m[1])
    flat = d.ravel()
    n_valid = int(np.count_nonzero(np.isfinite(flat)))
    if n_valid < 2:
        raise InputError("dem_error: fewer than two valid pixels for a variogram")
    share = n_valid / flat.size
    # first pixels: uniform draws over the grid, those on NaN dropped (oversampled by
    # 1 / share); the index of the valid pixels only when they are few
    valid = np.flatnonzero(np.isfinite(flat)) if share < 0.02 else None
    side = min(rows * ry, cols * rx)
    h_min = min(rx, ry)
    h_max = side / 3.0 if max_lag_m is None else float(max_lag_m)
    if h_max <= h_min:
        raise InputError(
            f"dem_error: the grid ({rows} x {cols} pixels) is too small for a variogram"
        )
    edges = np.geomspace(h_min * 0.999, h_max, n_bins + 1)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed))))
    sq = np.zeros(n_bins)
    hs = np.zeros(n_bins)
    counts = np.zeros(n_bins, dtype=np.int64)
    for b in range(n_bins):
        if valid is not None:
            p = valid[rng.integers(0, valid.size, pairs_per_bin)]
        else:
            p = rng.integers(0, flat.size, math.ceil(pairs_per_bin / share))
            p = p[np.isfinite(flat[p])][:pairs_per_bin]
        h = rng.uniform(edges[b], edges[b + 1], p.size)
        theta = rng.uniform(0.0, 2.0 * math.pi, p.size)
        dr = np.rint(h * np.sin(theta) / ry).astype(np.int64)
        dc = np.rint(h * np.cos(theta) / rx).astype(np.int64)
        r0, c0 = np.divmod(p, cols)
        r1, c1 = r0 + dr, c0 + dc
        inside = (r1 >= 0) & (r1 < rows) & (c1 >= 0) & (c1 < cols) & ((dr != 0) | (dc != 0))
        a = flat[p[inside]]
        v = flat[r1[inside] * cols + c1[inside]]
        dist = np.hypot(dr[inside] * ry, dc[inside] * rx)
        ok = np.isfinite(v)
        a, v, dist = a[ok], v[ok], dist[ok]
        k = np.clip(np.searchsorted(edges, dist, side="right") - 1, 0, n_bins - 1)
        np.add.at(sq, k, 0.5 * (a - v) ** 2)
        np.add.at(hs, k, dist)
        np.add.at(counts, k, 1)
    keep = counts > 0
    n = counts[keep]
    return Variogram(lag_m=hs[keep] / n, gamma=sq[keep] / n, pairs=n)


def fit_correlation(vario: Variogram, model: str = "exponential") -> tuple[float, float]:
    """Fit ``gamma(h) = s * (1 - rho(h))`` (:func:`correlation`, no nugget) to a variogram.

    The least-squares fit weights each bin by its number of pairs; ``L`` then means what
    it means for the members (for the exponential model ``rho(L) = 1/e``).

    Parameters
    ----------
    vario : Variogram
    model : {"exponential", "gaussian", "spherical"}

    Returns
    -------
    (sill, corr_length_m) : tuple of float
        ``s`` in m² and ``L`` in metres.

    Raises
    ------
    InputError
        An unknown model, fewer than three bins, or a fit that does not converge.
    """
    from scipy.optimize import curve_fit

    _check_model(model)
    h, g, n = vario.lag_m, vario.gamma, vario.pairs
    if h.size < 3:
        raise InputError("dem_error: fewer than three variogram bins to fit")

    def f(x: np.ndarray, s: float, length: float) -> np.ndarray:
        out: np.ndarray = s * (1.0 - correlation(x, length, model))
        return out

    s0 = float(np.average(g[-max(3, h.size // 4) :]))
    # first guess: the lag where gamma reaches 1 - 1/e of the sill
    above = np.flatnonzero(g >= (1.0 - math.exp(-1.0)) * s0)
    l0 = float(h[above[0]]) if above.size else float(h[-1])
    try:
        popt, _ = curve_fit(
            f,
            h,
            g,
            p0=(max(s0, 1e-12), max(l0, float(h[0]))),
            sigma=1.0 / np.sqrt(n),
            bounds=((0.0, 1e-3 * float(h[0])), (np.inf, 100.0 * float(h[-1]))),
            maxfev=10000,
        )
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"dem_error: the {model} variogram fit did not converge ({exc})") from exc
    return float(popt[0]), float(popt[1])
