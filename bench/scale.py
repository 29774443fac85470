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
``benchmark:`` files), the largest peak RSS of any job and the size of ``results/``.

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

import yaml
from workflow_stages import stage_table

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


def du(path: Path) -> int:
    """Bytes of the files under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def run_case(case: str, workdir: Path) -> None:
    # from scratch: an end-to-end figure, not an update of an earlier run
    for old in ("results", ".snakemake"):
        shutil.rmtree(workdir / old, ignore_errors=True)
    workdir.mkdir(parents=True, exist_ok=True)
    config = {"results": "results", "members_per_job": 20, "regions": {case: region(case)}}
    (workdir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    targets = []
    if case == "members200":
        targets = [f"results/{case}/maneuver_costs.parquet", f"results/{case}/risk.parquet"]
    cmd = [
        str(Path(sys.executable).parent / "snakemake"),
        "--snakefile", str(REPO / "Snakefile"), "--directory", str(workdir),
        "--configfile", str(workdir / "config.yaml"), "--replace-workflow-config",
        "--cores", "2", "--quiet", "rules", *targets,
    ]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"{case}: snakemake failed")
    results = workdir / "results"
    table = stage_table(results)
    print(f"\n== {case}: {elapsed:.0f} s end to end (snakemake --cores 2) ==")
    print(table.to_string())
    print(f"sum of job wall times: {table['total_s'].sum():.1f} s")
    print(f"largest job peak RSS: {table['max_rss_mb'].max() / 1000:.2f} GB")
    print(f"results/: {du(results) / 1e9:.2f} GB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="+", choices=("square", "members200", "tile"))
    ap.add_argument("--workdir", type=Path, default=REPO / "bench" / "out")
    args = ap.parse_args()
    for case in args.cases:
        run_case(case, args.workdir / case)


if __name__ == "__main__":
    main()
