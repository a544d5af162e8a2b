"""Deprecated alias (goes in skyroute 0.2): the web planner page is :mod:`skyroute.web.page`.

The page and its static files moved to :mod:`skyroute.web`, which the service and
``skyroute view`` share. The old names still resolve here, with a :class:`DeprecationWarning`.
"""

from __future__ import annotations

import warnings
from typing import Any

from skyroute.web import page as _moved

__all__: list[str] = []  # nothing new is meant to be imported from here

_NAMES = ("STATIC_FILES", "file_page", "page_html", "service_page")


def __getattr__(name: str) -> Any:
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"skyroute.serve.page is deprecated; import {name} from skyroute.web.page",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(_moved, name)
