"""The settings of the held-out evaluation (a region's ``evaluation`` block), apart from
the machinery that drives them (:mod:`ugvplan.evaluation.evaluate`): the workflow's
configuration check builds them before any job without loading the evaluation."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ugvplan.errors import InputError
from ugvplan.evaluation.truth import Truth
from ugvplan.models.dem_error import HELD_OUT

if TYPE_CHECKING:
    from ugvplan.settings import RegionSettings

#: How wet ground lies: one soil state for the region, or patches of a thresholded field.
WETNESS = ("uniform", "patchy")
#: The realization streams: ``test`` is reported, ``validation`` is for choosing defaults
#: (``bench/planner_choices.py``); they share no realization.
STREAMS = ("test", "validation")
#: What a strategy falls back to when its own re-plan finds no way on
#: (:data:`ugvplan.evaluation.evaluate.LAST_RESORT`): the fastest route over every arc
#: passable in some planning sample of either soil state (``pooled``), or, for a strategy
#: that knows the soil (``soil_clairvoyant``; ``hyperpath_belief`` once its belief is
#: certain), in some sample of that soil (``soil_state``).
LAST_RESORTS = ("pooled", "soil_state")
#: Root key of the validation stream's realizations (the test stream's is HELD_OUT).
HELD_OUT_VALIDATION = 0x56414C49


@dataclass(frozen=True)
class EvaluationSettings:
    """The ``evaluation`` block of a region's configuration.

    Attributes
    ----------
    realizations : int
        Held-out terrains per mission (0 = no evaluation).
    wet_probability : float
        Probability that the soil is wet (uniform), or the wet share of the area (patchy).
        Uniform soil is stratified: among the first n realizations exactly
        ⌊n·p + u⌋ − ⌊u⌋ are wet (n·p when it is an integer), u one uniform offset of the
        stream (:func:`ugvplan.evaluation.statistics.stratified_wet`).
    wetness : {"uniform", "patchy"}
    wet_corr_length_m : float
        Correlation length of the patchy wet field.
    max_time_factor : float
        A run slower than this many times the oracle's time has failed; a failed run
        counts as this many times the oracle's time in the failure-counted time.
    seed : int
        Root of the realizations' streams (the region's seed).
    sensing_radius_m : float
        The vehicle learns the realized time and passability of every maneuver whose
        crossed cell lies within this distance of where it stands (and always those
        leaving its node); 0 = the arcs leaving its node only.
    detection_rates_per_s : tuple of float
        Detection rates r per observer-second at which P(detected) = 1 − exp(−r·Σ t·n)
        is reported.
    stream : {"test", "validation"}
        Which realization stream is drawn.
    tradeoff_realizations : int
        Realizations of the validation stream on which each λ of the plan's trade-off
        sweep is evaluated (0 = not evaluated).
    truth : Truth
        What the realizations are drawn from where it differs from the planner's models
        (:mod:`ugvplan.evaluation.truth`).
    last_resort : {"soil_state", "pooled"}
        The arcs a strategy's last resort may use (:data:`LAST_RESORTS`; ``soil_state``
        chosen on the validation stream, ``bench/last_resort.py``).
    """

    realizations: int = 100
    wet_probability: float = 0.5
    wetness: str = "uniform"
    wet_corr_length_m: float = 500.0
    max_time_factor: float = 5.0
    seed: int = 0
    sensing_radius_m: float = 50.0
    detection_rates_per_s: tuple = (1 / 600, 1 / 300, 1 / 60, 1 / 30)
    stream: str = "test"
    tradeoff_realizations: int = 20
    truth: Truth = field(default_factory=Truth)
    last_resort: str = "soil_state"

    def __post_init__(self) -> None:
        def bad(key: str, why: str) -> InputError:
            return InputError(f"evaluation.{key} = {getattr(self, key)!r}: {why}")

        for key in ("realizations", "tradeoff_realizations"):
            r = getattr(self, key)
            if isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 0:
                raise bad(key, "give an integer >= 0 (0 turns it off)")
        if not (0.0 <= self.wet_probability <= 1.0):
            raise bad("wet_probability", "give a probability in [0, 1]")
        if self.wetness not in WETNESS:
            raise bad("wetness", "use 'uniform' or 'patchy'")
        if not (math.isfinite(self.wet_corr_length_m) and self.wet_corr_length_m > 0):
            raise bad("wet_corr_length_m", "give a correlation length in metres > 0")
        if not (math.isfinite(self.max_time_factor) and self.max_time_factor > 1):
            raise bad("max_time_factor", "give a factor > 1 of the oracle's time")
        radius = self.sensing_radius_m
        if (
            isinstance(radius, bool)
            or not isinstance(radius, int | float)
            or not (math.isfinite(radius) and radius >= 0)
        ):
            raise bad("sensing_radius_m", "give a distance in metres >= 0 (0: the node only)")
        rates = self.detection_rates_per_s
        if isinstance(rates, int | float):
            rates = (rates,)
        rates = tuple(rates)
        if not rates or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
            for v in rates
        ):
            raise bad("detection_rates_per_s", "give a list of rates per observer-second > 0")
        object.__setattr__(self, "detection_rates_per_s", tuple(float(v) for v in rates))
        if self.stream not in STREAMS:
            raise bad("stream", "use 'test' (reported) or 'validation' (for choosing)")
        if self.last_resort not in LAST_RESORTS:
            raise bad("last_resort", "use 'pooled' or 'soil_state'")
        if not isinstance(self.truth, Truth):
            object.__setattr__(self, "truth", Truth.from_config(self.truth))

    @property
    def stream_root(self) -> int:
        """The first spawn key of this stream's realizations."""
        return HELD_OUT if self.stream == "test" else HELD_OUT_VALIDATION

    @property
    def soil(self) -> tuple[float, str, float]:
        """The realizations' (wet_probability, wetness, wet_corr_length_m): the truth's
        where it gives them."""
        t = self.truth.soil
        return (
            float(t.get("wet_probability", self.wet_probability)),
            str(t.get("wetness", self.wetness)),
            float(t.get("wet_corr_length_m", self.wet_corr_length_m)),
        )

    def as_dict(self) -> dict:
        d = asdict(self)
        d["truth"] = self.truth.as_dict()
        d["detection_rates_per_s"] = list(self.detection_rates_per_s)
        return d

    @classmethod
    def for_region(cls, region: RegionSettings, **overrides: Any) -> EvaluationSettings:
        """The region's ``evaluation`` block with the region's seed (and ``overrides``)."""
        prior = region.planner_options().wet_probability
        block = {"wet_probability": prior, **region.evaluation}
        return cls(**{**block, "seed": region.member.seed, **overrides})
