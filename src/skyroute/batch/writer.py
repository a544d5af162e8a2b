"""Incremental, atomic and resumable batch output: routes GeoJSON plus a status CSV.

``OUT`` (for example ``routes.geojson``) is a GeoJSON FeatureCollection of the
verified routes, RFC 7946 LineStrings of WGS84 [lon, lat] (as ``skyroute plan``
writes them) with the altitude in metres above ground in ``properties["altitude_m"]``;
``routes.status.csv`` beside it has one row per request (status,
error, metrics). Both are written as they go to ``OUT.partial`` and
``routes.status.csv.partial`` (flushed every chunk) and renamed over the final
names only when the batch is complete, so an interrupted batch never leaves a
truncated ``OUT`` nor destroys an older one.

The routes file is written one feature per line::

    {"type": "FeatureCollection", "skyroute_batch": {...}, "features": [
    {"type": "Feature", ...}
    ,{"type": "Feature", ...}
    ]}

which is ordinary GeoJSON (``skyroute_batch`` is a foreign member holding the
run's fingerprint: map file digest, options and skyroute version) that can also be read back a
line at a time. Re-running with the same ``OUT`` resumes: requests with a
status row (other than ``error``) are kept and skipped; a truncated last line of
an interrupted run is dropped and that request planned again. A different map or
options refuse to resume (the outputs would mix two runs).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
from pathlib import Path
from typing import IO, Any

from skyroute import __version__
from skyroute._errors import InvalidInputError
from skyroute.common.atomic import atomic_write
from skyroute.export.geojson import route_geojson

from .request import BatchRequest
from .result import BatchResult

__all__ = ["STATUS_COLUMNS", "BatchWriter", "status_path_for"]

log = logging.getLogger(__name__)

STATUS_COLUMNS = (
    "index",
    "id",
    "status",
    "error",
    "length_m",
    "peak_risk",
    "cumulative_risk",
    "min_clearance_m",
    "waypoints",
    "planning_time_s",
)
_FORMAT = "skyroute-batch"
_VERSION = 1
_RETRIED = frozenset({"error"})  # statuses planned again on resume


def status_path_for(out: str | os.PathLike[str]) -> Path:
    """The status CSV beside ``out``: ``routes.geojson`` -> ``routes.status.csv``."""
    p = Path(out)
    stem = p.name[: -len(p.suffix)] if p.suffix.lower() in (".geojson", ".json") else p.name
    return p.with_name(stem + ".status.csv")


def _num(v: float, digits: int) -> float | None:
    return None if not math.isfinite(v) else round(float(v), digits)


class BatchWriter:
    """Write batch results incrementally; resume from an earlier run's output.

    Parameters
    ----------
    out
        The routes GeoJSON path; the status CSV goes beside it (:func:`status_path_for`).
    fingerprint
        JSON-able description of the run (map digest, map and planning options);
        resuming needs the same one. The skyroute version is added to it
        (``skyroute_version``): a run is never resumed by another version.
    altitude_m
        Flight altitude [m] above ground (``properties["altitude_m"]`` of every route).
    resume
        Keep the results of an earlier run with the same ``out`` (default); False starts afresh.

    Attributes
    ----------
    done : dict
        ``id -> status`` of the requests kept from an earlier run (skip them).
    """

    def __init__(
        self,
        out: str | os.PathLike[str],
        *,
        fingerprint: dict[str, Any],
        altitude_m: float,
        resume: bool = True,
    ) -> None:
        self.out = Path(out)
        self.status_path = status_path_for(self.out)
        # the version that plans belongs to the run: planner defaults may change between versions
        self.fingerprint = json.loads(
            json.dumps({**fingerprint, "skyroute_version": __version__}, allow_nan=False)
        )
        if not (isinstance(altitude_m, int | float) and math.isfinite(altitude_m)):
            raise InvalidInputError(f"altitude_m must be a finite number, got {altitude_m!r}")
        self.altitude_m = float(altitude_m)
        for p in (self.out, self.status_path):
            if not p.parent.is_dir():
                raise InvalidInputError(f"cannot write {p}: the folder {p.parent} does not exist")
            if p.is_dir():
                raise InvalidInputError(f"cannot write {p}: it is a folder")
        self._routes_partial = self.out.with_name(self.out.name + ".partial")
        self._status_partial = self.status_path.with_name(self.status_path.name + ".partial")
        self.done: dict[str, str] = {}
        self.kept_routes = 0
        self._routes: IO[str] | None = None
        self._status: IO[str] | None = None
        self._status_csv: Any = None
        self._n_features = 0
        self._open(resume)

    # -- reading an earlier run ----------------------------------------------------
    def _header_line(self) -> str:
        head = {
            "type": "FeatureCollection",
            "skyroute_batch": {"format": _FORMAT, "version": _VERSION, **self.fingerprint},
        }
        text = json.dumps(head, allow_nan=False, ensure_ascii=False)
        assert text.endswith("}")
        return text[:-1] + ', "features": [\n'

    def _read_features(self, path: Path) -> tuple[dict[str, Any] | None, list[tuple[str, str]]]:
        """(batch header or None, [(id, feature line)]) of a routes file, tolerant of a truncated end."""
        feats: list[tuple[str, str]] = []
        with path.open(encoding="utf-8") as fh:
            first = fh.readline()
            try:
                head = json.loads(first.rstrip("\n") + "]}")
            except ValueError:
                return self._read_whole(path)
            for line in fh:
                if not line.endswith("\n"):
                    break  # truncated by an interruption
                text = line.strip().lstrip(",")
                if text in ("]}", ""):
                    continue
                try:
                    feat = json.loads(text)
                    rid = str(feat["properties"]["request_id"])
                except (ValueError, KeyError, TypeError):
                    break
                feats.append((rid, text))
        return (head.get("skyroute_batch") if isinstance(head, dict) else None), feats

    def _read_whole(self, path: Path) -> tuple[dict[str, Any] | None, list[tuple[str, str]]]:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            feats = [
                (str(f["properties"]["request_id"]), json.dumps(f, allow_nan=False, ensure_ascii=False))
                for f in doc["features"]
            ]
        except (ValueError, KeyError, TypeError) as exc:
            raise InvalidInputError(
                f"cannot resume: {path} is not a skyroute batch output ({exc}); "
                "remove it, choose another output, or pass --restart"
            ) from exc
        return doc.get("skyroute_batch"), feats

    def _read_status(self, path: Path) -> list[dict[str, str]]:
        text = path.read_text(encoding="utf-8")
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]  # drop a truncated last row
        rows = []
        for row in csv.DictReader(io.StringIO(text, newline="")):
            if None in row or any(row.get(c) is None for c in STATUS_COLUMNS):
                break
            rows.append(row)
        return rows

    def _open(self, resume: bool) -> None:
        routes_src = self._routes_partial if self._routes_partial.exists() else self.out
        status_src = self._status_partial if self._status_partial.exists() else self.status_path
        kept_feats: list[str] = []
        kept_rows: list[dict[str, str]] = []
        if resume and routes_src.exists() and status_src.exists():
            head, feats = self._read_features(routes_src)
            if not isinstance(head, dict) or head.get("format") != _FORMAT:
                raise InvalidInputError(
                    f"cannot resume: {routes_src} was not written by `skyroute batch`; "
                    "remove it, choose another output, or pass --restart"
                )
            theirs = {k: v for k, v in head.items() if k not in ("format", "version")}
            if theirs != self.fingerprint:
                diff = sorted(
                    k for k in set(theirs) | set(self.fingerprint) if theirs.get(k) != self.fingerprint.get(k)
                )
                raise InvalidInputError(
                    f"cannot resume: {routes_src} was written for a different map, options or "
                    "skyroute version "
                    f"(differs in: {', '.join(diff)}); choose another output or pass --restart"
                )
            for row in self._read_status(status_src):
                if row["status"] not in _RETRIED and row["id"] not in self.done:
                    self.done[row["id"]] = row["status"]
                    kept_rows.append(row)
            seen: set[str] = set()
            for rid, text in feats:
                if self.done.get(rid) == "ok" and rid not in seen:
                    seen.add(rid)
                    kept_feats.append(text)
            # an 'ok' row whose route line was lost cannot be trusted: plan it again
            lost = [rid for rid, st in self.done.items() if st == "ok" and rid not in seen]
            for rid in lost:
                del self.done[rid]
            kept_rows = [r for r in kept_rows if r["id"] in self.done]
            log.info("resuming %s: %d requests already done", self.out, len(self.done))
        elif resume and (routes_src.exists() or status_src.exists()):
            log.warning("%s: found only one of the routes and status files; starting afresh", self.out)
        self.kept_routes = len(kept_feats)
        # (re)write the partial files with what is kept, then append to them
        with atomic_write(self._routes_partial, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(self._header_line())
            for k, text in enumerate(kept_feats):
                fh.write(("," if k else "") + text + "\n")
        self._n_features = len(kept_feats)
        with atomic_write(self._status_partial, "w", encoding="utf-8", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=STATUS_COLUMNS, lineterminator="\n")
            w.writeheader()
            w.writerows(kept_rows)
        self._routes = self._routes_partial.open("a", encoding="utf-8", newline="\n")
        self._status = self._status_partial.open("a", encoding="utf-8", newline="")
        self._status_csv = csv.writer(self._status, lineterminator="\n")

    # -- writing -------------------------------------------------------------------
    def feature(self, request: BatchRequest, result: BatchResult) -> dict[str, Any]:
        """The RFC 7946 GeoJSON Feature of an ``ok`` result, as ``skyroute plan`` writes routes.

        A LineString of [lon, lat] (:func:`skyroute.export.route_geojson`: the third
        coordinate would be a height above the WGS 84 ellipsoid, unknown here); the
        altitude above ground is ``properties["altitude_m"]``, the request's own
        properties come first.
        """
        assert result.lonlat is not None
        props = {
            **request.properties,
            "request_id": result.id,
            "index": result.index,
            "status": result.status,
            "length_m": _num(result.length_m, 3),
            "peak_risk": _num(result.peak_risk, 6),
            "cumulative_risk": _num(result.cumulative_risk, 4),
            "min_clearance_m": _num(result.min_clearance_m, 3),
            "waypoints": len(result.lonlat),
            "planning_time_s": round(result.time_s, 6),
            "altitude_m": self.altitude_m,
            "verified": True,
            **(result.properties or {}),  # a deconflicted fleet's schedule and outcome
        }
        name = str(props.pop("name", None) or f"route {result.id}")
        doc = route_geojson(result.lonlat, altitude_m=self.altitude_m, properties=props, name=name)
        return {
            "type": "Feature",
            "id": result.id,
            "geometry": doc["geometry"],
            "properties": doc["properties"],
        }

    def write(self, request: BatchRequest, result: BatchResult) -> None:
        """Append one result (its route if ``ok``, and its status row)."""
        if self._routes is None or self._status is None:
            raise InvalidInputError(f"{self.out}: the writer is closed")
        if result.ok:
            text = json.dumps(self.feature(request, result), allow_nan=False, ensure_ascii=False)
            self._routes.write(("," if self._n_features else "") + text + "\n")
            self._n_features += 1
        n = 0 if result.waypoints_m is None else len(result.waypoints_m)
        self._status_csv.writerow(
            [
                result.index,
                result.id,
                result.status,
                result.error,
                *(
                    "" if not math.isfinite(v) else repr(round(v, 6))
                    for v in (
                        result.length_m,
                        result.peak_risk,
                        result.cumulative_risk,
                        result.min_clearance_m,
                    )
                ),
                n or "",
                round(result.time_s, 6),
            ]
        )

    def flush(self) -> None:
        """Push what was written to the operating system (the routes file before the status file)."""
        if self._routes is not None and self._status is not None:
            self._routes.flush()
            self._status.flush()

    def close(self) -> None:
        """Finish both files and rename them over the final names (atomically, each)."""
        if self._routes is None or self._status is None:
            return
        self._routes.write("]}\n")
        for fh in (self._routes, self._status):
            fh.flush()
            os.fsync(fh.fileno())
            fh.close()
        self._routes = self._status = None
        # routes first: a crash in between leaves the status partial, which resume reads
        os.replace(self._routes_partial, self.out)
        os.replace(self._status_partial, self.status_path)

    def abort(self) -> None:
        """Stop writing, keeping the partial files for a later resume."""
        for fh in (self._routes, self._status):
            if fh is not None:
                with contextlib.suppress(OSError):
                    fh.flush()
                    fh.close()
        self._routes = self._status = None

    @property
    def routes_written(self) -> int:
        """Routes in the output so far (kept from an earlier run included)."""
        return self._n_features

    def __enter__(self) -> BatchWriter:
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
