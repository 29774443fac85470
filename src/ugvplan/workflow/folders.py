"""Plan folders of missions a region no longer has.

A mission removed from the config or from the missions file leaves its
``results/<region>/plans/<mission>/`` behind: the workflow never deletes a folder it no
longer makes. At parse time the Snakefile prints one warning line per region naming such
folders (:func:`stale_warnings`); ``ugvplan clean`` removes them
(:mod:`ugvplan.commands.clean`).
"""

from __future__ import annotations

import re
import shlex
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ugvplan.settings import RegionSettings

#: A mission's name, as the config schema and the missions file allow it; anything else
#: in ``plans/`` (hidden ``.<name>.part<pid>`` leftovers, stray files) is no plan folder.
MISSION_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


def plan_folders(plans_dir: str | Path) -> list[Path]:
    """The plan folders in ``plans_dir``: real folders (not links) named like a mission.

    Parameters
    ----------
    plans_dir : path
        ``results/<region>/plans`` (may be missing).

    Returns
    -------
    list of pathlib.Path
        Sorted by name.
    """
    plans = Path(plans_dir)
    if not plans.is_dir():
        return []
    return sorted(
        p
        for p in plans.iterdir()
        if MISSION_NAME.match(p.name) and p.is_dir() and not p.is_symlink()
    )


def stale_plan_folders(plans_dir: str | Path, missions: Iterable[str]) -> list[Path]:
    """The plan folders of ``plans_dir`` whose name is none of ``missions``.

    Parameters
    ----------
    plans_dir : path
        ``results/<region>/plans``.
    missions : iterable of str
        The region's missions (config and missions file).

    Returns
    -------
    list of pathlib.Path
    """
    keep = set(missions)
    return [p for p in plan_folders(plans_dir) if p.name not in keep]


def stale_warning(results: str | Path, region: str, missions: Iterable[str]) -> str | None:
    """One line naming the stale plan folders of a region and the command removing them.

    Parameters
    ----------
    results : path
        The ``results:`` folder.
    region : str
        The region's name.
    missions : iterable of str
        The region's current missions.

    Returns
    -------
    str or None
        None when every plan folder belongs to a mission.
    """
    region_dir = Path(results) / region
    stale = stale_plan_folders(region_dir / "plans", missions)
    if not stale:
        return None
    names = ", ".join(f"{p.name}/" for p in stale)
    command = f"ugvplan clean {shlex.quote(str(region_dir))}"
    return (
        f"{region_dir}/plans: {len(stale)} folder(s) of missions no longer in "
        f"regions.{region} (config or missions file): {names}; once this run has written "
        f"missions.csv, remove them with `{command}` (--dry-run to list)"
    )


def stale_warnings(results: str | Path, regions: Mapping[str, RegionSettings]) -> list[str]:
    """:func:`stale_warning` of every region that has stale plan folders.

    Parameters
    ----------
    results : path
        The ``results:`` folder.
    regions : mapping
        Region name → its :class:`~ugvplan.settings.RegionSettings` (config missions and
        missions-file missions).

    Returns
    -------
    list of str
        One line per region.
    """
    lines = (stale_warning(results, name, [*s.missions, *s.batch]) for name, s in regions.items())
    return [line for line in lines if line]
