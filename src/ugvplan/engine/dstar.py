"""D* Lite: cheapest routes to one goal, repaired as arc weights change (Koenig & Likhachev 2002).

The evaluation's ``replanning_route`` plans again from where the vehicle stands each time
what it senses makes its route possibly too costly; every plan is the cheapest route to
the goal on the map as sensed so far. Searching afresh costs a search over much of the
region every time. D* Lite keeps the cost to the goal ``g`` of every node from one plan
to the next and, when arcs change weight, repairs only the nodes whose cost changes and
that can matter to the vehicle's node (those whose key, cost plus a lower bound of the
way from the vehicle, is below the vehicle's own): the same cheapest cost, for a small
part of the work.

The search runs backward from the goal (``g`` and ``rhs`` are costs *to* the goal, the
vehicle's node is the start and moves), with the straight-line lower bound of the time
from the start as heuristic and the key modifier ``km`` of the algorithm's final version
(Koenig & Likhachev 2002, Figure 4), so that the queue need not be re-keyed when the start
moves. It starts from an exact tree of costs to the goal (every node consistent, the queue
empty): the first repair costs only what changed since.

One case is D* Lite's worst: a start that no longer reaches the goal (a vehicle that drove
into a dead-end pocket of closed ground). Its key is then infinite, so the repair runs
until the queue is empty and carries the change to every node whose cost went through the
pocket's closed exits (1.4 M nodes, 6–8 s, on the whole tile). A repair therefore checks,
once it has taken :data:`REACH_CHECK_POPS` nodes off the queue, whether the start still
reaches the goal over the arcs of finite weight (a depth-first walk over the pocket,
:func:`ugvplan.engine.shortest.reach`). If it does not, it answers "no route" and leaves
the rest of the queue for later repairs; if it does, it goes on to the end. Either way the
answer is exact: the repair may stop and go on between any two steps of its loop (its
invariants hold there), and a start that reaches nothing has no route.

Model reference: ``docs/models/evaluation.md`` (Re-planning that reuses its work).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ugvplan.engine import search_floats
from ugvplan.engine.shortest import ShortestPaths, changed_weight, reach
from ugvplan.errors import InputError

#: Nodes a repair takes off its queue before it checks whether the start still reaches the
#: goal (:class:`RouteRepair`): about 0.1–0.2 s of repair on the whole tile, where the check
#: costs about what a search over the reachable part costs (≤ 0.8 s there).
REACH_CHECK_POPS = 100_000


@nb.njit(cache=True, nogil=True, inline="always")
def _less(a1, a2, b1, b2):  # type: ignore[no-untyped-def]
    return a1 < b1 or (a1 == b1 and a2 < b2)


@nb.njit(cache=True, nogil=True)
def _heap_up(hn, k1, k2, pos, p):  # type: ignore[no-untyped-def]
    node, x1, x2 = hn[p], k1[p], k2[p]
    while p > 0:
        q = (p - 1) // 2
        if not _less(x1, x2, k1[q], k2[q]):
            break
        hn[p], k1[p], k2[p] = hn[q], k1[q], k2[q]
        pos[hn[p]] = p
        p = q
    hn[p], k1[p], k2[p] = node, x1, x2
    pos[node] = p


@nb.njit(cache=True, nogil=True)
def _heap_down(hn, k1, k2, pos, p, size):  # type: ignore[no-untyped-def]
    node, x1, x2 = hn[p], k1[p], k2[p]
    while True:
        c = 2 * p + 1
        if c >= size:
            break
        if c + 1 < size and _less(k1[c + 1], k2[c + 1], k1[c], k2[c]):
            c += 1
        if not _less(k1[c], k2[c], x1, x2):
            break
        hn[p], k1[p], k2[p] = hn[c], k1[c], k2[c]
        pos[hn[p]] = p
        p = c
    hn[p], k1[p], k2[p] = node, x1, x2
    pos[node] = p


@nb.njit(cache=True, nogil=True)
def _heap_remove(hn, k1, k2, pos, size, node):  # type: ignore[no-untyped-def]
    """Remove ``node`` from the heap; the new size."""
    p = pos[node]
    pos[node] = -1
    size -= 1
    if p == size:
        return size
    hn[p], k1[p], k2[p] = hn[size], k1[size], k2[size]
    pos[hn[p]] = p
    q = (p - 1) // 2
    if p > 0 and _less(k1[p], k2[p], k1[q], k2[q]):
        _heap_up(hn, k1, k2, pos, p)
    else:
        _heap_down(hn, k1, k2, pos, p, size)
    return size


@nb.njit(cache=True, nogil=True, inline="always")
def _h(xy, scale, start, s):  # type: ignore[no-untyped-def]
    return math.hypot(xy[s, 0] - xy[start, 0], xy[s, 1] - xy[start, 1]) * scale


@nb.njit(cache=True, nogil=True)
def _update_vertex(u, g, rhs, hn, k1, k2, pos, size, xy, scale, start, km):  # type: ignore[no-untyped-def]
    """Queue ``u`` with its key when it is inconsistent, take it out when it is not; the
    new heap size."""
    if g[u] != rhs[u]:
        m = min(g[u], rhs[u])
        x1 = m + _h(xy, scale, start, u) + km
        if pos[u] >= 0:
            p = pos[u]
            old1, old2 = k1[p], k2[p]
            k1[p], k2[p] = x1, m
            if _less(x1, m, old1, old2):
                _heap_up(hn, k1, k2, pos, p)
            else:
                _heap_down(hn, k1, k2, pos, p, size)
        else:
            hn[size], k1[size], k2[size] = u, x1, m
            pos[u] = size
            size += 1
            _heap_up(hn, k1, k2, pos, size - 1)
    elif pos[u] >= 0:
        size = _heap_remove(hn, k1, k2, pos, size, u)
    return size


@nb.njit(cache=True, nogil=True)
def _weights(arcs, w, bits, ids, vals):  # type: ignore[no-untyped-def]
    """The current weights of ``arcs`` (:func:`changed_weight`)."""
    out = np.empty(arcs.size)
    for i in range(arcs.size):
        out[i] = changed_weight(w, bits, ids, vals, arcs[i])
    return out


@nb.njit(cache=True, nogil=True)
def _set_bits(bits, arcs):  # type: ignore[no-untyped-def]
    for i in range(arcs.size):
        a = arcs[i]
        bits[a >> 3] |= np.uint8(1 << (a & 7))


@nb.njit(cache=True, nogil=True)
def _best_out(u, g, w, bits, ids, vals, fptr, farcs, head):  # type: ignore[no-untyped-def]
    """min over the arcs a leaving u of w[a] + g[head[a]], and the first arc reaching it."""
    best = np.inf
    arc = -1
    for k in range(fptr[u], fptr[u + 1]):
        a = farcs[k]
        v = changed_weight(w, bits, ids, vals, a) + g[head[a]]
        if v < best:
            best = v
            arc = a
    return best, arc


@nb.njit(cache=True, nogil=True)
def _repair(  # type: ignore[no-untyped-def]
    changed, old_w, new_w, w, bits, ids, vals, g, rhs, fptr, farcs, head, bptr, barcs,
    tail, goal, start, km, hn, k1, k2, pos, size, xy, scale, budget,
):  # fmt: skip
    """Update the vertices of the ``changed`` arcs (weights ``old_w`` before, ``new_w``
    now, as :func:`changed_weight` gives them already), then ComputeShortestPath until the
    start is consistent and no queued key is below its own, or until ``budget`` nodes have
    been taken off the queue (``budget`` < 0: no limit). Returns the heap size and whether
    the repair is complete; an incomplete one goes on where it stopped when called again."""
    for i in range(changed.size):
        a = changed[i]
        old = old_w[i]
        u = tail[a]
        if u == goal:
            continue
        v = head[a]
        if new_w[i] < old:
            c = new_w[i] + g[v]
            if c < rhs[u]:
                rhs[u] = c
        elif rhs[u] == old + g[v]:
            rhs[u], _ = _best_out(u, g, w, bits, ids, vals, fptr, farcs, head)
        size = _update_vertex(u, g, rhs, hn, k1, k2, pos, size, xy, scale, start, km)
    pops = 0
    while size > 0:
        if pops == budget:
            return size, False
        pops += 1
        m = min(g[start], rhs[start])
        s1 = m + km  # the start's key: h(start, start) = 0
        if not (_less(k1[0], k2[0], s1, m) or rhs[start] > g[start]):
            break
        u = hn[0]
        o1, o2 = k1[0], k2[0]
        mu = min(g[u], rhs[u])
        n1 = mu + _h(xy, scale, start, u) + km
        if _less(o1, o2, n1, mu):
            k1[0], k2[0] = n1, mu
            _heap_down(hn, k1, k2, pos, 0, size)
        elif g[u] > rhs[u]:
            g[u] = rhs[u]
            size = _heap_remove(hn, k1, k2, pos, size, u)
            for k in range(bptr[u], bptr[u + 1]):
                a = barcs[k]
                s = tail[a]
                if s == goal:
                    continue
                c = changed_weight(w, bits, ids, vals, a) + g[u]
                if c < rhs[s]:
                    rhs[s] = c
                    size = _update_vertex(s, g, rhs, hn, k1, k2, pos, size, xy, scale, start, km)
        else:
            g_old = g[u]
            g[u] = np.inf
            for k in range(bptr[u], bptr[u + 1]):
                a = barcs[k]
                s = tail[a]
                if s == goal:
                    continue
                if rhs[s] == changed_weight(w, bits, ids, vals, a) + g_old:
                    rhs[s], _ = _best_out(s, g, w, bits, ids, vals, fptr, farcs, head)
                size = _update_vertex(s, g, rhs, hn, k1, k2, pos, size, xy, scale, start, km)
            # rhs[u] does not depend on g[u] (no arc loops): u is queued again if it can
            # still reach the goal
            size = _update_vertex(u, g, rhs, hn, k1, k2, pos, size, xy, scale, start, km)
    return size, True


@nb.njit(cache=True, nogil=True)
def _extract(start, goal, g, w, bits, ids, vals, fptr, farcs, head, out):  # type: ignore[no-untyped-def]
    """The arcs of the route from ``start`` down the costs to the goal; their number (-1
    when the route breaks off)."""
    n = 0
    s = start
    while s != goal:
        if n >= out.size:
            return -1
        best, a = _best_out(s, g, w, bits, ids, vals, fptr, farcs, head)
        if a < 0 or not (best < np.inf):
            return -1
        out[n] = a
        n += 1
        s = head[a]
    return n


class RouteRepair:
    """Cheapest routes to one goal on weights that change, repaired by D* Lite.

    Parameters
    ----------
    forward, backward : ShortestPaths
        The adjacency of the arcs and of the reversed arcs (the planner's).
    weight : ndarray of float, shape (n_arcs,)
        The weights the search starts from (``inf`` = unusable); kept, not copied (float32
        or float64), so it must not change while the repair is used: the changes are told
        to :meth:`route`.
    to_goal : ndarray of float, shape (n_nodes,)
        The exact cost of every node to ``goal`` on ``weight`` (``inf`` where none), e.g.
        from :meth:`ShortestPaths.tree` on the reversed arcs.
    goal : int
    xy : ndarray of float, shape (n_nodes, 2)
        Node positions, for the heuristic.
    scale : float
        Seconds per metre of straight line: ``scale`` × the distance between two nodes
        must be at most the cheapest weight between them, under every weight given
        (0: no heuristic, plain Dijkstra order).
    reach_check_pops : int, optional
        Nodes a repair takes off its queue before it checks that the start still reaches
        the goal (default: :data:`REACH_CHECK_POPS` as it is when the repair is made; < 0:
        never); the routes do not depend on it.

    Raises
    ------
    InputError
        Shapes that do not match the arcs or nodes.
    """

    def __init__(
        self,
        forward: ShortestPaths,
        backward: ShortestPaths,
        weight: np.ndarray,
        to_goal: np.ndarray,
        goal: int,
        xy: np.ndarray,
        scale: float,
        reach_check_pops: int | None = None,
    ) -> None:
        n, m = forward.n_nodes, forward.n_arcs
        if weight.shape != (m,) or to_goal.shape != (n,) or xy.shape != (n, 2):
            raise InputError(
                f"route repair: need {m} weights, {n} costs to the goal and {n} positions"
            )
        self.forward, self.backward = forward, backward
        # the weights as the search started, shared (not copied: on the whole tile a
        # float64 copy is 0.6 GB per run), and the changed ones beside them: a bit per arc
        # says which, their weights in the order of their ids
        self.w = search_floats(weight)
        self._bits = np.zeros((m + 7) // 8, dtype=np.uint8)
        self._ids = np.empty(0, dtype=np.int64)
        self._vals = np.empty(0, dtype=np.float64)
        self.g = np.array(to_goal, dtype=np.float64)
        self.rhs = self.g.copy()
        self.goal = int(goal)
        self.xy = np.ascontiguousarray(xy, dtype=np.float64)
        self.scale = float(scale)
        self._hn = np.empty(n, dtype=np.int64)
        self._k1 = np.empty(n)
        self._k2 = np.empty(n)
        self._pos = np.full(n, -1, dtype=np.int64)
        self._size = 0
        self._km = 0.0
        self._last: int | None = None
        self.reach_check_pops = int(
            REACH_CHECK_POPS if reach_check_pops is None else reach_check_pops
        )

    def route(
        self, start: int, changed: np.ndarray, new_weight: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """The cheapest route from ``start`` to the goal after the arcs ``changed`` take
        the weights ``new_weight`` (both shape (k,); each arc once).

        Returns
        -------
        cost : float
            ``inf`` when no route is left.
        arcs : ndarray of int64
            The route's arcs in order (empty when none).
        """
        start = int(start)
        if self._last is not None and start != self._last:
            self._km += _h(self.xy, self.scale, self._last, start)
        self._last = start
        f, b = self.forward, self.backward
        changed = np.ascontiguousarray(changed, dtype=np.int64)
        new_weight = np.ascontiguousarray(new_weight, dtype=np.float64)
        old_weight = self._change(changed, new_weight)
        w, bits, ids, vals = self.w, self._bits, self._ids, self._vals
        budget = self.reach_check_pops
        while True:
            self._size, complete = _repair(
                changed, old_weight, new_weight, w, bits, ids, vals, self.g, self.rhs,
                f._ptr, f._arcs, f.head, b._ptr, b._arcs, f.tail, self.goal, start,
                self._km, self._hn, self._k1, self._k2, self._pos, self._size, self.xy,
                self.scale, budget,
            )  # fmt: skip
            if complete:
                break
            # a long repair: a start cut off from the goal would run it to an empty queue
            every_arc = np.empty(0), np.empty(0, dtype=np.bool_)  # no preference or block
            if not reach(start, self.goal, f._ptr, f._arcs, f.head, w, bits, ids, vals,
                         *every_arc, f.n_nodes):  # fmt: skip
                return np.inf, np.empty(0, dtype=np.int64)
            changed, old_weight, new_weight = changed[:0], old_weight[:0], new_weight[:0]
            budget = -1
        # the start may be left over-consistent (g above rhs): rhs, the cheapest way on
        # through its successors, whose costs are exact, is its cost
        cost = float(self.rhs[start]) if start != self.goal else 0.0
        if not np.isfinite(cost):
            return np.inf, np.empty(0, dtype=np.int64)
        out = np.empty(self.forward.n_nodes, dtype=np.int64)
        k = _extract(start, self.goal, self.g, w, bits, ids, vals, f._ptr, f._arcs, f.head, out)
        if k < 0:
            return np.inf, np.empty(0, dtype=np.int64)
        return cost, out[:k].copy()

    def _change(self, arcs: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """Give ``arcs`` (each once) the weights ``weight``; their weights before."""
        old: np.ndarray = _weights(arcs, self.w, self._bits, self._ids, self._vals)
        ids = np.concatenate([self._ids, arcs])
        vals = np.concatenate([self._vals, weight])
        order = np.argsort(ids, kind="stable")  # an arc changed again: its new weight last
        ids, vals = ids[order], vals[order]
        last = np.append(ids[1:] != ids[:-1], True)
        self._ids, self._vals = ids[last], vals[last]
        _set_bits(self._bits, arcs)
        return old
