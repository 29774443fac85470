"""Writing outputs so that they are complete or absent.

Every writer goes to a temporary name beside the target and renames it at the end, so
an interrupted job never leaves a half-written Parquet, GeoPackage, JSON or PNG behind.
A job killed outright (SIGKILL: the OOM killer, a cluster's time limit) leaves its hidden
temporary ``.<name>.part<pid><suffix>`` (or ``.<dir>.part<pid>``) behind; the next writer
of the same target removes those of processes no longer running
(:func:`remove_leftovers`).
"""

from __future__ import annotations

import contextlib
import glob
import json
import math
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq


def _running(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (ours always does)."""
    if pid == os.getpid():
        return True
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, under another user
        return True
    except (OverflowError, ValueError):  # no process has such a number
        return False
    return True


def remove_leftovers(path: str | Path, dry_run: bool = False) -> list[Path]:
    """Remove what killed writers of ``path`` left beside it.

    The temporary names of :func:`atomic_path` (``.<stem>.part<pid><suffix>``, with one
    more dot and ``.part<pid>`` per nested writer) and of :func:`atomic_dir`
    (``.<name>.part<pid>``, ``.<name>.old<pid>``) whose process no longer runs. Only one
    job writes a target at a time (Snakemake sees to it), so a leftover of a process that
    is not running here, even one of another machine of a cluster, is dead.

    Parameters
    ----------
    path : path
        The target (file or folder) about to be written.
    dry_run : bool
        Only list them.

    Returns
    -------
    list of pathlib.Path
        What was removed (or would be).
    """
    import shutil

    path = Path(path)
    if not path.parent.is_dir():
        return []
    stem, suffix = re.escape(path.stem), re.escape(path.suffix)
    name = re.escape(path.name)
    pattern = re.compile(
        rf"(?P<dots>\.+){stem}(?P<pids>(?:\.part\d+)+){suffix}"
        rf"|\.{name}\.(?:part|old)(?P<pid>\d+)"
    )
    removed = []
    for sibling in path.parent.glob(f".*{glob.escape(path.stem)}*"):
        m = pattern.fullmatch(sibling.name)
        if m is None:
            continue
        if m["pid"] is not None:
            pids = [int(m["pid"])]
        else:
            pids = [int(p) for p in re.findall(r"\d+", m["pids"])]
            if len(pids) != len(m["dots"]):
                continue
        if any(_running(pid) for pid in pids):
            continue
        if dry_run:
            pass
        elif sibling.is_dir() and not sibling.is_symlink():
            shutil.rmtree(sibling, ignore_errors=True)
        else:
            sibling.unlink(missing_ok=True)
        removed.append(sibling)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The leftovers of killed earlier writers of ``path`` are removed first
    (:func:`remove_leftovers`).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(path)
    tmp = path.with_name(f".{path.stem}.part{os.getpid()}{path.suffix}")
    if tmp.exists():
        tmp.unlink()
    try:
        yield tmp
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | Path]) -> Iterator[list[Path]]:
    """Yield temporary paths beside ``paths``; rename them all only when the block succeeds.

    For outputs that belong together but share their folder with other files (a plan's
    ``evaluation.*``): an error while writing any of them leaves every target as it was.

    Parameters
    ----------
    paths : sequence of path
        The targets.

    Yields
    ------
    list of pathlib.Path
        One temporary path per target, in order.
    """
    with contextlib.ExitStack() as stack:
        yield [stack.enter_context(atomic_path(p)) for p in paths]


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; it replaces ``path`` on success.

    A job writing several files of one output folder (a batch of missions) leaves either
    the complete new folder or the old one, never a mix. The leftovers of killed earlier
    writers of ``path`` are removed first (:func:`remove_leftovers`).
    """
    import shutil

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_leftovers(path)
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        old = path.with_name(f".{path.name}.old{os.getpid()}")
        if path.exists():
            path.replace(old)
        tmp.replace(path)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def read_table(path: str | Path, columns: list[str] | None = None) -> pd.DataFrame:
    """Read (some columns of) a Parquet table with the least memory.

    Arrow's buffers are released column by column as pandas takes them over, and the
    memory pool hands the freed memory back, so a job reading a 10⁷-row table peaks at
    about the size of the columns it asked for.
    """
    table = pq.read_table(path, columns=columns)
    df: pd.DataFrame = table.to_pandas(self_destruct=True, split_blocks=True)
    del table
    pa.default_memory_pool().release_unused()
    return df


def write_table(df: pd.DataFrame, path: str | Path) -> None:
    """Write a DataFrame (or GeoDataFrame, as GeoParquet with its CRS) to Parquet."""
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)


def write_layers(layers: dict, path: str | Path) -> None:
    """Write several GeoDataFrames as the layers of one GeoPackage."""
    with atomic_path(path) as tmp:
        for name, gdf in layers.items():
            gdf.to_file(tmp, layer=name, driver="GPKG", mode="a" if tmp.exists() else "w")


def _json_safe(value: Any) -> Any:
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
