"""Tests of the D* Lite route repair: a hand case, and every repair against a search afresh."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import grid_arcs

from ugvplan.engine.dstar import RouteRepair
from ugvplan.engine.shortest import ShortestPaths
from ugvplan.errors import InputError


def _repair(tail, head, n, weight, goal, xy, scale) -> tuple[RouteRepair, ShortestPaths]:
    fwd = ShortestPaths(tail, head, n)
    bwd = ShortestPaths(head, tail, n)
    to_goal, _ = bwd.tree(weight, goal)
    return RouteRepair(fwd, bwd, weight, to_goal, goal, xy, scale), fwd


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


@pytest.mark.parametrize("seed", range(4))
def test_every_repair_is_the_cheapest_route_as_a_vehicle_moves(seed: int) -> None:
    """A vehicle drives a random grid toward its goal; each step changes random arcs
    (cheaper, costlier, blocked, unblocked) and the repaired route must cost exactly what
    a search afresh finds, with the straight-line heuristic and without."""
    rng = np.random.default_rng(seed)
    nx, ny = 14, 11
    tail, head = grid_arcs(nx, ny)
    n, m = nx * ny, tail.size
    xy = np.column_stack([np.arange(n) % nx, np.arange(n) // nx]).astype(float)
    vmax = 2.0
    w = 1.0 / rng.uniform(0.2, vmax, m)  # unit arcs: at least 1 / vmax
    given = w.copy()
    goal = n - 1
    for scale in (0.0, (1 - 1e-9) / vmax):
        cur = w.copy()  # the weights now; the repair keeps w, which must not change
        rep, fwd = _repair(tail, head, n, w, goal, xy, scale)
        node, steps = 0, 0
        h = np.hypot(*(xy - xy[goal]).T) * scale
        while node != goal and steps < 200:
            k = int(rng.integers(1, 25))
            changed = rng.choice(m, size=k, replace=False)
            new = np.where(rng.random(k) < 0.2, np.inf, 1.0 / rng.uniform(0.2, vmax, k))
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


def test_shapes_that_do_not_match_are_refused() -> None:
    tail, head = np.array([0]), np.array([1])
    fwd, bwd = ShortestPaths(tail, head, 2), ShortestPaths(head, tail, 2)
    with pytest.raises(InputError, match="route repair"):
        RouteRepair(fwd, bwd, np.ones(2), np.zeros(2), 1, np.zeros((2, 2)), 0.0)
