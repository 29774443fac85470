"""``ugvplan hyperpath``: the risk-averse hyperpath of a link table (CSV).

Reads ``tail,head,C,R,D`` (extra columns pass through, node ids are integers or strings),
runs :func:`ugvplan.engine.hyperstar.hyperpath_frame` and writes the input columns plus ``accepted``
and ``P``. A JSON summary goes to stdout. Bad input raises :class:`ugvplan.errors.InputError`
(exit code 2, one line on stderr) before any output file is written; so does an ``--out``
in a folder that does not exist, or one that exists without ``--force``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ugvplan.commands.outputs import add_force, check_out_file
from ugvplan.errors import InputError
from ugvplan.io.files import atomic_path

HEURISTICS = ("none", "dijkstra")


def register(
    subparsers: argparse._SubParsersAction[argparse.ArgumentParser],
) -> argparse.ArgumentParser:
    """Add the ``hyperpath`` sub-command to ``subparsers`` and return its parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The object returned by :meth:`argparse.ArgumentParser.add_subparsers`.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "hyperpath",
        help="risk-averse hyperpath (modified Hyperstar) of a link table",
        description=(
            "Compute the modified-Hyperstar hyperpath of a CSV link table with columns "
            "tail,head,C,R,D (C undelayed cost, R visibility risk in [0, 1], D maximum "
            "delay). Prints a JSON summary; with --out writes the input columns plus "
            "'accepted' and 'P' (proportion of link preference)."
        ),
    )
    p.add_argument("network", type=Path, metavar="NETWORK.csv", help="link table (CSV)")
    p.add_argument("--origin", required=True, help="origin node id")
    p.add_argument("--destination", required=True, help="destination node id")
    p.add_argument(
        "--length-unit-speed",
        type=float,
        default=None,
        metavar="SPEED",
        help="C is a length: divide it by this speed (e.g. 50 for km at 50 km/h -> hours)",
    )
    p.add_argument(
        "--heuristic",
        choices=HEURISTICS,
        default="none",
        help=(
            "lower bound of the undelayed cost from the origin: 'none' (0; a CSV network has "
            "no coordinates, so no geometric bound) or 'dijkstra' (exact undelayed distance, "
            "consistent; changes no result, only the work)"
        ),
    )
    p.add_argument("--w-risk", type=float, default=1.0, help="weight of (1 - R) (default 1)")
    p.add_argument("--w-delay", type=float, default=1.0, help="weight of D (default 1)")
    p.add_argument(
        "--delay-ref",
        type=float,
        default=1.0,
        help="reference delay in the unit of C and D, so that with --w-delay other than 1 "
        "the waiting term stays a time (default 1: one second for costs in seconds)",
    )
    p.add_argument("--risk-column", default="R", help="column holding R (default R)")
    p.add_argument("--delay-column", default="D", help="column holding D (default D)")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="OUT.csv",
        help="output CSV (its folder must exist; an existing file needs --force)",
    )
    add_force(p)
    p.set_defaults(func=run)
    return p


def read_network(path: Path) -> pd.DataFrame:
    """Read the link table, turning every reading failure into :class:`InputError`.

    Parameters
    ----------
    path : pathlib.Path
        CSV file.

    Returns
    -------
    pandas.DataFrame
    """
    try:
        return pd.read_csv(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except pd.errors.EmptyDataError:
        raise InputError(f"{path}: the file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        msg = " ".join(str(exc).split())
        raise InputError(f"{path}: cannot read CSV ({msg})") from None


def _node_labels(df: pd.DataFrame, origin: str, destination: str) -> tuple[Any, Any]:
    """Align the types of the node ids: integers when both columns are, strings otherwise."""
    for col in ("tail", "head"):
        if df[col].isna().any():
            k = int(np.flatnonzero(df[col].isna().to_numpy())[0])
            raise InputError(f"column {col!r}, row {k}: missing node id")
    if all(pd.api.types.is_integer_dtype(df[c]) for c in ("tail", "head")):

        def to_int(name: str, v: str) -> Any:
            try:
                return int(v)
            except ValueError:
                raise InputError(f"unknown {name} {v!r}: node ids are integers") from None

        return to_int("origin", origin), to_int("destination", destination)
    df["tail"] = df["tail"].astype(str)
    df["head"] = df["head"].astype(str)
    return str(origin), str(destination)


def run(args: argparse.Namespace) -> int:
    """Run the ``hyperpath`` sub-command.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments of :func:`register`'s parser.

    Returns
    -------
    int
        0 on success (an unreachable origin is a result, not an error).

    Raises
    ------
    ugvplan.errors.InputError
        Unreadable file, missing column, non-numeric or invalid value, unknown origin or
        destination, bad option value, ``--out`` in a missing folder or existing without
        ``--force``.
    """
    from ugvplan.engine.hyperstar import hyperpath_frame

    if args.out is not None:
        check_out_file(args.out, args.force)
    df = read_network(args.network)
    needed = ["tail", "head", "C", args.risk_column, args.delay_column]
    missing = [c for c in needed if c not in df.columns]
    if missing:
        hint = "; pick others with --risk-column/--delay-column" if missing[0] in needed[3:] else ""
        raise InputError(
            f"{args.network}: missing column {missing[0]!r} (columns are {list(df.columns)}){hint}"
        )
    for opt, w in (("--w-risk", args.w_risk), ("--w-delay", args.w_delay)):
        if not math.isfinite(w) or w < 0:
            raise InputError(f"{opt} {w!r} must be a finite number >= 0")
    if not math.isfinite(args.delay_ref) or args.delay_ref <= 0:
        raise InputError(f"--delay-ref {args.delay_ref!r} must be a finite number > 0")
    work = df.copy()
    origin, destination = _node_labels(work, args.origin, args.destination)
    speed = args.length_unit_speed
    if speed is not None:
        if not math.isfinite(speed) or speed <= 0:
            raise InputError(f"--length-unit-speed {speed!r} must be a positive number")
        c = pd.to_numeric(work["C"], errors="coerce")
        bad = c.isna() & work["C"].notna()
        if bad.any():
            k = int(np.flatnonzero(bad.to_numpy())[0])
            raise InputError(
                f"{args.network}: column 'C', row {k}: {work['C'].iloc[k]!r} is not a number"
            )
        work["C"] = c / speed
    try:
        out, res, route = hyperpath_frame(
            work,
            origin,
            destination,
            R=args.risk_column,
            D=args.delay_column,
            heuristic=args.heuristic,
            w_risk=args.w_risk,
            w_delay=args.w_delay,
            delay_ref=args.delay_ref,
        )
    except InputError as exc:
        raise InputError(f"{args.network}: {exc}") from None
    if args.out is not None:
        result = df.copy()
        result["accepted"] = out["accepted"].to_numpy()
        result["P"] = out["P"].to_numpy()
        try:
            with atomic_path(args.out) as tmp:
                result.to_csv(tmp, index=False)
        except OSError as exc:
            raise InputError(f"{args.out}: cannot write ({exc.strerror})") from None
    summary = {
        "status": res.status,
        "origin_cost": res.origin_cost if math.isfinite(res.origin_cost) else None,
        "route": [_jsonable(v) for v in route],
        "links_with_flow": int(np.count_nonzero(res.P > 0)),
        "links_scanned": res.links_scanned,
    }
    print(json.dumps(summary))
    return 0


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v
