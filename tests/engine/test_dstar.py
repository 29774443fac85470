"""Tests of the D* Lite route repair: a hand case, and every repair against a search afresh."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import grid_arcs

from ugvplan.engine.dstar import REACH_CHECK_POPS, RouteRepair
from ugvplan.engine.shortest import ShortestPaths
from ugvplan.errors import InputError


def _repair(
    tail, head, n, weight, goal, xy, scale, pops: int = REACH_CHECK_POPS
) -> tuple[RouteRepair, ShortestPaths]:
    fwd = ShortestPaths(tail, head, n)
    bwd = ShortestPaths(head, tail, n)
    to_goal, _ = bwd.tree(weight, goal)
    return RouteRepair(fwd, bwd, weight, to_goal, goal, xy, scale, reach_check_pops=pops), fwd


def test_a_block_on_the_route_takes_the_detour_by_hand() -> None:
    # 0 → 1 → 3 costs 2, 0 → 2 → 3 costs 5; blocking 1 → 3 leaves the detour, then
    # making 2 → 3 cheap makes it cost 3, and unblocking 1 → 3 gives back the first
    tail = np.array([0, 1, 0, 2])
    head = np.array([1, 3, 2, 3])
    w = np.array([1.0, 1.0, 1.0, 4.0])
    xy = np.zeros((4, 2))
    rep, _ = _repair(tail, head, 4, w, 3, xy, 0.0)
    cost, arcs = rep.route(0, np.array([1]), np.array([np.inf]))
    assert cost == 5.0 and arcs.tolist() == [2, 3]
    cost, arcs = rep.route(0, np.array([3]), np.array([2.0]))
    assert cost == 3.0 and arcs.tolist() == [2, 3]
    cost, arcs = rep.route(0, np.array([1]), np.array([1.0]))
    assert cost == 2.0 and arcs.tolist() == [0, 1]
    # both ways blocked: no route; from the goal itself, the empty route
    cost, arcs = rep.route(0, np.array([1, 3]), np.array([np.inf, np.inf]))
    assert cost == np.inf and arcs.size == 0
    assert rep.route(3, np.zeros(0, np.int64), np.zeros(0))[0] == 0.0


@pytest.mark.parametrize("pops", [REACH_CHECK_POPS, 0, 3])
@pytest.mark.parametrize("seed", range(4))
def test_every_repair_is_the_cheapest_route_as_a_vehicle_moves(seed: int, pops: int) -> None:
    """A vehicle drives a random grid toward its goal; each step changes random arcs
    (cheaper, costlier, blocked, unblocked) and the repaired route must cost exactly what
    a search afresh finds, with the straight-line heuristic and without, and whether the
    repairs check early that the goal can still be reached (``pops``: after how many
    nodes; 0 and 3 check in nearly every repair, and stop some that find no route)."""
    rng = np.random.default_rng(seed)
    nx, ny = 14, 11
    tail, head = grid_arcs(nx, ny)
    n, m = nx * ny, tail.size
    xy = np.column_stack([np.arange(n) % nx, np.arange(n) // nx]).astype(float)
    vmax = 2.0
    w = 1.0 / rng.uniform(0.2, vmax, m)  # unit arcs: at least 1 / vmax
    given = w.copy()
    goal = n - 1
    # with early checks, more blocks: some repairs then find the vehicle cut off
    block_share = 0.2 if pops == REACH_CHECK_POPS else 0.6
    for scale in (0.0, (1 - 1e-9) / vmax):
        cur = w.copy()  # the weights now; the repair keeps w, which must not change
        rep, fwd = _repair(tail, head, n, w, goal, xy, scale, pops)
        node, steps = 0, 0
        h = np.hypot(*(xy - xy[goal]).T) * scale
        while node != goal and steps < 200:
            k = int(rng.integers(1, 25))
            changed = rng.choice(m, size=k, replace=False)
            new = np.where(rng.random(k) < block_share, np.inf, 1.0 / rng.uniform(0.2, vmax, k))
            cur[changed] = new
            cost, arcs = rep.route(node, changed, new)
            want, _, _ = fwd.search(cur, node, goal, heuristic=h)
            if not np.isfinite(want):
                assert cost == np.inf and arcs.size == 0
                # unblock everything to go on
                blocked = np.flatnonzero(~np.isfinite(cur))
                cur[blocked] = 1.0
                cost, arcs = rep.route(node, blocked, np.ones(blocked.size))
                want, _, _ = fwd.search(cur, node, goal, heuristic=h)
            assert cost == pytest.approx(want, rel=1e-12)
            assert float(np.sum(cur[arcs])) == pytest.approx(want, rel=1e-12)
            assert int(tail[arcs[0]]) == node and int(head[arcs[-1]]) == goal
            node = int(head[arcs[0]])
            steps += 1
        assert node == goal
        # the repair kept the weights it was given as they were: the changes live beside
        assert np.array_equal(w, given)


def test_a_pocket_with_no_way_out_is_told_early_and_the_repair_goes_on() -> None:
    """A vehicle in a dead-end pocket: every exit of the pocket blocked. A repair that
    checks early stops at "no route", leaving the rest of its work queued; backed out of
    the pocket, the vehicle gets the same routes as from a repair that ran to the end."""
    nx, ny = 30, 20
    tail, head = grid_arcs(nx, ny)
    n = nx * ny
    xy = np.column_stack([np.arange(n) % nx, np.arange(n) // nx]).astype(float)
    w = 1.0 + np.random.default_rng(7).random(tail.size)
    goal = n - 1
    # the pocket: columns 0-4 of rows 0-4; its exits are the arcs leaving it
    inside = (xy[:, 0] <= 4) & (xy[:, 1] <= 4)
    exits = np.flatnonzero(inside[tail] & ~inside[head])
    start, outside = 0, int(np.flatnonzero(~inside)[0])
    far = np.flatnonzero(~inside[tail] & ~inside[head])[:40]  # blocks outside the pocket
    cur = w.copy()
    cur[exits] = np.inf
    cur[far] = np.inf
    routes = []
    for pops, left_queued in ((REACH_CHECK_POPS, False), (0, True)):
        rep, fwd = _repair(tail, head, n, w, goal, xy, 1.0 / 2.0, pops)
        cost, arcs = rep.route(start, exits, np.full(exits.size, np.inf))
        assert cost == np.inf and arcs.size == 0
        assert (rep._size > 0) == left_queued
        cost, arcs = rep.route(outside, far, np.full(far.size, np.inf))
        want, want_arcs, _ = fwd.search(cur, outside, goal)
        assert cost == pytest.approx(want, rel=1e-12)
        assert arcs.tolist() == want_arcs.tolist()
        routes.append(arcs.tolist())
    assert routes[0] == routes[1]


def test_shapes_that_do_not_match_are_refused() -> None:
    tail, head = np.array([0]), np.array([1])
    fwd, bwd = ShortestPaths(tail, head, 2), ShortestPaths(head, tail, 2)
    with pytest.raises(InputError, match="route repair"):
        RouteRepair(fwd, bwd, np.ones(2), np.zeros(2), 1, np.zeros((2, 2)), 0.0)
