"""Observers on a map: posts, fields of view, ranges and candidate posts or areas.

:func:`draw_observers` adds them to a map axis drawn in the DEM's CRS, north up (see
:mod:`ugvplan.figures.common`), and returns legend handles.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import shapely
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Wedge

from ugvplan.models.observers import Candidates

if TYPE_CHECKING:
    from matplotlib.axes import Axes

COLOR = "#1f4fff"
CANDIDATE_COLOR = "#0b6e4f"


def _wedge_angles(azimuth_deg: float, fov_deg: float) -> tuple[float, float]:
    """matplotlib's (theta1, theta2), counter-clockwise from east, of a compass sector."""
    centre = 90.0 - azimuth_deg  # bearing clockwise from north -> angle from east
    return centre - 0.5 * fov_deg, centre + 0.5 * fov_deg


def draw_observers(
    ax: Axes, observers: pd.DataFrame | None, candidates: Candidates | None = None
) -> list:
    """Draw observers and candidates on a map axis.

    * fixed observers: filled triangles;
    * an observer's field of view (``fov_deg < 360``): a translucent wedge centred on its
      ``azimuth_deg`` (clockwise from north), of radius its ``max_range_m``, or a fifth of
      the axis extent when its range is unlimited;
    * an all-round observer with a finite ``max_range_m``: a dotted circle of that radius
      (a sector observer's range is its wedge's radius);
    * candidate areas: dashed outlines; candidate posts: hollow circles.

    Call it after the axis limits are set (the unlimited wedges' radius depends on them).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        A map in the DEM's CRS.
    observers : pandas.DataFrame, optional
        Columns ``x``, ``y`` and optionally ``max_range_m``, ``azimuth_deg``, ``fov_deg``
        (as :func:`ugvplan.models.observers.load_observers` gives).
    candidates : Candidates, optional
        From :func:`ugvplan.models.observers.load_candidates`.

    Returns
    -------
    list
        Legend handles of what was drawn.
    """
    handles: list = []
    if candidates is not None:
        handles += _draw_candidates(ax, candidates)
    if observers is None or observers.empty:
        return handles
    x = observers["x"].to_numpy(np.float64)
    y = observers["y"].to_numpy(np.float64)
    n = x.size
    rng = _column(observers, "max_range_m", math.inf)
    az = _column(observers, "azimuth_deg", 0.0)
    fov = _column(observers, "fov_deg", 360.0)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    default_r = max(abs(x1 - x0), abs(y1 - y0)) / 5.0
    wedges = circles = 0
    for i in range(n):
        if fov[i] < 360.0:
            r = rng[i] if math.isfinite(rng[i]) else default_r
            t1, t2 = _wedge_angles(az[i], fov[i])
            ax.add_patch(
                Wedge(
                    (x[i], y[i]), r, t1, t2, facecolor=COLOR, edgecolor=COLOR, alpha=0.18,
                    lw=0.8, zorder=5,
                )
            )  # fmt: skip
            wedges += 1
        elif math.isfinite(rng[i]):
            ax.add_patch(
                Circle(
                    (x[i], y[i]), rng[i], fill=False, edgecolor=COLOR, ls=":", lw=1.0,
                    zorder=5,
                )
            )  # fmt: skip
            circles += 1
    ax.scatter(x, y, marker="^", s=60, c=COLOR, edgecolors="white", linewidths=1.0, zorder=6)
    off_map = int(
        np.sum((x < min(x0, x1)) | (x > max(x0, x1)) | (y < min(y0, y1)) | (y > max(y0, y1)))
    )
    label = "observer" + (f" ({off_map} of {n} off the map)" if off_map else "")
    handles.append(Line2D([], [], marker="^", ls="", color=COLOR, mec="white", ms=8, label=label))
    if wedges:
        handles.append(Patch(facecolor=COLOR, edgecolor=COLOR, alpha=0.18, label="field of view"))
    if circles:
        handles.append(Line2D([], [], color=COLOR, ls=":", label="observer range"))
    return handles


def _column(df: pd.DataFrame, name: str, default: float) -> np.ndarray:
    if name not in df.columns:
        return np.full(len(df), default)
    v = pd.to_numeric(df[name], errors="coerce").to_numpy(np.float64)
    return np.where(np.isnan(v), default, v)


def _draw_candidates(ax: Axes, candidates: Candidates) -> list:
    if candidates.kind == "points":
        drawable = candidates.weights > 0
        ax.scatter(
            shapely.get_x(candidates.geoms[drawable]),
            shapely.get_y(candidates.geoms[drawable]),
            marker="o",
            s=40,
            facecolors="none",
            edgecolors=CANDIDATE_COLOR,
            linewidths=1.2,
            zorder=6,
        )
        return [
            Line2D(
                [], [], marker="o", ls="", mfc="none", mec=CANDIDATE_COLOR, ms=7,
                label=f"candidate post ({candidates.count} drawn per member)",
            )
        ]  # fmt: skip
    for poly in candidates.parts:
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)
            ax.plot(xy[:, 0], xy[:, 1], ls="--", lw=1.2, color=CANDIDATE_COLOR, zorder=5)
    return [
        Line2D(
            [], [], ls="--", color=CANDIDATE_COLOR,
            label=f"candidate area ({candidates.count} drawn per member)",
        )
    ]  # fmt: skip
