"""Writing outputs so that they are complete or absent.

Every writer goes to a temporary name beside the target and renames it at the end, so
an interrupted job never leaves a half-written Parquet, GeoPackage, JSON or PNG behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

import pandas as pd


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.part{os.getpid()}{path.suffix}")
    if tmp.exists():
        tmp.unlink()
    try:
        yield tmp
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_table(df: pd.DataFrame, path: str | Path) -> None:
    """Write a DataFrame (or GeoDataFrame, as GeoParquet with its CRS) to Parquet."""
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)


def write_layers(layers: dict, path: str | Path) -> None:
    """Write several GeoDataFrames as the layers of one GeoPackage."""
    with atomic_path(path) as tmp:
        for name, gdf in layers.items():
            gdf.to_file(tmp, layer=name, driver="GPKG", mode="a" if tmp.exists() else "w")


def _json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no infinity (RFC 8259)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item"):
        return _json_safe(value.item())
    return value


def write_json(data: dict, path: str | Path) -> None:
    """Write JSON, with non-finite numbers as ``null``."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(_json_safe(data), indent=2) + "\n")
