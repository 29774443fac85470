"""Cross-check of the Hyperstar engine against edsger's Cython Spiess–Florian solver.

With no heuristic, Hyperstar is Spiess & Florian with the frequency F = (1 - R) / D. edsger's
``HyperpathGenerating.run()`` fails with pandas >= 3 (read-only buffer), so its kernel
``edsger.spiess_florian.compute_SF_in`` is called directly with writable arrays.

Some edsger wheels (0.1.7) die with SIGILL at import on CPUs without AVX-512, which would
kill the whole test run at collection: the import is probed in a subprocess first, and the
cross-checks are skipped, with what happened, when the probe fails.
"""

from __future__ import annotations

import importlib
import signal

import numpy as np
import pytest
from conftest import TEST_DATA, grid_arcs, probe_import

from ugvplan.engine.hyperstar import HyperstarGraph

EDSGER_SKIP = probe_import("edsger.spiess_florian")
needs_edsger = pytest.mark.skipif(EDSGER_SKIP is not None, reason=str(EDSGER_SKIP))
# imported in-process only once a fresh interpreter survived the import
sf = importlib.import_module("edsger.spiess_florian") if EDSGER_SKIP is None else None


def test_probe_import_names_the_signal_that_killed_the_interpreter(tmp_path):
    (tmp_path / "dies_at_import.py").write_text(
        "import os, signal\nos.kill(os.getpid(), signal.SIGILL)\n"
    )
    reason = probe_import("dies_at_import", sys_path=[tmp_path])
    assert reason is not None
    assert "SIGILL" in reason and f"signal {int(signal.SIGILL)}" in reason
    assert "dies_at_import" in reason and "CPU instructions" in reason


def test_probe_import_reports_an_import_error_and_passes_a_good_module(tmp_path):
    assert probe_import("json") is None
    reason = probe_import("no_such_module_here", sys_path=[tmp_path])
    assert reason is not None and "ModuleNotFoundError" in reason


def two_way_grid(nx: int, ny: int, rng: np.random.Generator, risk: bool):
    tail, head = grid_arcs(nx, ny)
    m = tail.size
    C = rng.uniform(0.1, 2.0, m)
    D = rng.uniform(0.05, 3.0, m)
    R = rng.uniform(0.0, 0.95, m) if risk else np.zeros(m)
    return tail, head, C, R, D


def edsger_sf(tail, head, C, F, n, origin, dest):
    """All-to-one Spiess–Florian of edsger: labels u and link volumes for demand 1."""
    m = tail.size
    order = np.argsort(head, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.uint32)
    indptr[1:] = np.cumsum(np.bincount(head, minlength=n))
    v = np.zeros(m)
    u = np.full(n, np.inf)
    sf.compute_SF_in(
        indptr,
        order.astype(np.uint32),
        np.array(C, dtype=np.float64),
        np.array(F, dtype=np.float64),
        tail.astype(np.uint32),
        head.astype(np.uint32),
        np.array([origin], dtype=np.uint32),
        np.array([1.0]),
        v,
        u,
        n,
        dest,
    )
    return u, v


@needs_edsger
@pytest.mark.parametrize("risk", [False, True], ids=["R=0", "random R"])
@pytest.mark.parametrize("seed", range(8))
def test_matches_edsger_on_random_two_way_grids(seed, risk):
    rng = np.random.default_rng(seed + (100 if risk else 0))
    nx, ny = int(rng.integers(4, 25)), int(rng.integers(4, 25))
    n = nx * ny
    tail, head, C, R, D = two_way_grid(nx, ny, rng, risk)
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    for _ in range(3):
        o, d = (int(k) for k in rng.choice(n, size=2, replace=False))
        res = g.run(o, d)
        u_ref, v_ref = edsger_sf(tail, head, C, g.F, n, o, d)
        assert res.status == "ok"
        assert res.origin_cost == pytest.approx(u_ref[o], rel=1e-9, abs=1e-9)
        # every label the early stop settled (u <= u_origin) equals edsger's all-to-one label
        settled = res.u <= res.origin_cost
        assert settled.sum() >= 2
        np.testing.assert_allclose(res.u[settled], u_ref[settled], rtol=1e-9, atol=1e-9)
        assert np.all(u_ref[~settled] > res.origin_cost)
        np.testing.assert_allclose(res.P, v_ref, rtol=0, atol=1e-9)
        assert (res.P > 0).sum() == (v_ref > 1e-15).sum()


@needs_edsger
def test_matches_edsger_on_the_whole_grid_corner_to_corner():
    rng = np.random.default_rng(42)
    tail, head, C, R, D = two_way_grid(40, 40, rng, risk=True)
    n = 1600
    res = HyperstarGraph(tail, head, C, R, D, n_nodes=n).run(0, n - 1)
    u_ref, v_ref = edsger_sf(tail, head, C, res.F, n, 0, n - 1)
    settled = res.u <= res.origin_cost
    assert settled.mean() > 0.9
    np.testing.assert_allclose(res.u[settled], u_ref[settled], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.P, v_ref, rtol=0, atol=1e-9)
    assert res.origin_cost == pytest.approx(u_ref[0], rel=1e-12)


@needs_edsger
@pytest.mark.parametrize("scenario", ["A", "B", "C"])
def test_thesis_case3_matches_edsger(scenario):
    import pandas as pd

    from ugvplan.engine.hyperstar import hyperpath_frame

    df = pd.read_csv(TEST_DATA / "case3_grid_5x5.csv")
    _, res, _ = hyperpath_frame(df, 1, 20, R=f"R_{scenario}", D=f"D_{scenario}")
    codes, labels = pd.factorize(pd.concat([df["tail"], df["head"]], ignore_index=True))
    m, n = len(df), len(labels)
    labels = list(labels)
    o, d = labels.index(1), labels.index(20)
    u_ref, v_ref = edsger_sf(codes[:m], codes[m:], df["C"].to_numpy(), res.F, n, o, d)
    assert res.origin_cost == pytest.approx(u_ref[o], rel=1e-12)
    np.testing.assert_allclose(res.P, v_ref, atol=1e-12)
    assert (v_ref > 1e-15).sum() == {"A": 19, "B": 19, "C": 7}[scenario]
