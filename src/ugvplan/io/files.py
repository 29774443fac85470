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
import errno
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

from ugvplan.errors import InputError, OutputError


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


#: What GDAL, Arrow and SQLite say when the disk fills up under them (some raise no
#: ``OSError`` with ``errno.ENOSPC``, only a message).
DISK_FULL_MESSAGES = ("No space left on device", "Failed to commit transaction", "disk is full")
#: Below this much free space (bytes), an I/O error of a writer is taken for a full disk:
#: GDAL may report one as anything ("no such table: gpkg_contents" when the GeoPackage's
#: first pages did not fit).
LOW_SPACE = 16_000_000


def _free_bytes(folder: Path) -> int | None:
    import shutil

    try:
        return shutil.disk_usage(folder).free
    except OSError:
        return None


def _free_space(folder: Path) -> str:
    free = _free_bytes(folder)
    return "free space unknown" if free is None else f"{free / 1e6:.0f} MB free"


def _output_error(path: Path, exc: BaseException, shown: str) -> OutputError | None:
    """The user error a failed write of ``path`` (named ``shown`` in the message) is, if
    it is one: a full disk (by errno, by message, or an I/O error on a disk with next to
    no space left), a folder that cannot be written."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        what = "the disk is full" if exc.errno == errno.ENOSPC else "the disk quota is used up"
        return OutputError(
            f"{shown}: {what} ({exc.strerror}; {_free_space(path.parent)}); free space and re-run"
        )
    message = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    said = any(m.lower() in message.lower() for m in DISK_FULL_MESSAGES)
    # an I/O library's error (OSError: Arrow, rasterio; RuntimeError: pyogrio, GDAL) on a
    # disk with next to no space left
    io_error = isinstance(exc, OSError | RuntimeError)
    free = _free_bytes(path.parent) if io_error and not said else None
    if said or (free is not None and free < LOW_SPACE):
        return OutputError(
            f"{shown}: the disk is full ({type(exc).__name__}: {message[:120]}; "
            f"{_free_space(path.parent)}); free space and re-run"
        )
    if isinstance(exc, OSError) and exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        where = Path(exc.filename) if exc.filename else None
        # the target, its temporary sibling or a folder on the way to it (not an input)
        if where is not None and (where.parent == path.parent or where in path.parents):
            return OutputError(
                f"{shown}: cannot write it ({exc.strerror}); make {path.parent} writable "
                "(or choose another results: folder) and re-run"
            )
    return None


@contextlib.contextmanager
def _as_output_errors(
    path: Path, tmps: dict[Path, Path], shown: str | None = None
) -> Iterator[None]:
    """Turn a full disk or an unwritable folder while writing ``path`` into one line.

    ``tmps`` maps the writer's temporary names to their targets: the error of a writer
    nested in this one (that wrote into one of them) names the target instead.
    """
    try:
        yield
    except OutputError as exc:
        for tmp, target in tmps.items():
            if str(exc).startswith(str(tmp)):
                raise OutputError(f"{target}{str(exc)[len(str(tmp)) :]}") from exc
        raise
    except Exception as exc:
        error = _output_error(path, exc, shown or str(path))
        if error is None:
            raise
        raise error from exc


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The leftovers of killed earlier writers of ``path`` are removed first
    (:func:`remove_leftovers`).

    Raises
    ------
    ugvplan.errors.OutputError
        The disk is full (``ENOSPC``, or GDAL's / Arrow's words for it) or the folder
        cannot be written: one line naming ``path`` and the fix, instead of the writer's
        own error.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.part{os.getpid()}{path.suffix}")
    with _as_output_errors(path, {}):
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_leftovers(path)
    if tmp.exists():
        tmp.unlink()
    try:
        with _as_output_errors(path, {tmp: path}):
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
    targets = [Path(p) for p in paths]
    if not targets:
        yield []
        return
    folders = {p.parent for p in targets}
    shown = (
        f"{targets[0].parent}/{{{', '.join(p.name for p in targets)}}}"
        if len(targets) > 1 and len(folders) == 1
        else ", ".join(map(str, targets))
    )
    with contextlib.ExitStack() as stack:
        tmps = [stack.enter_context(atomic_path(p)) for p in targets]
        # the error names every target: which one the disk filled up under is unknown
        with _as_output_errors(targets[0], dict(zip(tmps, targets, strict=True)), shown):
            yield tmps


@contextlib.contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; it replaces ``path`` on success.

    A job writing several files of one output folder (a batch of missions) leaves either
    the complete new folder or the old one, never a mix. The leftovers of killed earlier
    writers of ``path`` are removed first (:func:`remove_leftovers`); a full disk or an
    unwritable folder is an :class:`~ugvplan.errors.OutputError` (see :func:`atomic_path`).
    """
    import shutil

    path = Path(path)
    tmp = path.with_name(f".{path.name}.part{os.getpid()}")
    with _as_output_errors(path, {}):
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_leftovers(path)
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
    try:
        with _as_output_errors(path, {tmp: path}):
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


#: Size from which the C heap maps an allocation of its own (glibc's ``M_MMAP_THRESHOLD``),
#: set by :func:`free_large_arrays_at_once`.
LARGE_ALLOCATION_BYTES = 4 * 2**20
_M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter


def free_large_arrays_at_once() -> bool:
    """Have every allocation of :data:`LARGE_ALLOCATION_BYTES` or more mapped on its own,
    so that it goes back to the system as soon as it is freed.

    glibc's malloc raises this threshold (from 128 kB up to 32 MB) each time a mapped
    block is freed, so after the first big array, arrays of a few megabytes (per node of
    a big graph, per arc of a small one) come from its heap, which keeps what they free:
    in the 100 km² square's evaluation, 0.4–0.6 GB while the threads drive. Fixing the
    threshold keeps it where it is. The setting is the process's, from the call on.

    Returns
    -------
    bool
        Whether it was set (False where the C library is not glibc).
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, LARGE_ALLOCATION_BYTES))


def release_table_memory() -> None:
    """Hand the memory of the tables freed so far back to the system: Arrow keeps what
    its tables freed in its own pool (for the next table) otherwise, so a job that reads
    big tables, drops them and goes on to other work would hold their memory to the end."""
    pa.default_memory_pool().release_unused()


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


def write_layers(
    layers: dict, path: str | Path, styles: dict[str, list[tuple[str, str, bool]]] | None = None
) -> None:
    """Write several GeoDataFrames as the layers of one GeoPackage.

    Parameters
    ----------
    layers : dict
        Layer name → GeoDataFrame.
    path : path
        The GeoPackage.
    styles : dict, optional
        Layer name → its QGIS styles ``(name, QML, default)`` (:mod:`ugvplan.io.qgis_styles`),
        stored by :func:`add_layer_styles` before the file is renamed into place; styles of
        layers not written are left out.
    """
    with atomic_path(path) as tmp:
        for name, gdf in layers.items():
            gdf.to_file(tmp, layer=name, driver="GPKG", mode="a" if tmp.exists() else "w")
        if styles and tmp.exists():
            add_layer_styles(tmp, {k: v for k, v in styles.items() if k in layers})


#: The ``layer_styles`` table as QGIS creates it in a GeoPackage.
LAYER_STYLES_DDL = """CREATE TABLE IF NOT EXISTS layer_styles (
    id INTEGER PRIMARY KEY AUTOINCREMENT, f_table_catalog TEXT(256), f_table_schema TEXT(256),
    f_table_name TEXT(256), f_geometry_column TEXT(256), styleName TEXT(30), styleQML TEXT,
    styleSLD TEXT, useAsDefault BOOLEAN, description TEXT, owner TEXT(30), ui TEXT(30),
    update_time DATETIME DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')))"""


def add_layer_styles(gpkg: str | Path, styles: dict[str, list[tuple[str, str, bool]]]) -> None:
    """Store QGIS styles in a GeoPackage's ``layer_styles`` table, which QGIS reads on open.

    The table is registered in ``gpkg_contents`` as an attributes table (as QGIS does);
    the styles a layer had are replaced. Write into the temporary file of
    :func:`atomic_path` (:func:`write_layers` does), never into a finished output.

    Parameters
    ----------
    gpkg : path
        The GeoPackage, its layers written.
    styles : dict
        Layer name → ``(style name, QML, use as default)`` per style; at most one default.

    Raises
    ------
    ValueError
        A layer that is not in the GeoPackage, or with more than one default style.
    """
    import sqlite3

    with contextlib.closing(sqlite3.connect(gpkg)) as db, db:
        geometry = dict(
            db.execute("SELECT table_name, column_name FROM gpkg_geometry_columns").fetchall()
        )
        for layer, entries in styles.items():
            if layer not in geometry:
                raise ValueError(f"{gpkg}: no layer {layer!r} to style")
            if sum(bool(default) for _, _, default in entries) > 1:
                raise ValueError(f"{layer}: more than one default style")
        db.execute(LAYER_STYLES_DDL)
        db.execute(
            "INSERT OR IGNORE INTO gpkg_contents (table_name, data_type, identifier, description,"
            " last_change) VALUES ('layer_styles', 'attributes', 'layer_styles', 'QGIS styles',"
            " strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))"
        )
        for layer, entries in styles.items():
            db.execute("DELETE FROM layer_styles WHERE f_table_name = ?", (layer,))
            db.executemany(
                "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name,"
                " f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, description,"
                " owner, ui) VALUES ('', '', ?, ?, ?, ?, '', ?, ?, '', NULL)",
                [
                    (layer, geometry[layer], name, qml, int(default), f"ugvplan: {name}")
                    for name, qml, default in entries
                ],
            )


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
