"""QGIS styles (QML) of the GeoPackage layers, stored in their ``layer_styles`` table.

QGIS reads a GeoPackage's ``layer_styles`` table when it opens a layer and applies the
style marked ``useAsDefault`` (the others are listed under *Layer Properties → Style*).
The styles here are minimal QML documents: a ``<qgis>`` root holding one
``<renderer-v2>`` (graduated, categorized or single symbol) whose symbols carry their
properties in both the ``<Option>`` form of QGIS ≥ 3.26 and the older ``<prop>`` form.

* ``layers.gpkg`` ``cells``: ``p_any`` graduated (default) and ``status`` categorized;
* ``hyperpath.gpkg`` ``hyperpath_links``: width and colour graduated by ``P``;
  ``most_likely_route``: a thick black line.
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

#: A style: (name, QML, whether it is the layer's default).
Style = tuple[str, str, bool]

_HEAD = "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>\n"


def _props(props: dict[str, str]) -> str:
    options = "".join(
        f'<Option name={quoteattr(k)} type="QString" value={quoteattr(v)}/>'
        for k, v in props.items()
    )
    old = "".join(f"<prop k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in props.items())
    return f'<Option type="Map">{options}</Option>{old}'


def _fill(name: str, colour: str) -> str:
    props = {"color": colour, "style": "solid", "outline_style": "no", "outline_color": colour}
    return (
        f'<symbol type="fill" name={quoteattr(name)} alpha="0.8" clip_to_extent="1" '
        f'force_rhr="0"><layer class="SimpleFill" enabled="1" locked="0" pass="0">'
        f"{_props(props)}</layer></symbol>"
    )


def _line(name: str, colour: str, width_mm: float) -> str:
    props = {
        "line_color": colour,
        "line_width": f"{width_mm:g}",
        "line_width_unit": "MM",
        "line_style": "solid",
        "capstyle": "round",
        "joinstyle": "round",
    }
    return (
        f'<symbol type="line" name={quoteattr(name)} alpha="1" clip_to_extent="1" '
        f'force_rhr="0"><layer class="SimpleLine" enabled="1" locked="0" pass="0">'
        f"{_props(props)}</layer></symbol>"
    )


def _qml(renderer: str) -> str:
    return f'{_HEAD}<qgis version="3.28.0" styleCategories="Symbology">{renderer}</qgis>\n'


def graduated_qml(
    attr: str,
    breaks: Sequence[float],
    colours: Sequence[str],
    widths_mm: Sequence[float] | None = None,
) -> str:
    """A graduated style on ``attr``: fills, or lines when ``widths_mm`` is given.

    Parameters
    ----------
    attr : str
        The field.
    breaks : sequence of float
        The class bounds, ``len(colours) + 1`` of them, increasing.
    colours : sequence of str
        One ``"R,G,B,A"`` per class.
    widths_mm : sequence of float, optional
        One line width per class (millimetres): a line style.
    """
    if len(breaks) != len(colours) + 1:
        raise ValueError(f"{len(colours)} colours need {len(colours) + 1} breaks")
    ranges, symbols = [], []
    for i, colour in enumerate(colours):
        lo, hi = breaks[i], breaks[i + 1]
        label = quoteattr(f"{lo:g} – {hi:g}")
        ranges.append(
            f'<range lower="{lo:.6f}" upper="{hi:.6f}" symbol="{i}" label={label} render="true"/>'
        )
        symbols.append(
            _fill(str(i), colour) if widths_mm is None else _line(str(i), colour, widths_mm[i])
        )
    method = "GraduatedColor" if widths_mm is None else "GraduatedSize"
    return _qml(
        f'<renderer-v2 type="graduatedSymbol" attr={quoteattr(attr)} '
        f'graduatedMethod="{method}" symbollevels="0" enableorderby="0" forceraster="0">'
        f"<ranges>{''.join(ranges)}</ranges><symbols>{''.join(symbols)}</symbols></renderer-v2>"
    )


def categorized_qml(attr: str, categories: Sequence[tuple[int | str, str, str]]) -> str:
    """A categorized fill style on ``attr``: one ``(value, label, "R,G,B,A")`` per class."""
    cats, symbols = [], []
    for i, (value, label, colour) in enumerate(categories):
        cats.append(
            f'<category value={quoteattr(str(value))} symbol="{i}" label={quoteattr(label)} '
            'render="true"/>'
        )
        symbols.append(_fill(str(i), colour))
    return _qml(
        f'<renderer-v2 type="categorizedSymbol" attr={quoteattr(attr)} symbollevels="0" '
        f'enableorderby="0" forceraster="0"><categories>{"".join(cats)}</categories>'
        f"<symbols>{''.join(symbols)}</symbols></renderer-v2>"
    )


def line_qml(colour: str, width_mm: float) -> str:
    """A single-symbol line style."""
    return _qml(
        '<renderer-v2 type="singleSymbol" symbollevels="0" enableorderby="0" forceraster="0">'
        f"<symbols>{_line('0', colour, width_mm)}</symbols></renderer-v2>"
    )


#: Risk classes (a probability) and their colours, light to dark red.
RISK_BREAKS = (0.0, 0.05, 0.2, 0.4, 0.6, 0.8, 1.0)
RISK_COLOURS = (
    "255,245,240,255",
    "252,187,161,255",
    "252,146,114,255",
    "251,106,74,255",
    "222,45,38,255",
    "165,15,21,255",
)
#: The cells' status codes (:func:`ugvplan.figures.maps.cell_cost_summary`).
STATUS_CATEGORIES = (
    (0, "0 passable", "26,150,65,255"),
    (1, "1 sometimes impassable", "253,174,97,255"),
    (2, "2 some maneuver never passable", "215,25,28,255"),
    (3, "3 impassable", "64,64,64,255"),
    (4, "4 no-go area", "120,60,160,255"),
)
#: Hyperpath classes of P with their colours (light to dark blue) and widths.
P_BREAKS = (0.0, 0.05, 0.2, 0.5, 0.9, 1.0)
P_COLOURS = ("158,202,225,255", "107,174,214,255", "49,130,189,255", "8,81,156,255", "8,48,107,255")
P_WIDTHS_MM = (0.3, 0.6, 1.0, 1.5, 2.2)


def cell_styles(risk_field: str = "p_any") -> list[Style]:
    """The styles of ``layers.gpkg`` ``cells``: the risk (default) and the status."""
    return [
        (f"{risk_field} (risk)", graduated_qml(risk_field, RISK_BREAKS, RISK_COLOURS), True),
        ("status", categorized_qml("status", STATUS_CATEGORIES), False),
    ]


def hyperpath_styles() -> dict[str, list[Style]]:
    """The styles of ``hyperpath.gpkg``: ``hyperpath_links`` by P, ``most_likely_route``."""
    return {
        "hyperpath_links": [
            ("P", graduated_qml("P", P_BREAKS, P_COLOURS, widths_mm=P_WIDTHS_MM), True)
        ],
        "most_likely_route": [("route", line_qml("0,0,0,255", 2.5), True)],
    }
