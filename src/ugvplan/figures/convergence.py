"""Convergence figure: risk measures of sampled cells against the number of members."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ugvplan.figures.common import save
from ugvplan.models.risk import PROBABILITY_MEASURES

CHANGE = 0.02

_TITLES = {
    "R": "R = max over members (thesis)",
    "p_mean": "p_mean = mean over members (Fisher)",
    "p_any": "p_any = share of members seen by ≥ 1 observer",
}


def plot_convergence(conv: pd.DataFrame, out_png: str | Path) -> Path:
    """Plot R, p_mean and p_any of sampled cells against the number of members N.

    One panel per measure: the median over sampled cells, the 25–75 % and 5–95 % bands,
    and a few individual cells; a fourth panel shows the share of sampled cells whose
    value at N is still more than ``CHANGE`` (0.02) from its value with all members
    (R, a maximum, gets there only by rising; a mean gets there like 1/sqrt(N)).

    Parameters
    ----------
    conv : pandas.DataFrame
        The table of :func:`ugvplan.models.risk.convergence` (``n, measure, cell, value``).
    out_png : str or Path
        Output PNG path.

    Returns
    -------
    Path
        ``out_png``.
    """
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    measures = [m for m in PROBABILITY_MEASURES if m in set(conv["measure"])]
    fig, grid = plt.subplots(2, 2, figsize=(10.5, 8.0))
    axes = [*grid.ravel()[: len(measures)], grid.ravel()[-1]]
    for extra in grid.ravel()[len(measures) : -1]:
        extra.set_visible(False)
    colors = {"R": "tab:red", "p_mean": "tab:blue", "p_any": "tab:green"}
    for ax, name in zip(axes, measures, strict=False):
        wide = conv[conv["measure"] == name].pivot(index="n", columns="cell", values="value")
        n = wide.index.to_numpy()
        v = wide.to_numpy()
        q = np.nanpercentile(v, [5, 25, 50, 75, 95], axis=1)
        for j in range(min(5, v.shape[1])):
            ax.plot(n, v[:, j], color="0.6", lw=0.7, label="single cells" if j == 0 else None)
        ax.fill_between(n, q[0], q[4], color=colors[name], alpha=0.15, label="5–95 %")
        ax.fill_between(n, q[1], q[3], color=colors[name], alpha=0.3, label="25–75 %")
        ax.plot(n, q[2], color=colors[name], lw=2, label="median")
        ax.set_title(_TITLES[name], fontsize=10)
        ax.set_xlabel("number of members N")
        ax.set_ylabel(name)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        # share of cells still more than CHANGE away from their value at the last N
        away = np.mean(np.abs(v - v[-1]) > CHANGE, axis=1)
        axes[-1].plot(n, away, color=colors[name], lw=1.5, label=name)
    ax = axes[-1]
    ax.set_title(f"cells still > {CHANGE} from their value at N = {conv['n'].max()}", fontsize=10)
    ax.set_xlabel("number of members N")
    ax.set_ylabel("share of sampled cells")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    n_cells = conv["cell"].nunique()
    fig.suptitle(f"Visibility risk against the number of DEM members ({n_cells} sampled cells)")
    fig.tight_layout()
    save(fig, out_png, dpi=110)
    return out_png
