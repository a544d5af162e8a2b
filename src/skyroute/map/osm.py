"""OpenStreetMap building readers: OSM XML / PBF files and Overpass API JSON.

Buildings are ways and multipolygon relations tagged ``building`` or
``building:part`` (``building=no`` excluded). Footprints are exact polygons
with their holes (courtyards); nothing is replaced by a hull.

- OSM XML (plain, ``.bz2``, ``.gz``) and PBF files are read with pyosmium's
  area assembler (:meth:`osmium.FileProcessor.with_areas`), which builds
  polygons from closed ways and from multipolygon relations.
- Overpass JSON responses are read directly, in both forms: ``out geom``
  (ways with ``geometry`` lists, relation members with their geometry) and the
  id form (ways with ``nodes`` ids, relations with member ``ref`` ids, plus
  separate node and way elements). Relation rings are joined from their member
  ways and filled by the even-odd rule (role tags are not trusted, as in
  osmium), so a courtyard is a hole and an island in it is filled again.

Everything is in WGS84 (lon, lat) [degrees]; no network is used.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import osmium
import shapely
from numpy.typing import NDArray

from skyroute._errors import InvalidInputError
from skyroute.map.footprint import BuildingRecords, is_building, lonlat_records, polygonal_part
from skyroute.map.format import sniff

__all__ = ["read_osm", "read_overpass_json"]

log = logging.getLogger(__name__)

_BUILDING_KEYS = ("building", "building:part")


def _single_parts(geoms: NDArray[np.object_]) -> NDArray[np.object_]:
    """MultiPolygons with one part become that Polygon (vectorised)."""
    if len(geoms) == 0:
        return geoms
    single = (shapely.get_type_id(geoms) == shapely.GeometryType.MULTIPOLYGON) & (
        shapely.get_num_geometries(geoms) == 1
    )
    out = geoms.copy()
    out[single] = shapely.get_geometry(geoms[single], 0)
    return out


# -- OSM XML / PBF with pyosmium --------------------------------------------------
def read_osm(
    path: str | os.PathLike[str],
    *,
    compression: str | None = None,
    fmt: str | None = None,
) -> BuildingRecords:
    """Building footprints of an OpenStreetMap XML or PBF file (pyosmium).

    Parameters
    ----------
    path
        An ``.osm``, ``.osm.bz2``, ``.osm.gz`` or ``.osm.pbf`` file.
    compression
        ``"bz2"``, ``"gz"`` or None, for XML files; detected from the content
        when both ``compression`` and ``fmt`` are None.
    fmt
        ``"osm-xml"`` or ``"osm-pbf"``; detected from the content when None,
        so the file name does not matter.

    Returns
    -------
    BuildingRecords
        Footprints in WGS84 (lon, lat) [degrees]; ids ``"way/<id>"`` and
        ``"relation/<id>"``; tags as read. ``skipped`` counts building ways that
        are not closed, and buildings osmium could not assemble (missing
        nodes or relation members, broken rings).

    Raises
    ------
    InvalidInputError
        If the file is missing or not OSM XML / PBF, or osmium cannot read it.
    """
    p = Path(path)
    if fmt is None:
        fmt, compression, _ = sniff(p)
        if fmt not in ("osm-xml", "osm-pbf"):
            raise InvalidInputError(f"{p}: expected OpenStreetMap XML or PBF, found {fmt}")
    osmium_format = "pbf" if fmt == "osm-pbf" else "osm" + (f".{compression}" if compression else "")
    geoms: list[str] = []
    ids: list[str] = []
    tags: list[dict[str, str]] = []
    open_ways = closed_ways = relations = 0
    factory = osmium.geom.WKBFactory()
    try:
        processor = (
            osmium.FileProcessor(osmium.io.File(str(p), osmium_format))
            .with_areas(osmium.filter.KeyFilter(*_BUILDING_KEYS))
            .with_filter(osmium.filter.KeyFilter(*_BUILDING_KEYS))
        )
        for entity in processor:
            obj: Any = entity  # pyosmium's union type; the is_*() tests narrow it
            if obj.is_area():
                otags = {t.k: t.v for t in obj.tags}
                if not is_building(otags):
                    continue
                try:
                    wkb = factory.create_multipolygon(obj)
                except (RuntimeError, osmium.InvalidLocationError) as exc:
                    log.debug("%s: area %d not built: %s", p, obj.orig_id(), exc)
                    continue
                kind = "way" if obj.from_way() else "relation"
                geoms.append(wkb)
                ids.append(f"{kind}/{obj.orig_id()}")
                tags.append(otags)
            elif obj.is_way():
                if is_building({t.k: t.v for t in obj.tags}):
                    if obj.is_closed():
                        closed_ways += 1
                    else:
                        open_ways += 1
            elif obj.is_relation():
                if obj.tags.get("type") == "multipolygon" and is_building({t.k: t.v for t in obj.tags}):
                    relations += 1
    except (RuntimeError, ValueError, OverflowError, osmium.InvalidLocationError) as exc:  # e.g. id="abc"
        raise InvalidInputError(f"{p}: osmium could not read the file as {fmt} ({exc})") from exc
    arr = np.empty(len(geoms), dtype=object)
    arr[:] = shapely.from_wkb(geoms) if geoms else []
    arr = _single_parts(arr)
    from_relations = sum(1 for i in ids if i.startswith("relation/"))
    failed = max(relations - from_relations, 0) + max(closed_ways - (len(ids) - from_relations), 0)
    if open_ways or failed:
        log.info(
            "%s: skipped %d unclosed building ways and %d buildings osmium could not assemble "
            "(missing nodes or members, broken rings)",
            p,
            open_ways,
            failed,
        )
    return BuildingRecords(arr, ids, tags, fmt, {}, open_ways + failed)


# -- Overpass JSON ----------------------------------------------------------------
def _lonlat(node: Mapping[str, Any]) -> tuple[float, float]:
    return (float(node["lon"]), float(node["lat"]))


def _geometry_coords(geometry: Sequence[Any]) -> NDArray[np.float64] | None:
    """(n, 2) lon/lat of an ``out geom`` geometry list, or None if a node is missing."""
    if any(g is None for g in geometry):
        return None
    return np.array([_lonlat(g) for g in geometry], dtype=np.float64)


def _node_coords(refs: Sequence[Any], nodes: Mapping[int, tuple[float, float]]) -> NDArray[np.float64] | None:
    try:
        return np.array([nodes[int(r)] for r in refs], dtype=np.float64)
    except KeyError:
        return None


def _way_coords(
    way: Mapping[str, Any], nodes: Mapping[int, tuple[float, float]]
) -> NDArray[np.float64] | None:
    if isinstance(way.get("geometry"), list):
        return _geometry_coords(way["geometry"])
    if isinstance(way.get("nodes"), list):
        return _node_coords(way["nodes"], nodes)
    return None


def _is_closed(c: NDArray[np.float64]) -> bool:
    return len(c) >= 4 and bool((c[0] == c[-1]).all())


def assemble_rings(lines: Sequence[NDArray[np.float64]]) -> shapely.Geometry | None:
    """A multipolygon from member way coordinates, filled by the even-odd rule.

    Parameters
    ----------
    lines
        (n, 2) coordinate arrays of the member ways, in any order and direction.
        Closed ways are rings; open ways are joined end to end into rings.

    Returns
    -------
    shapely.Geometry or None
        The polygonal area (Polygon or MultiPolygon), or None when no ring
        closes. Rings nested inside one another alternate between filled and
        hole, whatever their role tags say.
    """
    rings = [shapely.Polygon(c) for c in lines if _is_closed(c)]
    pieces = [shapely.LineString(c) for c in lines if not _is_closed(c) and len(c) >= 2]
    if pieces:
        merged = shapely.get_parts(shapely.line_merge(shapely.MultiLineString(pieces)))
        leftover = []
        for line in merged:
            coords = shapely.get_coordinates(line)
            if _is_closed(coords):
                rings.append(shapely.Polygon(coords))
            else:
                leftover.append(line)
        if leftover:
            faces = shapely.get_parts(shapely.polygonize(leftover))
            rings.extend(faces)
            if len(faces) == 0:
                log.debug("multipolygon: %d member line(s) do not close", len(leftover))
    rings = [g for g in shapely.make_valid(rings) if not g.is_empty] if rings else []
    if not rings:
        return None
    area = rings[0]
    for ring in rings[1:]:
        area = shapely.symmetric_difference(area, ring)
    area = polygonal_part(area)
    return None if area is None or area.is_empty else area


def read_overpass_json(data: Mapping[str, Any], *, source: str = "<Overpass JSON>") -> BuildingRecords:
    """Building footprints from an Overpass API JSON response.

    Parameters
    ----------
    data
        The parsed response: a mapping with an ``elements`` list. Both
        ``out geom`` and ``out body`` (with the nodes, and for relations the
        member ways, as separate elements) are understood.
    source
        Name of the input, for messages.

    Returns
    -------
    BuildingRecords
        Footprints in WGS84 (lon, lat) [degrees], ``format="overpass-json"``;
        ids ``"way/<id>"`` / ``"relation/<id>"``. ``skipped`` counts building
        ways that are not closed or miss nodes, and relations whose rings do not
        close. Metadata keeps ``osm3s`` and ``generator``.

    Raises
    ------
    InvalidInputError
        Listing every malformed element by index.
    """
    elements = data.get("elements")
    if not isinstance(elements, list):
        raise InvalidInputError(f"{source}: an Overpass response needs an 'elements' list")
    problems: list[str] = []
    nodes: dict[int, tuple[float, float]] = {}
    ways: dict[int, Mapping[str, Any]] = {}
    for i, el in enumerate(elements):
        if not isinstance(el, Mapping) or "type" not in el or "id" not in el:
            problems.append(f"element {i}: needs 'type' and 'id', got {str(el)[:60]!r}")
            continue
        try:
            if el["type"] == "node" and "lat" in el:
                nodes[int(el["id"])] = _lonlat(el)
            elif el["type"] == "way":
                ways[int(el["id"])] = el
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            problems.append(f"element {i} ({el['type']} {el['id']}): {what}")
    geoms: list[shapely.Geometry] = []
    ids: list[str] = []
    tags: list[Mapping[str, Any]] = []
    index: list[int] = []
    skipped = 0
    for i, el in enumerate(elements):
        if not isinstance(el, Mapping) or el.get("type") not in ("way", "relation"):
            continue
        etags = el.get("tags") or {}
        if not isinstance(etags, Mapping) or not is_building(etags):
            continue
        try:
            if el["type"] == "way":
                coords = _way_coords(el, nodes)
                geom = shapely.Polygon(coords) if coords is not None and _is_closed(coords) else None
            elif etags.get("type") == "multipolygon":
                lines = []
                members = el.get("members") or []
                if not isinstance(members, list):
                    raise TypeError(f"members must be a list, got {type(members).__name__}")
                for j, m in enumerate(members):
                    if not isinstance(m, Mapping):
                        raise TypeError(f"member {j} must be an object, got {str(m)[:40]!r}")
                    if m.get("type") != "way":
                        continue
                    if isinstance(m.get("geometry"), list):
                        c = _geometry_coords(m["geometry"])
                    else:
                        w = ways.get(int(m["ref"]))
                        c = _way_coords(w, nodes) if w is not None else None
                    if c is not None:
                        lines.append(c)
                geom = assemble_rings(lines)
            else:
                continue
        except (TypeError, ValueError, KeyError, OverflowError, shapely.errors.GEOSException) as exc:
            problems.append(f"element {i} ({el['type']} {el.get('id')}): malformed geometry ({exc})")
            continue
        if "id" not in el or isinstance(el["id"], Mapping | list):
            problems.append(
                f"element {i} ({el['type']}): needs a scalar 'id', got {str(el.get('id'))[:40]!r}"
            )
            continue
        if geom is None:
            skipped += 1
            continue
        geoms.append(geom)
        ids.append(f"{el['type']}/{el['id']}")
        tags.append(etags)
        index.append(i)
    if problems:
        raise InvalidInputError(f"{source}: {len(problems)} malformed element(s)", problems=problems)
    if skipped:
        log.info("%s: skipped %d unclosed or incomplete buildings", source, skipped)
    members = {k: data[k] for k in ("generator", "osm3s", "version") if k in data}
    return lonlat_records(geoms, index, ids, tags, "overpass-json", members, skipped, source)
