"""Held-out evaluation figure: distributions of realized time and exposure per strategy."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ugvplan.figures.common import save

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Colour and line style per strategy (the hyperpath ones solid, the baselines dashed).
STYLE = {
    "hyperpath_adaptive": dict(color="#1a9641", ls="-", lw=2.2),
    "hyperpath_by_P": dict(color="#a6d96a", ls="-", lw=1.6),
    "most_likely_route": dict(color="#2c7bb6", ls="-", lw=1.6),
    "fastest_C": dict(color="#d7191c", ls="--", lw=1.6),
    "fastest_C_plus_D": dict(color="#fdae61", ls="--", lw=1.6),
    "oracle": dict(color="black", ls=":", lw=1.4),
}


def _ecdf(ax: Axes, values: np.ndarray, label: str, style: dict) -> None:
    v = np.sort(values[np.isfinite(values)])
    if v.size == 0:
        return
    y = np.arange(1, v.size + 1) / v.size
    ax.step(v, y, where="post", label=label, **style)


def evaluation_figure(runs: pd.DataFrame, metrics: dict, title: str, out: str | Path) -> None:
    """Empirical CDFs of the realized time and exposure of each strategy (arrived runs),
    with the arrival rate in the legend."""
    fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.0), layout="constrained")
    for name, style in STYLE.items():
        if "strategy" not in runs:  # no realization: empty axes
            break
        r = runs[runs["strategy"] == name]
        if r.empty:
            continue
        m = metrics.get(name, {})
        label = f"{name} (arrived {100 * (m.get('arrived_fraction') or 0):.0f} %)"
        _ecdf(axes[0], r["time_s"].to_numpy(float), label, style)
        _ecdf(axes[1], r["exposure_s"].to_numpy(float), label, style)
    axes[0].set_xlabel("realized travel time (s)")
    axes[1].set_xlabel("realized exposure: seconds in cells seen by ≥ 1 observer")
    for ax in axes:
        ax.set_ylabel("share of held-out realizations")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=8, loc="lower right")
    n = int(runs["realization"].nunique()) if len(runs) else 0
    fig.suptitle(f"{title}: {n} held-out realizations (left or up is better)", fontsize=11)
    save(fig, out)
