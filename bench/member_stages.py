"""Benchmark: the two member stages (line of sight, speed model) per Monte Carlo member,
on one thread, on a region the workflow has already tessellated.

Loads the region's inputs as the ``visibility`` and ``travel_times`` rules do (its
``region.json``, DEM, grid, observers, vehicle and soil table), times one member of each
to compile, then ``--members`` members of each (``visibility_batch``, ``batch_partials``)
on one numba thread, as a job with ``threads: 1`` runs them, and prints the seconds per
member. ``--profile`` adds the functions that take the most time (``cProfile``, by own
time), the kernels among them.

To compare two versions of the code, run it with each on ``PYTHONPATH`` (for example a
``git worktree`` of the older commit), one after the other on a quiet machine.

Usage::

    .venv/bin/python bench/member_stages.py [REGION_RESULTS] [--members 4] [--profile]

``REGION_RESULTS`` defaults to ``bench/out/square/results/square`` (written by
``bench/scale.py square``).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from collections.abc import Callable
from pathlib import Path

import numba

from ugvplan.io.files import read_table
from ugvplan.io.raster import read_dem
from ugvplan.models.travel_times import GRAPH_COLUMNS, batch_partials
from ugvplan.models.vehicle import load_vehicle
from ugvplan.models.visibility import visibility_batch
from ugvplan.settings import RegionSettings
from ugvplan.terrain.grid import read_graph
from ugvplan.terrain.soils import load_soil_table

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "bench" / "out" / "square" / "results" / "square"


def stages(folder: Path) -> dict[str, Callable[[list[int]], object]]:
    """The two member stages of the region in ``folder``, as functions of the members."""
    s = RegionSettings.read(folder / "region.json")
    dem = read_dem(folder / s.dem)  # region.json's paths are relative to its folder
    cells = read_table(folder / "grid" / "cells.parquet", ["cell", "x", "y"])
    observers = read_table(folder / "observers.parquet")
    spec = s.observers.candidates
    candidates = s.observers.load_candidates(dem, folder / spec.file) if spec else None
    graph = read_graph(folder / "grid", geometry=False, columns=GRAPH_COLUMNS)
    vehicle = load_vehicle(folder / s.vehicle)
    soils = load_soil_table(folder / s.soil_table)

    def line_of_sight(members: list[int]) -> object:
        return visibility_batch(
            dem, cells, observers, members, s.member,
            target_height_m=s.visibility.target_height_m, curvature=s.visibility.curvature,
            candidates=candidates, detection=s.observers.detection_model(),
        )  # fmt: skip

    def speed_model(members: list[int]) -> object:
        return batch_partials(dem, graph, members, s.member, vehicle, soils, s.model_params())

    return {"line of sight": line_of_sight, "speed model": speed_model}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    numba.set_num_threads(1)
    members = list(range(1, args.members + 1))
    total = 0.0
    for name, run in stages(args.folder).items():
        run([0])  # compile (or load the compiled kernels)
        profile = cProfile.Profile() if args.profile else None
        t0 = time.perf_counter()
        if profile is not None:
            profile.runcall(run, members)
        else:
            run(members)
        per_member = (time.perf_counter() - t0) / len(members)
        total += per_member
        print(f"{name}: {per_member:.3f} s per member ({len(members)} members, one thread)")
        if profile is not None:
            out = io.StringIO()
            pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(8)
            print("\n".join(out.getvalue().splitlines()[6:]))
    print(f"both stages: {total:.3f} s per member")


if __name__ == "__main__":
    main()
