"""Benchmark helper: run a command and sample the resident memory of it and all its
descendants (Linux ``/proc``) every ``--every`` seconds; print the peak, when it came,
and a timeline. Snakemake's ``benchmark:`` files sample seldom and can miss a short peak
(the whole tile's plan job: 10,557 MiB in its file, 12,617 MiB sampled every 0.2 s here).

Usage::

    .venv/bin/python bench/peak_rss.py [--every 0.2] [--timeline 20] -- COMMAND ...

e.g. the tile's plan job, Snakemake's own process included::

    cd bench/out/tile_west_east && ../../../.venv/bin/python ../../peak_rss.py -- \\
        ../../../.venv/bin/snakemake --cores 2 --configfile config.yaml \\
        --replace-workflow-config --snakefile ../../../Snakefile --forcerun plan \\
        --until plan --rerun-triggers mtime -q
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

PAGE = os.sysconf("SC_PAGE_SIZE")


def tree_rss_mib(root: int) -> float:
    """Resident memory of ``root`` and its descendants, MiB (0 once they are gone)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            pages = int((d / "statm").read_text().split()[1])
        except OSError:  # gone meanwhile
            continue
        ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
        pid = int(d.name)
        children.setdefault(ppid, []).append(pid)
        rss[pid] = pages
    total, todo = 0, [root]
    while todo:
        pid = todo.pop()
        total += rss.get(pid, 0)
        todo += children.get(pid, [])
    return total * PAGE / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--every", type=float, default=0.2, help="seconds between samples")
    ap.add_argument("--timeline", type=int, default=20, help="timeline points printed")
    ap.add_argument("command", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    cmd = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not cmd:
        raise SystemExit("give the command after --")
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    samples: list[tuple[float, float]] = []
    while proc.poll() is None:
        samples.append((time.perf_counter() - t0, tree_rss_mib(proc.pid)))
        time.sleep(args.every)
    wall = time.perf_counter() - t0
    if not samples:
        raise SystemExit(f"the command ended before the first sample (exit {proc.returncode})")
    t_peak, peak = max(samples, key=lambda s: s[1])
    step = max(1, len(samples) // max(args.timeline, 1))
    print("timeline (s, MiB):", " ".join(f"{t:.0f}:{m:.0f}" for t, m in samples[::step]))
    print(f"peak {peak:,.0f} MiB at {t_peak:.0f} s of {wall:.0f} s (exit {proc.returncode})")
    sys.exit(proc.returncode)


if __name__ == "__main__":
    main()
