"""The memory model of the workflow's jobs: the estimate each rule requests as
``mem_mb``, and the check that refuses a region too big for the machine before any job.
"""

from __future__ import annotations

import math
import os

from ugvplan.errors import InputError

#: Peak memory of a job: (MB fixed, bytes per maneuver, bytes per cell). Fitted to the
#: peak RSS of each rule (Snakemake's benchmark files) in bench/scale.py's square (10.6 M
#: maneuvers) and tile (74 M) cases and in ``make run`` (0.1–0.6 M, batches of 4 missions
#: per plan and evaluation job), then raised by 10–20 % so that every measured job fits.
#: The cost merge streams row groups, so its memory does not grow with the maneuvers (it
#: grew from 0.45 to 0.78 GB from 2 to 10 member batches on the 100 km² square).
#: ``plan`` was refitted on the tile's plan job once it dropped the region's tables
#: before planning: 11.26 GB on 74.2 M maneuvers (16.5 GB before, above the previous
#: estimate of 9.9 GB). Its benchmark file had missed the peak of the graph's build:
#: sampled every 0.2 s (bench/peak_rss.py) the job took 13,653 MiB, and 11,829 MiB once the
#: graph is built chunk by chunk; 175 bytes per maneuver put it 10 % under the estimate.
#: Since the last graph's build drops the tables as it goes and a plan keeps what writing
#: reads, the tile's plan job takes 9,033 MiB, and 8,032 MiB since it plans the soil
#: states first and drops their costs after them; the estimate is kept for the plan_batch
#: jobs it also sizes, which hold the tables for their next mission. ``travel_times`` was
#: below its job on the tile (9,211 MiB against 6,752 MiB estimated: a member's link tables
#: were still held while the next member's were built); sampled from outside
#: (bench/memory_phases.py travel_times), the batch now peaks at 7,906 MiB while a member's
#: half-links are timed, and 115 bytes per maneuver put it 10 % under the estimate.
JOB_MEMORY = {
    "tessellate": (800, 70, 0),
    "visibility": (500, 0, 650),
    "travel_times": (550, 115, 0),
    "member_times": (550, 140, 0),
    "aggregate_risk": (400, 0, 2300),
    "aggregate_costs": (900, 0, 0),
    "plan": (650, 175, 0),
    "evaluate": (900, 300, 0),
    "region_maps": (1200, 58, 0),
}
#: Bytes per maneuver for each further mission a job holds at once (an evaluation batch
#: keeps one evaluator per mission: its priced costs, trees, sensor and map times, and the
#: two soil states' planners of ``hyperpath_belief``; a planning batch the last plan while
#: the next is made); a missions file's job holds its group, at most ``missions_per_job``
#: missions. Refitted on the 100 km² square's missions file (``bench/missions200.py
#: --missions 6 --per-job 3``: 10.78 M maneuvers; an evaluation job of 1 mission 2,888 MB,
#: of 3 missions 6,817 MB, so 185 bytes per maneuver per further mission; planning 2.35-2.6
#: GB for 1 mission, 2.92 GB for 3, at most 27 bytes), raised by 15-20 % for the evaluation
#: and doubled for the planning (one measured group each); they also cover ``make run``'s
#: groups (Big Tujunga's 4 missions on 0.64 M maneuvers: evaluation 1.27 GB, planning 0.77
#: GB). The previous fit (890 and 260 bytes, on groups of 2 taking 12.3 and 4.4 GB) was
#: measured before the evaluation and planning held less. The tile (74 M) was not measured.
PER_EXTRA_MISSION = {"evaluate": 220, "plan": 60}


def job_memory_mb(rule: str, n_maneuvers: int, n_cells: int, missions: int = 1) -> int:
    """Estimated peak memory of a job of ``rule`` on a region of that size, holding
    ``missions`` missions at once, in MB."""
    base, per_m, per_c = JOB_MEMORY.get(rule, (400, 0, 0))
    extra = PER_EXTRA_MISSION.get(rule, 0) * max(missions - 1, 0)
    return math.ceil(base + ((per_m + extra) * n_maneuvers + per_c * n_cells) / 1e6)


#: The rules whose job holds a whole group of a missions file at once.
GROUP_RULES = ("plan", "evaluate")


def check_missions_per_job(
    name: str,
    region: dict,
    box: tuple[float, float, float, float],
    limit_mb: float,
    per_job: int,
    given: bool,
) -> None:
    """Refuse a ``missions_per_job`` whose plan or evaluation job, holding that many
    missions at once, would need more memory than ``limit_mb`` (a job Snakemake could
    never schedule, or one that would run out of memory).

    Raises
    ------
    InputError
        Naming ``regions.<name>.missions_per_job``, the estimate and the largest number
        of missions per job that fits.
    """
    cells, maneuvers = region_size(region, box)

    def need(k: int) -> int:
        return max(job_memory_mb(rule, maneuvers, cells, k) for rule in GROUP_RULES)

    if need(per_job) <= limit_mb:
        return
    fits = 1
    while need(fits + 1) <= limit_mb:
        fits += 1
    value = f"{per_job}" if given else f"{per_job} (the default)"
    raise InputError(
        f"config: regions.{name}.missions_per_job = {value}: a plan or evaluation job "
        f"holding {per_job} missions of about {maneuvers:,} maneuvers each needs "
        f"~{need(per_job) / 1000:.1f} GB, more than the {limit_mb / 1000:.1f} GB a job may "
        f"use; set missions_per_job: {fits} or less, or give the jobs more memory "
        "(--resources mem_mb=...)"
    )


def region_size(region: dict, box: tuple[float, float, float, float]) -> tuple[int, int]:
    """Estimated (cells, maneuvers) of a region before tessellation: the box's hexagons and
    about 12 links × 7 maneuvers per cell (fewer at the edges)."""
    from ugvplan.terrain.hexgrid import hex_area

    area = max(box[2] - box[0], 0.0) * max(box[3] - box[1], 0.0)
    cells = int(area / hex_area(region["spacing_m"]))
    per_cell = 12 * 7 if region.get("connectivity", 12) == 12 else 6 * 3
    return cells, cells * per_cell


def check_memory(
    name: str, region: dict, box: tuple[float, float, float, float], limit_mb: float
) -> None:
    """Refuse a region whose heaviest job would need more memory than ``limit_mb``.

    Raises
    ------
    InputError
        With the estimate and the fixes.
    """
    cells, maneuvers = region_size(region, box)
    need = {rule: job_memory_mb(rule, maneuvers, cells) for rule in JOB_MEMORY}
    rule = max(need, key=need.__getitem__)
    if need[rule] > limit_mb:
        raise InputError(
            f"config: regions.{name}: about {cells:,} cells and {maneuvers:,} maneuvers need "
            f"~{need[rule] / 1000:.1f} GB in the {rule} job, more than the {limit_mb / 1000:.1f} "
            "GB available; use a coarser spacing_m, a smaller region (bounds), fewer members "
            "per job, or a cluster with more memory per job (--resources mem_mb=...)"
        )


def memory_limit_mb(global_mem_mb: float | None = None) -> float:
    """Memory a job may use: ``--resources mem_mb`` when given, else the machine's RAM."""
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e6
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        phys = float("inf")
    if global_mem_mb is None:
        return phys
    return min(phys, float(global_mem_mb))
