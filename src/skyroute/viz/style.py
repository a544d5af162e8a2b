"""What every view of a map shares: colours, labels, titles, paper sizes and map accessors.

Used by the static figures (:mod:`skyroute.viz.figures`) and the HTML map
(:mod:`skyroute.viz.html`), so neither imports the other's private helpers.
Nothing here needs matplotlib except :func:`paper_style` and
:func:`zone_colors` (which import it when called).

Colour choices: risk uses ``viridis`` (perceptually uniform, colour-blind
safe; dark = safe, yellow = dangerous); routes use the Okabe-Ito palette.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.decomposition.quadtree import DEFAULT_ZONES
from skyroute.field.risk_field import RiskField

__all__ = [
    "DOUBLE_COLUMN_IN",
    "MIN_FONT_PT",
    "OKABE_ITO",
    "RISK_CMAP",
    "SINGLE_COLUMN_IN",
    "building_arrays",
    "check_extent",
    "extent_of",
    "field_of",
    "geo_of",
    "height_classes",
    "map_name",
    "map_title",
    "paper_style",
    "zone_colors",
    "zone_label",
]

MM_PER_IN = 25.4
SINGLE_COLUMN_IN = 89.0 / MM_PER_IN
"""Width of one column of a two-column paper: 89 mm (3.50 in; IEEE 88.9 mm, Elsevier 90 mm)."""
DOUBLE_COLUMN_IN = 183.0 / MM_PER_IN
"""Width of a figure spanning both columns: 183 mm (7.20 in; IEEE 182 mm, Elsevier 190 mm)."""
MIN_FONT_PT = 6.0
"""Smallest text size a paper figure uses [pt] (most journals ask for >= 6 pt at print size)."""

OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
"""Colour-blind-safe qualitative palette (Okabe & Ito 2008), used for routes."""

RISK_CMAP = "viridis"
"""Colour map of risk (dark = safe, yellow = dangerous)."""


# -- map accessors ----------------------------------------------------------------------------
def field_of(obj: Any) -> RiskField:
    """The :class:`~skyroute.RiskField` of a field, a CityMap or a saved build.

    Raises
    ------
    InvalidInputError
        For anything else.
    """
    if isinstance(obj, RiskField):
        return obj
    f = getattr(obj, "field", None)
    if isinstance(f, RiskField):
        return f
    raise InvalidInputError(
        f"expected a RiskField, a CityMap or a saved build (SavedBuild), got {type(obj).__name__}"
    )


def check_extent(ext: Any, name: str) -> tuple[float, float, float, float]:
    """``ext`` as four floats (xmin, ymin, xmax, ymax) [m], or InvalidInputError naming ``name``."""
    try:
        x0, y0, x1, y1 = (float(v) for v in ext)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be (xmin, ymin, xmax, ymax) [m], got {ext!r}") from exc
    if not all(map(math.isfinite, (x0, y0, x1, y1))) or x1 <= x0 or y1 <= y0:
        raise InvalidInputError(f"{name} must be finite with xmin < xmax and ymin < ymax, got {ext!r}")
    return x0, y0, x1, y1


def extent_of(obj: Any) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) [m] of a map, build or field (a bare field's bounds plus 5 %)."""
    ext = getattr(obj, "extent", None)
    if ext is None and isinstance(obj, RiskField):
        x0, y0, x1, y1 = obj.bounds
        pad = max(x1 - x0, y1 - y0, 1.0) * 0.05
        ext = (x0 - pad, y0 - pad, x1 + pad, y1 + pad)
    return check_extent(ext, "extent")


def geo_of(obj: Any) -> Any | None:
    """The object if it converts local metres to lon/lat (``projection`` and ``to_lonlat``), else None."""
    if getattr(obj, "projection", None) is not None and callable(getattr(obj, "to_lonlat", None)):
        return obj
    return None


def building_arrays(obj: Any) -> tuple[list[Any], NDArray[np.float64], NDArray[np.bool_], NDArray[np.str_]]:
    """(footprints, tops [m], blocking, height sources) of a map's buildings, or of a field's units.

    Tops are ``nan`` when unknown and ``inf`` for unknown heights treated as
    obstacles; sources are the CityMap's ``height_source`` values
    (``tagged``, ``levels``, ``default``, ``obstacle``, ``rgeojson``), or the
    units' ``height_source`` property ("" when absent). A bare field's units
    are all blocking.
    """
    table = getattr(obj, "buildings", None)
    if table is not None and hasattr(table, "footprints"):
        src = getattr(table, "height_source", None)
        sources = np.asarray(src if src is not None else [""] * len(table.footprints), dtype=str)
        return (
            list(table.footprints),
            np.asarray(table.heights, float),
            np.asarray(table.blocking, bool),
            sources,
        )
    field = field_of(obj)
    geoms = [u.geometry for u in field.units]
    heights: list[float] = []
    names: list[str] = []
    for u in field.units:
        h = u.properties.get("height")
        heights.append(float(h) if isinstance(h, int | float) and not isinstance(h, bool) else np.nan)
        s = u.properties.get("height_source")
        names.append(s if isinstance(s, str) else "")
    return (
        geoms,
        np.array(heights, dtype=float),
        np.ones(len(geoms), dtype=bool),
        np.array(names, dtype=str),
    )


def map_name(obj: Any) -> str | None:
    """A readable name of a map: its ``name``, else its file's stem with ``_`` as spaces, capitalised.

    Examples
    --------
    >>> class M:
    ...     name = None
    ...     source = "data/boston_seaport.geojson"
    >>> map_name(M())
    'Boston Seaport'
    """
    name = getattr(obj, "name", None)
    if not name:
        source = getattr(obj, "source", None)
        if source is None:
            return None
        name = Path(str(source)).stem
    text = str(name).replace("_", " ").replace("-", " ").strip()
    if text and text == text.lower():  # a file stem: capitalise the words
        text = " ".join(w[:1].upper() + w[1:] for w in text.split())
    return text or None


def map_title(obj: Any, *, detail: str | None = None) -> str:
    """``"<map name>, flight altitude <a> m"`` (+ ``": detail"``), for a figure's title.

    Examples
    --------
    >>> class M:
    ...     name = "helsinki_center"
    ...     altitude_m = 20.0
    >>> map_title(M(), detail="6 deliveries")
    'Helsinki Center, flight altitude 20 m: 6 deliveries'
    """
    name = map_name(obj) or "map"
    alt = getattr(obj, "altitude_m", None)
    if alt is None:
        meta = getattr(getattr(obj, "field", obj), "metadata", None)
        alt = meta.get("altitude_m") if isinstance(meta, dict) else None
    title = name if not isinstance(alt, int | float) else f"{name}, flight altitude {alt:g} m"
    return f"{title}: {detail}" if detail else title


# -- zones and height classes -----------------------------------------------------------------
def zone_colors(
    zone_bounds: Sequence[float] = DEFAULT_ZONES, *, cmap: Any = RISK_CMAP
) -> NDArray[np.float64]:
    """RGBA colour of each zone, (len(zone_bounds) + 2, 4).

    Zone 0 (obstacle) is white; zone k >= 1 takes the colour map's value at the
    middle of its risk range (zone 1: (b0, 1], zone k: (b_{k-1}, b_{k-2}],
    safest: [0, b_last]).

    Examples
    --------
    >>> zone_colors((0.5,)).shape
    (3, 4)
    >>> zone_colors((0.5,))[0].tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    from matplotlib import colormaps

    b = [float(v) for v in zone_bounds]
    cm = colormaps[cmap] if isinstance(cmap, str) else cmap
    highs = np.array([1.0, *b])
    lows = np.array([*b, 0.0])
    out = np.ones((len(b) + 2, 4))
    out[1:] = cm(0.5 * (highs + lows))
    return out


def zone_label(z: int, zone_bounds: Sequence[float]) -> str:
    """``"0 obstacle"``, ``"1  0.8 < r ≤ 1"``, ..., ``"5  r ≤ 0.2"``: zone ``z``'s risk range.

    Examples
    --------
    >>> zone_label(2, (0.8, 0.6, 0.4, 0.2))
    '2  0.6 < r ≤ 0.8'
    """
    b = list(zone_bounds)
    if z == 0:
        return "0 obstacle"
    highs, lows = [1.0, *b], [*b, 0.0]
    lo, hi = lows[z - 1], highs[z - 1]
    return f"{z}  r ≤ {hi:g}" if lo == 0.0 else f"{z}  {lo:g} < r ≤ {hi:g}"


def _round_up(value: float) -> float:
    """The smallest 1-2-2.5-5 x 10^k number >= value."""
    if value <= 0:
        return 1.0
    exp = math.floor(math.log10(value))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10**exp >= value * (1 - 1e-12):
            return m * 10**exp
    return 10.0 ** (exp + 1)  # pragma: no cover


def height_classes(
    altitude_m: float, tallest_m: float | None = None, *, below: int = 2, max_above: int = 4
) -> NDArray[np.float64]:
    """Class boundaries [m] of building tops, with the flight altitude as one of them.

    ``below`` equal classes from 0 up to the altitude (buildings that do not
    reach the flight level), then classes doubling in height above it (1x,
    2x, 4x ... the altitude), at most ``max_above`` of them, the last one
    ending at ``tallest_m`` rounded up (1-2-2.5-5 steps).

    Examples
    --------
    >>> height_classes(40.0, 210.0).tolist()
    [0.0, 20.0, 40.0, 80.0, 160.0, 250.0]
    >>> height_classes(20.0, 15.0).tolist()   # nothing reaches the altitude: one class above it
    [0.0, 10.0, 20.0, 40.0]
    """
    alt = float(altitude_m)
    if not (math.isfinite(alt) and alt > 0):
        raise InvalidInputError(f"altitude_m must be > 0 [m], got {altitude_m!r}")
    if below < 1 or max_above < 1:
        raise InvalidInputError(f"below and max_above must be >= 1, got {below!r}, {max_above!r}")
    top = alt * 2.0 if tallest_m is None or not math.isfinite(tallest_m) else max(float(tallest_m), alt)
    edges = [alt * k / below for k in range(below + 1)]
    step = alt
    while len(edges) - below - 1 < max_above - 1 and step * 2 < top:
        step *= 2
        edges.append(step)
    last = _round_up(top)
    edges.append(last if last > edges[-1] else edges[-1] * 2)
    return np.array(edges, dtype=float)


# -- paper style ------------------------------------------------------------------------------
@contextlib.contextmanager
def paper_style(*, columns: int = 1, height_in: float | None = None) -> Iterator[dict[str, Any]]:
    """Temporarily set matplotlib rcParams for figures of a two-column paper.

    8 pt sans-serif text (7 pt ticks and legends, nothing below
    :data:`MIN_FONT_PT`), thin lines, TrueType fonts embedded in PDF
    (``pdf.fonttype`` 42), text kept as text in SVG (``svg.fonttype``
    ``none``), 300 dpi output, constrained layout, and a default figure size
    of one column (89 mm) or both columns (183 mm) wide.

    Parameters
    ----------
    columns
        1 (single column, 89 mm wide) or 2 (full width, 183 mm).
    height_in
        Figure height [in]; default 0.8 x the width.

    Yields
    ------
    dict
        The rcParams set (for inspection).

    Notes
    -----
    Figures made inside the block (``plot_*`` with ``ax=None``, or
    ``Figure()``) take the size when they are created. Save them without
    ``bbox_inches="tight"``, which would crop the figure to a different width;
    constrained layout already fits labels, colour bars and legends inside.
    :func:`skyroute.viz.figures.fit_map_height` then sets the height at which
    the map fills the width.

    Examples
    --------
    >>> import skyroute
    >>> from skyroute.viz import paper_style, plot_field
    >>> with paper_style():
    ...     ax = plot_field(skyroute.synthetic_city(n_buildings=5, seed=0), resolution=50)
    >>> round(ax.figure.get_size_inches()[0] * 25.4)
    89
    """
    if columns not in (1, 2):
        raise InvalidInputError(f"columns must be 1 or 2, got {columns!r}")
    width = SINGLE_COLUMN_IN if columns == 1 else DOUBLE_COLUMN_IN
    height = 0.8 * width if height_in is None else float(height_in)
    if not (math.isfinite(height) and height > 0):
        raise InvalidInputError(f"height_in must be > 0, got {height_in!r}")
    rc: dict[str, Any] = {
        "font.family": "sans-serif",
        "font.size": 8,
        "axes.titlesize": 8,
        "axes.labelsize": 8,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "legend.fontsize": 7,
        "legend.title_fontsize": 7,
        "figure.titlesize": 8,
        "figure.figsize": (width, height),
        "figure.dpi": 100,
        "savefig.dpi": 300,
        "savefig.bbox": None,
        "figure.constrained_layout.use": True,
        "figure.constrained_layout.h_pad": 0.04,
        "figure.constrained_layout.w_pad": 0.04,
        "lines.linewidth": 1.0,
        "lines.markersize": 4,
        "axes.linewidth": 0.6,
        "xtick.major.width": 0.6,
        "ytick.major.width": 0.6,
        "xtick.major.size": 2.5,
        "ytick.major.size": 2.5,
        "xtick.major.pad": 2.0,
        "ytick.major.pad": 2.0,
        "axes.labelpad": 2.0,
        "legend.frameon": False,
        "legend.handlelength": 1.6,
        "legend.columnspacing": 1.2,
        "image.cmap": RISK_CMAP,
        "hatch.linewidth": 0.5,
        "pdf.fonttype": 42,
        "ps.fonttype": 42,
        "svg.fonttype": "none",
    }
    import matplotlib

    with matplotlib.rc_context(rc):  # type: ignore[arg-type]
        yield rc
