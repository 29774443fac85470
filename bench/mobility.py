"""Benchmark: travel times of ~10^7 maneuvers × 2 soil states for one member.

A synthetic 12-connected hex graph of a 100 km² region at 30 m spacing (~128 k cells,
~1.5 M links, ~10.7 M maneuvers with |β| ≤ 90°), random smooth terrain and random soils.
Prints the time of :func:`ugvplan.costs.member_times` (gradients + maneuvers + half-links)
and of the kernel alone. Goal: < 10 s.

Run: ``.venv/bin/python bench/mobility.py [--side-km 10] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from ugvplan.costs import aggregate_costs, member_times
from ugvplan.mobility import LIMIT_NAMES
from ugvplan.soils import load_soil_table
from ugvplan.vehicle import load_vehicle

RING1 = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)]
RING2 = [(1, 1), (-1, 2), (-2, 1), (-1, -1), (1, -2), (2, -1)]


def hex_graph(nq: int, nr: int, spacing: float = 30.0):
    """Cells, links and maneuvers (|β| ≤ 90°) of a parallelogram of hexagons."""
    q, r = np.meshgrid(np.arange(nq), np.arange(nr))
    q = q.ravel()
    r = r.ravel()
    n = q.size
    x = spacing * (q + 0.5 * r)
    y = spacing * (np.sqrt(3) / 2) * r
    offs = RING1 + RING2
    ang = np.array([np.degrees(np.arctan2(np.sqrt(3) / 2 * dr, dq + 0.5 * dr)) for dq, dr in offs])
    order = np.argsort(ang)
    offs = [offs[i] for i in order]
    ang = ang[order]
    rings = np.array([1 if o in RING1 else 2 for o in offs])
    out_table = np.full((n, 12), -1, dtype=np.int64)
    lf, lt, ld = [], [], []
    for d, (dq, dr) in enumerate(offs):
        qq, rr = q + dq, r + dr
        ok = (qq >= 0) & (qq < nq) & (rr >= 0) & (rr < nr)
        lf.append(np.flatnonzero(ok))
        lt.append((rr * nq + qq)[ok])
        ld.append(np.full(ok.sum(), d))
    lf = np.concatenate(lf)
    lt = np.concatenate(lt)
    ld = np.concatenate(ld)
    length = np.hypot(x[lt] - x[lf], y[lt] - y[lf])
    out_table[lf, ld] = np.arange(lf.size)
    links = pd.DataFrame(
        {
            "link": np.arange(lf.size),
            "from_cell": lf,
            "to_cell": lt,
            "length_m": length,
            "bearing_deg": (90.0 - ang[ld]) % 360.0,
            "ring": rings[ld].astype(np.int8),
        }
    )
    ins, outs, turns = [], [], []
    for step in range(-3, 4):  # heading changes of -90..+90° in 30° steps
        cand = out_table[lt, (ld + step) % 12]
        ok = cand >= 0
        ins.append(np.flatnonzero(ok))
        outs.append(cand[ok])
        turns.append(np.full(ok.sum(), 30.0 * step))
    m_in = np.concatenate(ins)
    m_out = np.concatenate(outs)
    signed = np.concatenate(turns)
    maneuvers = pd.DataFrame(
        {
            "maneuver": np.arange(m_in.size),
            "in_link": m_in,
            "out_link": m_out,
            "via_cell": lt[m_in],
            "turn_deg": np.abs(signed),
            "turn_signed_deg": signed,
        }
    )
    cells = pd.DataFrame({"cell": np.arange(n), "x": x, "y": y})
    return cells, links, maneuvers


def terrain(x: np.ndarray, y: np.ndarray, seed: int = 0) -> np.ndarray:
    """Smooth random hills (grades up to ~70 %) plus 0.3 m i.i.d. noise."""
    rng = np.random.default_rng(seed)
    z = np.zeros_like(x)
    for _ in range(12):
        k = rng.uniform(2 * np.pi / 3000, 2 * np.pi / 300, 2)
        z += rng.uniform(2, 15) * np.sin(k[0] * x + rng.uniform(0, 6)) * np.cos(k[1] * y)
    return z + rng.normal(0, 0.3, x.size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--side-km", type=float, default=10.0, help="region side (default 10 km)")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--members", type=int, default=40, help="members in the aggregation test")
    args = ap.parse_args()
    side = args.side_km * 1000.0
    nq = round(side / 30.0)
    nr = round(side / (30.0 * np.sqrt(3) / 2))
    t0 = time.perf_counter()
    cells, links, maneuvers = hex_graph(nq, nr)
    soils = load_soil_table()
    rng = np.random.default_rng(1)
    cells["soil"] = rng.choice(np.array(soils.classes), len(cells), p=None)
    z = terrain(cells["x"].to_numpy(), cells["y"].to_numpy())
    vehicle = load_vehicle()
    print(
        f"graph: {len(cells):,} cells, {len(links):,} links, {len(maneuvers):,} maneuvers "
        f"({time.perf_counter() - t0:.1f} s to build)"
    )
    # compile / load the numba kernels outside the timing
    wc, wl, wm = hex_graph(6, 6)
    wc["soil"] = "ML"
    w_times, _ = member_times(wc, wl, wm, np.zeros(len(wc)), vehicle, soils)
    aggregate_costs([w_times])
    best = np.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        times, _half = member_times(cells, links, maneuvers, z, vehicle, soils)
        best = min(best, time.perf_counter() - t0)
    n = len(maneuvers)
    print(
        f"member_times: {best:.2f} s for {n:,} maneuvers x 2 states "
        f"(+ {len(links):,} half-links), {2 * n / best / 1e6:.1f} M evaluations/s"
    )
    codes, counts = np.unique(times["limit_dry"].to_numpy(), return_counts=True)
    share = ", ".join(f"{LIMIT_NAMES[c]} {k / n:.1%}" for c, k in zip(codes, counts, strict=True))
    print(f"dry limits: {share}")
    # aggregation: 40 members (synthetic spread of this member's times) over the first
    # 10^6 maneuvers, i.e. 80 samples per maneuver; scales linearly with the maneuvers
    sub = times.iloc[: min(n, 1_000_000)]
    members = []
    for k in range(args.members):
        f = np.random.default_rng(100 + k).uniform(0.98, 1.05, (len(sub), 2))
        members.append(
            pd.DataFrame(
                {
                    "maneuver": sub["maneuver"].to_numpy(),
                    "t_dry_s": sub["t_dry_s"].to_numpy() * f[:, 0],
                    "t_wet_s": sub["t_wet_s"].to_numpy() * f[:, 1],
                }
            )
        )
    for pct in (True, False):
        t0 = time.perf_counter()
        agg = aggregate_costs(members, percentiles=pct)
        dt = time.perf_counter() - t0
        print(
            f"aggregate_costs ({args.members} members x {len(sub):,} maneuvers, "
            f"p95 {'on' if pct else 'off'}): {dt:.2f} s "
            f"(-> ~{dt * n / len(sub):.0f} s for all {n:,}); "
            f"passable_any {agg['passable_any'].mean():.1%}"
        )


if __name__ == "__main__":
    main()
