"""Detection: the probability that an observer who has a line of sight notices the vehicle.

A line of sight is necessary but not sufficient: a vehicle at 4 km is a few pixels on a
watcher's retina. :class:`Detection` gives the probability ``d`` that an observer with a
clear line of sight detects the target, as a function of the horizontal distance ``d_m``
between them (metres):

* ``model="none"`` (the default): ``d = 1`` at every distance — visible means detected,
  the behaviour of the plain line-of-sight count.
* ``model="logistic"``: ``d = 1 / (1 + (d_m / d50_m) ** slope)``, a log-logistic fall-off:
  1 at the observer, 0.5 at ``d50_m`` metres, toward 0 far away; ``slope`` (default 2)
  sets how sharply it falls around ``d50_m`` (larger = closer to a hard cut at ``d50_m``).

The line-of-sight kernel (:func:`ugvplan.models.visibility.exposure`) evaluates the same formula
per observer and target; observers are assumed to detect independently of one another.
Reference: ``docs/models/visibility.md``, Detection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ugvplan.errors import InputError

MODELS = ("none", "logistic")

#: Model codes passed to the numba kernel (index in :data:`MODELS`).
MODEL_NONE = 0
MODEL_LOGISTIC = 1

_KEY = "observers.detection"


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{_KEY}.{name} = {value!r}; give a number")
    return float(value)


@dataclass(frozen=True)
class Detection:
    """Probability of detection given a line of sight, by distance.

    Parameters
    ----------
    model : {"none", "logistic"}, default "none"
        ``none``: always 1; ``logistic``: ``1 / (1 + (d / d50_m) ** slope)``.
    d50_m : float, optional
        Distance (metres, > 0) at which the logistic probability is 0.5; required for
        ``logistic``. ``inf`` gives the ``none`` model's probabilities.
    slope : float, default 2.0
        Steepness of the logistic fall-off (> 0).

    Raises
    ------
    InputError
        An unknown model, ``logistic`` without ``d50_m``, ``d50_m <= 0`` or ``slope <= 0``
        (the message names the ``observers.detection`` key).
    """

    model: str = "none"
    d50_m: float | None = None
    slope: float = 2.0

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise InputError(
                f"{_KEY}.model = {self.model!r}; use one of {', '.join(map(repr, MODELS))}"
            )
        slope = _number("slope", self.slope)
        if not math.isfinite(slope) or slope <= 0:
            raise InputError(f"{_KEY}.slope = {self.slope!r}; it must be a finite number > 0")
        if self.d50_m is not None:
            d50 = _number("d50_m", self.d50_m)
            if math.isnan(d50) or d50 <= 0:
                raise InputError(f"{_KEY}.d50_m = {self.d50_m!r}; it must be > 0 metres")
        elif self.model == "logistic":
            raise InputError(
                f"{_KEY}.d50_m is missing; the logistic model needs the distance in metres "
                f"at which half of the observers with a line of sight detect the vehicle"
            )

    @classmethod
    def from_config(cls, config: dict[str, Any] | None) -> Detection:
        """Build from the ``observers.detection`` config block (``None`` or ``{}``: none).

        Parameters
        ----------
        config : dict, optional
            Keys ``model``, ``d50_m``, ``slope``.

        Returns
        -------
        Detection

        Raises
        ------
        InputError
            An unknown key or a bad value.
        """
        if config is None:
            return cls()
        if not isinstance(config, dict):
            raise InputError(f"{_KEY} = {config!r}; give a mapping such as {{model: none}}")
        unknown = sorted(set(config) - {"model", "d50_m", "slope"})
        if unknown:
            raise InputError(
                f"{_KEY}: unknown key(s) {', '.join(unknown)}; use model, d50_m, slope"
            )
        kw = {k: config[k] for k in ("model", "d50_m", "slope") if config.get(k) is not None}
        return cls(**kw)

    @property
    def is_none(self) -> bool:
        """True when every observer with a line of sight detects (probability 1)."""
        return self.model == "none" or self.d50_m == math.inf

    def kernel_args(self) -> tuple[int, float, float]:
        """``(model code, d50_m, slope)`` as the numba kernel takes them."""
        if self.is_none:
            return MODEL_NONE, math.inf, float(self.slope)
        assert self.d50_m is not None  # the logistic model has one (__post_init__)
        return MODEL_LOGISTIC, float(self.d50_m), float(self.slope)

    def probability(self, d: np.ndarray) -> np.ndarray:
        """Probability of detection at horizontal distance(s) ``d`` (metres, >= 0).

        Parameters
        ----------
        d : array_like
            Distances in metres.

        Returns
        -------
        ndarray of float64
            Same shape as ``d``, in [0, 1].
        """
        d = np.asarray(d, dtype=np.float64)
        if self.is_none:
            return np.ones(d.shape)
        assert self.d50_m is not None  # the logistic model has one (__post_init__)
        p: np.ndarray = 1.0 / (1.0 + (d / float(self.d50_m)) ** float(self.slope))
        return p
