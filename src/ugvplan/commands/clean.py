"""``ugvplan clean``: remove the plan folders of missions a region no longer has.

A mission removed from the config or from the missions file leaves
``results/<region>/plans/<mission>/`` behind (the workflow warns about it at parse
time)::

    ugvplan clean results/mn_lidar --dry-run   # list what would go
    ugvplan clean results/mn_lidar

The region's missions are those of its ``missions.csv``, which the workflow's
``missions_table`` job rewrites at the end of every run: run the workflow after editing
the missions, then clean. A plan folder newer than ``missions.csv`` is kept (a mission
added since the table was written, or as old as it) and named. The hidden
``.<mission>.part<pid>`` folders a killed job left in ``plans/`` go too (those of a
process still running stay). Only folders directly inside ``results/<region>/plans/``
are removed; links are never followed, and nothing outside ``plans/`` is touched.
"""

from __future__ import annotations

import argparse
import csv
import re
import shutil
from pathlib import Path

from ugvplan.errors import InputError

#: The temporary name of a plan folder being rewritten (:func:`ugvplan.io.files.atomic_dir`).
LEFTOVER_FOLDER = re.compile(r"^\.([A-Za-z0-9_-]+)\.(?:part|old)\d+$")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``clean`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "clean",
        help="remove the plan folders of missions a region no longer has",
        description=(
            "Removes results/<region>/plans/<mission>/ for every mission that the region's "
            "missions.csv (rewritten by each workflow run) does not list. Run the workflow "
            "after removing missions, then clean. Folders newer than missions.csv are kept."
        ),
    )
    p.add_argument(
        "region_dir", type=Path, help="the region's results folder, e.g. results/mn_lidar"
    )
    p.add_argument(
        "--dry-run", "-n", action="store_true", help="print what would be removed, remove nothing"
    )
    p.set_defaults(func=run)


def current_missions(table: Path) -> set[str]:
    """The ``mission`` column of a region's ``missions.csv``.

    Raises
    ------
    ugvplan.errors.InputError
        The file has no ``mission`` column.
    """
    with table.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None or "mission" not in reader.fieldnames:
            raise InputError(
                f"{table}: no 'mission' column; re-run the workflow to rewrite missions.csv"
            )
        return {row["mission"] for row in reader}


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    from ugvplan.io.files import remove_leftovers
    from ugvplan.workflow.folders import stale_plan_folders

    region: Path = args.region_dir
    table = region / "missions.csv"
    if not region.is_dir():
        raise InputError(f"{region}: no such results folder; give results/<region>")
    if not table.is_file():
        raise InputError(
            f"{table}: not found; run the workflow first (missions.csv lists the region's missions)"
        )
    plans = region / "plans"
    if plans.is_symlink():
        raise InputError(f"{plans}: is a link; clean only removes folders inside the region")
    listed = table.stat().st_mtime
    verb = "would remove" if args.dry_run else "removed"
    removed = 0
    for folder in stale_plan_folders(plans, current_missions(table)):
        if folder.stat().st_mtime >= listed:
            print(
                f"kept {folder}/: newer than missions.csv (a mission added since the last "
                "run?); run the workflow, then clean again"
            )
            continue
        if not args.dry_run:
            shutil.rmtree(folder)
        print(f"{verb} {folder}/")
        removed += 1
    # what a killed plan_batch left of the folders it was rewriting (.<mission>.part<pid>)
    targets = {m[1] for p in plans.glob(".*") if (m := LEFTOVER_FOLDER.match(p.name))}
    for name in sorted(targets):
        for leftover in remove_leftovers(plans / name, dry_run=args.dry_run):
            print(f"{verb} {leftover}/ (left by a killed job)")
            removed += 1
    if not removed:
        print(f"{plans}: no folder of a mission missing from missions.csv")
    return 0
