"""Writing outputs so that they are complete or absent.

Every writer goes to a temporary name beside the target and renames it at the end, so
an interrupted job never leaves a half-written Parquet, GeoPackage, JSON or PNG behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ugvplan.errors import InputError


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
    the complete new folder or the old one, never a mix.
    """
    import shutil

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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


#: How a message about a broken intermediate file ends: the file is the workflow's own
#: output, so the fix is always to let the workflow write it again.
RERUN = "delete it and re-run the workflow"


def check_table(
    path: str | Path,
    columns: Sequence[str] = (),
    expect_rows: int | None = None,
    rows_of: str | None = None,
) -> pq.ParquetFile:
    """Open an intermediate Parquet table and check it against its companions.

    The one check of every file a job reads from an earlier job (member batches, cost
    tables, risk, the graph tables): a file cut short by a full disk, a copy from another
    run or a hand edit must stop the job with one line naming the file, what is wrong and
    the fix (:data:`RERUN`), not with a traceback of Arrow or numpy.

    Parameters
    ----------
    path : path
        The file.
    columns : sequence of str
        Columns it must have.
    expect_rows : int, optional
        The number of rows its companions give it (e.g. the graph's maneuvers).
    rows_of : str, optional
        Where ``expect_rows`` comes from, for the message (``"the graph has 5,400
        maneuvers"``); default ``"expected 5,400"``.

    Returns
    -------
    pyarrow.parquet.ParquetFile
        The open file (its schema, metadata and row groups are read from it).

    Raises
    ------
    InputError
        ``<file>: <what is wrong>; delete it and re-run the workflow``: missing, not a
        Parquet file (truncated or corrupted), a missing column, another number of rows.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: not found; run the workflow (or the command writing it)")
    try:
        pf = pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:
        size = path.stat().st_size
        raise InputError(
            f"{path}: not a Parquet file (truncated or corrupted: {size:,} bytes); {RERUN}"
        ) from exc
    names = pf.schema_arrow.names
    missing = [c for c in columns if c not in names]
    if missing:
        pf.close()
        what = "column" if len(missing) == 1 else "columns"
        raise InputError(
            f"{path}: missing {what} {', '.join(missing)} (it has {', '.join(names) or 'none'}); "
            f"{RERUN}"
        )
    rows = pf.metadata.num_rows
    if expect_rows is not None and rows != expect_rows:
        pf.close()
        raise InputError(
            f"{path}: {rows:,} rows, {rows_of or f'expected {expect_rows:,}'}; {RERUN}"
        )
    return pf


def table_rows(path: str | Path, columns: Sequence[str] = ()) -> int:
    """The number of rows of a Parquet table (from its footer), checked as by
    :func:`check_table`: what a job compares its other inputs against (the graph's
    maneuvers, links or cells)."""
    with check_table(path, columns) as pf:
        return int(pf.metadata.num_rows)


def read_table(
    path: str | Path,
    columns: list[str] | None = None,
    *,
    require: Sequence[str] = (),
    expect_rows: int | None = None,
    rows_of: str | None = None,
) -> pd.DataFrame:
    """Read (some columns of) a Parquet table with the least memory, checked first.

    Arrow's buffers are released column by column as pandas takes them over, and the
    memory pool hands the freed memory back, so a job reading a 10⁷-row table peaks at
    about the size of the columns it asked for.

    Parameters
    ----------
    path : path
        The file.
    columns : list of str, optional
        The columns to read (default all); each must be there.
    require : sequence of str
        Further columns that must be there (when reading them all).
    expect_rows, rows_of
        As in :func:`check_table`.

    Raises
    ------
    InputError
        As :func:`check_table`, or a file whose pages cannot be read.
    """
    pf = check_table(path, [*(columns or []), *require], expect_rows, rows_of)
    try:
        table = pf.read(columns=columns)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(f"{path}: cannot be read ({exc}); {RERUN}") from exc
    finally:
        pf.close()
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
