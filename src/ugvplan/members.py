"""Monte Carlo members: one batch of perturbed DEMs → visibility and travel times.

Member k of a region is its DEM plus the error field drawn from (region seed, k)
(:func:`ugvplan.dem_error.perturb_dem`); it is regenerated bit-identically wherever it is
needed, so the visibility and the travel times of member k see exactly the same terrain.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ugvplan.costs import member_times
from ugvplan.dem_error import perturb_dem
from ugvplan.mobility import ModelParams
from ugvplan.raster import Dem, bilinear
from ugvplan.soils import SoilTable
from ugvplan.vehicle import Vehicle
from ugvplan.visibility import observers_seeing

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MemberSettings:
    """What defines member k besides k: the DEM error model and the region's seed."""

    rmse_m: float
    corr_length_m: float = 0.0
    model: str = "exponential"
    seed: int = 0

    def perturbed(self, dem: Dem, member: int) -> np.ndarray:
        """Elevations of member ``member`` (NaN where the DEM has nodata)."""
        return perturb_dem(dem, self.rmse_m, self.corr_length_m, self.model, self.seed, member)


def visibility_batch(
    dem: Dem,
    cells: pd.DataFrame,
    observers: pd.DataFrame,
    members: Sequence[int],
    settings: MemberSettings,
    target_height_m: float = 1.83,
    curvature: bool = True,
    max_range_m: float | None = None,
) -> pd.DataFrame:
    """Observers seeing each cell centroid, for each member of a batch.

    Returns
    -------
    DataFrame
        member, cell, observers_seeing (int32), ``len(members) × len(cells)`` rows.
    """
    x = cells["x"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    frames = []
    for i, k in enumerate(members):
        t0 = time.perf_counter()
        z = settings.perturbed(dem, k)

        def progress(done: int, total: int, k=k) -> None:
            log.info("member %d: observer %d/%d done", k, done, total)

        counts = observers_seeing(
            z,
            dem.transform,
            observers,
            x,
            y,
            target_height_m,
            curvature,
            max_range_m=max_range_m,
            progress=progress,
        )
        frames.append(
            pd.DataFrame(
                {
                    "member": np.int32(k),
                    "cell": cells["cell"].to_numpy(np.int64),
                    "observers_seeing": counts.astype(np.int32),
                }
            )
        )
        log.info(
            "member %d (%d/%d): visibility of %d cells in %.2f s, mean observers seeing %.2f",
            k,
            i + 1,
            len(members),
            x.size,
            time.perf_counter() - t0,
            counts.mean(),
        )
    return pd.concat(frames, ignore_index=True)


def times_batch(
    dem: Dem,
    cells: pd.DataFrame,
    links: pd.DataFrame,
    maneuvers: pd.DataFrame,
    members: Sequence[int],
    settings: MemberSettings,
    vehicle: Vehicle,
    soils: SoilTable,
    params: ModelParams | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Dry and wet travel times of every maneuver and half-link, for each member of a batch.

    The member's elevation at a centroid is the bilinear sample of its perturbed DEM.

    Returns
    -------
    times, half_times : DataFrame
        :func:`ugvplan.costs.member_times` tables with a leading ``member`` column.
    """
    x = cells["x"].to_numpy(np.float64)
    y = cells["y"].to_numpy(np.float64)
    times, halves = [], []
    for i, k in enumerate(members):
        t0 = time.perf_counter()
        z = bilinear(settings.perturbed(dem, k), dem.transform, x, y)
        t, h = member_times(cells, links, maneuvers, z, vehicle, soils, params)
        t.insert(0, "member", np.int32(k))
        h.insert(0, "member", np.int32(k))
        times.append(t)
        halves.append(h)
        n_inf = int(np.count_nonzero(~np.isfinite(t["t_dry_s"].to_numpy())))
        log.info(
            "member %d (%d/%d): %d maneuvers timed in %.2f s, %d impassable when dry",
            k,
            i + 1,
            len(members),
            len(t),
            time.perf_counter() - t0,
            n_inf,
        )
    return pd.concat(times, ignore_index=True), pd.concat(halves, ignore_index=True)


def split_members(table: pd.DataFrame) -> list[pd.DataFrame]:
    """Split a batch table back into one table per member (member order kept)."""
    return [
        g.drop(columns="member").reset_index(drop=True)
        for _, g in table.groupby("member", sort=True)
    ]
