"""Visibility risk over Monte Carlo members, and how it converges with their number.

For a cell seen by ``c_m`` of ``n`` observers in member ``m`` (of ``N``):

* ``R = max_m c_m / n`` — the thesis' incident probability (a maximum: it can only grow
  as members are added, and on flat terrain it keeps growing long after N = 40);
* ``p_mean = mean_m c_m / n`` — Fisher's probable viewshed (a mean: it settles, with a
  standard error of at most ``0.5 / sqrt(N)``);
* ``p_any = mean_m [c_m > 0]`` — the fraction of members in which some observer sees it.

Always ``0 <= p_mean <= R <= 1`` and ``p_mean <= p_any``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ugvplan.errors import InputError

MEASURES = ("R", "p_mean", "p_any")


def _check(counts: np.ndarray, n_observers: int) -> np.ndarray:
    counts = np.asarray(counts)
    if counts.ndim == 1:
        counts = counts[None, :]
    if counts.ndim != 2 or counts.shape[0] == 0:
        raise InputError(
            f"risk: counts must have shape (n_members, n_cells) with n_members >= 1, "
            f"got {counts.shape}"
        )
    if isinstance(n_observers, bool) or int(n_observers) != n_observers or n_observers < 1:
        raise InputError(f"risk: n_observers = {n_observers!r}; it must be an integer >= 1")
    if counts.size and (counts.min() < 0 or counts.max() > n_observers):
        raise InputError(
            f"risk: observers_seeing ranges {counts.min()}..{counts.max()}, outside "
            f"0..{n_observers} (n_observers)"
        )
    return counts


def aggregate_risk(counts: np.ndarray, n_observers: int) -> pd.DataFrame:
    """Aggregate ``observers_seeing`` over members into risk per cell.

    Parameters
    ----------
    counts : ndarray of int, shape (n_members, n_cells)
        ``observers_seeing`` of each cell in each member.
    n_observers : int
        Total number of observers.

    Returns
    -------
    pandas.DataFrame
        Columns ``cell``, ``R``, ``p_mean``, ``p_any`` (float64), ``n_members`` (int).

    Raises
    ------
    InputError
        Bad shape, ``n_observers < 1``, counts outside ``0..n_observers``.
    """
    counts = _check(counts, n_observers)
    m, n_cells = counts.shape
    frac = counts.astype(np.float64) / float(n_observers)
    return pd.DataFrame(
        {
            "cell": np.arange(n_cells, dtype=np.int64),
            "R": frac.max(axis=0),
            "p_mean": frac.mean(axis=0),
            "p_any": (counts > 0).mean(axis=0),
            "n_members": np.full(n_cells, m, dtype=np.int64),
        }
    )


def convergence(
    counts: np.ndarray, n_observers: int, n_sample: int = 200, seed: int = 0
) -> pd.DataFrame:
    """Each risk measure of sampled cells against the number of members used.

    The value at ``n`` uses members ``0..n-1`` (members are added in order, as the
    workflow adds them).

    Parameters
    ----------
    counts : ndarray of int, shape (n_members, n_cells)
    n_observers : int
    n_sample : int, default 200
        Cells sampled (without replacement; all cells if fewer).
    seed : int, default 0
        Seed of the sample.

    Returns
    -------
    pandas.DataFrame
        Long table with columns ``n`` (1..N), ``measure`` (``R``, ``p_mean``, ``p_any``),
        ``cell``, ``value``.
    """
    counts = _check(counts, n_observers)
    m, n_cells = counts.shape
    rng = np.random.default_rng(seed)
    k = min(int(n_sample), n_cells)
    cells = np.sort(rng.choice(n_cells, size=k, replace=False)) if k < n_cells else np.arange(k)
    sub = counts[:, cells].astype(np.float64) / float(n_observers)
    n = np.arange(1, m + 1, dtype=np.float64)[:, None]
    values = {
        "R": np.maximum.accumulate(sub, axis=0),
        "p_mean": np.cumsum(sub, axis=0) / n,
        "p_any": np.cumsum(sub > 0, axis=0) / n,
    }
    frames = []
    for name in MEASURES:
        v = values[name]
        frames.append(
            pd.DataFrame(
                {
                    "n": np.repeat(np.arange(1, m + 1, dtype=np.int64), k),
                    "measure": name,
                    "cell": np.tile(cells.astype(np.int64), m),
                    "value": v.ravel(),
                }
            )
        )
    return pd.concat(frames, ignore_index=True)
