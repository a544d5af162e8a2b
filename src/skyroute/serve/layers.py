"""Deprecated alias (goes in skyroute 0.2): the page's map layers are :mod:`skyroute.web.layers`.

The layers moved to :mod:`skyroute.web`, which the service and ``skyroute view`` share. The
old names still resolve here, with a :class:`DeprecationWarning`.
"""

from __future__ import annotations

import warnings
from typing import Any

from skyroute.web import layers as _moved

__all__: list[str] = []  # nothing new is meant to be imported from here

_NAMES = (
    "HEIGHT_COLORS",
    "LONLAT_DECIMALS",
    "buildings_geojson",
    "cells_compact",
    "cells_geojson",
    "height_legend",
    "lonlat_bbox",
    "zone_colors_hex",
    "zone_legend",
)


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"skyroute.serve.layers is deprecated; import {name} from skyroute.web.layers",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(_moved, name)
