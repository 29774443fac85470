"""Tests of the Hyperstar engine: thesis cases, invariants on random networks, edge cases."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import TEST_DATA, grid_arcs

from ugvplan.engine.hyperstar import (
    HyperstarGraph,
    hyperpath_frame,
    hyperstar,
    link_preference,
)
from ugvplan.errors import InputError

INF = np.inf


def geometric_grid(nx: int, ny: int, seed: int, vmax: float = 2.0, r_max: float = 0.9):
    """Two-way grid on unit spacing, C = length / speed with speed <= vmax, random R and D."""
    rng = np.random.default_rng(seed)
    tail, head = grid_arcs(nx, ny)
    m = tail.size
    speed = rng.uniform(0.2, vmax, m)
    C = 1.0 / speed
    R = rng.uniform(0.0, r_max, m)
    D = rng.uniform(0.05, 3.0, m)
    xy = np.column_stack([np.arange(nx * ny) % nx, np.arange(nx * ny) // nx]).astype(float)
    return tail, head, C, R, D, xy


def euclid_heuristic(xy: np.ndarray, origin: int, vmax: float = 2.0) -> np.ndarray:
    return np.hypot(*(xy - xy[origin]).T) / vmax


def check_invariants(tail, head, res, origin, dest, n):
    P = res.P
    # P into the destination sums to 1
    assert P[head == dest].sum() == pytest.approx(1.0, abs=1e-12)
    # flow conservation: inflow + [origin] == outflow + [destination]
    inflow = np.bincount(head, weights=P, minlength=n)
    outflow = np.bincount(tail, weights=P, minlength=n)
    src = np.zeros(n)
    src[origin] += 1.0
    src[dest] -= 1.0
    np.testing.assert_allclose(inflow + src, outflow, atol=1e-12)
    # y is the inflow (1 at the origin)
    yexp = inflow.copy()
    yexp[origin] = 1.0
    np.testing.assert_allclose(res.y, yexp, atol=1e-12)
    # every link with flow is accepted, P in [0, 1]
    assert np.all(res.accepted[P > 0])
    assert P.min() >= 0.0 and P.max() <= 1.0 + 1e-12
    # the route follows links with flow from origin to destination
    assert res.route_nodes[0] == origin and res.route_nodes[-1] == dest
    assert np.all(P[res.route_links] > 0)
    np.testing.assert_array_equal(tail[res.route_links], res.route_nodes[:-1])
    np.testing.assert_array_equal(head[res.route_links], res.route_nodes[1:])


# ------------------------------------------------------------------------------------------
# Thesis cases
# ------------------------------------------------------------------------------------------


def test_case1_bell_network_with_speed_50():
    df = pd.read_csv(TEST_DATA / "case1_bell_network.csv")
    df["C"] = df["C"] / 50.0
    out, res, route = hyperpath_frame(df, 1, 4)
    assert route == [1, 2, 3, 4]
    assert res.status == "ok"
    # by hand: u3 = 0.32 + 1/0.8 = 1.57; u2 = (0.2 * (0.32 + 5) + 0.4 * 1.77) / 0.6 = 2.95333;
    # u1 = (0.3 * (2.05 + 1/0.3) + 0.5 * 3.11333) / 0.8 = 3.9645833
    assert res.origin_cost == pytest.approx(3.9645833333333336, rel=1e-12)
    np.testing.assert_allclose(
        out["P"], [0.625, 0.625 / 3, 0.375, 0.625 * 2 / 3, 0.375 + 0.625 * 2 / 3], rtol=1e-12
    )
    assert out["accepted"].all()
    assert res.links_scanned == 5
    np.testing.assert_allclose(res.u, [3.9645833333333336, 2.9533333333333336, 1.57, 0.0])


def test_case1_raw_lengths_collapse_to_1_2_4():
    df = pd.read_csv(TEST_DATA / "case1_bell_network.csv")
    _, res, route = hyperpath_frame(df, 1, 4)
    assert route == [1, 2, 4]
    assert res.origin_cost == pytest.approx(31.0)
    np.testing.assert_allclose(res.P, [1, 1, 0, 0, 0])


def test_case2_speed_30_prefers_1_3_4():
    df = pd.read_csv(TEST_DATA / "case2_hosseinloo_network.csv")
    df["C"] = df["C"] / 30.0
    out, res, route = hyperpath_frame(df, 1, 4)
    # the thesis claims 1-2-3-4; at node 1, F(1-3) = 2/9 > F(1-2) = 1/6 whatever the scaling
    assert route == [1, 3, 4]
    assert res.origin_cost == pytest.approx(10.453113553113553, rel=1e-12)
    np.testing.assert_allclose(out["P"].iloc[[0, 2]], [3 / 7, 4 / 7], rtol=1e-12)
    assert (out["P"] > 0).sum() == 5


@pytest.mark.parametrize("speed", [0.05, 0.5, 1.0, 1.39, 1.41, 2.0, 10.0, 30.0, 300.0])
def test_case2_no_speed_gives_the_thesis_route(speed):
    df = pd.read_csv(TEST_DATA / "case2_hosseinloo_network.csv")
    df["C"] = df["C"] / speed
    _, _, route = hyperpath_frame(df, 1, 4)
    assert route == ([1, 2, 4] if speed < 1.4 else [1, 3, 4])


def test_case2_raw_costs():
    df = pd.read_csv(TEST_DATA / "case2_hosseinloo_network.csv")
    _, res, route = hyperpath_frame(df, 1, 4)
    assert route == [1, 2, 4]
    assert res.origin_cost == pytest.approx(45.0)
    np.testing.assert_allclose(res.P, [1, 1, 0, 0, 0])


@pytest.mark.parametrize(
    ("scenario", "n_flow", "u1", "route"),
    [
        ("A", 19, 15.0767, [1, 6, 11, 12, 13, 14, 15, 20]),
        ("B", 19, 11.5402, [1, 6, 11, 12, 13, 18, 19, 20]),
        ("C", 7, 10.5372, [1, 6, 11, 16, 17, 18, 19, 20]),
    ],
)
def test_case3_grid(scenario, n_flow, u1, route):
    df = pd.read_csv(TEST_DATA / "case3_grid_5x5.csv")
    out, res, got_route = hyperpath_frame(df, 1, 20, R=f"R_{scenario}", D=f"D_{scenario}")
    assert int((out["P"] > 0).sum()) == n_flow
    assert res.origin_cost == pytest.approx(u1, abs=5e-5)
    assert got_route == route
    codes, labels = pd.factorize(pd.concat([df["tail"], df["head"]], ignore_index=True))
    m = len(df)
    labels = list(labels)
    check_invariants(codes[:m], codes[m:], res, labels.index(1), labels.index(20), len(labels))


@pytest.mark.parametrize("w_delay", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("w_risk", [0.5, 1.0, 2.0])
def test_case3_is_unit_invariant(w_delay, w_risk):
    """Seconds or minutes: the same P, and every label scaled by 1/60, whatever the weights
    (the reference delay is expressed in the same unit: 1 s = 1/60 min)."""
    df = pd.read_csv(TEST_DATA / "case3_grid_5x5.csv")
    kw = dict(R="R_A", D="D_A", w_risk=w_risk, w_delay=w_delay)
    sec, res_s, route_s = hyperpath_frame(df, 1, 20, delay_ref=1.0, **kw)
    mins = df.assign(C=df["C"] / 60.0, D_A=df["D_A"] / 60.0)
    out_m, res_m, route_m = hyperpath_frame(mins, 1, 20, delay_ref=1.0 / 60.0, **kw)
    np.testing.assert_allclose(out_m["P"], sec["P"], atol=1e-12)
    assert route_m == route_s
    assert res_m.origin_cost == pytest.approx(res_s.origin_cost / 60.0, rel=1e-12)
    if w_delay != 1.0:
        # without the reference (1 in each unit), the plan changes with the unit
        _, naive, _ = hyperpath_frame(mins, 1, 20, **kw)
        assert naive.origin_cost != pytest.approx(res_s.origin_cost / 60.0, rel=1e-6)


# ------------------------------------------------------------------------------------------
# Invariants on random networks
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_invariants_and_heuristic_on_random_grids(seed):
    rng = np.random.default_rng(1000 + seed)
    nx, ny = int(rng.integers(3, 14)), int(rng.integers(3, 14))
    tail, head, C, R, D, xy = geometric_grid(nx, ny, seed)
    n = nx * ny
    o, d = rng.choice(n, size=2, replace=False)
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    plain = g.run(o, d)
    check_invariants(tail, head, plain, o, d, n)
    h = euclid_heuristic(xy, o)
    guided = g.run(o, d, heuristic=h)
    check_invariants(tail, head, guided, o, d, n)
    assert guided.origin_cost == pytest.approx(plain.origin_cost, rel=1e-12)
    np.testing.assert_allclose(guided.P, plain.P, atol=1e-12)
    np.testing.assert_array_equal(guided.route_nodes, plain.route_nodes)
    assert guided.links_scanned <= plain.links_scanned
    # labels of the nodes on the hyperpath agree (with a heuristic, only those are final)
    on = plain.y > 0
    np.testing.assert_array_equal(guided.y > 0, on)
    np.testing.assert_allclose(guided.u[on], plain.u[on], rtol=1e-12)


def test_heuristic_prunes_and_early_stop_is_local():
    tail, head, C, R, D, xy = geometric_grid(60, 60, 7)
    n = 3600
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    o, d = 30 * 60 + 30, 30 * 60 + 40  # 10 links apart in the middle
    plain = g.run(o, d)
    guided = g.run(o, d, heuristic=euclid_heuristic(xy, o))
    full = g.run(0, n - 1)
    assert guided.origin_cost == pytest.approx(plain.origin_cost, rel=1e-12)
    np.testing.assert_allclose(guided.P, plain.P, atol=1e-12)
    assert plain.links_scanned < full.links_scanned / 5
    assert guided.links_scanned < plain.links_scanned
    # repeated queries on one graph give identical results (workspace is reset)
    again = g.run(o, d)
    np.testing.assert_array_equal(again.P, plain.P)
    np.testing.assert_array_equal(again.u, plain.u)
    assert again.links_scanned == plain.links_scanned


def test_bidirectional_never_both_accepted():
    tail, head, C, R, D, _ = geometric_grid(15, 15, 3)
    res = hyperstar(tail, head, C, R, D, 0, 224)
    m2 = tail.size // 2
    both = res.accepted[:m2] & res.accepted[m2:]
    assert not both.any()
    assert res.accepted.sum() > 100


# ------------------------------------------------------------------------------------------
# Link preference and weighting
# ------------------------------------------------------------------------------------------


def test_link_preference_values():
    R = np.array([0.0, 0.5, 1.0, 1.0, 0.2, 0.2, 0.0])
    D = np.array([2.0, 2.0, 2.0, 0.0, 0.0, INF, 0.5])
    F = link_preference(R, D)
    np.testing.assert_array_equal(F, [0.5, 0.25, 0.0, 0.0, INF, 0.0, 2.0])
    Fw = link_preference(R, D, w_risk=2.0, w_delay=0.5)
    np.testing.assert_allclose(Fw, [2**-0.5, 0.25 / 2**0.5, 0, 0, INF, 0, 2**0.5])
    # w_delay = 0 ignores the delay (D = 0 no longer special), R = 1 and D = inf still forbid
    F0 = link_preference(R, D, w_risk=1.0, w_delay=0.0)
    np.testing.assert_allclose(F0, [1.0, 0.5, 0.0, 0.0, 0.8, 0.0, 1.0])
    with pytest.raises(InputError, match="w_risk"):
        link_preference(R, D, w_risk=-1)


def test_weights_change_the_hyperpath():
    # two parallel links: a (risky, short wait) and b (safe, long wait)
    tail, head = [0, 0], [1, 1]
    C, R, D = [1.0, 1.0], [0.5, 0.0], [1.0, 2.0]
    base = hyperstar(tail, head, C, R, D, 0, 1)
    np.testing.assert_allclose(base.P, [0.5, 0.5])  # F = 0.5 and 0.5
    risk = hyperstar(tail, head, C, R, D, 0, 1, w_risk=3.0)
    np.testing.assert_allclose(risk.P, [0.125 / 0.625, 0.5 / 0.625])
    assert risk.origin_cost == pytest.approx(1.0 + 1.0 / 0.625)
    delay = hyperstar(tail, head, C, R, D, 0, 1, w_risk=0.0, w_delay=2.0)
    np.testing.assert_allclose(delay.P, [0.8, 0.2])


# ------------------------------------------------------------------------------------------
# Edge cases of docs/models/hyperstar.md
# ------------------------------------------------------------------------------------------


def diamond(D01=1.0, R01=0.0, D02=1.0, R02=0.0, C01=1.0, C02=1.0):
    """0 -> 1 -> 3 and 0 -> 2 -> 3; links 0:(0,1) 1:(0,2) 2:(1,3) 3:(2,3)."""
    tail = [0, 0, 1, 2]
    head = [1, 2, 3, 3]
    C = [C01, C02, 1.0, 2.0]
    R = [R01, R02, 0.0, 0.0]
    D = [D01, D02, 1.0, 1.0]
    return tail, head, C, R, D


def test_edge_d_zero_is_the_exact_limit():
    # u1 = 1 + 1 = 2, u2 = 2 + 1 = 3; at node 0: link 0 key 3, link 1 key 4.
    # D = 0 on link 0: u0 = 3 exactly, link 1 (key 4 > u0) is never accepted.
    t, h, C, R, D = diamond(D01=0.0)
    res = hyperstar(t, h, C, R, D, 0, 3)
    assert res.origin_cost == 3.0
    np.testing.assert_array_equal(res.P, [1.0, 0.0, 1.0, 0.0])
    assert not res.accepted[1]
    assert not np.isnan(res.u).any() and not np.isnan(res.P).any()
    # the D = 0 link arrives after an accepted link: earlier link drops out
    t, h, C, R, D = diamond(D02=0.0, C02=0.5)  # link 1 key 3.5 after link 0 (key 3), u0 = 4
    res = hyperstar(t, h, C, R, D, 0, 3)
    assert res.origin_cost == 3.5
    np.testing.assert_array_equal(res.P, [0.0, 1.0, 0.0, 1.0])
    np.testing.assert_array_equal(res.accepted, [False, True, True, True])
    # limit check: D -> 0 converges to the same answer
    t, h, C, R, D = diamond(D02=1e-9, C02=0.5)
    near = hyperstar(t, h, C, R, D, 0, 3)
    assert near.origin_cost == pytest.approx(3.5, abs=1e-8)
    np.testing.assert_allclose(near.P, res.P, atol=1e-8)


def test_edge_r_one_is_skipped_not_clipped():
    t, h, C, R, D = diamond(R01=1.0)
    res = hyperstar(t, h, C, R, D, 0, 3)
    assert res.F[0] == 0.0
    assert not res.accepted[0] and res.P[0] == 0.0
    assert res.origin_cost == pytest.approx(5.0)  # only 0 -> 2 -> 3: c 3 + waits 1 + 1
    np.testing.assert_array_equal(res.route_nodes, [0, 2, 3])
    # the only link fully visible: unreachable, not a cost of 1e20
    res = hyperstar([0], [1], [1.0], [1.0], [1.0], 0, 1)
    assert res.status == "unreachable" and res.origin_cost == INF


def test_edge_d_zero_and_r_one_is_forbidden():
    t, h, C, R, D = diamond(D01=0.0, R01=1.0)
    res = hyperstar(t, h, C, R, D, 0, 3)
    assert res.F[0] == 0.0
    assert res.origin_cost == pytest.approx(5.0)
    assert res.P[0] == 0.0 and not np.isnan(res.P).any()


def test_edge_d_infinite_is_forbidden():
    t, h, C, R, D = diamond(D01=INF)
    res = hyperstar(t, h, C, R, D, 0, 3)
    assert res.F[0] == 0.0 and res.P[0] == 0.0
    assert res.origin_cost == pytest.approx(5.0)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("R", 1.5, r"link 2 \(1 -> 3\): R = 1.5 is outside \[0, 1\]"),
        ("R", -0.1, r"link 2 .*R = -0.1 is outside"),
        ("D", -1.0, r"link 2 .*D = -1.0 is negative"),
        ("C", -1.0, r"link 2 .*C = -1.0 is negative"),
        ("C", INF, r"link 2 .*C = inf is not finite"),
        ("C", np.nan, r"link 2 .*C is NaN"),
        ("R", np.nan, r"link 2 .*R is NaN"),
        ("D", np.nan, r"link 2 .*D is NaN"),
    ],
)
def test_edge_invalid_values_name_the_link(field, value, match):
    t, h, C, R, D = diamond()
    arrays = {"C": list(C), "R": list(R), "D": list(D)}
    arrays[field][2] = value
    with pytest.raises(ValueError, match=match) as info:
        hyperstar(t, h, arrays["C"], arrays["R"], arrays["D"], 0, 3)
    assert isinstance(info.value, InputError)


def test_edge_invalid_arguments():
    t, h, C, R, D = diamond()
    with pytest.raises(InputError, match="origin"):
        hyperstar(t, h, C, R, D, 7, 3)
    with pytest.raises(InputError, match="tail"):
        hyperstar([0, -1], [1, 0], [1, 1], [0, 0], [1, 1], 0, 1)
    with pytest.raises(InputError, match=r"heuristic\[1\]"):
        hyperstar(t, h, C, R, D, 0, 3, heuristic=[0.0, np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match=r"heuristic\[2\]"):
        hyperstar(t, h, C, R, D, 0, 3, heuristic=[0.0, 0.0, -1.0, 0.0])
    with pytest.raises(InputError, match="heuristic\\[origin\\]"):
        hyperstar(t, h, C, R, D, 0, 3, heuristic=[1.0, 0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="one value per node"):
        hyperstar(t, h, C, R, D, 0, 3, heuristic=[0.0])


def test_edge_ties_are_rejected_and_zero_costs_keep_h_acyclic():
    # zero-cost, zero-delay links: a link whose key equals u_i exactly is rejected, so the
    # zero-cost two-way pairs (1, 0)/(0, 2) and (2, 1)/(1, 2) never form a cycle in H
    tail = [0, 1, 1, 2]
    head = [2, 2, 0, 1]
    C = [0.0, 0.0, 0.0, 0.0]
    R = [0.0, 0.0, 0.0, 0.0]
    D = [0.0, 0.0, 0.0, 0.0]
    res = hyperstar(tail, head, C, R, D, 1, 2)
    assert res.origin_cost == 0.0
    np.testing.assert_array_equal(res.accepted, [True, True, False, False])
    np.testing.assert_array_equal(res.P, [0.0, 1.0, 0.0, 0.0])
    # zero-cost two-way links with positive delay: flow is conserved
    tail = [0, 1, 1, 2, 2, 3]
    head = [1, 0, 2, 1, 3, 2]
    res = hyperstar(tail, head, [0.0] * 6, [0.0] * 6, [1.0, 2.0, 1.0, 2.0, 1.0, 2.0], 0, 3)
    assert res.origin_cost == pytest.approx(3.0)
    np.testing.assert_allclose(res.P, [1, 0, 1, 0, 1, 0])
    check_invariants(np.array(tail), np.array(head), res, 0, 3, 4)


def test_edge_unreachable_origin():
    tail, head = [0, 2], [1, 3]
    res = hyperstar(tail, head, [1.0, 1.0], [0.0, 0.0], [1.0, 1.0], 0, 3)
    assert res.status == "unreachable"
    assert res.origin_cost == INF
    assert res.P.sum() == 0.0 and res.y.sum() == 0.0
    assert res.route_nodes.size == 0 and res.route_links.size == 0
    assert not np.isnan(res.u).any() and not np.isnan(res.P).any()
    assert res.u[2] == pytest.approx(2.0)  # the label of a node that does reach


def test_edge_origin_is_destination():
    t, h, C, R, D = diamond()
    res = hyperstar(t, h, C, R, D, 3, 3)
    assert res.status == "ok" and res.origin_cost == 0.0
    assert res.P.sum() == 0.0
    np.testing.assert_array_equal(res.route_nodes, [3])


def test_frame_string_labels_and_heuristic_mapping():
    df = pd.DataFrame(
        {
            "tail": ["a", "a", "b", "c"],
            "head": ["b", "c", "d", "d"],
            "C": [1.0, 1.0, 1.0, 1.5],
            "R": [0.0, 0.0, 0.0, 0.0],
            "D": [1.0, 1.0, 1.0, 1.0],
            "extra": ["x", "y", "z", "w"],
        }
    )
    out, res, route = hyperpath_frame(df, "a", "d")
    assert route == ["a", "b", "d"]
    assert list(out.columns) == ["tail", "head", "C", "R", "D", "extra", "accepted", "P"]
    # u_b = 2, u_c = 2.5; u_a = (1 + 3 + 3.5) / 2 = 3.75; equal P: route by link index
    assert res.origin_cost == pytest.approx(3.75)
    np.testing.assert_allclose(out["P"], [0.5, 0.5, 0.5, 0.5])
    _, res2, _ = hyperpath_frame(df, "a", "d", heuristic={"a": 0, "b": 1, "c": 1, "d": 2})
    assert res2.origin_cost == pytest.approx(3.75)
    np.testing.assert_allclose(res2.P, res.P, atol=1e-15)
    with pytest.raises(InputError, match="unknown origin 'z'"):
        hyperpath_frame(df, "z", "d")
    with pytest.raises(InputError, match="missing column 'R'"):
        hyperpath_frame(df.drop(columns="R"), "a", "d")
    bad = df.assign(D=["1", "x", "1", "1"])
    with pytest.raises(InputError, match="column 'D', row 1: 'x' is not a number"):
        hyperpath_frame(bad, "a", "d")
    with pytest.raises(InputError, match=r"link 1 \('a' -> 'c'\): R = 2.0"):
        hyperpath_frame(df.assign(R=[0, 2.0, 0, 0]), "a", "d")


@pytest.mark.parametrize("seed", range(8))
def test_invariants_with_special_values(seed):
    """D = 0, C = 0, R = 1 and D = inf sprinkled on random grids: still a proper flow."""
    rng = np.random.default_rng(500 + seed)
    nx, ny = int(rng.integers(3, 12)), int(rng.integers(3, 12))
    tail, head, C, R, D, _ = geometric_grid(nx, ny, seed)
    m, n = tail.size, nx * ny
    pick = rng.random(m)
    D[pick < 0.1] = 0.0
    C[(pick > 0.1) & (pick < 0.2)] = 0.0
    R[(pick > 0.2) & (pick < 0.25)] = 1.0
    D[(pick > 0.25) & (pick < 0.3)] = INF
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    o, d = (int(k) for k in rng.choice(n, size=2, replace=False))
    plain = g.run(o, d)
    if plain.status != "ok":
        assert plain.P.sum() == 0.0
        return
    assert not np.isnan(plain.u).any() and not np.isnan(plain.P).any()
    check_invariants(tail, head, plain, o, d, n)
    assert np.all(plain.P[g.F == 0] == 0.0)
    exact = g.undelayed_distance(o)
    assert exact[o] == 0.0
    use = g.F > 0
    assert np.all(exact[head[use]] <= exact[tail[use]] + C[use] + 1e-12)  # consistent
    guided = g.run(o, d, heuristic="dijkstra")
    assert guided.origin_cost == pytest.approx(plain.origin_cost, rel=1e-12)
    np.testing.assert_allclose(guided.P, plain.P, atol=1e-12)


def test_graphs_sharing_a_workspace_give_their_own_results() -> None:
    """Two graphs of the same links with other costs and preferences (one with a fifth of
    its links unusable, one with more usable links than the other), queried in turn in
    one workspace, give exactly what each gives in a workspace of its own."""
    tail, head, C, R, D, xy = geometric_grid(12, 9, seed=7)
    n = 12 * 9
    rng = np.random.default_rng(8)
    F1 = link_preference(R, D)
    F1[rng.random(F1.size) < 0.2] = 0.0  # fewer usable links than the second graph
    F2 = link_preference(rng.uniform(0, 0.9, C.size), rng.uniform(0.05, 3.0, C.size))
    C2 = C * rng.uniform(1.0, 2.0, C.size)
    alone1 = HyperstarGraph.from_preference(tail, head, C, F1, n)
    alone2 = HyperstarGraph.from_preference(tail, head, C2, F2, n)
    shared1 = HyperstarGraph.from_preference(tail, head, C, F1, n)
    shared2 = HyperstarGraph.from_preference(tail, head, C2, F2, n, share_with=shared1)
    assert shared2._ws is shared1._ws and shared1._ws.mu >= np.count_nonzero(F2 > 0)
    blocked = rng.random(C.size) < 0.05
    for origin in (0, 17, 40, 77):
        h = euclid_heuristic(xy, origin)
        for kw in ({}, {"blocked": blocked}):
            for alone, shared in ((alone1, shared1), (alone2, shared2), (alone1, shared1)):
                a = alone.run(origin, n - 1, heuristic=h, **kw)
                b = shared.run(origin, n - 1, heuristic=h, **kw)
                assert a.origin_cost == b.origin_cost
                np.testing.assert_array_equal(a.P, b.P)
                np.testing.assert_array_equal(a.accepted, b.accepted)
                np.testing.assert_array_equal(a.route_links, b.route_links)


def test_a_workspace_is_shared_only_by_graphs_of_the_same_links() -> None:
    tail, head, C, R, D, _ = geometric_grid(4, 3, seed=1)
    g = HyperstarGraph(tail, head, C, R, D)
    other = HyperstarGraph(tail[:-1], head[:-1], C[:-1], R[:-1], D[:-1], n_nodes=12)
    with pytest.raises(InputError, match="same nodes and links"):
        other.share_workspace(g)


def test_a_graph_with_other_costs_is_the_graph_built_with_them() -> None:
    """``with_costs``: the same links, preference and workspace with other costs give
    exactly the graph built afresh with those costs; bad costs are named."""
    tail, head, C, R, D, xy = geometric_grid(10, 8, seed=3)
    n = 10 * 8
    F = link_preference(R, D)
    g = HyperstarGraph.from_preference(tail, head, C, F, n)
    C2 = C * np.random.default_rng(4).uniform(1.0, 3.0, C.size)
    other = g.with_costs(C2)
    fresh = HyperstarGraph.from_preference(tail, head, C2, F, n)
    assert other._ws is g._ws and other._in_idx is g._in_idx
    for origin in (0, 33):
        h = euclid_heuristic(xy, origin)
        for a, b in ((other, fresh), (g, HyperstarGraph.from_preference(tail, head, C, F, n))):
            x, y = a.run(origin, n - 1, heuristic=h), b.run(origin, n - 1, heuristic=h)
            assert x.origin_cost == y.origin_cost
            np.testing.assert_array_equal(x.P, y.P)
    bad = C2.copy()
    bad[5] = np.inf
    with pytest.raises(InputError, match=r"link 5 \(5 -> 6\): C = inf is invalid"):
        g.with_costs(bad)
    with pytest.raises(InputError, match="one value per link"):
        g.with_costs(C2[:-1])


def test_float32_costs_are_searched_as_their_float64_copies() -> None:
    """Costs held as float32 (the planner's) are kept as they are, not copied to
    float64, and every query gives, bit for bit, what their float64 copy gives: in the
    graph, per query, with a heuristic and with blocked links; the shortest paths on
    float32 weights likewise."""
    from ugvplan.engine.shortest import ShortestPaths

    tail, head, C, R, D, xy = geometric_grid(11, 9, seed=5)
    n = 11 * 9
    F = link_preference(R, D)
    c32 = (C * np.random.default_rng(6).uniform(1.0, 2.0, C.size)).astype(np.float32)
    g32 = HyperstarGraph.from_preference(tail, head, c32, F, n)
    g64 = HyperstarGraph.from_preference(tail, head, c32.astype(np.float64), F, n)
    assert g32.C is c32 and g64.C.dtype == np.float64
    blocked = np.random.default_rng(7).random(C.size) < 0.05
    for origin in (0, 23, 50):
        h = euclid_heuristic(xy, origin)
        for kw in ({}, {"blocked": blocked}, {"costs": c32[::-1].copy()}):
            k64 = {k: v.astype(np.float64) if k == "costs" else v for k, v in kw.items()}
            a, b = (
                g32.run(origin, n - 1, heuristic=h, **kw),
                g64.run(origin, n - 1, heuristic=h, **k64),
            )
            assert a.origin_cost == b.origin_cost
            np.testing.assert_array_equal(a.u, b.u)
            np.testing.assert_array_equal(a.P, b.P)
            np.testing.assert_array_equal(a.accepted, b.accepted)
    np.testing.assert_array_equal(g32.undelayed_distance(3), g64.undelayed_distance(3))
    paths = ShortestPaths(tail, head, n)
    for origin in (0, 40):
        x, y = paths.search(c32, origin, n - 1), paths.search(c32.astype(np.float64), origin, n - 1)
        assert x[0] == y[0]
        np.testing.assert_array_equal(x[1], y[1])
        for got, want in zip(
            paths.tree(c32, origin), paths.tree(c32.astype(np.float64), origin), strict=True
        ):
            np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("seed", [0, 1])
def test_grouped_positions_are_the_stable_argsort(seed) -> None:
    """The adjacency's counting sort gives the order of a stable argsort (keys with no
    position included, a mask or none), its group starts those of a bincount, int32."""
    from ugvplan.engine.shortest import grouped_positions

    rng = np.random.default_rng(seed)
    keys = rng.integers(0, 40, 5000).astype(np.int32)
    keys[keys == 7] = 8  # an empty group
    for where in (None, rng.random(keys.size) < 0.6):
        pos, starts = grouped_positions(keys, 45, where)
        sel = np.arange(keys.size) if where is None else np.flatnonzero(where)
        want = sel[np.argsort(keys[sel], kind="stable")]
        assert pos.dtype == np.int32
        np.testing.assert_array_equal(pos, want)
        np.testing.assert_array_equal(np.diff(starts), np.bincount(keys[sel], minlength=45))
        assert starts[0] == 0 and starts[7] == starts[8]


def test_positions_in_groups_concatenate_the_groups_asked() -> None:
    """The positions of the groups asked, one group after the other in the order asked
    (an empty group and no group at all included)."""
    from ugvplan.engine.shortest import grouped_positions, positions_in_groups

    rng = np.random.default_rng(3)
    keys = rng.integers(0, 30, 2000).astype(np.int32)
    keys[keys == 4] = 5  # group 4 is empty
    pos, starts = grouped_positions(keys, 30)
    for groups in ([17, 4, 2, 29], [4], [], list(rng.permutation(30))):
        want = [pos[starts[k] : starts[k + 1]] for k in groups]
        got = positions_in_groups(pos, starts, np.array(groups, dtype=np.int64))
        np.testing.assert_array_equal(got, np.concatenate([np.zeros(0, pos.dtype), *want]))


def test_cut_off_tells_a_pocket_by_hand() -> None:
    """0 → 1 → 2 → 3 (the goal) and 1 → 4: with 2 → 3 blocked the start's pocket is
    {0, 1, 2, 4}, told cut off; visiting at most 2 nodes it cannot tell; unblocked, or
    from the goal, it is not cut off; a link of no preference does not count."""
    from ugvplan.engine.shortest import ShortestPaths

    tail, head = np.array([0, 1, 2, 1]), np.array([1, 2, 3, 4])
    paths = ShortestPaths(tail, head, 5)
    C, F = np.ones(4), np.ones(4)
    blocked = np.array([False, False, True, False])
    assert paths.cut_off(0, 3, C, F, blocked, 10) is True
    assert paths.cut_off(0, 3, C, F, blocked, 2) is None
    assert paths.cut_off(0, 3, C, F, np.zeros(4, bool), 10) is False
    assert paths.cut_off(3, 3, C, F, blocked, 10) is False
    assert paths.cut_off(0, 3, C, np.array([1.0, 0.0, 1.0, 1.0]), np.zeros(4, bool), 10)
    with pytest.raises(InputError, match="one preference and block per arc"):
        paths.cut_off(0, 3, C, F, blocked[:3], 10)


@pytest.mark.parametrize("seed", range(3))
def test_cut_off_agrees_with_the_hyperstar_search(seed: int) -> None:
    """On a grid with many links blocked and some of no preference, the walk from an
    origin says it is cut off exactly when Hyperstar finds it unreachable, and with a
    small limit it says so or says it cannot tell, never the opposite."""
    from ugvplan.engine.shortest import ShortestPaths

    rng = np.random.default_rng(seed)
    tail, head, C, R, D, _ = geometric_grid(12, 10, seed=seed)
    n = 12 * 10
    F = link_preference(R, D)
    F[rng.random(F.size) < 0.1] = 0.0
    g = HyperstarGraph.from_preference(tail, head, C, F, n)
    paths = ShortestPaths(tail, head, n)
    told = {True: 0, False: 0}
    for share in (0.15, 0.3, 0.45):
        blocked = rng.random(C.size) < share
        for origin in range(n - 1):
            cut = paths.cut_off(origin, n - 1, C, F, blocked, n)
            assert cut is not None
            res = g.run(origin, n - 1, blocked=blocked)
            assert cut == (res.status == "unreachable")
            told[cut] += 1
            small = paths.cut_off(origin, n - 1, C, F, blocked, 5)
            assert small is None or small == cut
    assert told[True] and told[False]  # both cases met
