"""The modified Hyperstar algorithm: risk-averse hyperpaths with an A*-style heuristic.

The engine implements the algorithm of ``docs/models/hyperstar.md`` (the thesis' algorithm box
corrected, see its section "Corrections to the thesis' algorithm"): a backward label
setting from the destination (Spiess & Florian 1989 with Bell's 2009 heuristic and early stop)
followed by a loading pass that gives each link its proportion of link preference ``P`` and
each node its probability ``y``. The link preference that replaces the frequency of
Spiess & Florian is

.. math::  F_a = (1 - R_a)^{w_{risk}} / D_a^{w_{delay}}

(``w_risk = w_delay = 1`` is the thesis' ``(1 - R) / D``).

Two entry points:

* :func:`hyperstar` — one query on numpy arrays (validates, builds the graph, runs).
* :class:`HyperstarGraph` — validate and build once, then :meth:`HyperstarGraph.run` many
  queries; each query touches (and resets) only the nodes it labels, so an origin close to
  the destination costs little however large the network is.

:meth:`HyperstarGraph.repair` answers a query after some links changed from the final labels
of a previous one that the change cannot reach (a vehicle's re-plans), exactly.
:func:`hyperpath_frame` is a thin wrapper that takes a :class:`pandas.DataFrame` whose node
ids are any hashable labels. The numba kernels are ``_hyperstar_kernel`` and
``_hyperstar_repair_kernel`` in :mod:`ugvplan.engine.kernels` (they share the label setting
and the loading pass, and the heap helpers with :mod:`ugvplan.engine.shortest`).

Decisions (see ``docs/models/hyperstar.md``, Edge cases):

* A link ``a = (i, j)`` is accepted when ``u_i > u_j + c_a`` (strictly) or when ``u_i`` is
  still infinite. Ties are therefore rejected: this keeps the hyperpath acyclic even with
  zero-cost links, so ``C = 0`` is allowed. The expected cost ``u`` is the same as with
  ``>=``; only the split at an exactly tied node can differ.
* ``C`` must be finite and ``>= 0``: an impassable link is dropped by the caller or given
  ``R = 1`` or ``D = inf`` (both give ``F = 0``: the link is never used).
* ``D = 0`` (``F = inf``) is the exact limit: ``u_i = u_j + c_a``, ``f_i = inf``; the node's
  earlier accepted links drop out of the hyperpath (``accepted`` is cleared, ``P = 0``) and
  later ones are rejected.
"""

from __future__ import annotations

import copy
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from ugvplan.engine import index_dtype, search_floats
from ugvplan.engine.kernels import (
    _hyperstar_kernel,
    _hyperstar_repair_kernel,
    _reuse_bound_kernel,
)
from ugvplan.engine.shortest import grouped_positions
from ugvplan.errors import InputError

__all__ = [
    "HyperpathResult",
    "HyperstarGraph",
    "SearchMemory",
    "hyperpath_frame",
    "hyperstar",
    "link_preference",
]

_INF = np.inf


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HyperpathResult:
    """The hyperpath from one origin to one destination.

    Attributes
    ----------
    status : str
        ``"ok"``, or ``"unreachable"`` when the origin has no usable path to the destination.
    origin_cost : float
        ``u[origin]``, the expected cost of the optimal strategy; ``inf`` when unreachable.
    u : numpy.ndarray
        float64 per node: the label (expected cost to the destination). Exact for every node
        with ``y > 0``, and without a heuristic for every node with ``u <= origin_cost``;
        nodes the early stop (or the heuristic) did not settle keep an upper bound or ``inf``.
    y : numpy.ndarray
        float64 per node: probability of passing the node (1 at the origin and the
        destination when reachable; all 0 when unreachable).
    accepted : numpy.ndarray
        bool per link: the link is in the hyperpath set ``H`` of its tail node. Many accepted
        links carry ``P = 0`` (their tail is not reached from the origin).
    P : numpy.ndarray
        float64 per link: proportion of link preference (probability of using the link);
        0 everywhere when unreachable.
    F : numpy.ndarray
        float64 per link: the link preference used (read-only, shared with the graph).
    route_nodes : numpy.ndarray
        int64 node indices of the most-preferred route, origin to destination (from each node
        the out-link with the largest ``P``; ties go to the smaller link index). Empty when
        unreachable.
    route_links : numpy.ndarray
        int64 link indices of that route.
    links_scanned : int
        Number of links the label-setting pass scanned (the work measure).
    search : SearchMemory or None
        What :meth:`HyperstarGraph.repair` needs to reuse this query's labels; kept when
        the query asked for it (``keep_search``).
    """

    status: str
    origin_cost: float
    u: np.ndarray
    y: np.ndarray
    accepted: np.ndarray
    P: np.ndarray
    F: np.ndarray
    route_nodes: np.ndarray
    route_links: np.ndarray
    links_scanned: int
    search: SearchMemory | None = None


@dataclass(frozen=True)
class SearchMemory:
    """The part of a query that a later query on the same graph can reuse
    (:meth:`HyperstarGraph.repair`).

    Attributes
    ----------
    destination : int
        The query's destination.
    u : numpy.ndarray
        Its labels (the result's array, not a copy).
    final : numpy.ndarray
        bool per node: its label ``u`` is final (the Spiess–Florian label on the query's
        costs): ``u + h`` is below the least key the label setting left on its heap
        (every link of a smaller key was scanned; ``h`` the query's heuristic).
    accepted_order : numpy.ndarray
        The links accepted by the label-setting pass, in the order of acceptance (before
        the loading pass drops the links of a node with a ``D = 0`` link).
    """

    destination: int
    u: np.ndarray
    final: np.ndarray
    accepted_order: np.ndarray


# --------------------------------------------------------------------------------------------
# Link preference and validation
# --------------------------------------------------------------------------------------------


def _check_weight(name: str, w: float) -> float:
    w = float(w)
    if not np.isfinite(w) or w < 0:
        raise InputError(f"{name} = {w!r} must be a finite number >= 0")
    return w


def link_preference(
    R: npt.ArrayLike,
    D: npt.ArrayLike,
    w_risk: float = 1.0,
    w_delay: float = 1.0,
    delay_ref: float = 1.0,
) -> np.ndarray | float:
    """Return the link preference ``F = (1 - R)^w_risk / (D_ref · (D / D_ref)^w_delay)``.

    ``1 / F`` is the link's "waiting" term of the Spiess–Florian objective, which is added
    to costs: it must be a time. With ``w_delay = 1`` it is ``D / (1 - R)^w_risk`` whatever
    ``delay_ref``; with another exponent the reference delay ``D_ref`` (in the costs' unit)
    keeps it a time, so that expressing every C, D and ``D_ref`` in another unit gives the
    same hyperpath and scales every label by the same factor.

    Parameters
    ----------
    R : array_like
        Visibility risk per link, in ``[0, 1]``.
    D : array_like
        Maximum delay per link, ``>= 0``; ``inf`` marks an impassable link.
    w_risk, w_delay : float, optional
        Finite weights ``>= 0`` (1 and 1 give the thesis' ``(1 - R) / D``).
    delay_ref : float, optional
        Reference delay ``D_ref > 0`` in the unit of ``D`` (1: one second when costs are in
        seconds). No effect when ``w_delay = 1``.

    Returns
    -------
    numpy.ndarray
        float64 per link. ``F = 0`` where ``R = 1`` or ``D = inf`` (the link is never used,
        whatever the weights); ``F = inf`` where ``D = 0`` and ``R < 1`` when
        ``w_delay > 0`` (with ``w_delay = 0`` the delay is ignored and ``D = 0`` is not
        special).

    Notes
    -----
    No validation of the ranges is done here; :func:`hyperstar` validates its inputs.
    """
    w_risk = _check_weight("w_risk", w_risk)
    w_delay = _check_weight("w_delay", w_delay)
    delay_ref = float(delay_ref)
    if not (np.isfinite(delay_ref) and delay_ref > 0):
        raise InputError(f"delay_ref = {delay_ref!r} must be a finite number > 0")
    R = np.asarray(R, dtype=np.float64)
    D = np.asarray(D, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore", under="ignore"):
        num = np.power(1.0 - R, w_risk)
        den = (
            np.power(D, w_delay) if w_delay == 1.0 else delay_ref * np.power(D / delay_ref, w_delay)
        )
        F = num / den
    F = np.asarray(F, dtype=np.float64)
    if F.ndim == 0:
        F = F.reshape(1)
        out_scalar = True
    else:
        out_scalar = False
    out: np.ndarray = F.copy()
    out[np.broadcast_to(D == _INF, out.shape)] = 0.0
    out[np.broadcast_to(R >= 1.0, out.shape)] = 0.0
    if out_scalar:
        return float(out[0])
    return out


def _link_name(k: int, tail: np.ndarray, head: np.ndarray, labels: Sequence[Any] | None) -> str:
    if labels is None:
        return f"link {k} ({tail[k]} -> {head[k]})"
    return f"link {k} ({labels[tail[k]]!r} -> {labels[head[k]]!r})"


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _as_float_array(name: str, x: npt.ArrayLike, m: int) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric ({exc})") from None
    if a.ndim != 1 or a.shape[0] != m:
        raise InputError(f"{name} must be a 1-D array with one value per link ({m})")
    return a


def _validate_links(
    tail: npt.ArrayLike,
    head: npt.ArrayLike,
    C: npt.ArrayLike,
    R: npt.ArrayLike,
    D: npt.ArrayLike,
    n_nodes: int | None,
    labels: Sequence[Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Validate and convert the link arrays; raise :class:`InputError` naming the link."""
    tail_a = np.asarray(tail)
    head_a = np.asarray(head)
    if tail_a.ndim != 1 or head_a.ndim != 1 or tail_a.shape != head_a.shape:
        raise InputError("tail and head must be 1-D arrays of the same length")
    m = tail_a.shape[0]
    for name, a in (("tail", tail_a), ("head", head_a)):
        if a.dtype.kind not in "iu":
            if a.dtype.kind == "f" and m and np.all(np.isfinite(a)) and np.all(a == np.round(a)):
                continue
            if m:
                raise InputError(f"{name} must hold integer node indices 0..n_nodes-1")
    tail_i = tail_a.astype(np.int64)
    head_i = head_a.astype(np.int64)
    if n_nodes is None:
        n_nodes = int(max(tail_i.max(initial=-1), head_i.max(initial=-1)) + 1)
    n_nodes = int(n_nodes)
    for name, a in (("tail", tail_i), ("head", head_i)):
        bad = (a < 0) | (a >= n_nodes)
        if bad.any():
            k = _first_bad(bad)
            raise InputError(f"link {k}: {name} = {a[k]} is not a node index in 0..{n_nodes - 1}")
    C_a = _as_float_array("C", C, m)
    R_a = _as_float_array("R", R, m)
    D_a = _as_float_array("D", D, m)
    checks = (
        (np.isnan(C_a), "C is NaN", C_a),
        (np.isnan(R_a), "R is NaN", R_a),
        (np.isnan(D_a), "D is NaN", D_a),
        (C_a < 0, "C = {v} is negative", C_a),
        (
            np.isinf(C_a),
            "C = {v} is not finite (drop impassable links or set R = 1 or D = inf)",
            C_a,
        ),
        ((R_a < 0) | (R_a > 1), "R = {v} is outside [0, 1]", R_a),
        (D_a < 0, "D = {v} is negative", D_a),
    )
    for mask, msg, vals in checks:
        if mask.any():
            k = _first_bad(mask)
            name = _link_name(k, tail_i, head_i, labels)
            raise InputError(f"{name}: " + msg.format(v=vals[k]))
    return tail_i, head_i, C_a, R_a, D_a, n_nodes


# --------------------------------------------------------------------------------------------
# Graph and queries
# --------------------------------------------------------------------------------------------


class _Workspace:
    """The arrays a query works in: per node, and per usable link (``order``, ``sk``,
    ``hlist``). On entry to a query ``f = 0``, ``state = 0``, ``pos = -1``, ``best = -1``
    and ``frozen = False`` everywhere, and the kernel restores that for the nodes it
    touched; the link-sized arrays are written for a node before they are read, so their
    content between queries does not matter: one workspace can serve several graphs
    (:meth:`HyperstarGraph.share_workspace`)."""

    def __init__(self, n: int, m: int, mu: int, idx: np.dtype) -> None:
        self.idx = idx
        self._links(mu)
        # positions narrow where they fit (int32 below 2³¹): per node, on a big graph
        # tens of megabytes less per workspace (one per evaluation thread)
        node = index_dtype(n + 1)
        link = index_dtype(max(m, mu) + 1)
        self.f = np.zeros(n, dtype=np.float64)
        self.ptr = np.zeros(n, dtype=link)
        self.state = np.zeros(n, dtype=np.int8)
        self.hn = np.zeros(n, dtype=node)
        self.hk = np.zeros(n, dtype=np.float64)
        self.pos = np.full(n, -1, dtype=node)
        self.touched = np.zeros(n, dtype=node)
        self.best = np.full(n, -1, dtype=link)
        self.frozen = np.zeros(n, dtype=np.bool_)
        self.route_nodes = np.zeros(n + 1, dtype=node)
        self.route_links = np.zeros(n + 1, dtype=link)
        self.zero_h = np.zeros(n, dtype=np.float64)
        self.no_block = np.zeros(1, dtype=np.bool_)

    def _links(self, mu: int) -> None:
        self.mu = mu
        self.order = np.zeros(mu, dtype=self.idx)
        self.sk = np.zeros(mu, dtype=np.float64)
        self.hlist = np.zeros(max(mu, 1), dtype=self.idx)

    def fit(self, mu: int) -> None:
        """Grow the link-sized arrays to ``mu`` links (their content is not kept)."""
        if mu > self.mu:
            self._links(mu)


class HyperstarGraph:
    """A validated network ready for many Hyperstar queries.

    Parameters
    ----------
    tail, head : array_like of int
        Node indices ``0 .. n_nodes - 1`` of each directed link ``(tail, head)``.
    C : array_like of float
        Undelayed cost per link, finite and ``>= 0``.
    R : array_like of float
        Visibility risk per link in ``[0, 1]``.
    D : array_like of float
        Maximum delay per link, ``>= 0``; ``inf`` allowed (the link is never used).
    n_nodes : int, optional
        Number of nodes; default ``max(tail, head) + 1``.
    w_risk, w_delay, delay_ref : float, optional
        Weights and reference delay of the link preference, see :func:`link_preference`.
    node_labels : sequence, optional
        Labels used in error messages instead of node indices.

    Raises
    ------
    ugvplan.errors.InputError
        A ``ValueError`` naming the first offending link: NaN, ``C < 0`` or ``C = inf``,
        ``R`` outside ``[0, 1]``, ``D < 0``, a node index out of range.

    Notes
    -----
    Links with ``F = 0`` (``R = 1`` or ``D = inf``) are left out of the search structure.
    :meth:`from_preference` builds the graph from a link preference computed elsewhere
    (the terrain planner's). The instance keeps a workspace that each :meth:`run` restores
    for the nodes it touched: it is not safe to share one instance between threads.
    """

    def __init__(
        self,
        tail: npt.ArrayLike,
        head: npt.ArrayLike,
        C: npt.ArrayLike,
        R: npt.ArrayLike,
        D: npt.ArrayLike,
        n_nodes: int | None = None,
        w_risk: float = 1.0,
        w_delay: float = 1.0,
        node_labels: Sequence[Any] | None = None,
        delay_ref: float = 1.0,
    ) -> None:
        t, hd, c, r, d, n = _validate_links(tail, head, C, R, D, n_nodes, node_labels)
        self.R: np.ndarray | None = r
        self.D: np.ndarray | None = d
        self.w_risk = _check_weight("w_risk", w_risk)
        self.w_delay = _check_weight("w_delay", w_delay)
        F = link_preference(r, d, self.w_risk, self.w_delay, delay_ref)
        self._setup(t, hd, c, F, n, node_labels)

    @classmethod
    def from_preference(
        cls,
        tail: npt.ArrayLike,
        head: npt.ArrayLike,
        C: npt.ArrayLike,
        F: npt.ArrayLike,
        n_nodes: int,
        share_with: HyperstarGraph | None = None,
    ) -> HyperstarGraph:
        """A graph from costs and a link preference given directly.

        Parameters
        ----------
        tail, head : ndarray of int
            Node indices (int32 is kept as is: no copy for large graphs).
        C : ndarray of float
            Cost per link, finite and ``>= 0`` (float32 is kept as is, see
            :func:`ugvplan.engine.search_floats`).
        F : ndarray of float
            Link preference per link, ``>= 0``; ``0`` = never used, ``inf`` = no waiting.
        n_nodes : int
        share_with : HyperstarGraph, optional
            Run in that graph's workspace (:meth:`share_workspace`) instead of one's own.

        Raises
        ------
        ugvplan.errors.InputError
            Naming the first offending link.
        """
        tail = np.ascontiguousarray(tail)
        head = np.ascontiguousarray(head)
        m = tail.shape[0]
        if tail.ndim != 1 or head.shape != tail.shape or tail.dtype.kind not in "iu":
            raise InputError("tail and head must be 1-D integer arrays of the same length")
        for name, a in (("tail", tail), ("head", head)):
            if m and (a.min() < 0 or a.max() >= n_nodes):
                k = _first_bad((a < 0) | (a >= n_nodes))
                raise InputError(f"link {k}: {name} = {a[k]} is not a node in 0..{n_nodes - 1}")
        c = search_floats(C)  # float32 costs kept as they are: the same labels
        f = np.ascontiguousarray(F, dtype=np.float64)
        for name, a, bad in (
            ("C", c, ~np.isfinite(c) | (c < 0)),
            ("F", f, np.isnan(f) | (f < 0)),
        ):
            if a.shape != (m,):
                raise InputError(f"{name} must have one value per link ({m})")
            if bad.any():
                k = _first_bad(bad)
                raise InputError(f"{_link_name(k, tail, head, None)}: {name} = {a[k]!r} is invalid")
        g = cls.__new__(cls)
        g.R = None
        g.D = None
        g.w_risk = g.w_delay = float("nan")
        g._setup(tail, head, c, f, int(n_nodes), None, share_with)
        return g

    def _setup(
        self,
        t: np.ndarray,
        hd: np.ndarray,
        c: np.ndarray,
        F: npt.ArrayLike,
        n: int,
        node_labels: Sequence[Any] | None,
        share_with: HyperstarGraph | None = None,
    ) -> None:
        self.n_nodes: int = n
        self.n_links: int = int(t.shape[0])
        self.tail: np.ndarray = t
        self.head: np.ndarray = hd
        self.C: np.ndarray = c
        F = np.ascontiguousarray(F, dtype=np.float64)
        F.setflags(write=False)
        self.F: np.ndarray = F
        # CSC over the usable links: in-links of each node, by increasing link index
        self._in_idx, self._in_ptr = grouped_positions(hd, n, where=F > 0)
        self._labels = node_labels
        self.searchable = True
        if share_with is None:
            self._new_workspace()
        else:
            self.share_workspace(share_with)

    def _new_workspace(self) -> None:
        """The arrays each query works in (reset per touched node by the kernel)."""
        self._check_searchable()
        self._ws = _Workspace(self.n_nodes, self.n_links, self._in_idx.shape[0], self._in_idx.dtype)

    def release_search(self) -> None:
        """Drop the search structure and the workspace, keeping the links, costs ``C`` and
        preference ``F``: for a graph that will not be queried again (a plan about to be
        written; on 44 M links about 1.5 GB). A query afterwards raises."""
        self._in_idx = np.zeros(0, self._in_idx.dtype)
        self._in_ptr = np.zeros(1, self._in_ptr.dtype)
        self._ws = _Workspace(0, 0, 0, self._in_idx.dtype)
        self.searchable = False

    def _check_searchable(self) -> None:
        if not self.searchable:
            raise RuntimeError(
                "this Hyperstar graph's search structure was released (release_search); "
                "build the graph again to query it"
            )

    def share_workspace(self, other: HyperstarGraph) -> None:
        """Run this graph's queries in ``other``'s workspace from now on.

        For graphs of the same nodes and links that one thread queries one after the other
        (a planner's soil states): a query leaves the workspace as it found it, and its
        link-sized arrays are rewritten for every node it labels before they are read, so
        the results are exactly those of a workspace of one's own, for one workspace's
        memory. The shared arrays grow to fit both graphs' usable links.

        Raises
        ------
        ugvplan.errors.InputError
            ``other`` has other nodes or links.
        """
        if other.n_nodes != self.n_nodes or other.n_links != self.n_links:
            raise InputError("share_workspace: the graphs must have the same nodes and links")
        other._check_searchable()
        other._ws.fit(self._in_idx.shape[0])
        self._ws = other._ws

    def with_costs(self, C: npt.ArrayLike) -> HyperstarGraph:
        """The same links, preference, search structure and workspace with the costs
        ``C`` (finite, ``>= 0``): another weighing of the same arcs (a trade-off weight),
        queried in the same thread as this graph, for the memory of one cost array.

        Raises
        ------
        ugvplan.errors.InputError
            Naming the first offending link.
        """
        g = copy.copy(self)
        g.C = self._checked_costs(C, "C")
        return g

    def _checked_costs(self, costs: npt.ArrayLike, name: str) -> np.ndarray:
        """``costs`` as float (float32 kept, see :func:`ugvplan.engine.search_floats`), one
        finite value ``>= 0`` per link; else an error naming the first offending link as
        ``name``."""
        c = search_floats(costs)
        if c.shape != (self.n_links,):
            raise InputError(f"{name} must have one value per link ({self.n_links})")
        bad = ~np.isfinite(c) | (c < 0)
        if bad.any():
            k = _first_bad(bad)
            where = _link_name(k, self.tail, self.head, self._labels)
            raise InputError(
                f"{where}: {name} = {float(c[k])!r} is invalid (give a finite cost >= 0)"
            )
        return c

    def clone(self) -> HyperstarGraph:
        """A graph sharing this one's (read-only) links and search structure with a
        workspace of its own, for queries in another thread."""
        g = copy.copy(self)
        g._new_workspace()
        return g

    def _node(self, name: str, v: Any) -> int:
        try:
            iv = int(v)
        except (TypeError, ValueError):
            raise InputError(f"{name} = {v!r} is not a node index") from None
        if iv != v or not 0 <= iv < self.n_nodes:
            raise InputError(f"{name} = {v!r} is not a node index in 0..{self.n_nodes - 1}")
        return iv

    def undelayed_distance(self, origin: int) -> np.ndarray:
        """Return the exact undelayed cost from ``origin`` to every node over the usable links.

        Computed with :func:`scipy.sparse.csgraph.dijkstra` (parallel links keep their
        smallest ``C``; zero costs are kept as edges). It is a consistent lower bound, so it
        is a valid heuristic; nodes the origin cannot reach get the largest finite distance
        (any value is a bound there) so that the result is finite.

        Parameters
        ----------
        origin : int
            Node index.

        Returns
        -------
        numpy.ndarray
            float64 per node, 0 at the origin.
        """
        import scipy.sparse as sp
        from scipy.sparse.csgraph import dijkstra

        o = self._node("origin", origin)
        use = self.F > 0
        t, hd, c = self.tail[use], self.head[use], self.C[use].astype(np.float64)
        order = np.lexsort((c, hd, t))
        t, hd, c = t[order], hd[order], c[order]
        first = np.ones(t.size, dtype=bool)
        first[1:] = (t[1:] != t[:-1]) | (hd[1:] != hd[:-1])
        n = self.n_nodes
        graph = sp.csr_matrix((c[first], (t[first], hd[first])), shape=(n, n))
        # c has dtype Any here, and scipy-stubs match only matrices of a known dtype
        dist: np.ndarray = dijkstra(graph, directed=True, indices=o)  # type: ignore[call-overload]
        finite = np.isfinite(dist)
        dist[~finite] = dist[finite].max() if finite.any() else 0.0
        dist[o] = 0.0
        return dist

    def _heuristic(self, heuristic: npt.ArrayLike | str | None, origin: int) -> np.ndarray:
        if heuristic is None:
            return self._ws.zero_h
        if isinstance(heuristic, str):
            if heuristic == "none":
                return self._ws.zero_h
            if heuristic == "dijkstra":
                return self.undelayed_distance(origin)
            raise InputError(f"heuristic {heuristic!r}: use an array, None, 'none' or 'dijkstra'")
        h = np.ascontiguousarray(heuristic, dtype=np.float64)
        if h.shape != (self.n_nodes,):
            raise InputError(f"heuristic must have one value per node ({self.n_nodes})")
        bad = ~np.isfinite(h) | (h < 0)
        if bad.any():
            k = _first_bad(bad)
            raise InputError(f"heuristic[{k}] = {h[k]!r} must be finite and >= 0")
        if h[origin] != 0.0:
            raise InputError(
                f"heuristic[origin] = {h[origin]!r}: a lower bound of the cost from the origin "
                "must be 0 at the origin"
            )
        return h

    def run(
        self,
        origin: int,
        destination: int,
        heuristic: npt.ArrayLike | str | None = None,
        costs: np.ndarray | None = None,
        blocked: np.ndarray | None = None,
        keep_search: bool = False,
    ) -> HyperpathResult:
        """Compute the hyperpath from ``origin`` to ``destination``.

        Parameters
        ----------
        origin, destination : int
            Node indices.
        heuristic : array_like of float or str, optional
            Per node, a lower bound of the UNDELAYED cost from the origin to the node, finite,
            ``>= 0``, 0 at the origin and consistent (``h[head] <= h[tail] + C`` on every link;
            the caller's responsibility). ``None`` or ``"none"`` means 0 everywhere (plain
            Spiess–Florian with Bell's early stop); ``"dijkstra"`` computes the exact bound
            with :meth:`undelayed_distance` (costs one Dijkstra, so it pays only when the
            graph is reused for many queries from one origin or the search is large). The
            heuristic changes no result, only the work.
        costs : ndarray of float, optional
            Costs per link for this query instead of the graph's ``C`` (finite, ``>= 0``;
            the heuristic must bound these costs), e.g. one value of a trade-off sweep.
        blocked : ndarray of bool, optional
            Links to leave out of this query (e.g. maneuvers found blocked).
        keep_search : bool, optional
            Keep what :meth:`repair` needs to reuse this query's labels in the result's
            ``search`` (a bool per node and the accepted links).

        Returns
        -------
        HyperpathResult
        """
        o = self._node("origin", origin)
        d = self._node("destination", destination)
        return self._query(o, d, heuristic, costs, blocked, keep_search)

    def reuse_bound(
        self,
        previous: SearchMemory,
        changed: np.ndarray,
        cost_floor: np.ndarray,
        label_floor: np.ndarray,
    ) -> float:
        """The label below which a :meth:`repair` after a change may keep the labels of
        the search ``previous``: the least of ``ĉ_a + û_head`` over the changed links.

        A label ``u_i`` of the Spiess–Florian label setting depends only on the links
        whose ``c_a + u_head`` is below ``u_i``. With ``m`` the least of ``c_a + u_head``
        over the changed links (``c_a`` the least of its old and new cost, ``u_head`` its
        final label or a lower bound of it), every label below ``m`` is the same before
        and after the change, and so are its node's accepted links
        (``docs/models/hyperstar.md``, Re-planning that reuses its labels). Call it on
        each part of a change and take the least.

        Parameters
        ----------
        previous : SearchMemory
            The ``search`` of a query on this graph (same link preferences) run with
            ``keep_search`` (or of a repair).
        changed : ndarray of int
            Links whose cost or blocking differs between ``previous``'s query and the
            next (repeats allowed). A link left out makes the repair wrong: the caller's
            responsibility. Links of no preference (``F = 0``) are never searched and
            do not count.
        cost_floor : ndarray of float
            Per entry of ``changed``, at most the link's cost in either query.
        label_floor : ndarray of float
            Per node, a lower bound of its label (the expected cost to the destination)
            in ``previous``'s query, e.g. the least cost to the destination over the
            least cost of every link (``inf`` where no way leads there).

        Returns
        -------
        float
            ``inf`` when nothing changed.

        Raises
        ------
        ugvplan.errors.InputError
            ``previous`` is not a search of this graph, or the arrays do not fit.
        """
        memory = self._memory(previous)
        changed = np.asarray(changed)
        floor = np.asarray(cost_floor)
        lower = np.asarray(label_floor)
        if floor.shape != changed.shape or changed.ndim != 1:
            raise InputError("repair: cost_floor must give one value per changed link")
        if lower.shape != (self.n_nodes,):
            raise InputError(f"repair: label_floor must give one value per node ({self.n_nodes})")
        if not changed.size:
            return _INF
        bound = -1.0  # a link out of range
        if changed.dtype.kind in "iu":
            bound = _reuse_bound_kernel(
                changed, floor, self.head, self.F, memory.final, memory.u, lower
            )
        if bound < 0:
            raise InputError(f"repair: changed links must be in 0..{self.n_links - 1}")
        return float(bound)

    def repair(
        self,
        previous: SearchMemory,
        origin: int,
        below: float,
        heuristic: npt.ArrayLike | str | None = None,
        costs: np.ndarray | None = None,
        blocked: np.ndarray | None = None,
    ) -> HyperpathResult:
        """The hyperpath from ``origin`` to the destination of a previous query after
        some links' costs or blocking changed, keeping the final labels of that query
        below ``below`` (:meth:`reuse_bound` of the change): the hyperpath :meth:`run`
        gives with the same arguments.

        The nodes whose label is final and below ``below`` keep it and their accepted
        links, their out-links are not scanned again, and the search runs from the
        border of that set (``docs/models/hyperstar.md``, Re-planning that reuses its
        labels). The result keeps its search for the next repair.

        Parameters
        ----------
        previous : SearchMemory
            The ``search`` of a query on this graph run with ``keep_search`` (or of a
            repair).
        origin : int
            The new origin.
        below : float
            :meth:`reuse_bound` of the change (the least over its parts).
        heuristic, costs, blocked
            As in :meth:`run`, for the new query.

        Returns
        -------
        HyperpathResult
            With its ``search`` kept. The same labels of the nodes on the hyperpath, the
            same accepted links at them and the same links with flow, bit for bit; the
            flow ``P`` to rounding (a node's inflow is summed in another order). When
            nothing can be kept (``below`` is 0: the destination's own label changes)
            the search is :meth:`run`'s.

        Raises
        ------
        ugvplan.errors.InputError
            ``previous`` is not a :class:`SearchMemory` of this graph.
        """
        memory = self._memory(previous)
        o = self._node("origin", origin)
        d = memory.destination
        below = float(below)
        if not below > 0.0:
            return self._query(o, d, heuristic, costs, blocked, True)
        return self._query(o, d, heuristic, costs, blocked, True, (memory, below))

    def _memory(self, previous: SearchMemory) -> SearchMemory:
        if not isinstance(previous, SearchMemory) or previous.final.shape != (self.n_nodes,):
            raise InputError(
                "repair: previous must be the search of a query on this graph run with "
                "keep_search=True"
            )
        return previous

    def _query(
        self,
        o: int,
        d: int,
        heuristic: npt.ArrayLike | str | None,
        costs: np.ndarray | None,
        blocked: np.ndarray | None,
        keep_search: bool,
        reuse: tuple[SearchMemory, float] | None = None,
    ) -> HyperpathResult:
        """One query: fresh, or reusing ``reuse = (previous, below)``'s labels below
        ``below`` (:meth:`repair`)."""
        self._check_searchable()
        h = self._heuristic(heuristic, o)
        n, m = self.n_nodes, self.n_links
        C = self.C if costs is None else self._checked_costs(costs, "costs")
        use_blocked = blocked is not None
        ws = self._ws
        blk = ws.no_block
        if use_blocked:
            blk = np.ascontiguousarray(blocked, dtype=np.bool_)
            if blk.shape != (m,):
                raise InputError(f"blocked must have one value per link ({m})")
        u = np.full(n, _INF)
        y = np.zeros(n)
        P = np.zeros(m)
        acc = np.zeros(m, dtype=np.bool_)
        args = (
            o, d, h, self._in_ptr, self._in_idx, self.tail, self.head, C, self.F, blk,
            use_blocked, u, y, P, acc, ws.order, ws.sk, ws.f, ws.ptr, ws.state, ws.hn, ws.hk,
            ws.pos, ws.hlist, ws.touched, ws.best, ws.frozen, ws.route_nodes, ws.route_links,
        )  # fmt: skip
        keep = None
        if reuse is None:
            scanned, n_route, n_accepted, n_touched, stop_key = _hyperstar_kernel(*args)
        else:
            memory, below = reuse
            keep = memory.final & (memory.u < below)
            scanned, n_route, n_accepted, n_touched, stop_key = _hyperstar_repair_kernel(
                *args, memory.u, keep, memory.accepted_order
            )
        search = None
        if keep_search:
            # the labelled nodes are the touched ones; a kept label is final
            final = np.zeros(n, dtype=np.bool_) if keep is None else keep
            touched = ws.touched[:n_touched]
            final[touched] |= u[touched] + h[touched] < stop_key
            search = SearchMemory(d, u, final, ws.hlist[:n_accepted].copy())
        origin_cost = float(u[o])
        status = "ok" if np.isfinite(origin_cost) else "unreachable"
        route_nodes = ws.route_nodes[:n_route].astype(np.int64)
        route_links = ws.route_links[: max(n_route - 1, 0)].astype(np.int64)
        return HyperpathResult(
            status=status,
            origin_cost=origin_cost,
            u=u,
            y=y,
            accepted=acc,
            P=P,
            F=self.F,
            route_nodes=route_nodes,
            route_links=route_links,
            links_scanned=int(scanned),
            search=search,
        )


def hyperstar(
    tail: npt.ArrayLike,
    head: npt.ArrayLike,
    C: npt.ArrayLike,
    R: npt.ArrayLike,
    D: npt.ArrayLike,
    origin: int,
    destination: int,
    n_nodes: int | None = None,
    heuristic: np.ndarray | None = None,
    w_risk: float = 1.0,
    w_delay: float = 1.0,
    delay_ref: float = 1.0,
) -> HyperpathResult:
    """Compute the risk-averse hyperpath from ``origin`` to ``destination`` (one query).

    Parameters
    ----------
    tail, head : array_like of int
        Node indices ``0 .. n_nodes - 1`` of each directed link.
    C : array_like of float
        Undelayed cost (travel time) per link, finite and ``>= 0``.
    R : array_like of float
        Visibility risk per link, in ``[0, 1]``; ``R = 1`` forbids the link.
    D : array_like of float
        Maximum delay per link, ``>= 0``; ``D = 0`` means no waiting (``F = inf``, exact
        limit), ``D = inf`` forbids the link.
    origin, destination : int
        Node indices.
    n_nodes : int, optional
        Number of nodes; default ``max(tail, head) + 1``.
    heuristic : numpy.ndarray, optional
        Per node, a consistent lower bound of the undelayed cost FROM THE ORIGIN (0 at the
        origin); ``None`` = 0. See :meth:`HyperstarGraph.run`.
    w_risk, w_delay : float, optional
        Weights of ``F = (1 - R)^w_risk / D^w_delay``; 1 and 1 by default.
    delay_ref : float, optional
        Reference delay in the unit of C and D (see :func:`link_preference`).

    Returns
    -------
    HyperpathResult

    Raises
    ------
    ugvplan.errors.InputError
        (a ``ValueError``) naming the offending link or argument.

    Examples
    --------
    >>> r = hyperstar([0, 0, 1], [1, 2, 2], [1.0, 3.0, 1.0], [0, 0, 0], [1, 1, 1], 0, 2)
    >>> r.status, round(r.origin_cost, 4)
    ('ok', 3.5)
    """
    g = HyperstarGraph(
        tail, head, C, R, D, n_nodes=n_nodes, w_risk=w_risk, w_delay=w_delay, delay_ref=delay_ref
    )
    return g.run(origin, destination, heuristic=heuristic)


# --------------------------------------------------------------------------------------------
# DataFrame wrapper
# --------------------------------------------------------------------------------------------


def _numeric_column(df: pd.DataFrame, col: str) -> np.ndarray:
    s = df[col]
    conv = pd.to_numeric(s, errors="coerce")
    bad = conv.isna() & s.notna()
    if bad.any():
        k = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputError(f"column {col!r}, row {k}: {s.iloc[k]!r} is not a number")
    return conv.to_numpy(dtype=np.float64, na_value=np.nan)


def hyperpath_frame(
    df: pd.DataFrame,
    origin: Hashable,
    destination: Hashable,
    *,
    tail: str = "tail",
    head: str = "head",
    C: str = "C",
    R: str = "R",
    D: str = "D",
    heuristic: Mapping | pd.Series | str | None = None,
    w_risk: float = 1.0,
    w_delay: float = 1.0,
    delay_ref: float = 1.0,
) -> tuple[pd.DataFrame, HyperpathResult, list]:
    """Run :func:`hyperstar` on a table of links whose node ids are any hashable labels.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per directed link; extra columns pass through.
    origin, destination : hashable
        Node labels as they appear in the ``tail``/``head`` columns.
    tail, head, C, R, D : str, optional
        Column names.
    heuristic : mapping, pandas.Series or str, optional
        Node label -> consistent lower bound of the undelayed cost from the origin. Every
        node must be present. ``None`` or ``"none"`` = 0; ``"dijkstra"`` = the exact
        undelayed cost from the origin (see :meth:`HyperstarGraph.undelayed_distance`).
    w_risk, w_delay, delay_ref : float, optional
        Weights and reference delay of the link preference (:func:`link_preference`).

    Returns
    -------
    out : pandas.DataFrame
        A copy of ``df`` with the columns ``accepted`` (bool) and ``P`` (float) added
        (replaced if present).
    result : HyperpathResult
        Node arrays are indexed by the position of the label in ``pd.factorize`` order of
        ``tail`` then ``head`` (see ``out``'s labels via ``route``).
    route : list
        The most-preferred route as a list of the original node labels.

    Raises
    ------
    ugvplan.errors.InputError
        Missing column, non-numeric or missing value, invalid value (naming the link),
        unknown origin or destination.
    """
    for col in (tail, head, C, R, D):
        if col not in df.columns:
            raise InputError(f"missing column {col!r} (columns are {list(df.columns)})")
    for col in (tail, head):
        if df[col].isna().any():
            k = int(np.flatnonzero(df[col].isna().to_numpy())[0])
            raise InputError(f"column {col!r}, row {k}: missing node id")
    values = {col: _numeric_column(df, col) for col in (C, R, D)}
    m = len(df)
    both = pd.concat([df[tail], df[head]], ignore_index=True)
    codes, uniques = pd.factorize(both, sort=False)
    labels = list(uniques.tolist()) if hasattr(uniques, "tolist") else list(uniques)
    n = len(labels)
    index_of = {lab: k for k, lab in enumerate(labels)}

    def lookup(name: str, v: Hashable) -> int:
        try:
            return index_of[v]
        except (KeyError, TypeError):
            raise InputError(f"unknown {name} {v!r}: not a node of the network") from None

    o = lookup("origin", origin)
    d = lookup("destination", destination)
    h: np.ndarray | str | None = (
        heuristic if heuristic is None or isinstance(heuristic, str) else None
    )
    if heuristic is not None and not isinstance(heuristic, str):
        h = np.zeros(n)
        for k, lab in enumerate(labels):
            try:
                h[k] = float(heuristic[lab])
            except (KeyError, IndexError):
                raise InputError(f"heuristic has no value for node {lab!r}") from None
    g = HyperstarGraph(
        codes[:m],
        codes[m:],
        values[C],
        values[R],
        values[D],
        n_nodes=n,
        w_risk=w_risk,
        w_delay=w_delay,
        node_labels=labels,
        delay_ref=delay_ref,
    )
    res = g.run(o, d, heuristic=h)
    out = df.copy()
    out["accepted"] = res.accepted
    out["P"] = res.P
    route = [labels[int(k)] for k in res.route_nodes]
    return out, res, route
