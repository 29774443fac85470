"""Time–exposure trade-off of a mission: one strategy per exposure weight λ."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ugvplan.figures.common import save


def tradeoff_figure(summary: dict, out: str | Path) -> None:
    """Expected time against expected exposure of the strategy for each λ of the sweep.

    The chosen λ (``planner.exposure_weight``) is marked; the fastest route on C over the
    allowed arcs is drawn for reference. Under the thesis model (no λ) the figure says so.
    """
    sweep = summary.get("tradeoff") or []
    fig, ax = plt.subplots(figsize=(7.0, 5.2), layout="constrained")
    chosen = summary["planner"].get("exposure_weight")
    if sweep:
        t = np.array([e["expected_time_s"] for e in sweep])
        x = np.array([e["expected_exposure_s"] for e in sweep])
        lam = [e["exposure_weight"] for e in sweep]
        ax.plot(x, t, "-o", color="#2c7fb8", ms=6, label="hyperpath for each λ")
        # weights whose strategies coincide (within 2 % of the axes' spans) share a label
        span_x, span_t = max(np.ptp(x), 1e-9), max(np.ptp(t), 1e-9)
        groups: list[list[int]] = []
        for k in range(len(lam)):
            for g in groups:
                if abs(x[k] - x[g[0]]) < 0.02 * span_x and abs(t[k] - t[g[0]]) < 0.02 * span_t:
                    g.append(k)
                    break
            else:
                groups.append([k])
        for g in groups:
            text = "λ = " + ", ".join(f"{lam[k]:g}" for k in g)
            ax.annotate(text, (x[g[0]], t[g[0]]), textcoords="offset points", xytext=(6, 4),
                        fontsize=8)  # fmt: skip
        pick = [k for k, li in enumerate(lam) if li == chosen]
        if pick:
            k = pick[0]
            ax.plot(x[k], t[k], "o", ms=14, mfc="none", mec="#d7191c", mew=2,
                    label=f"chosen λ = {chosen:g}")  # fmt: skip
        base = x[0]
        if base > 0 and len(x) > 1:
            ax.set_title(
                f"{summary.get('region', '')} / {summary.get('mission', '')}: "
                f"{100 * (1 - x.min() / base):.0f} % less exposure for "
                f"{t[np.argmin(x)] - t[0]:+.1f} s (λ = 0 → {lam[int(np.argmin(x))]:g})",
                fontsize=10,
            )
    else:
        ax.text(0.5, 0.5, "no trade-off sweep (risk_model: thesis, or an empty sweep)",
                ha="center", va="center", transform=ax.transAxes)  # fmt: skip
    fastest = summary.get("baselines", {}).get("fastest_C_allowed") or {}
    if fastest:
        ax.plot(fastest["exposure_s"], fastest["time_s"], "s", color="#555555", ms=7,
                label="fastest route on C (allowed arcs)")  # fmt: skip
    ax.set_xlabel("expected exposure: seconds in view (Σ P·C·p)")
    ax.set_ylabel("expected undelayed time of the strategy (Σ P·C), s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    save(fig, out)
