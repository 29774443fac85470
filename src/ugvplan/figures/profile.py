"""Route profiles of a plan: elevation, slope, planned speed, risk and time along distance."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np

from ugvplan.figures.common import save

if TYPE_CHECKING:
    import pandas as pd

#: Label and line style per route: the most-likely route bold and black as on the map,
#: the baselines thin, in the map's colours and dashes (``fastest_C_allowed``, not on the
#: map, in the trade-off figure's grey).
STYLE: dict[str, tuple[str, dict[str, Any]]] = {
    "most_likely_route": ("most-likely route", dict(color="black", lw=2.2, ls="-")),
    "fastest_C": ("fastest on C (every arc)", dict(color="#00a0ff", lw=1.2, ls="--")),
    "fastest_C_allowed": ("fastest on C (allowed arcs)", dict(color="#555555", lw=1.2, ls="-.")),
    "fastest_C_plus_D": ("fastest on C + D (allowed arcs)", dict(color="#ff8c00", lw=1.2, ls=":")),
}


def profile_figure(profiles: dict[str, pd.DataFrame], out: str | Path) -> None:
    """Stacked panels along the distance from the start, one line per route.

    Panels: elevation (m); slope (%); planned speed (km/h); p_block (solid) and the
    exposure probability p (faded); cumulative planned time (min). The values of a
    segment (:func:`ugvplan.plan.profile.route_profile`) are drawn as steps over it.

    Parameters
    ----------
    profiles : dict
        Route name → its profile (:func:`ugvplan.plan.profile.route_profiles`); names
        outside :data:`STYLE` are drawn thin and grey.
    out : path
        The PNG to write.
    """
    fig, axes = plt.subplots(5, 1, figsize=(8.0, 10.0), sharex=True, layout="constrained")
    ax_z, ax_s, ax_v, ax_p, ax_t = axes
    for name, df in profiles.items():
        if df.empty:
            continue
        label, style = STYLE.get(name, (name, dict(color="#999999", lw=1.0, ls="-")))
        d = df["distance_m"].to_numpy(np.float64)
        ax_z.plot(d, df["elevation_m"], label=label, **style)
        step: dict[str, Any] = dict(where="post", **style)
        ax_s.step(d, df["slope_pct"], **step)
        ax_v.step(d, 3.6 * df["speed_mps"], **step)
        ax_p.step(d, df["p_block"], **step)
        ax_p.step(d, df["p"], alpha=0.4, **step)
        ax_t.plot(d, df["time_s"] / 60.0, **style)
    ax_z.set_ylabel("elevation (m)")
    ax_s.set_ylabel("slope (%)")
    ax_s.axhline(0.0, color="#bbbbbb", lw=0.8)
    ax_v.set_ylabel("planned speed\nlength / C (km/h)")
    ax_p.set_ylabel("p_block (solid),\np seen (faded)")
    ax_p.set_ylim(-0.02, 1.02)
    ax_t.set_ylabel("planned time (min)")
    ax_t.set_xlabel("distance from the start (m)")
    for ax in axes:
        ax.grid(alpha=0.3)
    if any(not df.empty for df in profiles.values()):
        ax_z.legend(fontsize=8, loc="best")
    else:
        ax_z.text(0.5, 0.5, "no route", ha="center", va="center", transform=ax_z.transAxes)
    save(fig, out)
