"""Benchmark: where a plan job's memory goes, phase by phase. Plans one mission of a
finished run in this process as the ``plan`` rule does (:func:`ugvplan.plan.mission.
plan_and_write`, the region's tables released as the graph is built; the planner's default
options, which a region without a ``planner`` block plans with) while a thread
samples the process's resident memory every ``--every`` seconds together with the
``ugvplan`` functions on the main thread's stack; prints one line per change of the
innermost functions (time, MiB, stack), then the peak and where it came.

``bench/peak_rss.py`` gives a job's peak as Snakemake runs it; this says which step of it
holds what. The whole tile's west–east mission (after ``bench/tile_mission.py``'s
workflow part)::

    .venv/bin/python bench/plan_phases.py bench/out/tile_west_east/results/tile \\
        --start 377500 3798000 --goal 411000 3798000 --out /tmp/plan_phases
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mib() -> float:
    """This process's resident memory, MiB."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * PAGE / 2**20


class StackSampler:
    """Samples (seconds, MiB, the main thread's ``ugvplan`` frames outermost first)."""

    def __init__(self, every: float) -> None:
        self.every = every
        self.samples: list[tuple[float, float, list[str]]] = []
        self._main = threading.get_ident()
        self._stop = threading.Event()
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            frame = sys._current_frames().get(self._main)
            stack = []
            while frame is not None:
                code = frame.f_code
                if "ugvplan" in code.co_filename:
                    stack.append(f"{Path(code.co_filename).stem}.{code.co_name}:{frame.f_lineno}")
                frame = frame.f_back
            self.samples.append((time.perf_counter() - self._t0, rss_mib(), stack[::-1]))
            self._stop.wait(self.every)

    def __enter__(self) -> StackSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("region", type=Path, help="results/<region> of a finished run")
    ap.add_argument("--start", type=float, nargs=2, required=True, metavar=("X", "Y"))
    ap.add_argument("--goal", type=float, nargs=2, required=True, metavar=("X", "Y"))
    ap.add_argument("--out", type=Path, required=True, help="plan folder to write")
    ap.add_argument("--every", type=float, default=0.2, help="seconds between samples")
    ap.add_argument("--depth", type=int, default=3, help="innermost frames printed")
    args = ap.parse_args()

    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.plan.mission import MapBase, plan_and_write, read_region
    from ugvplan.plan.planner import PlannerOptions
    from ugvplan.settings import Mission, RegionSettings

    region = args.region
    settings = RegionSettings.read(region / "region.json")
    with StackSampler(args.every) as sampler:
        data = read_region(region)
        vehicle = load_vehicle(settings.vehicle)
        base = MapBase(settings.dem, region / "grid" / "cells.parquet",
                       region / "observers.parquet", data)  # fmt: skip
        mission = Mission.from_dict({"start": list(args.start), "goal": list(args.goal)})
        plan_and_write(data, mission, vehicle, PlannerOptions(), args.out, {}, base, True)
    last = None
    for t, mib, stack in sampler.samples:
        where = " > ".join(stack[-args.depth :])
        if where != last:
            print(f"{t:7.1f} s {mib:8,.0f} MiB  {where}")
            last = where
    t, mib, stack = max(sampler.samples, key=lambda s: s[1])
    print(f"peak {mib:,.0f} MiB at {t:.1f} s: {' > '.join(stack)}")


if __name__ == "__main__":
    main()
