"""Region and mission maps (PNG): visibility risk, speed, delay, impassable cells and the
hyperpath — the thesis' Figures 34/36 made readable.

Per-cell summaries of maneuver costs (what the maps and ``layers.gpkg`` show):

* ``speed_kmh`` — median over the maneuvers crossing the cell of (horizontal length / C),
  the undelayed speed through the cell;
* ``delay_s`` — median D (the delay over the samples in which the maneuver passes) over
  the crossing maneuvers that pass in some sample;
* ``p_block`` — mean blocking probability of the crossing maneuvers that pass in some
  sample, and ``frac_sometimes`` the share of crossings impassable in some samples only;
* ``status`` — 0 every crossing maneuver passable in every sample, 1 some maneuver
  impassable in some sample, 2 some maneuver never passable, 3 no passable maneuver,
  4 inside a no-go area.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import geopandas as gpd
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ugvplan.figures.common import hex_collection, new_maps, save
from ugvplan.figures.observers import draw_observers
from ugvplan.io.raster import Dem
from ugvplan.terrain.grid import TerrainGraph

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes

    from ugvplan.models.observers import Candidates

STATUS_LABELS = (
    "passable in every sample",
    "some maneuvers impassable in some samples",
    "some maneuvers never passable",
    "impassable (no passable maneuver)",
    "no-go area",
)
STATUS_COLOURS = ("#ffffff00", "#fdae61", "#d7191c", "#2b0a3d", "#4d4d4d")


NO_GO_COLOUR = "#4d4d4d"
ROAD_STYLE: dict[str, Any] = dict(color="#8c510a", lw=2.2, alpha=0.9)


def _roads_and_areas(ax: Axes, cells: gpd.GeoDataFrame, roads: np.ndarray | None) -> list:
    """Draw no-go cells and road links on a map; return their legend handles."""
    handles: list[Artist] = []
    if "no_go" in cells.columns and cells["no_go"].any():
        blocked = cells[cells["no_go"].to_numpy(bool)]
        ax.add_collection(
            hex_collection(
                blocked,
                np.ones(len(blocked)),
                ListedColormap([NO_GO_COLOUR]),
                Normalize(0, 1),
                alpha=0.8,
                zorder=2,
            )
        )
        handles.append(Patch(facecolor=NO_GO_COLOUR, label="no-go area"))
    if roads is not None and len(roads):
        ax.add_collection(LineCollection(list(roads), zorder=3, **ROAD_STYLE))
        handles.append(Line2D([], [], label="road / trail", **ROAD_STYLE))
    return handles


def road_segments(graph: TerrainGraph) -> np.ndarray:
    """(n, 2, 2) segments of the links that follow a road (one per pair of directions)."""
    cells, links = graph.cells, graph.links
    if "road_speed_mps" not in links.columns:
        return np.zeros((0, 2, 2))
    v = links["road_speed_mps"].to_numpy()
    lf, lt = links["from_cell"].to_numpy(), links["to_cell"].to_numpy()
    on = np.isfinite(v) & (v > 0) & (lf < lt)
    x, y = cells["x"].to_numpy(), cells["y"].to_numpy()
    a, b = lf[on], lt[on]
    return np.stack([np.column_stack([x[a], y[a]]), np.column_stack([x[b], y[b]])], axis=1)


def cell_cost_summary(graph: TerrainGraph, costs: pd.DataFrame) -> pd.DataFrame:
    """Per-cell summaries of the maneuver costs (see the module docstring); cells of a
    no-go area (the cells' ``no_go`` column) get status 4.

    ``graph`` needs the links' ``length_m`` and the maneuvers' ``in_link, out_link,
    via_cell``; ``costs`` the ``C_s, D_s, p_block`` of every maneuver."""
    n_cells, links, maneuvers = len(graph.cells), graph.links, graph.maneuvers
    no_go = graph.cells["no_go"].to_numpy(bool) if "no_go" in graph.cells.columns else None
    length = links["length_m"].to_numpy()
    m_len = (length[maneuvers["in_link"].to_numpy()] + length[maneuvers["out_link"].to_numpy()]) / 2
    via = maneuvers["via_cell"].to_numpy()
    C = costs["C_s"].to_numpy(np.float64)
    D = costs["D_s"].to_numpy(np.float64)
    pb = costs["p_block"].to_numpy(np.float64)
    passes = np.isfinite(C)
    df = pd.DataFrame(
        {
            "cell": via,
            "speed": np.where(passes, m_len / np.where(passes, C, 1.0) * 3.6, np.nan),
            "delay": np.where(passes, D, np.nan),
            "p_block": np.where(passes, pb, np.nan),
            "sometimes": passes & (pb > 0),
            "never": ~passes,
        }
    )
    g = df.groupby("cell")
    out = pd.DataFrame(
        {
            "speed_kmh": g["speed"].median(),
            "delay_s": g["delay"].median(),
            "p_block": g["p_block"].mean(),
            "frac_sometimes": g["sometimes"].mean(),
            "frac_never": g["never"].mean(),
        }
    ).reindex(np.arange(n_cells))
    status = np.zeros(n_cells, dtype=np.int8)
    status[out["frac_sometimes"].fillna(0).to_numpy() > 0] = 1
    status[out["frac_never"].fillna(0).to_numpy() > 0] = 2
    status[out["frac_never"].fillna(1).to_numpy() >= 1] = 3
    if no_go is not None:
        status[np.asarray(no_go, dtype=bool)] = 4
    out["status"] = status
    out.index.name = "cell"
    return out.reset_index()


MEASURE_TITLES = {
    "R": "R: max over members of the fraction of observers seeing the cell",
    "p_mean": "p_mean: mean over members of that fraction",
    "p_any": "p_any: probability that at least one observer sees the cell",
}


def risk_map(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    risk: pd.DataFrame,
    observers: pd.DataFrame | None,
    out: str | Path,
    measure: str = "p_any",
    candidates: Candidates | None = None,
) -> None:
    """Visibility risk per cell: the planner's measure beside the thesis' R (or p_any)."""
    vals = risk.set_index("cell").reindex(cells["cell"])
    cols = [measure, "R" if measure != "R" else "p_any"]
    titles = [MEASURE_TITLES.get(c, c) for c in cols]
    fig, axes = new_maps(dem, cells, titles, points=observers)
    handles = []
    for ax, col in zip(axes, cols, strict=True):
        v = vals[col].to_numpy(np.float64)
        norm = Normalize(0, max(1.0, float(np.nanmax(v, initial=1.0))))
        pc = ax.add_collection(hex_collection(cells, v, "magma_r", norm))
        handles = draw_observers(ax, observers, candidates)
        cb = fig.colorbar(pc, ax=ax, shrink=0.8)
        cb.set_label(col + (" (feeds the planner)" if col == measure else ""))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", fontsize=8)
    n = int(risk["n_members"].iloc[0]) if "n_members" in risk else 0
    fig.suptitle(f"Visibility risk, {n} Monte Carlo members")
    save(fig, out)


def speed_map(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    summary: pd.DataFrame,
    out: str | Path,
    v_max_kmh: float | None = None,
) -> None:
    """Undelayed speed through each cell (median over its maneuvers of length / C)."""
    fig, (ax,) = new_maps(
        dem, cells, ["Undelayed speed through each cell (median of length / C; blank: impassable)"]
    )
    vmax = v_max_kmh or np.nanmax(summary["speed_kmh"].to_numpy(), initial=1.0)
    pc = ax.add_collection(
        hex_collection(cells, summary["speed_kmh"], "viridis", Normalize(0, vmax))
    )
    fig.colorbar(pc, ax=ax, shrink=0.8).set_label("median speed (km/h); blank = impassable")
    save(fig, out)


def delay_map(dem: Dem, cells: gpd.GeoDataFrame, summary: pd.DataFrame, out: str | Path) -> None:
    """Maximum delay D per cell crossing, and the blocking probability of the crossings."""
    fig, axes = new_maps(
        dem,
        cells,
        [
            "Maximum delay D when the crossing passes (median; blank: never passes)",
            "Blocking probability: share of samples in which a crossing is impassable",
        ],
    )
    d = summary["delay_s"].to_numpy()
    vmax = float(np.nanpercentile(d, 98)) if np.isfinite(d).any() else 1.0
    pc = axes[0].add_collection(hex_collection(cells, d, "cividis", Normalize(0, max(vmax, 1e-3))))
    fig.colorbar(pc, ax=axes[0], shrink=0.8).set_label("D (s)")
    pc2 = axes[1].add_collection(
        hex_collection(cells, summary["p_block"], "Oranges", Normalize(0, 1))
    )
    fig.colorbar(pc2, ax=axes[1], shrink=0.8).set_label(
        "mean p_block of the crossings (0 = always passable)"
    )
    save(fig, out)


def impassable_map(
    dem: Dem, cells: gpd.GeoDataFrame, summary: pd.DataFrame, out: str | Path
) -> None:
    """Cells by passability over all Monte Carlo members and both soil states."""
    fig, (ax,) = new_maps(dem, cells, ["Impassable cells over all members, dry and wet"])
    cmap = ListedColormap(STATUS_COLOURS)
    norm = BoundaryNorm(np.arange(-0.5, len(STATUS_COLOURS) + 0.5), cmap.N)
    ax.add_collection(hex_collection(cells, summary["status"], cmap, norm, alpha=0.85))
    counts = np.bincount(summary["status"].to_numpy(), minlength=len(STATUS_COLOURS))
    handles = [
        Patch(facecolor=c if i else "white", edgecolor="grey", label=f"{lab} ({n})")
        for i, (c, lab, n) in enumerate(zip(STATUS_COLOURS, STATUS_LABELS, counts, strict=True))
    ]
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncols=2)
    save(fig, out)


def hyperpath_map(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    layers: dict,
    risk: pd.DataFrame,
    observers: pd.DataFrame | None,
    summary: dict,
    out: str | Path,
    roads: np.ndarray | None = None,
    candidates: Candidates | None = None,
) -> None:
    """Hillshade + risk + the hyperpath coloured by P, the most-likely route, baselines,
    and the route to take if the soil turns out wet (where it differs from the plan's).

    ``roads``: segments (n, 2, 2) of the links that follow a road, drawn as a road layer;
    cells in no-go areas (a ``no_go`` column of ``cells``) are drawn dark."""
    st = summary["strategy"]
    measure = summary["planner"]["risk_measure"]
    title = (
        f"{summary.get('region', '')} / {summary.get('mission', '')}: hyperpath, expected "
        f"time {st['expected_time_s'] / 60:.1f} min, exposure {st['expected_exposure_s']:.0f} s, "
        f"{st['links_with_flow']} links with P > 0"
    )
    fig, (ax,) = new_maps(dem, cells, [title], panel_size=(9.0, 8.6))
    vals = risk.set_index("cell").reindex(cells["cell"])[measure].to_numpy()
    vmax = max(1.0, float(np.nanmax(vals, initial=1.0)))
    pc = ax.add_collection(hex_collection(cells, vals, "Reds", Normalize(0, vmax), alpha=0.45))
    fig.colorbar(pc, ax=ax, shrink=0.6, pad=0.01).set_label(f"visibility risk {measure}")
    handles = _roads_and_areas(ax, cells, roads)
    baselines = (
        ("fastest_C", "fastest on C (every arc)", "#00a0ff", "--"),
        ("fastest_C_plus_D", "fastest on C + D (allowed arcs)", "#ff8c00", ":"),
    )
    for name, label, colour, ls in baselines:
        style: dict[str, Any] = dict(color=colour, lw=1.6, ls=ls)
        if name in layers and len(layers[name]):
            for geom in layers[name].geometry:
                xy = np.asarray(geom.coords)
                ax.plot(xy[:, 0], xy[:, 1], zorder=4, **style)
            handles.append(Line2D([], [], label=label, **style))
    flow = layers["hyperpath_links"].sort_values("P")
    segs = [np.asarray(g.coords) for g in flow.geometry]
    p = flow["P"].to_numpy()
    lc = LineCollection(
        segs,
        array=p,
        cmap="viridis",
        norm=Normalize(0, 1),
        linewidths=0.8 + 4.0 * p,
        zorder=5,
        capstyle="round",
    )
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, shrink=0.6, pad=0.01).set_label("P: probability the link is driven")
    route = layers.get("most_likely_route")
    if route is not None and len(route):
        xy = np.asarray(route.geometry.iloc[0].coords)
        ax.plot(xy[:, 0], xy[:, 1], color="black", lw=1.2, zorder=6)
        prob = summary.get("most_likely_route", {}).get("probability")
        label = "most-likely route" + (f" (driven with P = {prob:.2g})" if prob else "")
        handles.append(Line2D([], [], color="black", lw=1.2, label=label))
    wet = layers.get("route_if_wet")
    if wet is not None and len(wet) and not summary["contingency"]["wet"]["same_as_plan"]:
        style = dict(color="#7b3294", lw=1.8, ls=(0, (4, 2)))
        xy = np.asarray(wet.geometry.iloc[0].coords)
        ax.plot(xy[:, 0], xy[:, 1], zorder=6, **style)
        handles.append(Line2D([], [], label="route if the soil turns out wet", **style))
    handles.append(
        Line2D(
            [],
            [],
            color=plt.get_cmap("viridis")(0.6),
            lw=3,
            label="hyperpath links (width, colour = P)",
        )
    )
    points = (("start", "o", "#1a9641"), ("via", "D", "#fdae61"), ("goal", "*", "#d7191c"))
    for name, marker, colour in points:
        if name not in layers or not len(layers[name]):
            continue
        pts = layers[name].geometry
        ax.scatter(
            pts.x,
            pts.y,
            marker=marker,
            s=160 if marker == "*" else 90,
            c=colour,
            edgecolors="white",
            linewidths=1.2,
            zorder=12,  # above the map furniture (north arrow, scale bar)
        )
        handles.append(
            Line2D([], [], marker=marker, ls="", color=colour, mec="white", ms=10, label=name)
        )
    handles += draw_observers(ax, observers, candidates)
    fig.legend(handles=handles, loc="outside lower center", fontsize=8, ncols=4)
    save(fig, out)
