"""Benchmark: the whole workflow at scale, with wall time, peak memory and disk per stage.

Cases (each a region of the Big Tujunga 30 m SRTM DEM shipped in ``data/``):

* ``square`` — a 10 km × 10 km square at 30 m spacing (≈ 128 k cells, ≈ 10.6 M maneuvers),
  40 members, 20 observers on the highest ground around it, one corner-to-corner mission
  with the default held-out evaluation (100 realizations);
* ``members200`` — the same square with 200 members, up to the aggregated costs and risk
  (the members stage only), to check that memory stays flat and time grows linearly;
* ``tile`` — the whole DEM tile (≈ 690 km², ≈ 0.9 M cells, ≈ 75 M maneuvers), 40 members,
  one mission, 20 held-out realizations.

Each case runs ``snakemake --cores 2`` in its own work folder (default
``bench/out/<case>``) and prints the elapsed time, the table of
``bench/workflow_stages.py`` (jobs, wall time and peak RSS per stage, from the
``benchmark:`` files), the largest peak RSS of any job and the size of ``results/``, then
the unit costs a cluster run is sized with: job seconds per member and km² for the member
stages, per km² for the others, and the peak RSS of one job per km² — with the projection
of a run of ``--project AREA_KM2 MEMBERS`` (default 700 km², 200 members) from them.

Usage::

    .venv/bin/python bench/scale.py square [members200] [tile] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import yaml
from workflow_stages import stage_table

from ugvplan.terrain.hexgrid import hex_area

REPO = Path(__file__).resolve().parents[1]
DEM = REPO / "data" / "bigtujunga_srtm30m_utm11.tif"
SQUARE = [389000, 3793000, 399000, 3803000]


def region(case: str) -> dict:
    """The region block of a case."""
    r = {
        "dem": str(DEM),
        "spacing_m": 30,
        "soil": {"class": "GF"},
        "dem_error": {"rmse_m": 0.35, "corr_length_m": 90},
        "members": 40,
        "observers": {"auto": "highest", "count": 20, "band_m": 1500},
    }
    if case in ("square", "members200"):
        r["bounds"] = SQUARE
        r["missions"] = {"corner": {"start": [389114, 3793635], "goal": [398700, 3802710]}}
    if case == "members200":
        r["members"] = 200
        r["evaluation"] = {"realizations": 0}
    if case == "tile":
        r["missions"] = {"across": {"start": [378500, 3790500], "goal": [410000, 3806000]}}
        r["observers"]["band_m"] = 0
        r["evaluation"] = {"realizations": 20}
    return r


MEMBER_STAGES = ("visibility", "travel_times")


def unit_costs(table: pd.DataFrame, area_km2: float, members: int) -> pd.DataFrame:
    """Per stage: job seconds per unit (member × km² for the member stages, km² for the
    others) and the largest job's peak RSS per km² (MB)."""
    t = table.droplevel(0)
    per_member = t.index.isin(MEMBER_STAGES)
    units = pd.Series(area_km2, index=t.index).where(~per_member, area_km2 * members)
    return pd.DataFrame(
        {
            "unit": pd.Series("km²", index=t.index).where(~per_member, "member·km²"),
            "job_s_per_unit": t["total_s"] / units,
            "rss_mb_per_km2": t["max_rss_mb"] / area_km2,
        }
    )


def projection(costs: pd.DataFrame, area_km2: float, members: int) -> str:
    """Job seconds of a run of that size from the unit costs (linear in area, and in
    members for the member stages), and the largest job's memory."""
    per_member = costs.index.isin(MEMBER_STAGES)
    seconds = costs["job_s_per_unit"] * area_km2 * (1 + per_member * (members - 1))
    memory = costs["rss_mb_per_km2"] * area_km2
    return (
        f"projected for {area_km2:g} km² and {members} members: "
        f"{seconds.sum() / 3600:.1f} h of job time ({seconds[per_member].sum() / 3600:.1f} h "
        f"in member batches), largest job ~{memory.max() / 1000:.1f} GB ({memory.idxmax()})"
    )


def du(path: Path) -> int:
    """Bytes of the files under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def report_costs(results: Path, case: str, project: tuple[float, int]) -> None:
    """Print the unit costs of a finished case and the projection of ``project``."""
    table = stage_table(results)
    reg = region(case)
    cells = pq.read_metadata(results / case / "grid" / "cells.parquet").num_rows
    area_km2 = cells * hex_area(reg["spacing_m"]) / 1e6
    costs = unit_costs(table, area_km2, reg["members"])
    print(f"\nunit costs ({cells:,} cells = {area_km2:.0f} km², {reg['members']} members):")
    print(costs.to_string(float_format=lambda v: f"{v:.4g}"))
    print(projection(costs, *project))


def run_snakemake(workdir: Path, regions: dict, targets: list[str]) -> float:
    """``snakemake --cores 2`` on a config of ``regions`` written into ``workdir`` (the
    whole workflow, or ``targets``); the elapsed seconds. A failed run stops the script
    with the end of its output."""
    workdir.mkdir(parents=True, exist_ok=True)
    config = {"results": "results", "members_per_job": 20, "regions": regions}
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    cmd = [
        str(Path(sys.executable).parent / "snakemake"), *targets,
        "--snakefile", str(REPO / "Snakefile"), "--directory", str(workdir),
        "--configfile", str(workdir / "config.yaml"), "--replace-workflow-config",
        "--cores", "2", "--quiet", "rules",
    ]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True)
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"{', '.join(regions)}: snakemake failed")
    return time.perf_counter() - t0


def run_case(case: str, workdir: Path, project: tuple[float, int]) -> None:
    # from scratch: an end-to-end figure, not an update of an earlier run
    for old in ("results", ".snakemake"):
        shutil.rmtree(workdir / old, ignore_errors=True)
    workdir.mkdir(parents=True, exist_ok=True)
    targets = []
    if case == "members200":
        targets = [f"results/{case}/maneuver_costs.parquet", f"results/{case}/risk.parquet"]
    elapsed = run_snakemake(workdir, {case: region(case)}, targets)
    results = workdir / "results"
    table = stage_table(results)
    print(f"\n== {case}: {elapsed:.0f} s end to end (snakemake --cores 2) ==")
    print(table.to_string())
    print(f"sum of job wall times: {table['total_s'].sum():.1f} s")
    print(f"largest job peak RSS: {table['max_rss_mb'].max() / 1000:.2f} GB")
    print(f"results/: {du(results) / 1e9:.2f} GB")
    report_costs(results, case, project)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="+", choices=("square", "members200", "tile"))
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out")
    ap.add_argument("--project", nargs=2, type=float, default=(700.0, 200),
                    metavar=("AREA_KM2", "MEMBERS"))  # fmt: skip
    args = ap.parse_args()
    project = (args.project[0], int(args.project[1]))
    for case in args.cases:
        run_case(case, args.workdir / case, project)


if __name__ == "__main__":
    main()
