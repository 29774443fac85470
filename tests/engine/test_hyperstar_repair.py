"""Tests of the Hyperstar repair: a query that reuses the labels of a previous one after some
links changed is exactly a fresh query (``HyperstarGraph.repair``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from test_hyperstar import INF, euclid_heuristic, geometric_grid

from ugvplan.engine.hyperstar import HyperpathResult, HyperstarGraph
from ugvplan.errors import InputError

VMAX = 2.0  # geometric_grid's speeds are at most this: C >= 1 / VMAX on every unit link


def least_cost_to(dest: int, tail, head, cost, n: int) -> np.ndarray:
    """The least cost from every node to ``dest`` over ``cost`` (the label floor)."""
    graph = sp.csr_matrix((cost, (head, tail)), shape=(n, n))  # reversed links
    out: np.ndarray = dijkstra(graph, directed=True, indices=dest)
    return out


def assert_same(repaired: HyperpathResult, fresh: HyperpathResult, tail) -> None:
    """The same hyperpath: bit for bit the labels of the nodes on it, the links accepted
    at them and the links with flow; the flow itself to rounding (the loading pass sums a
    node's inflow in the order the links were accepted, which the reuse changes)."""
    assert repaired.status == fresh.status
    assert repaired.origin_cost == fresh.origin_cost
    on = fresh.y > 0
    np.testing.assert_array_equal(repaired.y > 0, on)
    np.testing.assert_array_equal(repaired.u[on], fresh.u[on])
    np.testing.assert_array_equal(repaired.accepted[on[tail]], fresh.accepted[on[tail]])
    np.testing.assert_array_equal(repaired.P > 0, fresh.P > 0)
    np.testing.assert_allclose(repaired.P, fresh.P, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(repaired.y, fresh.y, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(repaired.route_links, fresh.route_links)


def change_near(rng, xy, tail, C, at: int, radius: float, share: float):
    """New costs: a ``share`` of the links within ``radius`` of node ``at`` made up to 3×
    dearer or cheaper (never below 1 / VMAX, so the heuristic still bounds them)."""
    near = np.hypot(*(xy[tail] - xy[at]).T) <= radius
    pick = np.flatnonzero(near & (rng.random(C.size) < share))
    new = C.copy()
    new[pick] = np.maximum(C[pick] * rng.uniform(1 / 3, 3, pick.size), 1 / VMAX)
    return new, pick


def walk(res: HyperpathResult, steps: int) -> int:
    """The node ``steps`` links along the most-preferred route."""
    return int(res.route_nodes[min(steps, res.route_nodes.size - 1)])


@pytest.mark.parametrize("seed", range(16))
def test_repair_after_local_changes_is_a_fresh_query(seed):
    """A vehicle's re-plans: it drives a few links along the route, the costs around it
    change and links ahead are found blocked; three re-plans in a row, each repaired from
    the last, each bit for bit the fresh query."""
    rng = np.random.default_rng(4000 + seed)
    nx, ny = int(rng.integers(12, 30)), int(rng.integers(12, 30))
    tail, head, C, R, D, xy = geometric_grid(nx, ny, seed)
    n = nx * ny
    if seed % 4 == 0:  # the special values: D = 0 (F = inf), C = 0 is not allowed by VMAX
        D[rng.random(tail.size) < 0.05] = 0.0
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    o, d = 0, n - 1
    res = g.run(o, d, heuristic=euclid_heuristic(xy, o), keep_search=True)
    costs, blocked = C.copy(), np.zeros(tail.size, dtype=bool)
    saved = []
    for _ in range(3):
        if res.status != "ok" or res.route_nodes.size < 3:
            break
        o = walk(res, int(rng.integers(1, 4)))
        new, pick = change_near(rng, xy, tail, costs, o, radius=4.0, share=0.5)
        ahead = np.flatnonzero(np.hypot(*(xy[tail] - xy[o]).T) <= 3.0)
        newly = rng.choice(ahead, size=min(3, ahead.size), replace=False)
        newly = newly[~blocked[newly]]
        blocked_new = blocked.copy()
        blocked_new[newly] = True
        changed = np.concatenate([pick, newly])
        floor = np.minimum(costs, new)[changed]
        label_floor = least_cost_to(d, tail, head, np.minimum(costs, new), n)
        h = euclid_heuristic(xy, o)
        fresh = g.run(o, d, heuristic=h, costs=new, blocked=blocked_new)
        # the change in two parts, as a vehicle knows it: re-priced, found blocked
        below = min(
            g.reuse_bound(res.search, pick, np.minimum(costs, new)[pick], label_floor),
            g.reuse_bound(res.search, newly, costs[newly], label_floor),
        )
        assert below == g.reuse_bound(res.search, changed, floor, label_floor)
        repaired = g.repair(res.search, o, below, heuristic=h, costs=new, blocked=blocked_new)

        assert_same(repaired, fresh, tail)
        saved.append(fresh.links_scanned - repaired.links_scanned)
        res, costs, blocked = repaired, new, blocked_new
    assert sum(saved) > 0  # the reuse is why it exists: fewer links scanned in all


def test_changes_that_reach_every_label_leave_nothing_to_reuse_and_stay_exact():
    """Links changed all over the grid, the destination's in-links among them: the
    repair keeps nothing and is the fresh query."""
    rng = np.random.default_rng(7)
    tail, head, C, R, D, _ = geometric_grid(20, 20, 7)
    n = 400
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    res = g.run(0, n - 1, keep_search=True)
    new = np.maximum(C * rng.uniform(0.5, 2.0, C.size), 1 / VMAX)
    changed = np.arange(C.size)
    label_floor = least_cost_to(n - 1, tail, head, np.minimum(C, new), n)
    fresh = g.run(5, n - 1, costs=new)
    below = g.reuse_bound(res.search, changed, np.minimum(C, new), label_floor)
    assert below <= np.min(C[head == n - 1])  # the destination's in-links changed
    repaired = g.repair(res.search, 5, below, costs=new)
    assert_same(repaired, fresh, tail)
    assert repaired.links_scanned == fresh.links_scanned


def test_changes_behind_the_vehicle_need_no_search():
    """Changes only upstream of the new origin: its label and every label it depends on
    are kept, so the repair scans no link, and gives the fresh query's hyperpath."""
    tail, head, C, R, D, _ = geometric_grid(25, 25, 3)
    n = 625
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    res = g.run(0, n - 1, keep_search=True)
    o = walk(res, 12)
    behind = np.flatnonzero(res.u[head] > res.u[o] + 5.0)  # well above the new origin
    new = C.copy()
    new[behind] *= 2.0
    label_floor = least_cost_to(n - 1, tail, head, C, n)
    below = g.reuse_bound(res.search, behind, C[behind], label_floor)
    repaired = g.repair(res.search, o, below, costs=new)
    assert repaired.links_scanned == 0
    assert_same(repaired, g.run(o, n - 1, costs=new), tail)
    # and with nothing changed at all
    nothing = g.reuse_bound(res.search, np.array([], dtype=np.int64), np.array([]), label_floor)
    assert nothing == INF
    again = g.repair(res.search, o, nothing)
    assert again.links_scanned == 0
    assert_same(again, g.run(o, n - 1), tail)


def test_repair_needs_a_kept_search_and_arrays_that_fit():
    tail, head, C, R, D, _ = geometric_grid(5, 5, 1)
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=25)
    floor = np.zeros(25)
    with pytest.raises(InputError, match="keep_search"):
        g.repair(g.run(0, 24).search, 3, 1.0)
    res = g.run(0, 24, keep_search=True)
    assert res.search is not None and res.search.destination == 24
    assert res.search.final[24] and res.search.final[0]
    with pytest.raises(InputError, match="keep_search"):
        g.reuse_bound(g.run(0, 24).search, np.array([1]), np.array([1.0]), floor)
    with pytest.raises(InputError, match="cost_floor"):
        g.reuse_bound(res.search, np.array([1, 2]), np.array([1.0]), floor)
    with pytest.raises(InputError, match="label_floor"):
        g.reuse_bound(res.search, np.array([1]), np.array([1.0]), floor[:3])
    with pytest.raises(InputError, match="changed links"):
        g.reuse_bound(res.search, np.array([tail.size]), np.array([1.0]), floor)
    # a label floor of inf where the destination cannot be reached is allowed
    unbounded = g.reuse_bound(res.search, np.array([1]), np.array([C[1]]), floor + INF)
    assert np.isfinite(g.repair(res.search, 3, unbounded).origin_cost)
    # a link of no preference is never searched: it does not bound what is kept
    no_preference = HyperstarGraph(
        tail, head, C, R, np.where(np.arange(C.size) == 1, INF, D), n_nodes=25
    )
    kept = no_preference.run(0, 24, keep_search=True)
    assert no_preference.reuse_bound(kept.search, np.array([1]), np.array([0.0]), floor) == INF
