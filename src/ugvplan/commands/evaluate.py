"""``ugvplan evaluate``: drive a plan's strategies through held-out terrain realizations.

Evaluates a mission the workflow planned, or an ad-hoc plan of ``ugvplan plan``, on a
region the workflow has computed::

    ugvplan evaluate results/bigtujunga --mission nw_to_se --realizations 200 --out ev1
    ugvplan evaluate results/mn_lidar --plan plan1 --out plan1

Writes ``evaluation.json``, ``evaluation.parquet`` and ``evaluation.png`` into ``--out``
(required, so that the workflow's ``plans/<mission>/evaluation.*`` are never replaced by
accident; existing files there need ``--force``) and prints the metrics per strategy as
JSON. The three files are written together or not at all.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ugvplan.commands.outputs import add_force, check_out_folder
from ugvplan.commands.progress import progress_bar
from ugvplan.errors import InputError

#: The files the command writes into ``--out``.
OUTPUTS = ("evaluation.json", "evaluation.parquet", "evaluation.png")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` sub-command to ``subparsers`` and set its ``func``."""
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate a plan's strategies on held-out terrain realizations",
        description=(
            "Drives the hyperpath strategies and the baselines of a plan through terrain "
            "realizations that the planner never saw and reports arrival, time, exposure "
            "and re-plans per strategy (see docs/models/evaluation.md). Writes "
            "evaluation.json, .parquet and .png into --out, all or none; --out is required "
            "so that the workflow's plans/<mission>/evaluation.* are never replaced "
            "unless --force is given."
        ),
        epilog="A progress bar of the realizations is drawn on stderr when it is a terminal.",
    )
    p.add_argument("region_dir", help="the region's results folder, e.g. results/bigtujunga")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--mission", help="a mission the workflow planned (plans/<mission>)")
    which.add_argument("--plan", help="a plan folder written by `ugvplan plan`")
    p.add_argument(
        "--realizations",
        type=int,
        help="held-out terrains, 1 to 10000 (default the region's)",
    )
    p.add_argument(
        "--dem",
        type=Path,
        help="the region's DEM, when the results folder was moved away from the DEM that "
        "region.json names (relative to the region folder)",
    )
    p.add_argument("--seed", type=int, help="root seed of the realizations (default the region's)")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="realizations evaluated at once, in threads (default: the CPU count numba uses); "
        "the result does not depend on it",
    )
    p.add_argument("--wet-probability", type=float, help="probability of wet soil")
    p.add_argument("--wetness", choices=("uniform", "patchy"))
    p.add_argument(
        "--sensing-radius",
        dest="sensing_radius_m",
        type=float,
        help="metres within which the vehicle senses realized times (default the region's)",
    )
    p.add_argument(
        "--stream",
        choices=("test", "validation"),
        help="the realization stream (test: reported; validation: for choosing settings)",
    )
    p.add_argument(
        "--truth",
        type=Path,
        help="a YAML file with an evaluation.truth block (dem_error, observers, soil, "
        "speed_model): draw the realizations from it instead of the planner's models",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output folder of evaluation.json, .parquet and .png (its parent must exist); "
        "giving the plan's folder replaces its evaluation only with --force",
    )
    add_force(p)
    p.set_defaults(func=run)


def read_truth(path: Path) -> dict:
    """The truth block of a YAML file: ``{dem_error, observers, soil, speed_model}``, at
    the top or under ``truth:`` (or ``evaluation: {truth: ...}``), checked like the config's.

    Raises
    ------
    InputError
        A missing or unreadable file, or a bad block (naming the file and the key).
    """
    import yaml

    from ugvplan.evaluation.truth import Truth

    if not path.is_file():
        raise InputError(f"--truth {path}: file not found; give a YAML file with a truth block")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise InputError(f"--truth {path}: invalid YAML ({str(exc).splitlines()[0]})") from exc
    if isinstance(data, dict) and "evaluation" in data:
        data = data["evaluation"] or {}
    if isinstance(data, dict) and "truth" in data:
        data = data["truth"] or {}
    try:
        Truth.from_config(data)
    except InputError as exc:
        raise InputError(f"--truth {path}: {exc}") from exc
    return dict(data)


def run(args: argparse.Namespace) -> int:
    """Run the command; return the exit code."""
    from ugvplan.evaluation.evaluate import evaluate_plan
    from ugvplan.settings import MAX_REALIZATIONS

    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs {args.jobs}: give a number of threads >= 1")
    if args.realizations is not None and args.realizations < 1:
        raise InputError(
            f"--realizations {args.realizations}: give a number of held-out realizations >= 1"
        )
    if args.realizations is not None and args.realizations > MAX_REALIZATIONS:
        raise InputError(
            f"--realizations {args.realizations}: give at most {MAX_REALIZATIONS} (about 12 s "
            f"each on a 700 km² region, so {MAX_REALIZATIONS} run for 33 core-hours, while "
            "the sampling error of an arrival rate is already below 0.005)"
        )
    region = Path(args.region_dir)
    if not region.is_dir():
        raise InputError(f"{region}: no such results folder; give results/<region>")
    if args.mission is not None:
        plan_dir = region / "plans" / args.mission
        if not plan_dir.is_dir():
            known = sorted(p.name for p in (region / "plans").glob("*") if p.is_dir())
            raise InputError(
                f"--mission {args.mission!r}: no plan in {region / 'plans'}; known missions: "
                f"{', '.join(known) or 'none (run the workflow first)'}"
            )
    else:
        plan_dir = Path(args.plan)
        if not plan_dir.is_dir():
            raise InputError(f"--plan {plan_dir}: no such folder; give a folder of `ugvplan plan`")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out}: is a file; give a folder")
    check_out_folder(args.out, OUTPUTS, args.force)
    overrides = {
        k: v
        for k, v in (
            ("realizations", args.realizations),
            ("seed", args.seed),
            ("wet_probability", args.wet_probability),
            ("wetness", args.wetness),
            ("sensing_radius_m", args.sensing_radius_m),
            ("stream", args.stream),
        )
        if v is not None
    }
    if args.truth is not None:
        overrides["truth"] = read_truth(args.truth)
    try:
        with progress_bar(args.realizations, "realizations") as progress:
            metrics = evaluate_plan(
                region, plan_dir, args.out, overrides, progress, args.dem, args.jobs
            )
    except InputError as exc:
        msg = str(exc)
        for key in overrides:
            flag = "--" + key.replace("_", "-")
            msg = msg.replace(f"evaluation.{key}", flag)
        raise InputError(msg) from exc
    print(json.dumps(metrics, indent=2))
    return 0
