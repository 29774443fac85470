"""``ugvplan run``: the whole workflow for one mission on one DEM, no config file needed.

::

    ugvplan run dem.tif --start 429300 5150530 --goal 429600 5150840
    ugvplan run dem.tif --start -118.14 34.32 --goal -118.13 34.33 --lonlat --out run1

The command writes a complete workflow configuration (one region: the whole DEM; one
mission, ``mission``) into the output folder as ``config.yaml`` and runs the project's
Snakefile on it with that folder as Snakemake's working directory, so the run caches and
resumes like any workflow run: the same command again does nothing, a changed goal
re-plans (and re-evaluates) only, more members only compute the new ones.

Snakemake runs as a subprocess of this interpreter (``python -m snakemake``), not through
its Python API: the API is not stable across Snakemake's major versions, running the
Snakefile in-process would let Snakemake reconfigure this process's logging and exit
handling, and a subprocess keeps Snakemake's own progress log and error messages exactly
as a ``snakemake`` command prints them, with its exit code. The configuration is checked
here first, with the workflow's own checks (:func:`ugvplan.workflow.config.check_config`),
so a bad input is one :class:`~ugvplan.errors.InputError` naming the argument, before
anything is written. The user's guide is docs/run.md.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ugvplan.errors import InputError

if TYPE_CHECKING:
    from ugvplan.settings import RegionSettings

#: Monte Carlo members and held-out realizations of a ``ugvplan run`` (the workflow's
#: defaults are 40 and 100): 95 s for a 10 km² region at 30 m spacing (13,000 cells) on
#: 2 cores, 62 s of it the evaluation.
DEFAULT_MEMBERS = 20
DEFAULT_REALIZATIONS = 30
#: The validation realizations of the held-out trade-off sweep (workflow default 20).
DEFAULT_TRADEOFF_REALIZATIONS = 10
#: Members per Snakemake job: fixed (not derived from --cores), so that another --cores
#: does not re-run the members.
MEMBERS_PER_JOB = 10
#: The one mission's name (its plan folder: results/<region>/plans/mission/).
MISSION = "mission"
#: First line of the config this command writes.
HEADER = "# Written by `ugvplan run`; re-run that command (or snakemake with this file).\n"


def workflow_dir() -> Path:
    """The folder holding the project's ``Snakefile`` (the repository root: the workflow
    ships with the source tree, not in the package).

    Raises
    ------
    ugvplan.errors.InputError
        This ``ugvplan`` is not installed from a source tree (no ``Snakefile`` next to
        ``src/``).
    """
    base = Path(__file__).resolve().parents[3]
    if not (base / "Snakefile").is_file():
        raise InputError(
            f"the workflow (Snakefile) is not in {base}: `ugvplan run` needs ugvplan "
            "installed from its repository (pip install -e <repository>)"
        )
    return base


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "run",
        help="run the whole workflow for one mission on a DEM (no config file needed)",
        description=(
            "Writes a workflow config (the whole DEM as one region, one mission) into the "
            "output folder as config.yaml and runs the workflow on it with Snakemake, so "
            "that it caches and resumes: the same command again does nothing, a changed "
            "goal re-plans only. Defaults: the workflow's, except "
            f"{DEFAULT_MEMBERS} members and {DEFAULT_REALIZATIONS} held-out realizations "
            "(the workflow's 40 and 100), which finish a 10 km² DEM at 30 m spacing in "
            "about 1.5 minutes on 2 cores (most of it the evaluation); the time grows with "
            "the number of cells (area / spacing²), the members and the realizations. "
            "Prints where the plan is and its summary."
        ),
    )
    p.add_argument("dem", type=Path, help="a GeoTIFF DEM with a CRS (any CRS)")
    p.add_argument(
        "--start", nargs=2, type=float, metavar=("X", "Y"), required=True, help="start point"
    )
    p.add_argument(
        "--goal", nargs=2, type=float, metavar=("X", "Y"), required=True, help="goal point"
    )
    p.add_argument(
        "--lonlat",
        action="store_true",
        help="--start and --goal are WGS 84 longitude, latitude (default: x, y in the DEM's CRS)",
    )
    p.add_argument(
        "--observers",
        type=Path,
        metavar="FILE",
        help="observer points: a CSV with x, y columns (in the DEM's CRS, or "
        "--observers-crs) or a GeoPackage/GeoJSON (any CRS); optional columns height_m, "
        "max_range_m, azimuth_deg, fov_deg (docs/inputs.md). Default: the 10 highest "
        "cells of the DEM",
    )
    p.add_argument("--observers-crs", metavar="CRS", help="CRS of the x, y of an --observers CSV")
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="output folder (default ./ugvplan-run-<DEM name>); everything goes in it",
    )
    p.add_argument(
        "--members",
        type=int,
        metavar="N",
        default=DEFAULT_MEMBERS,
        help=f"Monte Carlo members (default {DEFAULT_MEMBERS})",
    )
    p.add_argument(
        "--realizations",
        type=int,
        metavar="N",
        default=DEFAULT_REALIZATIONS,
        help=f"held-out realizations of the evaluation, 0 = no evaluation (default "
        f"{DEFAULT_REALIZATIONS})",
    )
    p.add_argument(
        "--spacing",
        type=float,
        default=30.0,
        metavar="M",
        help="distance between hexagon centres, metres (default 30)",
    )
    p.add_argument(
        "--cores",
        type=int,
        metavar="N",
        default=os.cpu_count() or 1,
        help="cores Snakemake may use (default all of this machine's)",
    )
    p.add_argument(
        "--verbose",
        action="store_true",
        help="print Snakemake's whole log (every job, why it runs); default the job counts "
        "and the progress",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the config.yaml of a different run (another DEM) in the output folder",
    )
    p.set_defaults(func=run)


def region_name(dem: Path) -> str:
    """The region's name: the DEM's file name without suffix, other characters than
    letters, digits, ``_`` and ``-`` replaced by ``_``."""
    stem = dem.name.split(".")[0] or "region"
    return re.sub(r"[^A-Za-z0-9_-]", "_", stem)


def build_config(args: argparse.Namespace, dem: Path) -> dict[str, Any]:
    """The workflow configuration of one ``ugvplan run`` (paths absolute).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    dem : pathlib.Path
        The DEM, absolute.

    Returns
    -------
    dict
        A configuration following ``config/schema.yaml``: one region, one mission.
    """
    suffix = "_lonlat" if args.lonlat else ""
    mission = {
        f"start{suffix}": [float(v) for v in args.start],
        f"goal{suffix}": [float(v) for v in args.goal],
    }
    observers: dict[str, Any] = {}
    if args.observers is not None:
        observers["file"] = str(args.observers.resolve())
        if args.observers_crs:
            observers["crs"] = args.observers_crs
    region: dict[str, Any] = {
        "description": f"ugvplan run on {dem.name}",
        "dem": str(dem),
        "spacing_m": float(args.spacing),
        "members": int(args.members),
        "observers": observers,
        "evaluation": {
            "realizations": int(args.realizations),
            "tradeoff_realizations": min(DEFAULT_TRADEOFF_REALIZATIONS, int(args.realizations)),
        },
        "missions": {MISSION: mission},
    }
    return {
        "results": "results",
        "members_per_job": MEMBERS_PER_JOB,
        "regions": {region_name(dem): region},
    }


def check_arguments(args: argparse.Namespace) -> Path:
    """The checks of the command line that the workflow's checks do not name as well;
    returns the DEM, absolute.

    Raises
    ------
    ugvplan.errors.InputError
        A missing DEM or observers file, a DEM without CRS, bad numbers.
    """
    import rasterio

    dem: Path = args.dem
    if not dem.is_file():
        raise InputError(f"DEM {dem}: file not found; give the path of a GeoTIFF DEM")
    try:
        with rasterio.open(dem) as src:
            crs = src.crs
    except rasterio.errors.RasterioError as exc:
        raise InputError(f"DEM {dem}: cannot read it as a raster ({exc})") from exc
    if crs is None:
        raise InputError(
            f"DEM {dem}: has no CRS; assign the one it is in, e.g. "
            f"`gdal_edit.py -a_srs EPSG:32611 {dem}`, and run again"
        )
    if args.observers is not None and not args.observers.is_file():
        raise InputError(
            f"--observers {args.observers}: file not found; give a CSV (x, y) or a "
            "GeoPackage/GeoJSON of points, or leave --observers out"
        )
    if args.observers_crs and args.observers is None:
        raise InputError("--observers-crs: needs --observers")
    for flag, value, low in (
        ("--members", args.members, 1),
        ("--realizations", args.realizations, 0),
        ("--cores", args.cores, 1),
    ):
        if value < low:
            raise InputError(f"{flag} {value}: must be at least {low}")
    if not (math.isfinite(args.spacing) and args.spacing > 0):
        raise InputError(f"--spacing {args.spacing:g}: must be a positive number of metres")
    for flag in ("start", "goal"):
        if not all(math.isfinite(v) for v in getattr(args, flag)):
            raise InputError(f"--{flag}: coordinates must be finite numbers")
    return dem.resolve()


#: The config's fields → the command line's arguments, for the check's messages.
def _argument_names(region: str, dem: Path) -> list[tuple[str, str]]:
    at = f"regions.{region}"
    m = f"{at}.missions.{MISSION}"
    return [
        (f"{m}.start_lonlat", "--start (lon, lat)"),
        (f"{m}.goal_lonlat", "--goal (lon, lat)"),
        (f"{m}.start", "--start"),
        (f"{m}.goal", "--goal"),
        (f"{m}:", "--start, --goal:"),
        (f"{at}.observers.file", "--observers"),
        (f"{at}.observers.crs", "--observers-crs"),
        (f"{at}.members", "--members"),
        (f"{at}.spacing_m", "--spacing"),
        (f"{at}.evaluation.realizations", "--realizations"),
        (f"{at}.dem", f"DEM {dem}"),
        (f"{at}.", "the DEM's region: "),
        (at, "the DEM's region"),
    ]


def check(config: dict[str, Any], out: Path, dem: Path) -> RegionSettings:
    """Run the workflow's configuration checks on ``config`` as the Snakefile will.

    Returns
    -------
    ugvplan.settings.RegionSettings
        The one region's settings (start and goal in the DEM's CRS).

    Raises
    ------
    ugvplan.errors.InputError
        The workflow's message, with the config's fields renamed to the arguments.
    """
    from ugvplan.workflow.config import check_config

    trial = copy.deepcopy(config)
    trial["results"] = str(out.absolute() / config["results"])
    base = workflow_dir()
    (name,) = trial["regions"]
    try:
        settings = check_config(trial, base / "config" / "schema.yaml", out, fallback=base)
    except InputError as exc:
        message = str(exc).removeprefix("config: ")
        for field, argument in _argument_names(name, dem):
            message = message.replace(field, argument)
        message = re.sub(
            r"give them as (start|goal): \[x, y\] \(without _lonlat\)", "drop --lonlat", message
        )
        raise InputError(message) from exc
    region: RegionSettings = settings[name]
    return region


def _same_run(old: Any, new: dict[str, Any]) -> bool:
    """Whether an existing config is one of ``ugvplan run`` on the same DEM (then a changed
    start, goal or setting updates it; the workflow re-runs what changed)."""
    if not isinstance(old, dict) or not isinstance(old.get("regions"), dict):
        return False
    if set(old["regions"]) != set(new["regions"]):
        return False
    (name,) = new["regions"]
    region = old["regions"][name]
    return isinstance(region, dict) and region.get("dem") == new["regions"][name]["dem"]


def prepare_folder(out: Path, config: dict[str, Any], force: bool) -> bool:
    """Check the output folder against ``config``; return whether config.yaml must be
    (re)written.

    Raises
    ------
    ugvplan.errors.InputError
        ``out`` is a file, its parent is missing, or it holds the config of a different
        run (another DEM, or not written by ``ugvplan run``) and ``force`` is false.
    """
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, not a folder; give a folder")
    if not out.absolute().parent.is_dir():
        raise InputError(f"--out {out}: folder {out.parent} does not exist; create it first")
    path = out / "config.yaml"
    if not path.exists():
        return True
    try:
        old = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        old = None
    if old == config:
        return False
    if not _same_run(old, config) and not force:
        raise InputError(
            f"--out {out}: {path} is the config of a different run (another DEM, or not "
            "written by `ugvplan run`); give another --out, or pass --force to replace it"
        )
    return True


def write_config(out: Path, config: dict[str, Any]) -> None:
    """Write ``out/config.yaml`` atomically (a temporary file renamed over it)."""
    out.mkdir(exist_ok=True)
    text = HEADER + yaml.safe_dump(config, sort_keys=False)
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".config.", suffix=".yaml")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, out / "config.yaml")
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_replaced(out: Path, old_regions: set[str], keep: str) -> None:
    """With ``--force``: remove the results of the replaced config's regions."""
    for name in sorted(old_regions - {keep}):
        folder = out / "results" / name
        if re.fullmatch(r"[A-Za-z0-9_-]+", name) and folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder)
            print(f"ugvplan run: removed {folder} (the replaced run's)", file=sys.stderr)


def snakemake_command(out: Path, cores: int, verbose: bool = False) -> list[str]:
    """The Snakemake command line of a run in ``out`` (without ``verbose``, Snakemake's
    job blocks and host information are left out: the job counts, progress, errors stay)."""
    base = workflow_dir()
    return [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(base / "Snakefile"),
        "--directory",
        str(out.absolute()),
        "--configfile",
        str(out.absolute() / "config.yaml"),
        "--replace-workflow-config",
        # a run killed half-way resumes: its unfinished jobs run again
        "--rerun-incomplete",
        "--cores",
        str(cores),
        *([] if verbose else ["--quiet", "host", "rules"]),
    ]


def run_snakemake(out: Path, cores: int, verbose: bool = False) -> tuple[int, bool]:
    """Run the workflow in ``out``, its log passed through to stderr.

    Returns
    -------
    tuple of (int, bool)
        Snakemake's exit code, and whether it had nothing to do.
    """
    idle = False
    # the jobs import the ugvplan of this Snakefile's folder, the one running here
    src = str(Path(__file__).resolve().parents[2])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [src, os.environ.get("PYTHONPATH")])),
    }
    with subprocess.Popen(
        snakemake_command(out, cores, verbose),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        cwd=out,
        env=env,
    ) as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            idle = idle or line.startswith("Nothing to be done")
            sys.stderr.write(line)
        code = proc.wait()
    return code, idle


def _old_regions(out: Path) -> set[str]:
    try:
        old = yaml.safe_load((out / "config.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return set()
    regions = old.get("regions") if isinstance(old, dict) else None
    return {str(k) for k in regions} if isinstance(regions, dict) else set()


def report(plan: Path) -> None:
    """Print where the plan is and its summary (``summary.json``)."""
    import json

    summary = json.loads((plan / "summary.json").read_text())
    st = summary["strategy"]
    print(f"plan: {plan}")
    for name in ("summary.json", "hyperpath.gpkg", "map.png", "evaluation.json"):
        if (plan / name).exists():
            print(f"  {plan / name}")
    print(f"status: {summary['status']}")
    print(
        f"expected time {st['expected_time_s']:.0f} s ({st['expected_time_s'] / 60:.1f} min), "
        f"expected exposure {st['expected_exposure_s']:.0f} s"
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    dem = check_arguments(args)
    out: Path = args.out if args.out is not None else Path(f"ugvplan-run-{dem.stem}")
    config = build_config(args, dem)
    write = prepare_folder(out, config, args.force)
    settings = check(config, out, dem)
    (name,) = config["regions"]
    if write:
        replaced = _old_regions(out)
        write_config(out, config)
        remove_replaced(out, replaced, name)
    start, goal = settings.missions[MISSION].start, settings.missions[MISSION].goal
    print(
        f"ugvplan run: region {name} ({out / 'config.yaml'}), start ({start[0]:.1f}, "
        f"{start[1]:.1f}), goal ({goal[0]:.1f}, {goal[1]:.1f}) in the DEM's CRS",
        file=sys.stderr,
    )
    code, idle = run_snakemake(out, args.cores, args.verbose)
    if code != 0:
        print(
            f"ugvplan run: the workflow failed (exit {code}); see its log above and "
            f"{out / 'results' / name / 'logs'}",
            file=sys.stderr,
        )
        return code
    if idle:
        print("ugvplan run: nothing to do, the plan is up to date", file=sys.stderr)
    report(out / "results" / name / "plans" / MISSION)
    return 0
