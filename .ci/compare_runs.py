"""Compare two `results/` folders of the same config (a local run and a SLURM run).

Usage: python .ci/compare_runs.py RESULTS_A RESULTS_B

Every Parquet table must be equal (`DataFrame.equals`), every GeoTIFF band equal (NaN,
the float nodata, equal to NaN), every JSON document equal except for measured wall
times, and every text export (CSV, GPX, KML) byte-identical. Logs, benchmarks and
pictures are not compared. Exit 1 on the first list of differences, naming the files.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import rasterio

SKIPPED_DIRS = {"logs", "benchmarks"}
SKIPPED_SUFFIXES = {".png", ".log", ".html"}
TEXT_SUFFIXES = {".csv", ".gpx", ".kml", ".txt"}
# measured wall times: the only values that differ between two runs of the same config
TIMING_KEYS = {"planning_time_s", "time_s", "wall_s", "seconds"}


def _files(root: Path) -> set[Path]:
    return {
        p.relative_to(root)
        for p in root.rglob("*")
        if p.is_file()
        and not SKIPPED_DIRS & set(p.relative_to(root).parts)
        and p.suffix not in SKIPPED_SUFFIXES
    }


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _equal(a: Path, b: Path) -> bool:
    if a.suffix == ".parquet":
        return pd.read_parquet(a).equals(pd.read_parquet(b))
    if a.suffix == ".json":
        return _without_timings(json.loads(a.read_text())) == _without_timings(
            json.loads(b.read_text())
        )
    if a.suffix == ".tif":
        with rasterio.open(a) as ra, rasterio.open(b) as rb:
            xa, xb = ra.read(), rb.read()
            nan = bool(np.issubdtype(xa.dtype, np.floating))  # NaN is the float nodata
            return ra.transform == rb.transform and np.array_equal(xa, xb, equal_nan=nan)
    if a.suffix in TEXT_SUFFIXES:
        return a.read_bytes() == b.read_bytes()
    return True  # other formats (e.g. GeoPackage) carry write times; their tables are Parquet


def main(a: Path, b: Path) -> int:
    files_a, files_b = _files(a), _files(b)
    problems = [f"only in {a}: {p}" for p in sorted(files_a - files_b)]
    problems += [f"only in {b}: {p}" for p in sorted(files_b - files_a)]
    compared = 0
    for rel in sorted(files_a & files_b):
        compared += 1
        if not _equal(a / rel, b / rel):
            problems.append(f"differs: {rel}")
    if problems:
        print("\n".join(problems))
        return 1
    print(f"outputs equal: {compared} files compared ({a} vs {b})")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
