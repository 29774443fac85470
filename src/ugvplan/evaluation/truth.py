"""A truth unlike the plan: what the held-out realizations are drawn from, when it is not
what the planner assumed (``evaluation.truth``).

By default the realizations are drawn from the planner's own models (the DEM error model,
the observers, the soil, the speed model): the evaluation then asks whether the plan pays
off *if the planner's models are right*. A truth overrides any of them independently:

* ``dem_error``: ``rmse_m``, ``corr_length_m``, ``model`` of the realizations' DEM error
  (the same random stream, so realization r is the same draw, scaled or reshaped);
* ``observers``: each fixed observer's position moved by a Gaussian of
  ``position_jitter_m`` per axis and its sector turned by one of ``heading_jitter_deg``
  (both drawn anew per realization), a share ``drop_share`` of them absent, and
  ``extra`` observers the planner does not know (``{auto: highest, count, band_m}``, placed
  like the ``auto`` placement among the points the planner's observers leave);
* ``soil``: ``wet_probability``, ``wetness``, ``wet_corr_length_m`` of the realizations;
* ``speed_model``: keys of :class:`ugvplan.models.mobility.ModelParams`.

The DEM window the realizations are drawn on is fixed by the region (its cells, the
planner's observers and candidate areas), never by the truth: the same realization index
gives the same terrain under every truth, so strategies and truths stay paired. Moved or
extra observers are kept inside that window (a position outside it is clipped onto its
edge), and a moved observer that would stand on nodata stays where the planner thinks.
Model reference: ``docs/models/evaluation.md`` (A truth unlike the plan).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ugvplan.errors import InputError

#: The keys of each block of ``evaluation.truth``.
TRUTH_KEYS = {
    "dem_error": ("rmse_m", "corr_length_m", "model"),
    "observers": ("position_jitter_m", "heading_jitter_deg", "drop_share", "extra"),
    "soil": ("wet_probability", "wetness", "wet_corr_length_m"),
    "speed_model": None,  # ModelParams checks its own keys
}
#: Sub-key of a realization's observer perturbation stream (HELD_OUT, r, k).
STREAM_TRUTH_OBSERVERS = 4


def _unknown(where: str, given: Mapping[str, Any], known: tuple[str, ...]) -> None:
    extra = sorted(set(given) - set(known))
    if extra:
        raise InputError(f"{where}: unknown key(s) {extra}; known keys: {', '.join(known)}")


@dataclass(frozen=True)
class ObserverTruth:
    """How the true observers differ from the planner's (module docstring)."""

    position_jitter_m: float = 0.0
    heading_jitter_deg: float = 0.0
    drop_share: float = 0.0
    extra: dict | None = None

    def __post_init__(self) -> None:
        where = "evaluation.truth.observers"
        for key in ("position_jitter_m", "heading_jitter_deg"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise InputError(f"{where}.{key} = {v!r}: give a number >= 0")
        if not (isinstance(self.drop_share, int | float) and 0.0 <= self.drop_share < 1.0):
            raise InputError(f"{where}.drop_share = {self.drop_share!r}: give a share in [0, 1)")
        if self.extra is not None:
            e = self.extra
            if not isinstance(e, Mapping) or e.get("auto", "highest") != "highest":
                raise InputError(f"{where}.extra = {e!r}: give {{auto: highest, count: N}}")
            _unknown(f"{where}.extra", e, ("auto", "count", "band_m", "min_separation_m"))
            count = e.get("count")
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise InputError(f"{where}.extra.count = {count!r}: give an integer >= 1")
            object.__setattr__(self, "extra", {"auto": "highest", "band_m": 500.0, **e})

    @property
    def changes_anything(self) -> bool:
        return bool(
            self.position_jitter_m or self.heading_jitter_deg or self.drop_share or self.extra
        )

    def perturb(
        self,
        observers: pd.DataFrame,
        rng: np.random.Generator,
        window: tuple[float, float, float, float],
        valid: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    ) -> pd.DataFrame:
        """The true fixed observers of one realization (``rng``: its own stream).

        A moved observer is kept inside ``window``; one that would stand where ``valid``
        says there is no ground (DEM nodata) stays where the planner thinks it is."""
        obs = observers.copy()
        n = len(obs)
        if n == 0:
            return obs
        # every draw is made whatever the settings, so each setting's draws stay the same
        # when another is changed
        dx = rng.normal(0.0, 1.0, n) * self.position_jitter_m
        dy = rng.normal(0.0, 1.0, n) * self.position_jitter_m
        dh = rng.normal(0.0, 1.0, n) * self.heading_jitter_deg
        keep = rng.random(n) >= self.drop_share
        x0, y0, x1, y1 = window
        x = np.clip(obs["x"].to_numpy(float) + dx, x0, x1)
        y = np.clip(obs["y"].to_numpy(float) + dy, y0, y1)
        if valid is not None:
            off = ~np.asarray(valid(x, y), dtype=bool)
            x[off] = obs["x"].to_numpy(float)[off]
            y[off] = obs["y"].to_numpy(float)[off]
        obs["x"], obs["y"] = x, y
        if "azimuth_deg" in obs.columns:
            az = obs["azimuth_deg"].to_numpy(float)
            obs["azimuth_deg"] = np.where(np.isfinite(az), np.mod(az + dh, 360.0), az)
        return obs[keep].reset_index(drop=True)


@dataclass(frozen=True)
class Truth:
    """What the realizations are drawn from where it differs from the planner's models.

    Attributes
    ----------
    dem_error : dict
        Replaces keys of the region's DEM error model (``rmse_m``, ``corr_length_m``,
        ``model``).
    observers : ObserverTruth
    soil : dict
        Replaces ``wet_probability``, ``wetness``, ``wet_corr_length_m``.
    speed_model : dict
        Replaces keys of the region's speed model.
    """

    dem_error: dict = field(default_factory=dict)
    observers: ObserverTruth = field(default_factory=ObserverTruth)
    soil: dict = field(default_factory=dict)
    speed_model: dict = field(default_factory=dict)

    @classmethod
    def from_config(cls, block: Mapping[str, Any] | None) -> Truth:
        """The ``evaluation.truth`` block (None or {}: the planner's own models).

        Raises
        ------
        InputError
            An unknown block or key, a bad value, a missing file (naming the key).
        """
        if not block:
            return cls()
        if not isinstance(block, Mapping):
            raise InputError(f"evaluation.truth = {block!r}: give a mapping of blocks")
        _unknown("evaluation.truth", block, tuple(TRUTH_KEYS))
        for name, keys in TRUTH_KEYS.items():
            sub = block.get(name)
            if sub is None:
                continue
            if not isinstance(sub, Mapping):
                raise InputError(f"evaluation.truth.{name} = {sub!r}: give a mapping")
            if keys is not None:
                _unknown(f"evaluation.truth.{name}", sub, keys)
        dem = dict(block.get("dem_error") or {})
        if "rmse_m" in dem and not (
            isinstance(dem["rmse_m"], int | float) and math.isfinite(dem["rmse_m"])
            and dem["rmse_m"] >= 0
        ):  # fmt: skip
            raise InputError(f"evaluation.truth.dem_error.rmse_m = {dem['rmse_m']!r}: give >= 0")
        speed = dict(block.get("speed_model") or {})
        if speed:
            from ugvplan.models.mobility import ModelParams

            try:
                ModelParams.from_config(speed)
            except InputError as exc:
                raise InputError(f"evaluation.truth.{exc}") from exc
        soil = dict(block.get("soil") or {})
        if "wet_probability" in soil and not (0.0 <= soil["wet_probability"] <= 1.0):
            raise InputError(
                f"evaluation.truth.soil.wet_probability = {soil['wet_probability']!r}: "
                "give a probability in [0, 1]"
            )
        if "wetness" in soil and soil["wetness"] not in ("uniform", "patchy"):
            raise InputError(
                f"evaluation.truth.soil.wetness = {soil['wetness']!r}: use uniform or patchy"
            )
        return cls(
            dem_error=dem,
            observers=ObserverTruth(**dict(block.get("observers") or {})),
            soil=soil,
            speed_model=speed,
        )

    @property
    def is_plan(self) -> bool:
        """Whether the realizations come from the planner's own models."""
        return not (
            self.dem_error or self.observers.changes_anything or self.soil or self.speed_model
        )

    def as_dict(self) -> dict:
        return {
            "dem_error": dict(self.dem_error),
            "observers": {
                "position_jitter_m": self.observers.position_jitter_m,
                "heading_jitter_deg": self.observers.heading_jitter_deg,
                "drop_share": self.observers.drop_share,
                "extra": self.observers.extra,
            },
            "soil": dict(self.soil),
            "speed_model": dict(self.speed_model),
        }
