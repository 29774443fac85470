"""Paired statistics of the held-out evaluation: strategies compared realization by realization.

Every strategy is driven through the same realizations, so two strategies are compared on
the differences within each realization (a paired design), not on two independent
samples: what makes a realization hard (wet soil, a blocked valley) is shared, and the
differences are much less variable than either strategy's values.

The input is the evaluation's runs table, one row per (realization, strategy) with
``realization``, ``strategy``, ``arrived``, ``time_s``, ``exposure_s`` and
``oracle_time_s`` (NaN where the oracle found no route). The building blocks:

* :func:`failure_counted_time` — the primary time, counting a failed run as
  ``factor`` × the oracle's time; :func:`with_derived_columns` adds it and the in-view
  share to the table;
* :func:`paired` — mean difference, paired standard error, t-interval and ratio of means
  of one column over the realizations where both strategies have a value;
* :func:`paired_bootstrap` — the difference of the 95th percentile or of the CVaR90,
  resampling realizations jointly;
* :func:`mcnemar` — the exact McNemar test of arrival;
* :func:`compare` — all of them for every strategy against each baseline, as JSON;
* :func:`across_missions` — a mean ratio over missions, with its t-interval;
* :func:`stratified_wet` — the systematic (stratified) draw of uniform soil over
  realizations.

The formulas, the exclusions and the reasons: ``docs/models/evaluation-statistics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import TypedDict

import numpy as np
import pandas as pd
from scipy import stats

from ugvplan.errors import InputError

#: Name of the failure-counted time added by :func:`with_derived_columns`.
FAILURE_COUNTED = "failure_counted_time_s"
#: Name of the in-view share (``exposure_s / time_s``) added by :func:`with_derived_columns`.
IN_VIEW_SHARE = "in_view_share"
#: Baselines of :func:`compare` by default (those absent from the table are skipped).
BASELINES = ("fastest_C", "priced_route")
#: Default bootstrap resamples of :func:`paired_bootstrap`.
RESAMPLES = 1000
#: Confidence level of every interval.
LEVEL = 0.95
#: The columns :func:`compare` compares with :func:`paired`, in this order.
PAIRED_COLUMNS = (FAILURE_COUNTED, "time_s", "exposure_s", IN_VIEW_SHARE)
#: Relative distance below which ``k·p`` is taken as the integer next to it
#: (:func:`stratified_wet`).
_SNAP = 1e-12


class Paired(TypedDict):
    """The result of :func:`paired` (``None``: undefined)."""

    n: int
    mean_strategy: float | None
    mean_baseline: float | None
    mean_difference: float | None
    se: float | None
    se_unpaired: float | None
    ci95_low: float | None
    ci95_high: float | None
    t: float | None
    p_value: float | None
    ratio: float | None


class Bootstrap(TypedDict):
    """The result of :func:`paired_bootstrap` (``None``: undefined)."""

    n: int
    resamples: int
    strategy: float | None
    baseline: float | None
    difference: float | None
    se: float | None
    ci95_low: float | None
    ci95_high: float | None


class McNemar(TypedDict):
    """The result of :func:`mcnemar` (``None``: undefined)."""

    n: int
    b: int
    c: int
    arrived_difference: float | None
    p_value: float


class AcrossMissions(TypedDict):
    """The result of :func:`across_missions` (``None``: undefined)."""

    n: int
    excluded: int
    mean: float | None
    se: float | None
    ci95_low: float | None
    ci95_high: float | None


# --------------------------------------------------------------------------- helpers


def _finite(x: float) -> float | None:
    """``x`` as a float, or None when it is NaN or infinite (JSON has neither)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _require(runs: pd.DataFrame, columns: Iterable[str]) -> None:
    missing = [c for c in columns if c not in runs.columns]
    if missing:
        raise InputError(
            f"runs table: missing column(s) {', '.join(missing)}; "
            f"it has {', '.join(map(str, runs.columns))}"
        )


def _wide(runs: pd.DataFrame, column: str, strategies: Sequence[str]) -> pd.DataFrame:
    """``column`` of the ``strategies`` as a realization × strategy table (sorted by
    realization), after checking that the design is paired: each strategy has exactly one
    row in every realization of the table."""
    _require(runs, ("realization", "strategy", column))
    if len(set(strategies)) < len(strategies):
        raise InputError(f"strategies {', '.join(strategies)}: compare two different ones")
    names = runs["strategy"].astype(str)
    present = set(names)
    for s in strategies:
        if s not in present:
            raise InputError(f"runs table: no strategy {s!r}; it has {', '.join(sorted(present))}")
    keep = names.isin(strategies).to_numpy()
    sel = pd.DataFrame(
        {
            "realization": runs["realization"].to_numpy()[keep],
            "strategy": names.to_numpy()[keep],
            column: runs[column].to_numpy()[keep],
        }
    )
    dup = sel.duplicated(["realization", "strategy"])
    if dup.any():
        r, s = sel.loc[dup, ["realization", "strategy"]].iloc[0]
        raise InputError(
            f"runs table: strategy {s!r} has more than one row in realization {r}; "
            "give one row per (realization, strategy)"
        )
    realizations = np.sort(runs["realization"].unique())
    counts = sel.groupby("strategy")["realization"].size()
    for s in strategies:
        if counts[s] != realizations.size:
            have = sel.loc[sel["strategy"] == s, "realization"].to_numpy()
            gone = np.setdiff1d(realizations, have)[:5]
            raise InputError(
                f"runs table: strategy {s!r} has no row for realization(s) "
                f"{', '.join(map(str, gone))}; the comparison is paired: every strategy "
                "needs a row in every realization"
            )
    return sel.pivot(index="realization", columns="strategy", values=column).loc[
        realizations, list(strategies)
    ]


def _pair(
    runs: pd.DataFrame, strategy: str, baseline: str, column: str
) -> tuple[np.ndarray, np.ndarray]:
    """The values of ``column`` of both strategies over the realizations where both are
    finite, aligned by realization (sorted)."""
    wide = _wide(runs, column, (strategy, baseline))
    a = wide[strategy].to_numpy(np.float64)
    b = wide[baseline].to_numpy(np.float64)
    ok = np.isfinite(a) & np.isfinite(b)
    return a[ok], b[ok]


def _t_interval(mean: float, se: float, n: int) -> tuple[float | None, float | None]:
    if n < 2 or not math.isfinite(se):
        return None, None
    h = float(stats.t.ppf(0.5 + LEVEL / 2, n - 1)) * se
    return _finite(mean - h), _finite(mean + h)


def _p95(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """95th percentile (numpy's default linear interpolation) along ``axis``."""
    return np.asarray(np.percentile(v, 95, axis=axis))


def _cvar90(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean of the ``max(1, ceil(0.1·n))`` largest values along ``axis`` (CVaR90)."""
    s = np.sort(np.moveaxis(v, axis, -1), axis=-1)
    k = max(1, math.ceil((1 - 0.9) * s.shape[-1]))
    return np.asarray(s[..., -k:].mean(axis=-1))


#: Tail statistics of :func:`paired_bootstrap`, by name.
TAIL_STATISTICS: dict[str, Callable[..., np.ndarray]] = {"p95": _p95, "cvar90": _cvar90}


# --------------------------------------------------------------------------- per row


def failure_counted_time(runs: pd.DataFrame, factor: float) -> pd.Series:
    """The primary time of every run, failures counted.

    * ``time_s`` where the run arrived;
    * ``factor × oracle_time_s`` where it failed although a route existed (the oracle
      arrived): ``factor`` is the evaluation's ``max_time_factor``, beyond which a run
      counts as failed, so a failure costs exactly the worst time an arrived run may take;
    * NaN where the oracle found no route (``oracle_time_s`` NaN): no route exists in that
      realization, no strategy can be blamed, and the realization is left out.

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (columns ``arrived``, ``time_s``, ``oracle_time_s``).
    factor : float
        ``max_time_factor`` of the evaluation (finite, > 1).

    Returns
    -------
    pandas.Series
        Seconds, indexed like ``runs``, named :data:`FAILURE_COUNTED`.

    Raises
    ------
    InputError
        A column is missing or ``factor`` is not a finite number > 1.
    """
    if not (math.isfinite(factor) and factor > 1):
        raise InputError(f"factor = {factor!r}: give max_time_factor, a finite number > 1")
    _require(runs, ("arrived", "time_s", "oracle_time_s"))
    arrived = runs["arrived"].to_numpy(bool)
    oracle = runs["oracle_time_s"].to_numpy(np.float64)
    t = np.where(arrived, runs["time_s"].to_numpy(np.float64), factor * oracle)
    t = np.where(np.isnan(oracle), np.nan, t)
    return pd.Series(t, index=runs.index, name=FAILURE_COUNTED)


def with_derived_columns(runs: pd.DataFrame, factor: float) -> pd.DataFrame:
    """A copy of ``runs`` with :data:`FAILURE_COUNTED` (:func:`failure_counted_time`) and
    :data:`IN_VIEW_SHARE` (``exposure_s / time_s``; NaN where the run did not arrive or
    ``time_s`` is 0) added.

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (columns ``arrived``, ``time_s``, ``exposure_s``,
        ``oracle_time_s``).
    factor : float
        ``max_time_factor`` of the evaluation.

    Returns
    -------
    pandas.DataFrame
    """
    _require(runs, ("exposure_s",))
    fct = failure_counted_time(runs, factor)
    t = runs["time_s"].to_numpy(np.float64)
    ex = runs["exposure_s"].to_numpy(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(t > 0, ex / t, np.nan)
    out = runs.copy()
    out[FAILURE_COUNTED] = fct
    out[IN_VIEW_SHARE] = share
    return out


# --------------------------------------------------------------------------- paired


def paired(runs: pd.DataFrame, strategy: str, baseline: str, column: str) -> Paired:
    """Paired comparison of ``column``, ``strategy`` against ``baseline``.

    Over the ``n`` realizations where both values are finite (for ``time_s`` and
    ``exposure_s``: where both arrived), with ``d = a − b`` per realization (``a`` the
    strategy's value, ``b`` the baseline's):

    * ``mean_difference`` = mean(d), ``se`` = sd(d)/√n (``ddof=1``);
    * ``ci95_low``, ``ci95_high`` = mean(d) ∓ t(0.975, n − 1)·se;
    * ``t`` = mean(d)/se and its two-sided ``p_value`` (the paired t-test; None when se = 0);
    * ``ratio`` = Σa/Σb, the ratio of the means over the same realizations (None when
      Σb = 0);
    * ``se_unpaired`` = √(sd(a)²/n + sd(b)²/n), what the standard error would be if the
      two samples were independent (for comparison only).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table; derived columns come from :func:`with_derived_columns`.
    strategy, baseline : str
        Strategy names of the table.
    column : str
        The column compared.

    Returns
    -------
    Paired
        JSON-ready: floats, ``None`` where undefined (n < 2 for the spread, n = 0 for the
        means).

    Raises
    ------
    InputError
        A column or strategy is missing, or the table is not paired (a strategy without a
        row in some realization, or with two).
    """
    a, b = _pair(runs, strategy, baseline, column)
    n = int(a.size)
    out: Paired = {
        "n": n, "mean_strategy": None, "mean_baseline": None, "mean_difference": None,
        "se": None, "se_unpaired": None, "ci95_low": None, "ci95_high": None,
        "t": None, "p_value": None, "ratio": None,
    }  # fmt: skip
    if n == 0:
        return out
    d = a - b
    mean = float(d.mean())
    sb = float(b.sum())
    out["mean_strategy"] = _finite(a.mean())
    out["mean_baseline"] = _finite(b.mean())
    out["mean_difference"] = _finite(mean)
    out["ratio"] = _finite(a.sum() / sb) if sb != 0 else None
    if n < 2:
        return out
    se = float(d.std(ddof=1)) / math.sqrt(n)
    out["se"] = _finite(se)
    out["se_unpaired"] = _finite(math.sqrt((a.var(ddof=1) + b.var(ddof=1)) / n))
    out["ci95_low"], out["ci95_high"] = _t_interval(mean, se, n)
    if se > 0:
        t = mean / se
        out["t"] = _finite(t)
        out["p_value"] = _finite(2.0 * stats.t.sf(abs(t), n - 1))
    return out


def paired_bootstrap(
    runs: pd.DataFrame,
    strategy: str,
    baseline: str,
    column: str,
    statistic: str,
    *,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> Bootstrap:
    """Difference of a tail statistic of ``column``, ``strategy`` minus ``baseline``, with a
    paired bootstrap interval.

    Over the ``n`` realizations where both values are finite, ``difference`` =
    stat(a) − stat(b). The bootstrap (:func:`scipy.stats.bootstrap`, ``paired=True``)
    draws ``resamples`` sets of ``n`` realizations with replacement, the same realizations
    for both strategies, and recomputes the difference on each; ``se`` is the standard
    deviation of those differences and the interval their 2.5 % and 97.5 % percentiles
    (percentile method).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table; derived columns come from :func:`with_derived_columns`.
    strategy, baseline : str
        Strategy names of the table.
    column : str
        The column compared (:data:`FAILURE_COUNTED` in :func:`compare`).
    statistic : {"p95", "cvar90"}
        The 95th percentile (numpy's linear interpolation), or the CVaR90: the mean of the
        ``max(1, ceil(0.1·n))`` largest values (as ``time_cvar90_s`` of the evaluation).
    resamples : int
        Bootstrap resamples B (≥ 1).
    seed : int
        Seed of the resampling (:func:`numpy.random.default_rng`): the same seed, table
        and arguments give the same result.

    Returns
    -------
    Bootstrap
        JSON-ready; the spread is ``None`` for n < 2, everything but ``n`` for n = 0.

    Raises
    ------
    InputError
        An unknown statistic, ``resamples`` < 1, or the errors of :func:`paired`.
    """
    if statistic not in TAIL_STATISTICS:
        raise InputError(f"statistic = {statistic!r}: use one of {', '.join(TAIL_STATISTICS)}")
    if isinstance(resamples, bool) or not isinstance(resamples, int) or resamples < 1:
        raise InputError(f"resamples = {resamples!r}: give an integer >= 1")
    stat = TAIL_STATISTICS[statistic]
    a, b = _pair(runs, strategy, baseline, column)
    n = int(a.size)
    out: Bootstrap = {
        "n": n, "resamples": resamples, "strategy": None, "baseline": None,
        "difference": None, "se": None, "ci95_low": None, "ci95_high": None,
    }  # fmt: skip
    if n == 0:
        return out
    sa, sb = float(stat(a)), float(stat(b))
    out["strategy"], out["baseline"] = _finite(sa), _finite(sb)
    out["difference"] = _finite(sa - sb)
    if n < 2:
        return out

    def diff(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.asarray(stat(x, axis=axis) - stat(y, axis=axis))

    res = stats.bootstrap(
        (a, b),
        diff,
        n_resamples=resamples,
        batch=max(1, 2_000_000 // n),
        vectorized=True,
        paired=True,
        confidence_level=LEVEL,
        method="percentile",
        # random_state, not rng (scipy >= 1.15 only): the same draws on every supported scipy
        random_state=np.random.default_rng(seed),
    )
    out["se"] = _finite(res.standard_error)
    out["ci95_low"] = _finite(res.confidence_interval.low)
    out["ci95_high"] = _finite(res.confidence_interval.high)
    return out


def mcnemar(runs: pd.DataFrame, strategy: str, baseline: str) -> McNemar:
    """Exact McNemar test of arrival, ``strategy`` against ``baseline``.

    Over the ``n`` realizations where a route exists (``oracle_time_s`` not NaN), ``b``
    counts those where the strategy arrived and the baseline failed, ``c`` the reverse.
    Under the hypothesis that both arrive equally often, ``b`` given ``b + c`` is
    binomial with p = 1/2: ``p_value`` is the exact two-sided binomial test
    (:func:`scipy.stats.binomtest`), 1 when ``b + c = 0``. ``arrived_difference`` =
    (b − c)/n is the difference of the arrival rates over those realizations.

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (columns ``arrived``, ``oracle_time_s``).
    strategy, baseline : str
        Strategy names of the table.

    Returns
    -------
    McNemar

    Raises
    ------
    InputError
        As :func:`paired`.
    """
    _require(runs, ("arrived", "oracle_time_s"))
    pair = (strategy, baseline)
    arrived = _wide(runs, "arrived", pair).to_numpy(bool)
    route = _wide(runs, "oracle_time_s", pair).notna().to_numpy().all(axis=1)
    a, z = arrived[route, 0], arrived[route, 1]
    b, c, n = int(np.sum(a & ~z)), int(np.sum(~a & z)), int(route.sum())
    p = float(stats.binomtest(b, b + c, 0.5).pvalue) if b + c else 1.0
    return {
        "n": n,
        "b": b,
        "c": c,
        "arrived_difference": (b - c) / n if n else None,
        "p_value": p,
    }


def compare(
    runs: pd.DataFrame,
    baselines: Sequence[str] = BASELINES,
    factor: float = 5.0,
    seed: int = 0,
    resamples: int = RESAMPLES,
) -> dict[str, dict[str, dict[str, object]]]:
    """Every strategy of the table against each baseline present, as JSON.

    ``{strategy: {baseline: {metric: {...}}}}`` for every strategy and every baseline
    of ``baselines`` that is in the table (a baseline is not compared with itself), with
    the metrics

    * ``arrived``: :func:`mcnemar`;
    * ``failure_counted_time_s``, ``time_s``, ``exposure_s``, ``in_view_share``:
      :func:`paired` (``time_s``, ``exposure_s`` and ``in_view_share`` over the
      realizations where both arrived, the failure-counted time over those with a route);
    * ``failure_counted_time_s_p95``, ``failure_counted_time_s_cvar90``:
      :func:`paired_bootstrap` of the failure-counted time.

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table.
    baselines : sequence of str
        The strategies compared against; those absent from the table are skipped.
    factor : float
        ``max_time_factor`` of the evaluation (:func:`failure_counted_time`).
    seed : int
        Seed of every bootstrap (comparisons over the same number of realizations draw
        the same resampled realizations).
    resamples : int
        Bootstrap resamples.

    Returns
    -------
    dict
        Floats, ints and ``None`` only: ``json.dumps(..., allow_nan=False)`` accepts it.
    """
    _require(runs, ("realization", "strategy"))
    table = with_derived_columns(runs, factor)
    names = list(dict.fromkeys(table["strategy"].astype(str)))
    out: dict[str, dict[str, dict[str, object]]] = {}
    for s in names:
        out[s] = {}
        for base in (x for x in baselines if x in names and x != s):
            m: dict[str, object] = {"arrived": mcnemar(table, s, base)}
            for col in PAIRED_COLUMNS:
                m[col] = paired(table, s, base, col)
            for stat in TAIL_STATISTICS:
                m[f"{FAILURE_COUNTED}_{stat}"] = paired_bootstrap(
                    table, s, base, FAILURE_COUNTED, stat, resamples=resamples, seed=seed
                )
            out[s][base] = m
    return out


# --------------------------------------------------------------------------- missions


def across_missions(ratios: Sequence[float | None] | np.ndarray) -> AcrossMissions:
    """Mean of per-mission ratios with a 95 % t-interval over the missions.

    Each mission contributes one number (e.g. the ``ratio`` of :func:`paired` of the
    failure-counted time, strategy over baseline, of that mission). With ``n`` missions:
    mean, ``se`` = sd/√n and mean ∓ t(0.975, n − 1)·se; the spread is ``None`` for
    n < 2. Missions whose ratio is undefined (``None`` or NaN) are left out and counted in
    ``excluded``.

    Parameters
    ----------
    ratios : sequence of float or None
        One ratio per mission.

    Returns
    -------
    AcrossMissions

    Raises
    ------
    InputError
        A ratio is infinite.
    """
    v = np.array([np.nan if r is None else r for r in ratios], dtype=np.float64).ravel()
    if np.isinf(v).any():
        raise InputError("across_missions: a ratio is infinite; give finite ratios or None")
    ok = v[~np.isnan(v)]
    n = int(ok.size)
    out: AcrossMissions = {
        "n": n, "excluded": int(v.size - n), "mean": None, "se": None,
        "ci95_low": None, "ci95_high": None,
    }  # fmt: skip
    if n == 0:
        return out
    mean = float(ok.mean())
    out["mean"] = mean
    if n >= 2:
        se = float(ok.std(ddof=1)) / math.sqrt(n)
        out["se"] = se
        out["ci95_low"], out["ci95_high"] = _t_interval(mean, se, n)
    return out


# --------------------------------------------------------------------------- soil


def stratified_wet(n: int, p: float, u: float) -> np.ndarray:
    """Uniform soil of realizations ``0 … n − 1`` by systematic sampling.

    With ``F(k) = floor(k·p + u)``, realization ``r`` is wet iff ``F(r + 1) − F(r) = 1``.
    Among the first ``n`` realizations exactly ``F(n) − F(0) = floor(n·p + u)`` are wet
    (``n·p`` when it is an integer), realization ``r`` depends only on ``(r, p, u)`` (adding
    realizations never changes the existing ones), and over ``u`` uniform on [0, 1) each
    realization is wet with probability ``p``.

    ``k·p`` is computed in floating point; a product within a relative 1e-12 of an
    integer is taken as that integer, so that, e.g., ``p = 0.29`` gives 29 wet among 100
    (``0.29 * 100`` is ``28.999999999999996`` in binary floating point).

    Parameters
    ----------
    n : int
        Number of realizations (≥ 0).
    p : float
        Probability of wet soil, in [0, 1].
    u : float
        The offset in [0, 1), one uniform draw of the caller's random stream (drawn once,
        not per realization, and independent of ``n``).

    Returns
    -------
    numpy.ndarray
        ``bool``, shape ``(n,)``: True where the realization is wet.

    Raises
    ------
    InputError
        ``n``, ``p`` or ``u`` out of range.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise InputError(f"n = {n!r}: give a number of realizations >= 0")
    if not (0.0 <= p <= 1.0):
        raise InputError(f"wet_probability = {p!r}: give a probability in [0, 1]")
    if not (0.0 <= u < 1.0):
        raise InputError(f"u = {u!r}: give an offset in [0, 1)")
    kp = np.arange(int(n) + 1, dtype=np.float64) * float(p)
    m = np.rint(kp)
    kp = np.where(np.abs(kp - m) <= _SNAP * np.maximum(m, 1.0), m, kp)
    whole = np.floor(kp)
    # floor(kp + u) without rounding kp + u: the integer part plus 1 when the fractions
    # (kp − whole is exact) reach 1.
    f = whole + (kp - whole + float(u) >= 1.0)
    wet: np.ndarray = np.diff(f) == 1
    return wet
