"""Benchmark: travel times of ~10^7 maneuvers × 2 soil states for one member, and the
partial aggregates of a member batch.

A synthetic 12-connected hex graph of a 100 km² region at 30 m spacing
(:func:`ugvplan.terrain.grid.lattice_graph`: ~128 k cells, ~1.5 M links, ~10.6 M maneuvers with
|β| ≤ 90°), random smooth terrain and random soils. Prints the time of one member's
travel times as a ``travel_times`` job computes them (gradients, the per-link limits,
every maneuver and half-link in both soil states, folded into the batch's partial
aggregates as they are computed), on one thread (as a job with ``threads: 1``) and on all
of numba's, plus the peak memory of the process. Goal: < 10 s per member.

Run: ``.venv/bin/python bench/mobility.py [--side-km 10] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import resource
import time

import numba
import numpy as np

from ugvplan.models.mobility import LIMIT_NAMES, half_link_times_on
from ugvplan.models.travel_times import (
    GraphArrays,
    TimeAccumulator,
    maneuver_times_chunked,
    member_terrain,
)
from ugvplan.models.vehicle import load_vehicle
from ugvplan.terrain.grid import lattice_graph, square_lattice
from ugvplan.terrain.soils import load_soil_table


def terrain(x: np.ndarray, y: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth random hills (grades up to ~70 %) plus 0.3 m i.i.d. noise."""
    rng = np.random.default_rng(seed)
    z = np.zeros_like(x)
    for _ in range(12):
        k = rng.uniform(2 * np.pi / 3000, 2 * np.pi / 300, 2)
        z += rng.uniform(2, 15) * np.sin(k[0] * x + rng.uniform(0, 6)) * np.cos(k[1] * y)
    return z + rng.normal(0, 0.3, x.size)


def one_member(arrays, z, vehicle, soils, partials) -> float:
    """Seconds for one member as a ``travel_times`` job times it: its terrain, every
    maneuver in both soil states folded into the batch partials as computed, the
    half-links."""
    man, dep, arr = partials
    t0 = time.perf_counter()
    terrain_ = member_terrain(arrays, z, vehicle, soils)
    man.add_maneuver_times(terrain_, arrays)
    d, r, d_c, r_c = half_link_times_on(terrain_)
    dep.add(d, d_c)
    arr.add(r, r_c)
    return time.perf_counter() - t0


def empty_partials(arrays) -> tuple[TimeAccumulator, TimeAccumulator, TimeAccumulator]:
    return (
        TimeAccumulator.empty(arrays.n_maneuvers),
        TimeAccumulator.empty(arrays.n_links),
        TimeAccumulator.empty(arrays.n_links),
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--side-km", type=float, default=10.0, help="region side (default 10 km)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    t0 = time.perf_counter()
    graph = lattice_graph(*square_lattice(args.side_km * 1000.0, 30.0), 30.0)
    soils = load_soil_table()
    rng = np.random.default_rng(1)
    graph.cells["soil"] = rng.choice(np.array(soils.classes), len(graph.cells))
    arrays = GraphArrays.from_graph(graph, soils)
    z = terrain(arrays.x, arrays.y)
    vehicle = load_vehicle()
    n = arrays.n_maneuvers
    print(
        f"graph: {arrays.x.size:,} cells, {arrays.n_links:,} links, {n:,} maneuvers "
        f"({time.perf_counter() - t0:.1f} s to build)"
    )
    small = lattice_graph(*square_lattice(200.0, 30.0), 30.0)  # compile / load the kernels
    sa = GraphArrays.from_graph(small, soils)
    one_member(sa, np.zeros(sa.x.size), vehicle, soils, empty_partials(sa))
    partials = empty_partials(arrays)
    best = {}
    for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
        numba.set_num_threads(threads)
        best[threads] = min(
            one_member(arrays, z, vehicle, soils, partials) for _ in range(args.repeat)
        )
    figures = ", ".join(
        f"{t} thread{'s' * (t > 1)} {s:.2f} s ({2 * n / s / 1e6:.1f} M maneuver-states/s)"
        for t, s in best.items()
    )
    print(
        f"one member, {n:,} maneuvers x 2 states (+ {arrays.n_links:,} half-links) folded "
        f"into the batch partials as a travel_times job does: {figures}"
    )
    _, dry = maneuver_times_chunked(member_terrain(arrays, z, vehicle, soils), arrays)
    dry = dry[0]
    codes, counts = np.unique(dry, return_counts=True)
    share = ", ".join(f"{LIMIT_NAMES[c]} {k / n:.1%}" for c, k in zip(codes, counts, strict=True))
    print(f"dry limits: {share}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    print(f"peak RSS of this process: {peak:.2f} GB")


if __name__ == "__main__":
    main()
