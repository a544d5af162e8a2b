"""Others' ASTM F3548 operational intents for tests, as a USS receives them (plain JSON dicts).

``operational_intent`` builds one Accepted intent of priority 0 with one volume: an outline
given as (lon, lat) vertices, a W84 altitude band [m] and a time window in seconds after ``t0``.
Keyword arguments replace fields of the volume (for example ``time_end=...`` to make it invalid).
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["box_outline", "operational_intent", "rfc3339", "write_intents"]


def rfc3339(t0: dt.datetime, s: float) -> dict[str, str]:
    """The F3548 ``Time`` ``s`` seconds after ``t0`` (UTC, ``Z``)."""
    return {"value": (t0 + dt.timedelta(seconds=s)).isoformat().replace("+00:00", "Z"), "format": "RFC3339"}


def box_outline(center: tuple[float, float], half_deg: float) -> list[tuple[float, float]]:
    """A box of (lon, lat) vertices around ``center``: ``half_deg`` wide each way, half as tall."""
    lon, lat = center
    return [
        (lon - half_deg, lat - half_deg / 2),
        (lon + half_deg, lat - half_deg / 2),
        (lon + half_deg, lat + half_deg / 2),
        (lon - half_deg, lat + half_deg / 2),
    ]


def operational_intent(
    ident: str,
    outline: Sequence[tuple[float, float]],
    t0: dt.datetime,
    start_s: float,
    end_s: float,
    *,
    lower_m: float = 0.0,
    upper_m: float = 200.0,
    **volume_fields: Any,
) -> dict[str, Any]:
    """One Accepted, priority-0 ``OperationalIntent`` (``reference`` + ``details``) with one volume."""
    vol = {
        "volume": {
            "outline_polygon": {"vertices": [{"lng": a, "lat": b} for a, b in outline]},
            "altitude_lower": {"value": lower_m, "reference": "W84", "units": "M"},
            "altitude_upper": {"value": upper_m, "reference": "W84", "units": "M"},
        },
        "time_start": rfc3339(t0, start_s),
        "time_end": rfc3339(t0, end_s),
        **volume_fields,
    }
    return {
        "reference": {
            "id": ident,
            "manager": "other",
            "uss_availability": "Normal",
            "version": 1,
            "state": "Accepted",
            "time_start": rfc3339(t0, start_s),
            "time_end": rfc3339(t0, end_s),
            "uss_base_url": "https://other.example",
            "subscription_id": "s",
        },
        "details": {"volumes": [vol], "off_nominal_volumes": [], "priority": 0},
    }


def write_intents(path: Path, intents: list[dict[str, Any]]) -> str:
    """``intents`` written as a JSON array at ``path``; the path as a string."""
    path.write_text(json.dumps(intents), encoding="utf-8")
    return str(path)
