"""Benchmark: where a plan or evaluation job's memory goes, step by step. Runs one job's
work in this process while a thread samples the process's resident memory every
``--every`` seconds together with the ``ugvplan`` functions on the stacks of the threads
that run them (the main thread's innermost frames, then each worker thread's innermost
one); prints one line per change of those frames (time, MiB, stacks), then the peak and
where it came.

``bench/peak_rss.py`` gives a job's peak as Snakemake runs it; this says which step of it
holds what.

``plan`` plans one mission of a finished run as the ``plan`` rule does
(:func:`ugvplan.plan.mission.plan_and_write`, the region's tables released as the graph is
built; the planner's default options, which a region without a ``planner`` block plans
with). The whole tile's west–east mission (after ``bench/tile_mission.py``'s workflow
part)::

    .venv/bin/python bench/memory_phases.py plan bench/out/tile_west_east/results/tile \\
        --start 377500 3798000 --goal 411000 3798000 --out /tmp/plan_phases

``evaluate`` evaluates one plan folder as the ``evaluate`` rule does
(:func:`ugvplan.evaluation.evaluate.evaluate_plan`, the region's settings, with
``--realizations`` and ``--tradeoff-realizations`` in place of theirs where given)::

    .venv/bin/python bench/memory_phases.py evaluate bench/out/tile_west_east/results/tile \\
        --plan /tmp/plan_phases --out /tmp/evaluate_phases --realizations 2 \\
        --tradeoff-realizations 1
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path
from types import FrameType

PAGE = os.sysconf("SC_PAGE_SIZE")


def rss_mib() -> float:
    """This process's resident memory, MiB."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * PAGE / 2**20


def ugvplan_frames(frame: FrameType | None) -> list[str]:
    """The ``ugvplan`` frames of a stack, outermost first (``module.function:line``)."""
    stack = []
    while frame is not None:
        code = frame.f_code
        if "ugvplan" in code.co_filename:
            stack.append(f"{Path(code.co_filename).stem}.{code.co_name}:{frame.f_lineno}")
        frame = frame.f_back
    return stack[::-1]


class StackSampler:
    """Samples (seconds, MiB, the main thread's ``ugvplan`` frames outermost first, the
    innermost ``ugvplan`` frame of each other thread in one)."""

    def __init__(self, every: float) -> None:
        self.every = every
        self.samples: list[tuple[float, float, list[str], list[str]]] = []
        self._main = threading.get_ident()
        self._stop = threading.Event()
        self._t0 = time.perf_counter()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        me = threading.get_ident()
        while not self._stop.is_set():
            frames = sys._current_frames()
            main = ugvplan_frames(frames.get(self._main))
            workers = []
            for ident, frame in frames.items():
                if ident not in (self._main, me):
                    stack = ugvplan_frames(frame)
                    if stack:
                        workers.append(stack[-1])
            self.samples.append((time.perf_counter() - self._t0, rss_mib(), main, workers))
            self._stop.wait(self.every)

    def __enter__(self) -> StackSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def report(self, depth: int) -> None:
        """Print a line per change of the frames shown, then the peak."""
        last = None
        for t, mib, stack, workers in self.samples:
            where = " > ".join(stack[-depth:]) + "".join(f" | {w}" for w in sorted(workers))
            if where != last:
                print(f"{t:7.1f} s {mib:8,.0f} MiB  {where}")
                last = where
        t, mib, stack, workers = max(self.samples, key=lambda s: s[1])
        threads = "".join(f" | {w}" for w in sorted(workers))
        print(f"peak {mib:,.0f} MiB at {t:.1f} s: {' > '.join(stack)}{threads}")


def plan(args: argparse.Namespace) -> None:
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
    sampler.report(args.depth)


def evaluate(args: argparse.Namespace) -> None:
    from ugvplan.evaluation.evaluate import evaluate_plan

    overrides = {
        key: value
        for key, value in (("realizations", args.realizations),
                           ("tradeoff_realizations", args.tradeoff_realizations))
        if value is not None
    }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    with StackSampler(args.every) as sampler:
        evaluate_plan(args.region, args.plan, args.out, overrides, workers=args.workers)
    sampler.report(args.depth)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--every", type=float, default=0.2, help="seconds between samples")
    ap.add_argument("--depth", type=int, default=3, help="innermost frames printed")
    sub = ap.add_subparsers(dest="job", required=True)
    p = sub.add_parser("plan", help="plan one mission as the plan rule does")
    p.add_argument("region", type=Path, help="results/<region> of a finished run")
    p.add_argument("--start", type=float, nargs=2, required=True, metavar=("X", "Y"))
    p.add_argument("--goal", type=float, nargs=2, required=True, metavar=("X", "Y"))
    p.add_argument("--out", type=Path, required=True, help="plan folder to write")
    p.set_defaults(run=plan)
    e = sub.add_parser("evaluate", help="evaluate one plan folder as the evaluate rule does")
    e.add_argument("region", type=Path, help="results/<region> of a finished run")
    e.add_argument("--plan", type=Path, required=True, help="the plan folder")
    e.add_argument("--out", type=Path, required=True, help="where its evaluation goes")
    e.add_argument("--realizations", type=int, help="test realizations (default: the region's)")
    e.add_argument(
        "--tradeoff-realizations",
        type=int,
        help="validation realizations of the trade-off (default: the region's)",
    )
    e.add_argument("--workers", type=int, help="realizations at once (default numba's threads)")
    e.set_defaults(run=evaluate)
    args = ap.parse_args()
    args.run(args)


if __name__ == "__main__":
    main()
