"""Batch route requests and their readers (CSV and GeoJSON).

Coordinates are WGS84 (lon, lat) in every :class:`BatchRequest`; the CSV
columns are named ``*_lat`` / ``*_lon`` as map apps show them.

A request row or feature that cannot be read does not stop the read: it becomes
a :class:`BatchRequest` whose ``error`` says what is wrong (file, row or feature
index, field), so the batch gives it a status row of its own. Only problems of
the whole file (unreadable, no header, missing columns, not a FeatureCollection)
raise :class:`~skyroute.InvalidInputError`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError

__all__ = ["CSV_COLUMNS", "BatchRequest", "read_requests", "read_requests_csv", "read_requests_geojson"]

CSV_COLUMNS = ("id", "from_lat", "from_lon", "to_lat", "to_lon")
"""Required CSV columns; ``via`` and ``risk_weight`` are optional, others are passed through."""

_OPTIONAL = ("via", "risk_weight")


@dataclass(frozen=True)
class BatchRequest:
    """One route request of a batch.

    Attributes
    ----------
    id : str
        The request's identifier (unique within a batch; resume keys on it).
    points : tuple of (lon, lat)
        Start, vias in order, goal (WGS84 degrees); empty when ``error`` is set.
    risk_weight : float or None
        ``w`` of the objective ``J = integral of (1 + w r) ds`` for this request, as
        ``skyroute plan --risk-weight`` (None: the library's default, 6).
    properties : dict
        Extra CSV columns or the GeoJSON feature's properties, passed through to the output.
    source : str
        Where the request came from (``"requests.csv row 7"``), for messages.
    error : str or None
        Why the row could not be read; such a request is reported, never planned.
    """

    id: str
    points: tuple[tuple[float, float], ...] = ()
    risk_weight: float | None = None
    properties: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    error: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.id, str):
            raise InvalidInputError(f"request id must be a string, got {self.id!r}")
        pts = tuple((float(p[0]), float(p[1])) for p in self.points)
        object.__setattr__(self, "points", pts)
        if self.error is None:
            if len(pts) < 2:
                raise InvalidInputError(f"request {self.id!r} needs at least 2 points, got {len(pts)}")
            for lon, lat in pts:
                if not (
                    math.isfinite(lon) and math.isfinite(lat) and -180 <= lon <= 180 and -90 <= lat <= 90
                ):
                    raise InvalidInputError(
                        f"request {self.id!r}: ({lon!r}, {lat!r}) is not a (lon, lat) position in degrees"
                    )
            if self.risk_weight is not None and not (
                math.isfinite(self.risk_weight) and self.risk_weight >= 0
            ):
                raise InvalidInputError(
                    f"request {self.id!r}: risk_weight must be finite and >= 0, got {self.risk_weight!r}"
                )

    @property
    def ok(self) -> bool:
        """Whether the request was read without error (and can be planned)."""
        return self.error is None


def _mark_duplicates(requests: list[BatchRequest]) -> list[BatchRequest]:
    seen: dict[str, str] = {}
    out = []
    for r in requests:
        if r.id in seen:
            r = BatchRequest(
                id=r.id,
                properties=r.properties,
                source=r.source,
                error=f"{r.source}: duplicate id {r.id!r} (first used at {seen[r.id]})",
            )
        else:
            seen[r.id] = r.source
        out.append(r)
    return out


# -- CSV -------------------------------------------------------------------------


def _degrees(text: str, column: str, lo: float, hi: float) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{column} must be a number in degrees, got {text!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{column} must be finite, got {text!r}")
    if not lo <= v <= hi:
        hint = " (are latitude and longitude swapped?)" if column.endswith("lat") else ""
        raise ValueError(f"{column} {v!r} is outside [{lo:g}, {hi:g}]{hint}")
    return v


def _via_points(text: str) -> list[tuple[float, float]]:
    """``"lat,lon;lat,lon"`` (or ``"lat lon; lat lon"``) -> [(lon, lat), ...]."""
    out = []
    for k, part in enumerate(p for p in text.split(";") if p.strip()):
        nums = part.replace(",", " ").split()
        if len(nums) != 2:
            raise ValueError(
                f"via point {k} must be LAT,LON, got {part.strip()!r} (separate points with ';')"
            )
        lat = _degrees(nums[0], f"via point {k} lat", -90, 90)
        lon = _degrees(nums[1], f"via point {k} lon", -180, 180)
        out.append((lon, lat))
    return out


def read_requests_csv(path: str | Path) -> list[BatchRequest]:
    """Read requests from a CSV file with a header row.

    Columns: ``id,from_lat,from_lon,to_lat,to_lon`` (required), ``via``
    (optional: ``LAT,LON`` points separated by ``;``) and ``risk_weight``
    (optional, >= 0); any other column is passed through as a property.
    An empty optional cell means "not given".

    Returns
    -------
    list of BatchRequest
        In file order; a row that cannot be read has ``error`` set (row number,
        column and problem), and a repeated id is an error of the later row.

    Raises
    ------
    InvalidInputError
        If the file cannot be read, has no header, or lacks a required column.
    """
    p = Path(path)
    try:
        fh = p.open(encoding="utf-8-sig", newline="")
    except FileNotFoundError as exc:
        raise InvalidInputError(f"{p}: no such request file") from exc
    except OSError as exc:
        raise InvalidInputError(f"{p}: cannot read the request file ({exc})") from exc
    out: list[BatchRequest] = []
    with fh:
        try:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header is None:
                raise InvalidInputError(
                    f"{p}: empty request file (expected a header row {','.join(CSV_COLUMNS)})"
                )
            names = [h.strip() for h in header]
            missing = [c for c in CSV_COLUMNS if c not in names]
            if missing:
                raise InvalidInputError(
                    f"{p}: the header lacks the column(s) {', '.join(missing)} "
                    f"(expected {','.join(CSV_COLUMNS)}[,via][,risk_weight], got {','.join(names)})"
                )
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise InvalidInputError(f"{p}: the header repeats the column(s) {', '.join(dup)}")
            col = {n: i for i, n in enumerate(names)}
            for row in reader:
                line = reader.line_num
                if not any(c.strip() for c in row):
                    continue  # blank line
                out.append(_csv_request(row, col, names, f"{p} line {line}", len(out)))
        except csv.Error as exc:
            raise InvalidInputError(f"{p} line {reader.line_num}: malformed CSV ({exc})") from exc
        except UnicodeDecodeError as exc:
            raise InvalidInputError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    return _mark_duplicates(out)


def _csv_request(row: list[str], col: dict[str, int], names: list[str], where: str, n: int) -> BatchRequest:
    def cell(name: str) -> str:
        i = col.get(name)
        return row[i].strip() if i is not None and i < len(row) else ""

    rid = cell("id") or f"row{n + 1}"
    props = {
        name: (row[i] if i < len(row) else "")
        for i, name in enumerate(names)
        if name not in CSV_COLUMNS and name not in _OPTIONAL
    }
    if len(row) != len(names):
        return BatchRequest(
            id=rid,
            properties=props,
            source=where,
            error=f"{where}: {len(row)} fields, the header has {len(names)}",
        )
    problems = []
    if not cell("id"):
        problems.append("id is empty")
    pts: list[tuple[float, float]] = []
    for end in ("from", "to"):
        try:
            lat = _degrees(cell(f"{end}_lat"), f"{end}_lat", -90, 90)
            lon = _degrees(cell(f"{end}_lon"), f"{end}_lon", -180, 180)
            pts.append((lon, lat))
        except ValueError as exc:
            problems.append(str(exc))
    vias: list[tuple[float, float]] = []
    if cell("via"):
        try:
            vias = _via_points(cell("via"))
        except ValueError as exc:
            problems.append(f"via: {exc}")
    weight = None
    if cell("risk_weight"):
        try:
            weight = float(cell("risk_weight"))
            if not (math.isfinite(weight) and weight >= 0):
                raise ValueError
        except ValueError:
            problems.append(f"risk_weight must be a number >= 0, got {cell('risk_weight')!r}")
    if problems:
        return BatchRequest(id=rid, properties=props, source=where, error=f"{where}: " + "; ".join(problems))
    return BatchRequest(
        id=rid, points=(pts[0], *vias, pts[1]), risk_weight=weight, properties=props, source=where
    )


# -- GeoJSON ---------------------------------------------------------------------


def read_requests_geojson(path: str | Path | Mapping[str, Any]) -> list[BatchRequest]:
    """Read requests from a GeoJSON FeatureCollection (lon, lat WGS84).

    Each Feature is one request: a ``LineString`` or ``MultiPoint`` of two or
    more positions (start, vias..., goal). Its id is the feature's ``id``, else
    ``properties.id``, else its index; ``properties.risk_weight`` (>= 0) sets the
    risk weight; all properties are passed through.

    Returns
    -------
    list of BatchRequest
        In feature order; a feature that cannot be read has ``error`` set
        (feature index and problem).

    Raises
    ------
    InvalidInputError
        If the file cannot be read or is not a FeatureCollection.

    Examples
    --------
    A feature that cannot be a request is reported, not raised:

    >>> doc = {"type": "FeatureCollection", "features": [
    ...     {"type": "Feature", "id": "a", "properties": {"risk_weight": 5},
    ...      "geometry": {"type": "LineString", "coordinates": [[24.93, 60.16], [24.95, 60.17]]}},
    ...     {"type": "Feature", "properties": {},
    ...      "geometry": {"type": "Point", "coordinates": [24.93, 60.16]}}]}
    >>> good, bad = read_requests_geojson(doc)
    >>> good.points, good.risk_weight
    (((24.93, 60.16), (24.95, 60.17)), 5.0)
    >>> bad.ok, bad.error
    (False, "<dict> features[1]: geometry must be a LineString or MultiPoint ... got 'Point'")
    """
    from skyroute.common.geojson import check_feature_id, check_json_value, load_document

    doc, source = load_document(path, "GeoJSON")
    if not isinstance(doc, Mapping) or doc.get("type") != "FeatureCollection":
        got = doc.get("type") if isinstance(doc, Mapping) else type(doc).__name__
        raise InvalidInputError(f"{source}: requests must be a GeoJSON FeatureCollection, got {got!r}")
    feats = doc.get("features")
    if not isinstance(feats, list):
        raise InvalidInputError(f"{source}: 'features' must be an array, got {type(feats).__name__}")
    out: list[BatchRequest] = []
    for i, feat in enumerate(feats):
        where = f"{source} features[{i}]"
        if not isinstance(feat, Mapping) or feat.get("type") != "Feature":
            out.append(BatchRequest(id=str(i), source=where, error=f"{where}: not a Feature"))
            continue
        problems: list[str] = []
        raw_props = feat.get("properties")
        props: dict[str, Any] = {}
        if raw_props is not None:
            copied, ok = check_json_value(raw_props, "properties", problems)
            if ok and isinstance(copied, dict):
                props = copied
            elif ok:
                problems.append(f"properties must be an object, got {type(raw_props).__name__}")
        fid = feat.get("id", props.get("id"))
        if fid is None or check_feature_id(fid) is not None:
            if fid is not None:
                problems.append(f"id {check_feature_id(fid)}")
            fid = i
        rid = str(fid)
        pts = _geojson_points(feat.get("geometry"), problems)
        weight = props.get("risk_weight")
        if weight is not None and not (
            isinstance(weight, int | float)
            and not isinstance(weight, bool)
            and math.isfinite(weight)
            and weight >= 0
        ):
            problems.append(f"properties.risk_weight must be a number >= 0, got {weight!r}")
            weight = None
        if problems:
            out.append(
                BatchRequest(id=rid, properties=props, source=where, error=f"{where}: " + "; ".join(problems))
            )
            continue
        out.append(
            BatchRequest(
                id=rid,
                points=tuple(pts),
                risk_weight=None if weight is None else float(weight),
                properties=props,
                source=where,
            )
        )
    return _mark_duplicates(out)


def _geojson_points(geom: Any, problems: list[str]) -> list[tuple[float, float]]:
    if not isinstance(geom, Mapping):
        problems.append("geometry must be a LineString or MultiPoint of (lon, lat) positions")
        return []
    gtype = geom.get("type")
    if gtype not in ("LineString", "MultiPoint"):
        problems.append(f"geometry must be a LineString or MultiPoint (start, vias..., goal), got {gtype!r}")
        return []
    coords = geom.get("coordinates")
    if not isinstance(coords, Sequence) or isinstance(coords, str) or len(coords) < 2:
        problems.append("geometry.coordinates must hold at least 2 positions (start and goal)")
        return []
    pts = []
    for k, pos in enumerate(coords):
        ok = (
            isinstance(pos, Sequence)
            and not isinstance(pos, str)
            and len(pos) >= 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in pos[:2])
        )
        if not ok:
            problems.append(f"geometry.coordinates[{k}] must be a [lon, lat] position, got {pos!r}")
            continue
        lon, lat = float(pos[0]), float(pos[1])
        if not (math.isfinite(lon) and -180 <= lon <= 180):
            problems.append(f"geometry.coordinates[{k}]: longitude {pos[0]!r} is outside [-180, 180]")
        elif not (math.isfinite(lat) and -90 <= lat <= 90):
            problems.append(
                f"geometry.coordinates[{k}]: latitude {pos[1]!r} is outside [-90, 90] "
                "(GeoJSON positions are [lon, lat])"
            )
        else:
            pts.append((lon, lat))
    return pts


def read_requests(path: str | Path) -> list[BatchRequest]:
    """Read a request file: GeoJSON (``.geojson``/``.json``, or content starting with ``{``) or CSV.

    See :func:`read_requests_csv` and :func:`read_requests_geojson`.
    """
    p = Path(path)
    if p.suffix.lower() in (".geojson", ".json"):
        return read_requests_geojson(p)
    if p.suffix.lower() == ".csv":
        return read_requests_csv(p)
    try:
        with p.open("rb") as fh:
            head = fh.read(64).lstrip(b"\xef\xbb\xbf \t\r\n")
    except FileNotFoundError as exc:
        raise InvalidInputError(f"{p}: no such request file") from exc
    except OSError as exc:
        raise InvalidInputError(f"{p}: cannot read the request file ({exc})") from exc
    return read_requests_geojson(p) if head.startswith(b"{") else read_requests_csv(p)
