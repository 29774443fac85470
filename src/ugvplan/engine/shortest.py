"""Shortest paths on a fixed arc set with per-query weights: Dijkstra / A* in numba.

The planner's baselines (fastest on C, on C + D) and the evaluation (the oracle on the
realized times, the blind strategies' re-plans) all search the same arcs with different
weights, often many times. :class:`ShortestPaths` builds the forward adjacency (CSR by
tail) once; each query takes a weight per arc (``inf`` = unusable), an optional mask of
blocked arcs and an optional heuristic, and costs one heap-based search with an early
stop at the destination (``_search`` in :mod:`ugvplan.engine.kernels`, which shares the heap
helpers with Hyperstar).

With a heuristic ``h`` (a lower bound of the cost from each node to the destination that
is consistent, ``h[tail] <= w + h[head]`` on every usable arc) the search is A*; the path
and its cost are the same, only fewer nodes are settled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from ugvplan.engine import index_dtype, search_floats
from ugvplan.engine.kernels import _reset_search, _search
from ugvplan.errors import InputError


@nb.njit(cache=True, nogil=True)
def _trace(pred, tail, origin, dest, out):  # type: ignore[no-untyped-def]
    n = 0
    node = dest
    while node != origin:
        a = pred[node]
        out[n] = a
        n += 1
        node = tail[a]
    # reverse in place
    for k in range(n // 2):
        tmp = out[k]
        out[k] = out[n - 1 - k]
        out[n - 1 - k] = tmp
    return n


@nb.njit(cache=True, nogil=True, inline="always")
def changed_weight(w, bits, ids, vals, a):  # type: ignore[no-untyped-def]
    """The weight of arc ``a`` among weights ``w`` with some changed beside them: where bit
    ``a`` of ``bits`` is set, its changed weight (``vals`` at ``a``'s place in the sorted
    ``ids``); else, and always when ``bits`` is empty, ``w[a]``."""
    if bits.size and bits[a >> 3] & (1 << (a & 7)):
        return vals[np.searchsorted(ids, a)]
    return w[a]


@nb.njit(cache=True, nogil=True)
def reach(origin, goal, ptr, arcs, head, weight, bits, ids, vals, F, blocked, limit):  # type: ignore[no-untyped-def]
    """Walk depth first from ``origin`` over the arcs of finite weight (``weight`` with the
    changes ``bits, ids, vals`` of :func:`changed_weight`), ``F > 0`` and not ``blocked``
    (``F``, ``blocked`` empty: every arc): 1 when it reaches ``goal``, 0 when every node it
    can reach is visited without it, -1 when more than ``limit`` nodes are visited first.
    ``ptr``, ``arcs``: the arcs grouped by tail (:func:`grouped_positions`)."""
    if origin == goal:
        return 1
    seen = np.zeros(ptr.size - 1, dtype=np.bool_)
    stack = np.empty(limit + 1, dtype=np.int64)
    seen[origin] = True
    stack[0] = origin
    top, visited = 1, 1
    while top > 0:
        top -= 1
        i = stack[top]
        for k in range(ptr[i], ptr[i + 1]):
            a = arcs[k]
            j = head[a]
            if seen[j] or (blocked.size and blocked[a]) or (F.size and not (F[a] > 0.0)):
                continue
            if not (changed_weight(weight, bits, ids, vals, a) < np.inf):
                continue
            if j == goal:
                return 1
            if visited == limit:
                return -1
            seen[j] = True
            visited += 1
            stack[top] = j
            top += 1
    return 0


@nb.njit(cache=True, nogil=True)
def _group_starts(keys, use, use_all, n):  # type: ignore[no-untyped-def]
    """Start of each key's group among the used positions (``n + 1`` values)."""
    ptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(keys.size):
        if use_all or use[i]:
            ptr[keys[i] + 1] += 1
    for k in range(n):
        ptr[k + 1] += ptr[k]
    return ptr


@nb.njit(cache=True, nogil=True)
def _group_fill(keys, use, use_all, ptr, out):  # type: ignore[no-untyped-def]
    """Each used position ``i`` into its key's group, in increasing order."""
    nxt = ptr[:-1].copy()
    for i in range(keys.size):
        if use_all or use[i]:
            k = keys[i]
            out[nxt[k]] = i
            nxt[k] += 1


def grouped_positions(
    keys: np.ndarray, n: int, where: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The positions of ``keys`` (each in ``0 .. n - 1``) grouped by key, each group in
    increasing order, and where each group starts: the adjacency of a graph by its tails
    (or heads). The order of ``np.argsort(keys, kind="stable")`` by a counting sort, in
    one pass and without its int64 temporaries: the positions come as int32 below 2³¹.

    Parameters
    ----------
    keys : ndarray of int
    n : int
        Number of keys.
    where : ndarray of bool, optional
        Only these positions (default all).

    Returns
    -------
    positions : ndarray of int32 (int64 from 2³¹ elements)
    starts : ndarray of int64, shape (n + 1,)
        Group ``k`` is ``positions[starts[k]:starts[k + 1]]``.
    """
    use_all = where is None
    use = np.zeros(1, dtype=np.bool_) if where is None else np.ascontiguousarray(where, np.bool_)
    ptr = _group_starts(keys, use, use_all, int(n))
    out = np.empty(int(ptr[-1]), dtype=index_dtype(keys.size))
    _group_fill(keys, use, use_all, ptr, out)
    return out, ptr


def positions_in_groups(
    positions: np.ndarray, starts: np.ndarray, groups: np.ndarray
) -> np.ndarray:
    """The positions of the groups ``groups`` of :func:`grouped_positions`'s
    ``(positions, starts)``, one group after the other in the order given, each in its
    own (increasing) order."""
    groups = np.asarray(groups, dtype=np.int64)
    first = starts[groups]
    size = starts[groups + 1] - first
    ends = np.cumsum(size)
    # the output's k-th position is the group's (k − its first rank)-th
    shift = np.repeat(first - (ends - size), size)
    out: np.ndarray = positions[shift + np.arange(int(ends[-1]) if ends.size else 0)]
    return out


@dataclass
class SearchWorkspace:
    """The arrays of one search at a time (:meth:`ShortestPaths.workspace`), put back as
    they were after each: distances ``inf``, predecessor arcs and heap positions -1; the
    heap's nodes and keys and the settled nodes as scratch."""

    dist: np.ndarray
    pred: np.ndarray
    pos: np.ndarray
    hn: np.ndarray
    hk: np.ndarray
    done: np.ndarray

    def arrays(self, n_nodes: int) -> tuple[np.ndarray, ...]:
        """The six arrays, checked to fit ``n_nodes`` nodes.

        Raises
        ------
        InputError
            A workspace made for another number of nodes.
        """
        if self.dist.shape != (n_nodes,):
            raise InputError(
                f"shortest paths: a workspace for {self.dist.size} nodes, not {n_nodes}"
            )
        return self.dist, self.pred, self.pos, self.hn, self.hk, self.done


class ShortestPaths:
    """Forward adjacency of a directed arc set, for many shortest-path queries.

    Parameters
    ----------
    tail, head : array_like of int
        Node indices ``0 .. n_nodes - 1`` of each arc.
    n_nodes : int
        Number of nodes.

    Raises
    ------
    InputError
        Lengths differ or a node index is out of range.
    """

    def __init__(self, tail: npt.ArrayLike, head: npt.ArrayLike, n_nodes: int) -> None:
        tail = np.asarray(tail)
        head = np.asarray(head)
        if tail.shape != head.shape or tail.ndim != 1:
            raise InputError("shortest paths: tail and head must be 1-D of the same length")
        for name, a in (("tail", tail), ("head", head)):
            if a.size and (a.min() < 0 or a.max() >= n_nodes):
                raise InputError(f"shortest paths: {name} holds a node outside 0..{n_nodes - 1}")
        self.n_nodes = int(n_nodes)
        self.n_arcs = int(tail.size)
        self.tail = tail
        self.head = head
        self._arcs, self._ptr = grouped_positions(tail, self.n_nodes)
        self._zero_h = np.zeros(self.n_nodes)
        self._no_block = np.zeros(1, dtype=np.bool_)
        self._none_done = np.zeros(0, dtype=np.int64)  # a search that records no nodes
        # no weights changed beside the given ones (:func:`changed_weight`)
        self._no_changes = (
            np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros(0, np.float64)
        )  # fmt: skip

    def _weight(self, weight: np.ndarray) -> np.ndarray:
        weight = search_floats(weight)
        if weight.shape != (self.n_arcs,):
            raise InputError(f"shortest paths: need one weight per arc ({self.n_arcs})")
        return weight

    def _workspace(self) -> tuple[np.ndarray, ...]:
        """Fresh search arrays: distance, predecessor arc, heap position, heap nodes and
        keys."""
        n = self.n_nodes
        return (
            np.full(n, np.inf),
            np.full(n, -1, dtype=np.int64),
            np.full(n, -1, dtype=np.int64),
            np.empty(n, dtype=np.int64),
            np.empty(n, dtype=np.float64),
        )

    def workspace(self) -> SearchWorkspace:
        """Search arrays to pass to :meth:`search` again and again (one caller, one
        thread at a time): each search then costs the nodes it touches, not the setting
        of an array over every node (on the whole tile's graph of 10.6 M nodes, 25 ms per
        search for arrays of 0.4 GB, where a re-plan's A* settles a few hundred nodes)."""
        dist, pred, pos, hn, hk = self._workspace()
        return SearchWorkspace(dist, pred, pos, hn, hk, np.empty(self.n_nodes, np.int64))

    def out_arcs(self, node: int) -> np.ndarray:
        """Arc ids leaving ``node``, by increasing arc id."""
        return self._arcs[self._ptr[node] : self._ptr[node + 1]]

    def search(
        self,
        weight: np.ndarray,
        origin: int,
        destination: int,
        heuristic: np.ndarray | None = None,
        blocked: np.ndarray | None = None,
        workspace: SearchWorkspace | None = None,
    ) -> tuple[float, np.ndarray, int]:
        """Cheapest path from ``origin`` to ``destination``.

        Parameters
        ----------
        weight : ndarray of float, shape (n_arcs,)
            Cost of each arc, ``>= 0``; ``inf`` (or NaN) = not usable.
        origin, destination : int
        heuristic : ndarray of float, shape (n_nodes,), optional
            Consistent lower bound of the cost to ``destination`` (A*); default 0.
        blocked : ndarray of bool, shape (n_arcs,), optional
            Arcs to leave out.
        workspace : SearchWorkspace, optional
            Arrays of :meth:`workspace` to search in, put back as they were afterwards
            (default: fresh arrays for this search).

        Returns
        -------
        cost : float
            ``inf`` when the destination cannot be reached.
        arcs : ndarray of int64
            Arc ids of the path in order (empty when unreachable or origin == destination).
        settled : int
            Nodes settled (the work measure).
        """
        weight = self._weight(weight)
        h = self._zero_h if heuristic is None else np.ascontiguousarray(heuristic, np.float64)
        use_blocked = blocked is not None
        blk = np.ascontiguousarray(blocked, dtype=np.bool_) if use_blocked else self._no_block
        if workspace is None:
            dist, pred, pos, hn, hk = self._workspace()
            done = self._none_done
        else:
            dist, pred, pos, hn, hk, done = workspace.arrays(self.n_nodes)
        settled, size = _search(
            self._ptr, self._arcs, self.head, weight, blk, use_blocked, h,
            int(origin), int(destination), dist, pred, pos, hn, hk, done,
        )  # fmt: skip
        cost = float(dist[destination])
        arcs = np.empty(0, dtype=np.int64)
        if np.isfinite(cost):
            out = np.empty(settled, dtype=np.int64)  # a path runs through settled nodes
            k = _trace(pred, self.tail, int(origin), int(destination), out)
            arcs = out[:k].copy()
        if workspace is not None:
            _reset_search(dist, pred, pos, hn, done, settled, size)
        return cost, arcs, int(settled)

    def cut_off(
        self,
        origin: int,
        goal: int,
        weight: np.ndarray,
        preference: np.ndarray,
        blocked: np.ndarray,
        limit: int,
    ) -> bool | None:
        """Whether ``origin`` is cut off from ``goal`` over the arcs of finite ``weight``,
        positive ``preference`` (a hyperpath's link preference F) and not ``blocked``:
        True when at most ``limit`` nodes can be reached from it and the goal is not one,
        False when the goal is reached, None (not known) when more than ``limit`` nodes
        are reached first. Costs the nodes it visits: a vehicle shut in a pocket of the
        graph is told so for the size of the pocket, where a search from the goal would
        label everything the goal can reach before it gives up."""
        weight = self._weight(weight)
        pref = np.asarray(preference)
        blk = np.asarray(blocked, dtype=np.bool_)
        if pref.shape != (self.n_arcs,) or blk.shape != (self.n_arcs,):
            raise InputError(
                f"shortest paths: need one preference and block per arc ({self.n_arcs})"
            )
        none = self._no_changes
        found = reach(int(origin), int(goal), self._ptr, self._arcs, self.head, weight,
                      none[0], none[1], none[2], pref, blk, int(limit))  # fmt: skip
        return None if found < 0 else found == 0

    def tree(self, weight: np.ndarray, origin: int) -> tuple[np.ndarray, np.ndarray]:
        """Cheapest cost from ``origin`` to every node, and the arc reaching each node on
        a cheapest path (-1 for the origin and unreachable nodes)."""
        weight = self._weight(weight)
        dist, pred, pos, hn, hk = self._workspace()
        _search(
            self._ptr, self._arcs, self.head, weight, self._no_block, False, self._zero_h,
            int(origin), -1, dist, pred, pos, hn, hk, self._none_done,
        )  # fmt: skip
        return dist, pred
