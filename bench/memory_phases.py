"""Benchmark: where a plan or evaluation job's memory goes, step by step. Runs one job's
work in a child process and samples, every ``--every`` seconds, its resident memory
(``/proc``) and its threads' stacks (``py-spy dump``, from outside: a sampler inside the
process would hold the frames it reads, and with them the locals of functions that have
returned, such as a region's tables, until Python's cycle collector runs); prints one line
per change of the ``ugvplan`` frames (time, MiB, the main thread's innermost frames, then
each worker thread's innermost one), then the peak and where it came. Needs ``py-spy``
(``.venv/bin/pip install -e '.[bench]'``).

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

``travel_times`` times the maneuvers of a member batch as the ``travel_times`` rule does
(:func:`ugvplan.models.travel_times.batch_partials`, then
:func:`~ugvplan.models.travel_times.write_batch`), members ``0 .. --members - 1``; the whole
tile, after ``bench/scale.py tile``'s member stages::

    .venv/bin/python bench/memory_phases.py travel_times bench/out/tile/results/tile \\
        --members 2 --out /tmp/times_phases
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

PAGE = os.sysconf("SC_PAGE_SIZE")
#: a thread's header and a frame in ``py-spy dump``'s output
THREAD = re.compile(r"^Thread (0x[0-9A-Fa-f]+|\d+)")
FRAME = re.compile(r"^\s+(\S+) \((\S*ugvplan/\S+?)\.py:(\d+)\)")


def rss_mib(pid: int) -> float:
    """A process's resident memory, MiB (0 once it has ended)."""
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE / 2**20
    except (FileNotFoundError, ProcessLookupError):
        return 0.0


def ugvplan_stacks(py_spy: str, pid: int) -> list[list[str]]:
    """The ``ugvplan`` frames of each thread of ``pid`` (``module.function:line``,
    outermost first; the main thread's first), from ``py-spy dump``."""
    out = subprocess.run(
        [py_spy, "dump", "--pid", str(pid), "--nonblocking"],
        capture_output=True, text=True, check=False,
    ).stdout  # fmt: skip
    stacks: list[list[str]] = []
    main = 0
    for line in out.splitlines():
        if t := THREAD.match(line):
            if t.group(1) == str(pid):
                main = len(stacks)
            stacks.append([])
        elif stacks and (m := FRAME.match(line)):
            func, path, lineno = m.groups()
            stacks[-1].append(f"{Path(path).stem}.{func}:{lineno}")
    if stacks:
        stacks.insert(0, stacks.pop(main))
    return [stack[::-1] for stack in stacks]


def sample(cmd: list[str], every: float) -> list[tuple[float, float, list[str], list[str]]]:
    """Run ``cmd`` and sample it until it ends: (seconds, MiB, the main thread's frames,
    the innermost frame of each other thread with ``ugvplan`` frames)."""
    py_spy = shutil.which("py-spy", path=str(Path(sys.executable).parent)) or shutil.which("py-spy")
    if py_spy is None:
        sys.exit("memory_phases: py-spy is not installed (.venv/bin/pip install -e '.[bench]')")
    child = subprocess.Popen(cmd)
    t0 = time.perf_counter()
    samples = []
    while child.poll() is None:
        mib = rss_mib(child.pid)
        stacks = ugvplan_stacks(py_spy, child.pid)
        if stacks:
            workers = [stack[-1] for stack in stacks[1:] if stack]
            samples.append((time.perf_counter() - t0, mib, stacks[0], workers))
        time.sleep(every)
    if child.returncode:
        sys.exit(f"memory_phases: the job failed (exit {child.returncode})")
    return samples


def report(samples: list[tuple[float, float, list[str], list[str]]], depth: int) -> None:
    """Print a line per change of the frames shown, then the peak."""
    last = None
    for t, mib, stack, workers in samples:
        where = " > ".join(stack[-depth:]) + "".join(f" | {w}" for w in sorted(workers))
        if where != last:
            print(f"{t:7.1f} s {mib:8,.0f} MiB  {where}")
            last = where
    t, mib, stack, workers = max(samples, key=lambda s: s[1])
    threads = "".join(f" | {w}" for w in sorted(workers))
    print(f"peak {mib:,.0f} MiB at {t:.1f} s: {' > '.join(stack)}{threads}")


def plan(args: argparse.Namespace) -> None:
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.plan.mission import MapBase, plan_and_write, read_region
    from ugvplan.plan.planner import PlannerOptions
    from ugvplan.settings import Mission, RegionSettings

    region = args.region
    settings = RegionSettings.read(region / "region.json")
    data = read_region(region)
    vehicle = load_vehicle(settings.vehicle)
    base = MapBase(settings.dem, region / "grid" / "cells.parquet",
                   region / "observers.parquet", data)  # fmt: skip
    mission = Mission.from_dict({"start": list(args.start), "goal": list(args.goal)})
    plan_and_write(data, mission, vehicle, PlannerOptions(), args.out, {}, base, True)


def evaluate(args: argparse.Namespace) -> None:
    from ugvplan.evaluation.evaluate import evaluate_plan

    overrides = {
        key: value
        for key, value in (("realizations", args.realizations),
                           ("tradeoff_realizations", args.tradeoff_realizations))
        if value is not None
    }  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    evaluate_plan(args.region, args.plan, args.out, overrides, workers=args.workers)


def travel_times(args: argparse.Namespace) -> None:
    from ugvplan.io.raster import read_dem
    from ugvplan.models.travel_times import GRAPH_COLUMNS, batch_partials, write_batch
    from ugvplan.models.vehicle import load_vehicle
    from ugvplan.settings import RegionSettings, job_blocks
    from ugvplan.terrain.grid import read_graph
    from ugvplan.terrain.soils import load_soil_table

    region = args.region
    settings = RegionSettings.read(region / "region.json")
    # the rule's params.speed_model: the typed block, None when the region sets none
    params = job_blocks({"speed_model": settings.speed_model or None}).speed_model
    partials = batch_partials(
        read_dem(settings.dem),
        read_graph(region / "grid", geometry=False, columns=GRAPH_COLUMNS),
        range(args.members),
        settings.member,
        load_vehicle(settings.vehicle),
        load_soil_table(settings.soil_table),
        params,
    )
    args.out.mkdir(parents=True, exist_ok=True)
    write_batch(partials, args.out / "partial.parquet", args.out / "half_partial.parquet")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--every", type=float, default=0.2, help="seconds between samples")
    ap.add_argument("--depth", type=int, default=3, help="innermost frames printed")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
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
    t = sub.add_parser("travel_times", help="time a member batch as the travel_times rule does")
    t.add_argument("region", type=Path, help="results/<region> of a finished run")
    t.add_argument("--members", type=int, default=2, help="members 0 .. N - 1 (default 2)")
    t.add_argument("--out", type=Path, required=True, help="folder of the batch's partials")
    t.set_defaults(run=travel_times)
    args = ap.parse_args()
    if args.child:  # the job itself, sampled by the parent
        args.run(args)
        return
    report(sample([sys.executable, __file__, "--child", *sys.argv[1:]], args.every), args.depth)


if __name__ == "__main__":
    main()
