"""The commands' ``--out``: checked before any work, never replaced unless asked.

Every command (but ``plan``) checks its output up front: the folder the output goes in
must exist (a typo never creates a tree of folders), and an existing output is an error
naming the file and ``--force``, so that the command line never replaces the workflow's
files by accident. The writers of :mod:`ugvplan.io.files` still create missing folders, which
the workflow's rule scripts rely on.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from pathlib import Path

from ugvplan.errors import InputError


def add_force(parser: argparse.ArgumentParser) -> None:
    """Add ``--force`` (replace an existing output) to a command's parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    parser.add_argument(
        "--force", action="store_true", help="replace an existing output (default: refuse)"
    )


def _parent_exists(path: Path, option: str) -> None:
    parent = path.absolute().parent
    if not parent.is_dir():
        raise InputError(f"{option} {path}: folder {path.parent} does not exist; create it first")


def check_out_file(path: Path, force: bool, option: str = "--out") -> None:
    """Check a command's output file before the work.

    Parameters
    ----------
    path : pathlib.Path
        The output file.
    force : bool
        Whether an existing file may be replaced (``--force``).
    option : str
        The option naming ``path``, for the messages.

    Raises
    ------
    ugvplan.errors.InputError
        The folder of ``path`` does not exist, ``path`` is a folder, or it exists and
        ``force`` is false.
    """
    _parent_exists(path, option)
    if path.is_dir():
        raise InputError(f"{option} {path}: is a folder; give a file name")
    if path.exists() and not force:
        raise InputError(f"{option} {path}: the file exists; pass --force to replace it")


def check_out_folder(
    folder: Path, names: Iterable[str], force: bool, option: str = "--out"
) -> None:
    """Check a command's output folder before the work.

    The folder itself may be missing (the writers create it), not its parent.

    Parameters
    ----------
    folder : pathlib.Path
        The output folder.
    names : iterable of str
        The files the command writes into ``folder``.
    force : bool
        Whether existing files (or a file in place of ``folder``, which the command then
        removes just before it writes) may be replaced.
    option : str
        The option naming ``folder``, for the messages.

    Raises
    ------
    ugvplan.errors.InputError
        The parent of ``folder`` does not exist, or ``folder`` is a file or holds one of
        ``names`` and ``force`` is false.
    """
    _parent_exists(folder, option)
    if folder.exists() and not folder.is_dir():
        if not force:
            raise InputError(
                f"{option} {folder}: is a file, not a folder; give a folder, or pass --force "
                "to replace the file"
            )
        return
    for name in names:
        if (folder / name).exists() and not force:
            raise InputError(
                f"{option} {folder}: {folder / name} exists; pass --force to replace it"
            )
