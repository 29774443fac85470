"""The numba kernels that share the binary-heap helpers: Hyperstar's label setting and the
Dijkstra / A* search of :mod:`ugvplan.engine.shortest`.

They live in one file because numba's ``cache=True`` invalidates a cached kernel only when
the file that defines the kernel changes: a kernel that calls a helper defined in another
file keeps the old compiled helper after that file is edited. Keeping every kernel that
calls :func:`_sift_up` / :func:`_sift_down` (or :func:`_sort_in_links`) in the same file
as the helpers lets one copy serve them all. Nothing here validates its input; the
Python-level APIs (:class:`ugvplan.engine.hyperstar.HyperstarGraph`,
:class:`ugvplan.engine.shortest.ShortestPaths`) check and prepare the arrays, then call these.

The heap is three arrays: ``hn`` the node at each heap position, ``hk`` its key (smallest
on top) and ``pos`` the heap position of each node (the caller's sentinels, -1 / -2, for
nodes not in the heap).
"""

from __future__ import annotations

import numba as nb
import numpy as np

# in-link lists up to this length are sorted by insertion, longer ones by mergesort
_SMALL_DEGREE = 32


# --------------------------------------------------------------------------------------------
# Binary heap of nodes keyed by float
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True, nogil=True)
def _sift_up(hn, hk, pos, p):  # type: ignore[no-untyped-def]
    node = hn[p]
    key = hk[p]
    while p > 0:
        parent = (p - 1) >> 1
        if hk[parent] <= key:
            break
        hn[p] = hn[parent]
        hk[p] = hk[parent]
        pos[hn[p]] = p
        p = parent
    hn[p] = node
    hk[p] = key
    pos[node] = p


@nb.njit(cache=True, nogil=True)
def _sift_down(hn, hk, pos, p, size):  # type: ignore[no-untyped-def]
    node = hn[p]
    key = hk[p]
    while True:
        c = 2 * p + 1
        if c >= size:
            break
        if c + 1 < size and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= key:
            break
        hn[p] = hn[c]
        hk[p] = hk[c]
        pos[hn[p]] = p
        p = c
    hn[p] = node
    hk[p] = key
    pos[node] = p


# --------------------------------------------------------------------------------------------
# Hyperstar (ugvplan.engine.hyperstar)
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True, nogil=True)
def _sort_in_links(order, sk, in_idx, s, e, tail, C, h):  # type: ignore[no-untyped-def]
    """Sort the in-links ``in_idx[s:e]`` of one node by ``h[tail] + C`` into ``order``/``sk``.

    Ties keep the link-index order (``in_idx`` is sorted by link index), so the result is
    deterministic whatever the previous query left in ``order``.
    """
    for k in range(s, e):
        a = in_idx[k]
        order[k] = a
        sk[k] = h[tail[a]] + C[a]
    if e - s <= _SMALL_DEGREE:
        for k in range(s + 1, e):
            a = order[k]
            v = sk[k]
            q = k - 1
            while q >= s and sk[q] > v:
                order[q + 1] = order[q]
                sk[q + 1] = sk[q]
                q -= 1
            order[q + 1] = a
            sk[q + 1] = v
    else:
        idx = np.argsort(sk[s:e], kind="mergesort")
        o2 = order[s:e][idx]
        k2 = sk[s:e][idx]
        order[s:e] = o2
        sk[s:e] = k2


@nb.njit(cache=True, nogil=True)
def _push_node(  # type: ignore[no-untyped-def]
    j, label, in_ptr, in_idx, tail, C, h, order, sk, ptr, hn, hk, pos, size
):
    """Put node ``j`` (label ``label``) on the heap keyed by its cheapest in-link, its
    in-links sorted (:func:`_sort_in_links`); nothing for a node without in-links.
    Returns the heap's new size."""
    s = in_ptr[j]
    e = in_ptr[j + 1]
    if e > s:
        _sort_in_links(order, sk, in_idx, s, e, tail, C, h)
        ptr[j] = s
        hn[size] = j
        hk[size] = label + sk[s]
        size += 1
        _sift_up(hn, hk, pos, size - 1)
    return size


@nb.njit(cache=True, nogil=True)
def _label_setting(  # type: ignore[no-untyped-def]
    origin, h, in_ptr, in_idx, tail, C, F, blocked, use_blocked, u, acc, order, sk, f, ptr,
    state, hn, hk, pos, hlist, touched, frozen, n_t, n_h, size,
):  # fmt: skip
    """The label-setting pass from a heap of ``size`` nodes, until no key is below
    ``u[origin]``; the links of ``frozen`` tails (a repair's kept labels) are passed over.

    Returns
    -------
    (n_touched, n_accepted, links_scanned, stop_key): ``stop_key`` is the least key left
    on the heap (``inf`` when it ran empty), every link of a smaller key was scanned.
    """
    inf = np.inf
    scanned = 0
    stop_key = inf
    while size > 0:
        j = hn[0]
        key = hk[0]
        if key > u[origin]:
            stop_key = key
            break
        k = ptr[j]
        a = order[k]
        k += 1
        ptr[j] = k
        if k < in_ptr[j + 1]:
            hk[0] = u[j] + sk[k]
            _sift_down(hn, hk, pos, 0, size)
        else:
            pos[j] = -1
            size -= 1
            if size > 0:
                hn[0] = hn[size]
                hk[0] = hk[size]
                _sift_down(hn, hk, pos, 0, size)
        scanned += 1
        if use_blocked and blocked[a]:
            continue

        i = tail[a]
        if frozen[i]:
            continue
        t = u[j] + C[a]
        ui = u[i]
        if ui > t:
            fa = F[a]
            fi = f[i]
            if fa == inf:
                ui = t
                fi = inf
            elif fi == 0.0:
                ui = t + 1.0 / fa
                fi = fa
            else:
                ui = (fi * ui + fa * t) / (fi + fa)
                fi = fi + fa
            u[i] = ui
            f[i] = fi
            acc[a] = True
            hlist[n_h] = a
            n_h += 1
            if state[i] == 0:
                state[i] = 1
                touched[n_t] = i
                n_t += 1
                size = _push_node(
                    i, ui, in_ptr, in_idx, tail, C, h, order, sk, ptr, hn, hk, pos, size
                )
            else:
                p = pos[i]
                if p >= 0:
                    hk[p] = ui + sk[ptr[i]]
                    _sift_up(hn, hk, pos, p)
    return n_t, n_h, scanned, stop_key


@nb.njit(cache=True, nogil=True)
def _load(  # type: ignore[no-untyped-def]
    origin, dest, tail, head, F, u, y, P, acc, f, hlist, n_h, best, route_nodes, route_links
):
    """The loading pass in reverse acceptance order (a topological order of the
    hyperpath) and the most-preferred route; returns the number of route nodes."""
    inf = np.inf
    n = u.shape[0]
    n_route = 0
    if u[origin] < inf:
        y[origin] = 1.0
        for q in range(n_h - 1, -1, -1):
            a = hlist[q]
            i = tail[a]
            fi = f[i]
            if fi == inf and F[a] != inf:
                acc[a] = False  # dropped out: the node has a D = 0 link
                continue
            yi = y[i]
            if yi == 0.0:
                continue
            if fi == inf:
                p_a = yi
            else:
                p_a = F[a] / fi * yi
            P[a] = p_a
            y[head[a]] += p_a
            b = best[i]
            if b < 0 or p_a > P[b] or (p_a == P[b] and a < b):
                best[i] = a
        # most-preferred route
        node = origin
        route_nodes[0] = origin
        n_route = 1
        while node != dest and n_route <= n:
            a = best[node]
            if a < 0:
                break
            route_links[n_route - 1] = a
            node = head[a]
            route_nodes[n_route] = node
            n_route += 1
    else:
        for q in range(n_h):
            a = hlist[q]
            if f[tail[a]] == inf and F[a] != inf:
                acc[a] = False
    return n_route


@nb.njit(cache=True, nogil=True)
def _reset(touched, n_t, f, state, pos, best, frozen):  # type: ignore[no-untyped-def]
    """Restore the workspace of the touched nodes."""
    for q in range(n_t):
        i = touched[q]
        f[i] = 0.0
        state[i] = 0
        pos[i] = -1
        best[i] = -1
        frozen[i] = False


@nb.njit(cache=True, nogil=True)
def _hyperstar_kernel(  # type: ignore[no-untyped-def]
    origin, dest, h, in_ptr, in_idx, tail, head, C, F, blocked, use_blocked, u, y, P, acc,
    order, sk, f, ptr, state, hn, hk, pos, hlist, touched, best, frozen, route_nodes,
    route_links,
):  # fmt: skip
    """Label setting, loading and route extraction for one query.

    ``u``, ``y``, ``P`` and ``acc`` are fresh result arrays (``inf``, 0, 0, False). The
    other arrays are the graph's persistent workspace; on entry ``f = 0``, ``state = 0``,
    ``pos = -1``, ``best = -1``, ``frozen = False`` everywhere, and the kernel restores
    that for the nodes it touched before returning.

    Returns
    -------
    (links_scanned, n_route_nodes, n_accepted, n_touched, stop_key): the first
    ``n_accepted`` of ``hlist`` are the accepted links in the order of acceptance, the
    first ``n_touched`` of ``touched`` the nodes labelled; see :func:`_label_setting`
    for ``stop_key``.
    """
    u[dest] = 0.0
    state[dest] = 1
    touched[0] = dest
    size = _push_node(dest, 0.0, in_ptr, in_idx, tail, C, h, order, sk, ptr, hn, hk, pos, 0)
    return _search_load_reset(
        origin, dest, h, in_ptr, in_idx, tail, head, C, F, blocked, use_blocked, u, y, P,
        acc, order, sk, f, ptr, state, hn, hk, pos, hlist, touched, best, frozen,
        route_nodes, route_links, 1, 0, size,
    )  # fmt: skip


@nb.njit(cache=True, nogil=True)
def _search_load_reset(  # type: ignore[no-untyped-def]
    origin, dest, h, in_ptr, in_idx, tail, head, C, F, blocked, use_blocked, u, y, P, acc,
    order, sk, f, ptr, state, hn, hk, pos, hlist, touched, best, frozen, route_nodes,
    route_links, n_t, n_h, size,
):  # fmt: skip
    """What a query does once its heap is started (``n_t`` nodes touched, ``n_h`` links
    accepted, ``size`` nodes on the heap): the label setting, the loading pass and the
    reset of the workspace; the result tuple of :func:`_hyperstar_kernel`."""
    n_t, n_h, scanned, stop_key = _label_setting(
        origin, h, in_ptr, in_idx, tail, C, F, blocked, use_blocked, u, acc, order, sk, f,
        ptr, state, hn, hk, pos, hlist, touched, frozen, n_t, n_h, size,
    )  # fmt: skip
    n_route = _load(
        origin, dest, tail, head, F, u, y, P, acc, f, hlist, n_h, best, route_nodes, route_links
    )
    _reset(touched, n_t, f, state, pos, best, frozen)
    return scanned, n_route, n_h, n_t, stop_key


@nb.njit(cache=True, nogil=True)
def _hyperstar_repair_kernel(  # type: ignore[no-untyped-def]
    origin, dest, h, in_ptr, in_idx, tail, head, C, F, blocked, use_blocked, u, y, P, acc,
    order, sk, f, ptr, state, hn, hk, pos, hlist, touched, best, frozen, route_nodes,
    route_links, prev_u, keep, prev_accepted,
):  # fmt: skip
    """:func:`_hyperstar_kernel` that starts from a previous query's labels: every node
    of ``keep`` keeps its label ``prev_u`` and its accepted links (those of
    ``prev_accepted``, the previous query's in their order of acceptance), its out-links
    are not scanned again, and the heap starts from those of its nodes with an in-link
    from another node (``docs/models/hyperstar.md``, Re-planning that reuses its labels).
    Same arguments and result otherwise."""
    inf = np.inf
    n = u.shape[0]
    n_t = 0
    for i in range(n):
        if keep[i]:
            frozen[i] = True
            state[i] = 1
            u[i] = prev_u[i]
            touched[n_t] = i
            n_t += 1
    n_h = 0
    for q in range(prev_accepted.shape[0]):  # their link preferences summed as they were
        a = prev_accepted[q]
        i = tail[a]
        if frozen[i]:
            fa = F[a]
            fi = f[i]
            if fa == inf:
                fi = inf
            elif fi == 0.0:
                fi = fa
            else:
                fi = fi + fa
            f[i] = fi
            acc[a] = True
            hlist[n_h] = a
            n_h += 1
    size = 0
    for q in range(n_t):
        j = touched[q]
        s = in_ptr[j]
        e = in_ptr[j + 1]
        border = False
        for k in range(s, e):
            a = in_idx[k]
            if not frozen[tail[a]] and not (use_blocked and blocked[a]):
                border = True
                break
        if border:
            size = _push_node(
                j, u[j], in_ptr, in_idx, tail, C, h, order, sk, ptr, hn, hk, pos, size
            )
    return _search_load_reset(
        origin, dest, h, in_ptr, in_idx, tail, head, C, F, blocked, use_blocked, u, y, P,
        acc, order, sk, f, ptr, state, hn, hk, pos, hlist, touched, best, frozen,
        route_nodes, route_links, n_t, n_h, size,
    )  # fmt: skip


@nb.njit(cache=True, nogil=True)
def _reuse_bound_kernel(changed, cost_floor, head, F, final, u, label_floor):  # type: ignore[no-untyped-def]
    """:meth:`HyperstarGraph.reuse_bound` in one pass: the least of ``cost_floor + û_head``
    over the ``changed`` links of some preference (``F > 0``), û the head's final label
    ``u`` or else its ``label_floor``; -1 when a link is out of range."""
    n = head.shape[0]
    least = np.inf
    for q in range(changed.shape[0]):
        a = changed[q]
        if a < 0 or a >= n:
            return -1.0
        if F[a] == 0:  # a link of no preference is never searched
            continue
        j = head[a]
        label = (u[j] if final[j] else label_floor[j]) + np.float64(cost_floor[q])
        if label < least:
            least = label
    return least


# --------------------------------------------------------------------------------------------
# Dijkstra / A* (ugvplan.engine.shortest)
# --------------------------------------------------------------------------------------------


@nb.njit(cache=True, nogil=True)
def _search(  # type: ignore[no-untyped-def]
    ptr, arcs, head, weight, blocked, use_blocked, h, origin, dest, dist, pred, pos, hn, hk,
    done,
):  # fmt: skip
    """A* from ``origin`` to ``dest``; fills ``dist``/``pred`` for settled nodes.

    ``dist`` must be ``inf``, ``pred`` -1 and ``pos`` -1 everywhere on entry (fresh
    arrays, or arrays put back by :func:`_reset_search`). The settled nodes are written to
    ``done`` in order when it has room for every node (size 0: not written). Returns the
    number of settled nodes and of nodes left on the heap ``hn``: every node the search
    touched is one or the other.
    """
    record = done.size > 0
    dist[origin] = 0.0
    hn[0] = origin
    hk[0] = h[origin]
    pos[origin] = 0
    size = 1
    settled = 0
    while size > 0:
        i = hn[0]
        pos[i] = -2  # settled
        size -= 1
        if size > 0:
            hn[0] = hn[size]
            hk[0] = hk[size]
            pos[hn[0]] = 0
            _sift_down(hn, hk, pos, 0, size)
        if record:
            done[settled] = i
        settled += 1
        if i == dest:  # dest = -1: no early stop, the whole tree
            break
        di = dist[i]
        for k in range(ptr[i], ptr[i + 1]):
            a = arcs[k]
            w = weight[a]
            if not (w < np.inf):
                continue
            if use_blocked and blocked[a]:
                continue
            j = head[a]
            if pos[j] == -2:
                continue
            nd = di + w
            if nd < dist[j]:
                dist[j] = nd
                pred[j] = a
                key = nd + h[j]
                if pos[j] == -1:
                    hn[size] = j
                    hk[size] = key
                    pos[j] = size
                    size += 1
                    _sift_up(hn, hk, pos, size - 1)
                else:
                    p = pos[j]
                    hk[p] = key
                    _sift_up(hn, hk, pos, p)
    return settled, size


@nb.njit(cache=True, nogil=True)
def _reset_search(dist, pred, pos, hn, done, settled, size):  # type: ignore[no-untyped-def]
    """Put back what :func:`_search` changed (its settled nodes ``done[:settled]`` and
    those left on the heap ``hn[:size]``), for the next search on the same arrays: the
    work of the nodes touched, not of every node."""
    for q in range(settled):
        i = done[q]
        dist[i] = np.inf
        pred[i] = -1
        pos[i] = -1
    for q in range(size):
        i = hn[q]
        dist[i] = np.inf
        pred[i] = -1
        pos[i] = -1
