"""The soil table: traction coefficient and motion resistance per soil class and state.

The default table (``config/soils/uscs.csv``, a copy of the package data
``ugvplan/data/soils/uscs.csv``) is the speed model's soil table (``docs/models/speed.md``,
Soil table), keyed by a short class id (``G``, ``GF``, ``S``,
``SF``, ``ML``, ``CL``, ``CH``, ``O``, ``PT``, ``R``, ``W``); its ``uscs`` column lists
the Unified Soil Classification groups each id covers, so a SSURGO unified class (``SM``,
``CL-ML`` …) maps onto it. A user may replace the file: every class needs ``mu_dry, fr_dry,
mu_wet, fr_wet`` unless it is flagged NO-GO for that state.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ugvplan.data import data_path
from ugvplan.errors import InputError

#: The shipped default soil table (package data).
DEFAULT_SOIL_TABLE = data_path("soils", "uscs.csv")

#: The soil states, in the order of the kernels' rows and the tables' columns (row 0 dry).
STATES = ("dry", "wet")
_REQUIRED = ("soil", "mu_dry", "fr_dry", "mu_wet", "fr_wet", "nogo_dry", "nogo_wet")


@dataclass(frozen=True)
class SoilClasses:
    """The classes of a soil table and their USCS aliases: what the tessellation needs of
    it (the class codes), without the coefficients.

    Attributes
    ----------
    classes : tuple of str
        Class ids; the index of a class in this tuple is its integer code.
    aliases : dict of str to str
        USCS group (upper case) → class id, from the ``uscs`` column.
    source : str
        The file the table was read from.
    """

    classes: tuple[str, ...]
    aliases: dict[str, str]
    source: str

    @classmethod
    def from_list(cls, entries: Iterable[str], source: str = "soil table") -> SoilClasses:
        """From :meth:`as_list`'s form: the class ids, then ``"GROUP=class"`` aliases."""
        classes, aliases = [], {}
        for e in entries:
            if "=" in e:
                group, cls_id = e.split("=", 1)
                aliases[group] = cls_id
            else:
                classes.append(e)
        return cls(classes=tuple(classes), aliases=aliases, source=source)

    def as_list(self) -> list[str]:
        """The class ids, then the aliases as ``"GROUP=class"`` (sorted): a plain list a
        rule can track as a parameter."""
        return [*self.classes, *sorted(f"{k}={v}" for k, v in self.aliases.items())]

    def code(self, name: str) -> int:
        """Return the integer code of a class id or USCS group name.

        Raises
        ------
        InputError
            If the name is neither a class id nor a USCS group of the table.
        """
        key = str(name).strip().upper()
        if key in self.classes:
            return self.classes.index(key)
        if key in self.aliases:
            return self.classes.index(self.aliases[key])
        raise InputError(
            f"{self.source}: unknown soil class {name!r}; known classes are "
            f"{', '.join(self.classes)} (or USCS groups {', '.join(sorted(self.aliases))})"
        )

    def codes(self, names: Iterable[Any]) -> np.ndarray:
        """Vectorised :meth:`code` over an iterable of names (int16 array)."""
        names = pd.Series(names, dtype="object")
        uniq = {n: self.code(n) for n in names.dropna().unique()}
        if names.isna().any():
            raise InputError(f"soil class missing (empty) for {int(names.isna().sum())} cells")
        return np.asarray(names.map(uniq).to_numpy(dtype=np.int16))


@dataclass(frozen=True, kw_only=True)
class SoilTable(SoilClasses):
    """Soil coefficients, one row per class, in a fixed class order.

    Attributes
    ----------
    classes, aliases, source
        As in :class:`SoilClasses`.
    mu, fr : dict of str to ndarray
        Traction coefficient and motion resistance per state (``"dry"``, ``"wet"``),
        one value per class (NaN where the class is NO-GO in that state).
    nogo : dict of str to ndarray of bool
        Whether the class is impassable in that state.
    """

    mu: dict[str, np.ndarray]
    fr: dict[str, np.ndarray]
    nogo: dict[str, np.ndarray]


def _as_bool(series: pd.Series, path: Path, field: str) -> np.ndarray:
    text = series.astype(str).str.strip().str.lower()
    ok = text.isin(["true", "false", "1", "0", "yes", "no"])
    if not ok.all():
        bad = series[~ok].iloc[0]
        raise InputError(f"{path}: field {field!r} must be true/false, got {bad!r}")
    return text.isin(["true", "1", "yes"]).to_numpy()


def load_soil_table(path: str | Path | None = None) -> SoilTable:
    """Read and validate a soil table CSV.

    Parameters
    ----------
    path : str or Path, optional
        CSV with columns ``soil, mu_dry, fr_dry, mu_wet, fr_wet, nogo_dry, nogo_wet`` and
        optionally ``uscs`` (comma-separated USCS groups) and ``description``. Defaults to
        :data:`DEFAULT_SOIL_TABLE`.

    Returns
    -------
    SoilTable

    Raises
    ------
    InputError
        Unreadable file, missing column, duplicate class, a coefficient missing for a
        passable state, or a coefficient outside (0, 2].
    """
    path = Path(path) if path is not None else DEFAULT_SOIL_TABLE
    try:
        df = pd.read_csv(path, dtype={"soil": str, "uscs": str}, keep_default_na=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: cannot read soil table ({exc})") from exc
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise InputError(
            f"{path}: soil table lacks column(s) {', '.join(missing)}; "
            f"required: {', '.join(_REQUIRED)}"
        )
    df["soil"] = df["soil"].astype(str).str.strip().str.upper()
    dup = df["soil"][df["soil"].duplicated()]
    if len(dup):
        raise InputError(f"{path}: soil class {dup.iloc[0]!r} is listed twice")
    mu: dict[str, np.ndarray] = {}
    fr: dict[str, np.ndarray] = {}
    nogo: dict[str, np.ndarray] = {}
    for state in STATES:
        nogo[state] = _as_bool(df[f"nogo_{state}"], path, f"nogo_{state}")
        for name, store in (("mu", mu), ("fr", fr)):
            field = f"{name}_{state}"
            values = pd.to_numeric(df[field], errors="coerce").to_numpy(dtype=float, copy=True)
            need = ~nogo[state]
            bad = need & ~(np.isfinite(values) & (values > 0) & (values <= 2))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise InputError(
                    f"{path}: soil class {df['soil'].iloc[i]!r} field {field!r} = "
                    f"{df[field].iloc[i]!r}; give a coefficient in (0, 2] or set "
                    f"nogo_{state} = true"
                )
            values[~need] = np.nan
            store[state] = values
    aliases: dict[str, str] = {}
    if "uscs" in df.columns:
        for cls, groups in zip(df["soil"], df["uscs"].fillna(""), strict=True):
            for g in str(groups).split(","):
                g = g.strip().upper()
                if g and g != cls:
                    aliases[g] = cls
    return SoilTable(
        classes=tuple(df["soil"]),
        mu=mu,
        fr=fr,
        nogo=nogo,
        aliases=aliases,
        source=str(path),
    )
