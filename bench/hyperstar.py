"""Benchmark of the Hyperstar engine against edsger's Cython Spiess–Florian (all-to-one).

Usage::

    .venv/bin/python bench/hyperstar.py            # 300x300 and 1000x1000 grids
    .venv/bin/python bench/hyperstar.py --small    # 60x60 and 100x100 (smoke test)

Two-way grids with unit-length links, random C in [0.5, 5), D in [0.05, 3), R in [0, 0.9)
(seed 0). Every time is the best of 5 runs after a warm-up (JIT compilation excluded), with
the graph built once (``HyperstarGraph`` / edsger's CSC arrays) as both libraries allow.
edsger has no early stop nor heuristic: its time is always the all-to-one solve. The
heuristic is the Manhattan distance from the origin times min C, computed inside the timed
query. Each row also checks the result against edsger (|du_origin|, max |dP|).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import numpy as np

from ugvplan.engine.hyperstar import HyperstarGraph

# Some edsger wheels die with SIGILL at import (0.1.7 without AVX-512), which no `except`
# catches: probe the import in a fresh interpreter first (the tests' own probe).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import probe_import

_why_not = probe_import("edsger.spiess_florian")
if _why_not is not None:  # pragma: no cover
    sys.exit(f"bench/hyperstar.py needs edsger (pip install -e '.[test]'): {_why_not}")
sf = importlib.import_module("edsger.spiess_florian")

REPEATS = 5


def two_way_grid(nx: int, ny: int, seed: int = 0):
    """Return tail, head, C, R, D of a two-way ``nx`` x ``ny`` grid and node coordinates."""
    rng = np.random.default_rng(seed)
    idx = np.arange(nx * ny, dtype=np.int64).reshape(ny, nx)
    a = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
    b = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])
    tail = np.concatenate([a, b])
    head = np.concatenate([b, a])
    m = tail.size
    C = rng.uniform(0.5, 5.0, m)
    D = rng.uniform(0.05, 3.0, m)
    R = rng.uniform(0.0, 0.9, m)
    ix = np.arange(nx * ny) % nx
    iy = np.arange(nx * ny) // nx
    return tail, head, C, R, D, ix, iy


class Edsger:
    """edsger's compute_SF_in with its CSC arrays built once (writable, as it needs)."""

    def __init__(self, tail, head, C, F, n):
        order = np.argsort(head, kind="stable")
        self.indptr = np.zeros(n + 1, dtype=np.uint32)
        self.indptr[1:] = np.cumsum(np.bincount(head, minlength=n))
        self.edge_idx = order.astype(np.uint32)
        self.C = np.array(C, dtype=np.float64)
        self.F = np.array(F, dtype=np.float64)
        self.tail = tail.astype(np.uint32)
        self.head = head.astype(np.uint32)
        self.n = n

    def run(self, origin, dest):
        v = np.zeros(self.tail.size)
        u = np.full(self.n, np.inf)
        sf.compute_SF_in(
            self.indptr,
            self.edge_idx,
            self.C,
            self.F,
            self.tail,
            self.head,
            np.array([origin], dtype=np.uint32),
            np.array([1.0]),
            v,
            u,
            self.n,
            dest,
        )
        return u, v


def best_of(fn, repeats=REPEATS):
    fn()  # warm-up (JIT, page faults)
    best = np.inf
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_grid(nx, ny, od_pairs, rows):
    tail, head, C, R, D, ix, iy = two_way_grid(nx, ny)
    n, m = nx * ny, tail.size
    t0 = time.perf_counter()
    g = HyperstarGraph(tail, head, C, R, D, n_nodes=n)
    build = time.perf_counter() - t0
    ed = Edsger(tail, head, C, g.F, n)
    cmin = float(C.min())

    def manhattan(o):
        return (np.abs(ix - ix[o]) + np.abs(iy - iy[o])) * cmin

    for label, o, d in od_pairs:
        t_ed, (u_ref, v_ref) = best_of(lambda o=o, d=d: ed.run(o, d))
        for hname in ("none", "manhattan"):
            if hname == "none":
                t_ug, res = best_of(lambda o=o, d=d: g.run(o, d))
            else:
                t_ug, res = best_of(lambda o=o, d=d: g.run(o, d, heuristic=manhattan(o)))
            du = abs(res.origin_cost - u_ref[o])
            dp = float(np.abs(res.P - v_ref).max())
            rows.append(
                (f"{nx}x{ny}", m, label, hname, t_ug, t_ed, t_ug / t_ed, res.links_scanned,
                 du, dp)
            )  # fmt: skip
    return build


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="small grids (smoke test)")
    args = ap.parse_args(argv)
    sizes = [(60, 100)] if args.small else [(300, 1000)]
    rows: list[tuple] = []
    builds = []
    for size, big in sizes:
        nx = ny = size
        mid = (ny // 2) * nx + nx // 2
        od = [
            ("corner->corner", 0, nx * ny - 1),
            ("OD 20 links", mid, mid + 10 + 10 * nx),
        ]
        builds.append((f"{nx}x{ny}", bench_grid(nx, ny, od, rows)))
        builds.append(
            (f"{big}x{big}", bench_grid(big, big, [("corner->corner", 0, big * big - 1)], rows))
        )
    head = (
        f"{'grid':>9} {'links':>9} {'query':>15} {'heuristic':>9} {'ugvplan s':>10} "
        f"{'edsger s':>9} {'ratio':>6} {'scanned':>9} {'|du_o|':>8} {'max|dP|':>8}"
    )
    print(f"Hyperstar vs edsger Spiess-Florian, best of {REPEATS} (ratio = ugvplan / edsger)")
    print(head)
    print("-" * len(head))
    for grid, m, q, h, tu, te, ratio, scanned, du, dp in rows:
        print(
            f"{grid:>9} {m:>9} {q:>15} {h:>9} {tu:>10.5f} {te:>9.5f} {ratio:>6.3f} "
            f"{scanned:>9} {du:>8.1e} {dp:>8.1e}"
        )
    print("graph build (validation + CSC, once): " + ", ".join(f"{g} {t:.3f} s" for g, t in builds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
