"""Benchmark: a missions file of 200 missions on bench/scale.py's 100 km² square, planned,
evaluated and mapped in groups of ``missions_per_job`` (one job per group, see
docs/results.md#batches-of-missions).

Builds a CSV of 200 random start/goal pairs (seeded; at least 2 km apart, 300 m inside the
square) on the ``square`` region of bench/scale.py (10 km × 10 km at 30 m spacing, ≈ 10.6 M
maneuvers, 40 members), runs ``snakemake --cores 2`` on it in a temporary folder (or
``--workdir``) with ``--resources mem_mb`` the machine's memory, and prints from the
``benchmark:`` files:

* the job time per mission of the group jobs (plan_batch, evaluate_batch,
  interactive_maps_batch: their summed wall time over the 200 missions) and of the region
  stages (once per region, whatever the missions);
* the run's wall time;
* the projection of 1,000 missions on 50 nodes: the groups of ``missions_per_job`` run in
  parallel, a node taking one group's plan, evaluation and map jobs in turn (the per-mission
  times above, so each job's fixed start-up is counted per mission as measured), after the
  region stages.

It takes hours on 2 cores (the evaluation drives every mission through the held-out
realizations: about 100 s of job time per planned mission with 20 realizations, one
evaluation job at a time; 200 missions are about 6 h); ``-n`` only builds the workflow's
DAG and prints its job counts. Missions that do not plan (a start or goal cut off by
impassable ground) are listed as failed in ``missions.csv`` and are not evaluated: the
evaluation and map times are per planned mission, each group job's peak RSS is printed.
Stopped early, the benchmark files of the jobs that finished under ``--workdir`` still give
the per-mission job times.

Usage::

    .venv/bin/python bench/missions200.py [-n] [--per-job 2] [--realizations 20]
        [--missions 200] [--workdir DIR] [--evaluate-threads 1]
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from scale import REPO, SQUARE, region

from ugvplan.workflow.resources import job_memory_mb, memory_limit_mb, region_size

CASE = "missions200"
GROUP_RULES = ("plan_batch", "evaluate_batch", "interactive_maps_batch")
#: The projected run: missions and nodes.
PROJECT = (1000, 50)


def missions_csv(path: Path, n: int, seed: int = 200) -> None:
    """``n`` random start/goal pairs in the square, in the DEM CRS (UTM 11N)."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = SQUARE
    margin = 300.0
    rows: list[dict] = []
    while len(rows) < n:
        sx, gx = rng.uniform(x0 + margin, x1 - margin, 2)
        sy, gy = rng.uniform(y0 + margin, y1 - margin, 2)
        if math.hypot(gx - sx, gy - sy) < 2000:
            continue
        rows.append(
            {
                "name": f"m{len(rows):03d}",
                "start_x": round(sx, 1),
                "start_y": round(sy, 1),
                "goal_x": round(gx, 1),
                "goal_y": round(gy, 1),
            }
        )
    pd.DataFrame(rows).to_csv(path, index=False)


def write_config(workdir: Path, n: int, per_job: int, realizations: int) -> dict:
    workdir.mkdir(parents=True, exist_ok=True)
    missions_csv(workdir / "missions.csv", n)
    r = region("square")
    r.pop("missions")
    r["missions_file"] = str(workdir / "missions.csv")
    r["missions_per_job"] = per_job
    r["evaluation"] = {"realizations": realizations}
    config = {"results": "results", "members_per_job": 20, "regions": {CASE: r}}
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return r


def job_seconds(results: Path) -> pd.DataFrame:
    """Per rule, the summed wall time (``s``) and the largest peak RSS of one job
    (``max_rss``, MB), from results/<case>/benchmarks/*.tsv."""
    rows: dict[str, dict[str, float]] = {}
    for tsv in sorted((results / CASE / "benchmarks").glob("*.tsv")):
        rule = re.sub(r"_(g|b)\d+$", "", tsv.stem)
        rule = re.sub(r"^(plan|evaluate|interactive_map)_(?!batch).*", r"\1", rule)
        last = pd.read_csv(tsv, sep="\t").iloc[-1]
        row = rows.setdefault(rule, {"s": 0.0, "max_rss": 0.0})
        row["s"] += float(last["s"])
        row["max_rss"] = max(row["max_rss"], float(last["max_rss"]))
    if not rows:
        raise SystemExit(f"no benchmark files under {results / CASE}")
    return pd.DataFrame(rows).T.sort_index()


def report(results: Path, elapsed: float, n: int, per_job: int) -> None:
    """Print the job time per mission of the group jobs and the projection. A mission
    that does not plan (its start or goal cut off) is not evaluated or mapped: the
    evaluation and map times are per planned mission."""
    jobs = job_seconds(results)
    table = results / CASE / "missions.csv"
    planned = int((pd.read_csv(table)["status"] == "ok").sum()) if table.exists() else n
    group = jobs.reindex(list(GROUP_RULES)).fillna(0.0)
    per_mission = group["s"] / pd.Series(
        {"plan_batch": n, "evaluate_batch": planned, "interactive_maps_batch": planned}
    ).clip(lower=1)
    once = jobs["s"].drop(list(GROUP_RULES), errors="ignore")
    print(f"\n== {CASE}: {n} missions ({planned} planned) in groups of {per_job}: "
          f"{elapsed:.0f} s wall time (snakemake --cores 2) ==")  # fmt: skip
    print("job time per mission (s; evaluation and maps per planned mission), "
          "largest job (MB):")  # fmt: skip
    for rule in GROUP_RULES:
        print(f"  {rule:24s} {per_mission[rule]:8.2f} s   {group.loc[rule, 'max_rss']:8.0f} MB")
    print(f"  total {per_mission.sum():.2f} s per mission")
    print(f"region stages (once): {once.sum():.0f} s of job time")
    summed = float(jobs["s"].sum())
    print(
        f"wall time {elapsed:.0f} s = {elapsed / (summed / 2):.2f}x the job time summed over "
        f"2 cores ({summed:.0f} s / 2)"
    )
    missions, nodes = PROJECT
    groups = math.ceil(missions / per_job)
    rounds = math.ceil(groups / nodes)
    wall = rounds * per_job * per_mission.sum()
    print(
        f"projected for {missions:,} missions on {nodes} nodes ({groups} groups of {per_job}, "
        f"{rounds} round(s)): {missions * per_mission.sum() / 3600:.1f} h of job time, "
        f"~{wall / 60:.0f} min of wall time for the missions after the region stages"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", "--dry-run", action="store_true", help="build the DAG only")
    ap.add_argument("--missions", type=int, default=200)
    ap.add_argument("--per-job", type=int, default=2,
                    help="missions_per_job (on 25 GB at most 9 fit on the square)")  # fmt: skip
    ap.add_argument("--realizations", type=int, default=20, help="held-out realizations")
    ap.add_argument("--workdir", type=Path, default=None, help="default a temporary folder")
    ap.add_argument("--evaluate-threads", type=int, default=None,
                    help="threads of an evaluate_batch job (snakemake --set-threads; default "
                         "the rule's 2: one job at a time on 2 cores)")  # fmt: skip
    args = ap.parse_args()
    workdir = (args.workdir or Path(tempfile.mkdtemp(prefix=f"{CASE}-"))).resolve()
    r = write_config(workdir, args.missions, args.per_job, args.realizations)
    cells, maneuvers = region_size({"spacing_m": r["spacing_m"], "connectivity": 12}, tuple(SQUARE))
    mem = job_memory_mb("evaluate", maneuvers, cells, min(args.per_job, args.missions))
    limit = int(memory_limit_mb())
    print(f"{workdir}: {args.missions} missions, missions_per_job {args.per_job}; an "
          f"evaluate_batch job asks ~{mem / 1000:.1f} GB (of {limit / 1000:.1f} GB)")  # fmt: skip
    cmd = [
        str(Path(sys.executable).parent / "snakemake"),
        "--snakefile", str(REPO / "Snakefile"), "--directory", str(workdir),
        "--configfile", str(workdir / "config.yaml"), "--replace-workflow-config",
        "--cores", "2", "--resources", f"mem_mb={limit}",
    ]  # fmt: skip
    if args.evaluate_threads is not None:
        cmd += ["--set-threads", f"evaluate_batch={args.evaluate_threads}"]
    if args.dry_run:
        proc = subprocess.run([*cmd, "-n"], cwd=workdir, capture_output=True, text=True)
        text = proc.stdout + proc.stderr
        if proc.returncode != 0:
            raise SystemExit(text[-3000:])
        print(text[text.index("Job stats:") :].split("\n\n")[0])
        return
    t0 = time.perf_counter()
    proc = subprocess.run([*cmd, "--quiet", "rules"], cwd=workdir, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"{CASE}: snakemake failed")
    report(workdir / "results", elapsed, args.missions, args.per_job)


if __name__ == "__main__":
    main()
