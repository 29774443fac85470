"""Map furniture shared by every figure: hillshade, hexagon layers, scale bar, north arrow.

All maps are drawn in the DEM's projected CRS (metres), north up, with matplotlib's Agg
backend, and saved atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import shapely
from matplotlib.collections import PolyCollection
from matplotlib.colors import LightSource
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from ugvplan.io.files import atomic_path
from ugvplan.io.raster import Dem

if TYPE_CHECKING:
    import geopandas as gpd
    import numpy.typing as npt
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.colors import Colormap, Normalize
    from matplotlib.figure import Figure


def map_extent(
    cells: gpd.GeoDataFrame, pad_frac: float = 0.03, points: pd.DataFrame | None = None
) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the cells (and optional extra points) with a margin."""
    xmin, ymin, xmax, ymax = cells.total_bounds
    if points is not None and len(points):
        px, py = np.asarray(points["x"], float), np.asarray(points["y"], float)
        xmin, xmax = min(xmin, px.min()), max(xmax, px.max())
        ymin, ymax = min(ymin, py.min()), max(ymax, py.max())
    pad = pad_frac * max(xmax - xmin, ymax - ymin)
    return xmin - pad, xmax + pad, ymin - pad, ymax + pad


def draw_hillshade(ax: Axes, dem: Dem, extent: tuple[float, float, float, float]) -> None:
    """Grey hillshade of the DEM (sun from the north-west), cropped to ``extent`` (xmin,
    xmax, ymin, ymax) by :meth:`ugvplan.io.raster.Dem.window`, the one map-to-pixel window."""
    crop = dem.window((extent[0], extent[2], extent[1], extent[3]), pad=0)
    z = crop.z
    if z.size == 0:
        return
    fill = np.where(np.isfinite(z), z, np.nanmean(z))
    shade = LightSource(azdeg=315, altdeg=45).hillshade(
        fill, vert_exag=1.0, dx=dem.res[0], dy=dem.res[1]
    )
    xmin, ymin, xmax, ymax = crop.bounds
    ax.imshow(
        shade,
        cmap="gray",
        extent=(xmin, xmax, ymin, ymax),
        origin="upper",
        vmin=0,
        vmax=1,
        interpolation="bilinear",
        zorder=0,
    )


def hex_collection(
    cells: gpd.GeoDataFrame,
    values: npt.ArrayLike,
    cmap: str | Colormap,
    norm: Normalize | None,
    alpha: float = 0.75,
    **kw: Any,
) -> PolyCollection:
    """Hexagons of ``cells`` coloured by ``values`` (NaN → transparent)."""
    coords = shapely.get_coordinates(cells.geometry.exterior)
    n = len(cells)
    verts = coords.reshape(n, -1, 2)
    pc = PolyCollection(
        verts,  # type: ignore[arg-type]  # an (n, 7, 2) array; the stubs want a Sequence
        array=np.ma.masked_invalid(np.asarray(values, float)),
        cmap=cmap,
        norm=norm,
        alpha=alpha,
        edgecolors="none",
        **kw,
    )
    return pc


def add_scale_bar(ax: Axes, extent: tuple[float, float, float, float]) -> None:
    """A scale bar of a round length (about a fifth of the map width), bottom left."""
    width = extent[1] - extent[0]
    target = width / 5
    exp = 10 ** np.floor(np.log10(target))
    length = max(m * exp for m in (1, 2, 5) if m * exp <= target)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(
        ax.transData,
        length,
        label,
        "lower left",
        pad=0.5,
        sep=4,
        frameon=True,
        size_vertical=width / 250,
    )
    bar.patch.set_alpha(0.8)
    bar.set_zorder(10)
    ax.add_artist(bar)


def add_north_arrow(ax: Axes) -> None:
    """A north arrow in the top-right corner (maps are drawn north-up)."""
    ax.annotate(
        "N",
        xy=(0.95, 0.95),
        xytext=(0.95, 0.84),
        xycoords="axes fraction",
        ha="center",
        va="center",
        fontsize=12,
        fontweight="bold",
        arrowprops=dict(facecolor="black", width=4, headwidth=11, headlength=10),
        bbox=dict(boxstyle="circle,pad=0.1", fc="white", ec="none", alpha=0.7),
        zorder=10,
    )


def crs_label(crs: Any) -> str:
    """A CRS's name for an axis label; an unnamed custom CRS (e.g. a local Albers) is
    described by its datum and projection method instead of "unknown"."""
    name = str(getattr(crs, "name", "") or "")
    if name and name.lower() != "unknown":
        return name
    try:
        op = crs.coordinate_operation
        return f"{crs.datum.name}, {op.method_name}" if op is not None else "custom CRS"
    except AttributeError:
        return "custom CRS"


def setup_map(
    ax: Axes, dem: Dem, cells: gpd.GeoDataFrame, title: str, points: pd.DataFrame | None = None
) -> tuple[float, float, float, float]:
    """Draw the hillshade, axis labels, scale bar and north arrow on ``ax``; return the extent.

    The map shows the cells and, when given, the extra ``points`` (e.g. observers).
    """
    extent = map_extent(cells, points=points)
    draw_hillshade(ax, dem, extent)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=11)
    ax.set_xlabel(f"Easting (m), {crs_label(dem.crs)}", fontsize=8)
    ax.set_ylabel("Northing (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.ticklabel_format(useOffset=False, style="plain")
    add_scale_bar(ax, extent)
    add_north_arrow(ax)
    return extent


def new_maps(
    dem: Dem,
    cells: gpd.GeoDataFrame,
    titles: list[str],
    panel_size: tuple[float, float] = (7.0, 6.5),
    points: pd.DataFrame | None = None,
) -> tuple[Figure, list[Axes]]:
    """A figure with one map panel per title, side by side (see :func:`setup_map`)."""
    fig, axes = plt.subplots(
        1,
        len(titles),
        figsize=(panel_size[0] * len(titles), panel_size[1]),
        layout="constrained",
        squeeze=False,
    )
    for ax, title in zip(axes[0], titles, strict=True):
        setup_map(ax, dem, cells, title, points)
    return fig, list(axes[0])


def save(fig: Figure, path: str | Path, dpi: int = 130) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
