"""Visibility risk over Monte Carlo members, and how it converges with their number.

In member ``m`` (of ``N``) of a region with ``n`` observers, each observer ``o`` that
has a line of sight to a cell detects the vehicle there with probability ``d_o`` (1
without a detection model, see :mod:`ugvplan.models.detection`). Per member and cell the
visibility stage gives ``n_detect_m = sum_o d_o`` (the expected number of observers
detecting; the number seeing, ``c_m``, without a detection model) and ``p_detect_m = 1 -
prod_o (1 - d_o)`` (the probability that at least one detects; ``[c_m > 0]`` without a
model). The measures (:data:`MEASURES`) are:

* ``R = max_m n_detect_m / n`` — the thesis' incident probability (a maximum: it can only
  grow as members are added, and on flat terrain it keeps growing long after N = 40);
* ``p_mean = mean_m n_detect_m / n`` — Fisher's probable viewshed, the expected share of
  observers detecting (a mean: it settles, with a standard error of at most
  ``0.5 / sqrt(N)``);
* ``p_any = mean_m p_detect_m`` — the probability that some observer detects the vehicle
  (without a detection model, the fraction of members in which some observer sees it);
* ``n_mean = mean_m n_detect_m`` — the expected number of observers detecting it (not a
  probability: in ``[0, n]``; ``n_mean = n · p_mean``).

The first three are probabilities in [0, 1] (:data:`PROBABILITY_MEASURES`). Always
``0 <= p_mean <= R <= 1`` and ``p_mean <= p_any <= 1`` (a member's chance that one of ``n``
observers detects is at least their mean chance ``n_detect_m / n``). ``R`` and ``p_any``
are not ordered.

:func:`aggregate_risk` (all members) and :func:`convergence` (members ``0..k-1`` for each
``k``) compute the measures with the same function, :func:`_measures`, from running
reductions over members; :class:`RiskAccumulator` does both for members added batch by
batch (the workflow's aggregation, with the memory of one batch).

Reference: ``docs/models/visibility.md``, Risk measures.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ugvplan.errors import InputError

#: Every risk measure, in table order.
MEASURES = ("R", "p_mean", "p_any", "n_mean")
#: The measures that are probabilities in [0, 1] (a planner's risk input).
PROBABILITY_MEASURES = ("R", "p_mean", "p_any")

# float32 storage of n_detect and p_detect may overshoot its bound by a rounding step.
_TOL = 1e-6


def _measures(
    frac_max: np.ndarray,
    frac_sum: np.ndarray,
    p_sum: np.ndarray,
    n: np.ndarray | int,
    n_observers: int,
) -> dict[str, np.ndarray]:
    """Every measure from reductions over ``n`` members (the one place for the formulas).

    Parameters
    ----------
    frac_max, frac_sum : ndarray
        Maximum and sum over the members of ``n_detect / n_observers``.
    p_sum : ndarray
        Sum over the members of ``p_detect``.
    n : int or ndarray
        Number of members reduced (broadcast against the sums).
    n_observers : int

    Returns
    -------
    dict of ndarray
        One array per name of :data:`MEASURES`.
    """
    p_mean = frac_sum / n
    return {
        "R": frac_max,
        "p_mean": p_mean,
        "p_any": p_sum / n,
        "n_mean": p_mean * float(n_observers),
    }


def _check(
    n_detect: np.ndarray, n_observers: int, p_detect: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """``(n_detect / n_observers, p_detect)`` as float64 (members, cells), validated."""
    nd = np.asarray(n_detect)
    if nd.ndim == 1:
        nd = nd[None, :]
    if nd.ndim != 2 or nd.shape[0] == 0:
        raise InputError(
            f"risk: n_detect must have shape (n_members, n_cells) with n_members >= 1, "
            f"got {nd.shape}"
        )
    if np.ndim(n_observers) != 0:
        raise InputError(
            f"risk: n_observers = an array of shape {np.shape(n_observers)}; it must be an "
            f"integer >= 1 (pass p_detect by keyword)"
        )
    if isinstance(n_observers, bool) or int(n_observers) != n_observers or n_observers < 1:
        raise InputError(
            f"risk: n_observers = {n_observers!r}; it must be an integer >= 1 "
            f"(pass p_detect by keyword)"
        )
    n_obs = int(n_observers)
    if nd.size and not np.isfinite(nd).all():
        raise InputError("risk: n_detect holds NaN or inf; every value must be in 0..n_observers")
    if nd.size and (nd.min() < 0 or nd.max() > n_obs * (1 + _TOL)):
        raise InputError(
            f"risk: observers_seeing / n_detect ranges {nd.min()}..{nd.max()}, outside "
            f"0..{n_obs} (n_observers)"
        )
    if p_detect is None:
        if nd.size and not np.issubdtype(nd.dtype, np.integer):
            raise InputError(
                "risk: n_detect is not an integer count; pass p_detect too (the probability "
                "that at least one observer detects)"
            )
        p = (nd > 0).astype(np.float64)
    else:
        p = np.asarray(p_detect, dtype=np.float64)
        if p.ndim == 1:
            p = p[None, :]
        if p.shape != nd.shape:
            raise InputError(f"risk: p_detect has shape {p.shape}, n_detect {nd.shape}")
        if p.size and not (np.isfinite(p).all() and p.min() >= 0 and p.max() <= 1 + _TOL):
            raise InputError(
                f"risk: p_detect ranges {np.nanmin(p)}..{np.nanmax(p)}; it must be in [0, 1]"
            )
    return nd.astype(np.float64) / float(n_obs), p


class RiskAccumulator:
    """The risk measures and their convergence over members added batch by batch.

    Holds the running reductions over members (maximum and sums per cell) and the
    sampled cells' per-member values, so a workflow aggregates any number of members
    with the memory of one batch. Members are reduced one at a time in the order they are
    added, so the result does not depend on how they are split into batches.

    Parameters
    ----------
    n_cells : int
    n_observers : int
        Number of observers per member.
    n_sample : int, default 200
        Cells sampled for :meth:`convergence` (without replacement; all cells if fewer).
    seed : int, default 0
        Seed of the sample.
    """

    def __init__(self, n_cells: int, n_observers: int, n_sample: int = 200, seed: int = 0) -> None:
        self.n_cells = int(n_cells)
        self.n_observers = n_observers
        rng = np.random.default_rng(seed)
        k = min(int(n_sample), self.n_cells)
        self.sample = (
            np.sort(rng.choice(self.n_cells, size=k, replace=False))
            if k < self.n_cells
            else np.arange(k)
        )
        self.frac_max = np.zeros(self.n_cells)
        self.frac_sum = np.zeros(self.n_cells)
        self.p_sum = np.zeros(self.n_cells)
        self.n_members = 0
        self._sub_frac: list[np.ndarray] = []
        self._sub_p: list[np.ndarray] = []

    def add(self, n_detect: np.ndarray, p_detect: np.ndarray | None = None) -> None:
        """Add members: ``n_detect`` (and ``p_detect``) of shape (members, n_cells), as in
        :func:`aggregate_risk`.

        Raises
        ------
        InputError
            Values out of range (see :func:`aggregate_risk`) or another number of cells.
        """
        frac, p = _check(n_detect, self.n_observers, p_detect)
        if frac.shape[1] != self.n_cells:
            raise InputError(
                f"risk: members with {frac.shape[1]} cells added to an aggregate of "
                f"{self.n_cells} cells; every member must cover the same cells"
            )
        for j in range(frac.shape[0]):
            np.maximum(self.frac_max, frac[j], out=self.frac_max)
            self.frac_sum += frac[j]
            self.p_sum += p[j]
        self.n_members += frac.shape[0]
        self._sub_frac.append(frac[:, self.sample])
        self._sub_p.append(p[:, self.sample])

    def risk(self) -> pd.DataFrame:
        """The measures per cell over every member added (see :func:`aggregate_risk`)."""
        if self.n_members == 0:
            raise InputError("risk: no member added")
        values = _measures(
            self.frac_max, self.frac_sum, self.p_sum, self.n_members, self.n_observers
        )
        return pd.DataFrame(
            {
                "cell": np.arange(self.n_cells, dtype=np.int64),
                **{name: values[name] for name in MEASURES},
                "n_members": np.full(self.n_cells, self.n_members, dtype=np.int64),
            }
        )

    def convergence(self) -> pd.DataFrame:
        """Each measure of the sampled cells against the number of members used (see
        :func:`convergence`)."""
        if self.n_members == 0:
            raise InputError("risk: no member added")
        m, k, cells = self.n_members, self.sample.size, self.sample
        sub = np.concatenate(self._sub_frac)
        n = np.arange(1, m + 1, dtype=np.float64)[:, None]
        values = _measures(
            np.maximum.accumulate(sub, axis=0),
            np.cumsum(sub, axis=0),
            np.cumsum(np.concatenate(self._sub_p), axis=0),
            n,
            self.n_observers,
        )
        frames = []
        for name in MEASURES:
            frames.append(
                pd.DataFrame(
                    {
                        "n": np.repeat(np.arange(1, m + 1, dtype=np.int64), k),
                        "measure": name,
                        "cell": np.tile(cells.astype(np.int64), m),
                        "value": values[name].ravel(),
                    }
                )
            )
        return pd.concat(frames, ignore_index=True)


def _accumulate(
    n_detect: np.ndarray,
    n_observers: int,
    p_detect: np.ndarray | None,
    n_sample: int = 200,
    seed: int = 0,
) -> RiskAccumulator:
    nd = np.asarray(n_detect)
    n_cells = nd.shape[-1] if nd.ndim in (1, 2) else 0
    acc = RiskAccumulator(n_cells, n_observers, n_sample, seed)
    acc.add(nd, p_detect)
    return acc


def aggregate_risk(
    n_detect: np.ndarray, n_observers: int, *, p_detect: np.ndarray | None = None
) -> pd.DataFrame:
    """Aggregate per-member detection over members into risk per cell.

    Parameters
    ----------
    n_detect : ndarray, shape (n_members, n_cells)
        ``n_detect`` of each cell in each member (the expected number of observers
        detecting), or the integer ``observers_seeing`` counts without a detection model.
    n_observers : int
        Number of observers per member.
    p_detect : ndarray, shape (n_members, n_cells), optional
        Keyword only. Probability that at least one observer detects the cell in each
        member. Omitted:
        ``n_detect`` must be integer counts and ``p_detect = [counts > 0]``, which gives
        exactly the measures of the plain line-of-sight count.

    Returns
    -------
    pandas.DataFrame
        Columns ``cell``, ``R``, ``p_mean``, ``p_any``, ``n_mean`` (float64, see the module
        doc), ``n_members`` (int).

    Raises
    ------
    InputError
        Bad shapes, ``n_observers < 1``, ``n_detect`` outside ``0..n_observers``,
        ``p_detect`` outside [0, 1], non-integer ``n_detect`` without ``p_detect``.
    """
    return _accumulate(n_detect, n_observers, p_detect).risk()


def convergence(
    n_detect: np.ndarray,
    n_observers: int,
    n_sample: int = 200,
    seed: int = 0,
    *,
    p_detect: np.ndarray | None = None,
) -> pd.DataFrame:
    """Each risk measure of sampled cells against the number of members used.

    The value at ``n`` uses members ``0..n-1`` (members are added in order, as the
    workflow adds them); at ``n = N`` it equals :func:`aggregate_risk`.

    Parameters
    ----------
    n_detect : ndarray, shape (n_members, n_cells)
    n_observers : int
    n_sample : int, default 200
        Cells sampled (without replacement; all cells if fewer).
    seed : int, default 0
        Seed of the sample.
    p_detect : ndarray, optional
        As in :func:`aggregate_risk` (keyword only).

    Returns
    -------
    pandas.DataFrame
        Long table with columns ``n`` (1..N), ``measure`` (each of :data:`MEASURES`),
        ``cell``, ``value``.
    """
    return _accumulate(n_detect, n_observers, p_detect, n_sample, seed).convergence()


def accumulate_batches(
    visibility: Sequence[str | Path],
    draws: Sequence[str | Path],
    n_cells: int | None = None,
) -> tuple[RiskAccumulator, np.ndarray]:
    """Reduce the visibility tables of a region's member batches, one batch at a time
    (the memory of one batch, whatever the number of members).

    Parameters
    ----------
    visibility : sequence of path
        ``members/b<k>/visibility.parquet`` in member order (columns ``member``, ``cell``,
        ``n_detect``, ``p_detect``).
    draws : sequence of path
        ``members/b<k>/observers.parquet``: the observers each member drew.
    n_cells : int, optional
        The graph's number of cells: each batch holds one row per member and cell
        (default: the cells of the first batch).

    Returns
    -------
    RiskAccumulator
        Holding every member.
    ndarray
        The cell ids, in the accumulator's column order.

    Raises
    ------
    InputError
        A batch file that is not a Parquet file, lacks a column, or holds another number
        of rows than its members times the graph's cells; batches drawn with different
        observer settings, out of member order, or covering other cells (naming the file;
        the fix is to delete it, or the members folder, and re-run).
    """
    from ugvplan.io.files import RERUN, read_table

    frames = [read_table(f, require=["member"]) for f in draws]
    all_draws = pd.concat(frames, ignore_index=True)
    per_member = all_draws.groupby("member").size()
    if per_member.nunique() != 1:
        raise InputError(
            f"{', '.join(map(str, draws))}: the members drew different numbers of observers "
            f"({per_member.to_dict()}), so the batches come from different observer "
            "settings; delete the region's members folder and run the workflow again"
        )
    n_obs = int(per_member.iloc[0])
    acc: RiskAccumulator | None = None
    cells = np.empty(0, dtype=np.int64)
    last = -1
    for path, drawn in zip(visibility, frames, strict=True):
        vis = read_table(path, ["member", "cell", "n_detect", "p_detect"])
        members = np.unique(vis["member"].to_numpy())
        if len(drawn) and not np.array_equal(members, np.unique(drawn["member"].to_numpy())):
            raise InputError(
                f"{path}: members {members.tolist()}, but the observers file beside it drew "
                f"for members {np.unique(drawn['member'].to_numpy()).tolist()}; {RERUN}"
            )
        if n_cells is not None:
            n, whose = n_cells, "the graph's "
        elif acc is not None:
            n, whose = cells.size, "the first batch's "
        else:
            n, whose = int(vis["cell"].nunique()), ""
        k = members.size
        if len(vis) != k * n:
            raise InputError(
                f"{path}: {len(vis):,} rows, {k} members × {whose}{n:,} cells need "
                f"{k * n:,}; {RERUN}"
            )
        try:
            n_detect = vis.pivot(index="member", columns="cell", values="n_detect").sort_index()
            p_detect = vis.pivot(index="member", columns="cell", values="p_detect").sort_index()
        except ValueError as exc:  # a (member, cell) pair given twice
            raise InputError(f"{path}: a member has a cell twice ({exc}); {RERUN}") from exc
        del vis
        if n_detect.index.min() <= last:
            raise InputError(
                f"{path}: members {n_detect.index.min()}..{n_detect.index.max()} come after "
                f"member {last}; the batches must be given in member order"
            )
        last = int(n_detect.index.max())
        if acc is None:
            cells = n_detect.columns.to_numpy()
            acc = RiskAccumulator(cells.size, n_obs)
        elif not (
            n_detect.columns.size == cells.size and (n_detect.columns.to_numpy() == cells).all()
        ):
            raise InputError(
                f"{path}: its members cover other cells than the first batch's; delete the "
                "region's members folder and run the workflow again"
            )
        acc.add(n_detect.to_numpy(), p_detect=p_detect.to_numpy())
    if acc is None:
        raise InputError("no visibility batch given; run the workflow's visibility jobs first")
    return acc, cells


def write_risk(
    visibility: Sequence[str | Path],
    draws: Sequence[str | Path],
    risk_path: str | Path,
    convergence_path: str | Path,
    n_cells: int | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame, RiskAccumulator]:
    """Aggregate the member batches (:func:`accumulate_batches`, ``n_cells`` the graph's
    cells) and write the risk per cell and the convergence table; returns both tables and
    the accumulator."""
    from ugvplan.io.files import write_table

    acc, cells = accumulate_batches(visibility, draws, n_cells)
    risk = acc.risk()
    risk["cell"] = cells
    write_table(risk, risk_path)
    conv = acc.convergence()
    write_table(conv, convergence_path)
    return risk, conv, acc
