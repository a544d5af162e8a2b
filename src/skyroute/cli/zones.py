"""``skyroute zones FILE``: what a zone file holds, and which zones apply at a time and altitude."""

from __future__ import annotations

import argparse
import datetime as dt
from typing import Any

from skyroute.cli.common import EXIT_OK, Progress, positive_arg
from skyroute.map.geozone import Ground, Zone, parse_time
from skyroute.map.geozone_file import read_zone_file
from skyroute.map.restriction import applicable_zones

__all__ = ["add_parser", "cmd_zones"]


def add_parser(sub: Any, name: str, common: argparse.ArgumentParser) -> None:
    """Register ``zones`` on the CLI's subparsers."""
    p = sub.add_parser(
        name, parents=[common], help="list the zones of a GeoJSON / ED-269 / ED-318 file and which apply"
    )
    p.add_argument("file", metavar="FILE", nargs="+", help="zone file(s)")
    p.add_argument("--at", help="planned time, ISO 8601 (default: now, UTC)")
    p.add_argument(
        "--altitude",
        type=positive_arg("--altitude"),
        default=None,
        help="flight altitude above ground [m]; without it every altitude counts",
    )
    p.add_argument("--band", type=float, default=0.0, help="height of the flight band above --altitude [m]")
    p.add_argument("--authorisation", action="append", default=[], metavar="ID", help="authorised zone id")
    p.add_argument(
        "--ground-amsl", type=float, default=None, help="ground elevation above mean sea level [m]"
    )
    p.add_argument(
        "--ground-wgs84", type=float, default=None, help="ground height above the WGS84 ellipsoid [m]"
    )
    p.set_defaults(run=cmd_zones)


def _band(z: Zone) -> str:
    parts = []
    for v in z.volumes:
        lo = "ground" if v.lower.value_m in (None, 0.0) and v.lower.reference == "AGL" else v.lower.describe()
        shape = f"circle r={v.circle[2]:g} m" if v.circle else v.shape.geom_type
        parts.append(f"{shape}, {lo} to {v.upper.describe()}")
    return "; ".join(parts)


def cmd_zones(args: argparse.Namespace, progress: Progress) -> int:
    at = parse_time(args.at if args.at else dt.datetime.now(dt.UTC), what="--at")
    ground = Ground(amsl_m=args.ground_amsl, wgs84_m=args.ground_wgs84)
    auth = set(args.authorisation)
    for path in args.file:
        zf = read_zone_file(path)
        print(f"{path}: {len(zf)} zones ({zf.format})")
        if args.altitude is not None:
            hits = {
                z.identifier
                for z, _ in applicable_zones(
                    zf.zones, at=at, altitude_m=args.altitude, band_m=args.band, ground=ground
                )
            }
            where = f"at {at.isoformat()}, {args.altitude:g} m"
        else:
            hits = {z.identifier for z in zf.zones if z.restriction != "NO_RESTRICTION" and z.active_at(at)}
            where = f"at {at.isoformat()} (any altitude)"
        for z in zf.zones:
            if z.identifier not in hits:
                state = "does not apply"
            elif z.blocks(auth):
                state = "APPLIES: no-fly"
            elif z.restriction == "CONDITIONAL":
                state = "applies: conditional (higher cost)"
            else:
                state = "applies: authorised"
            name = f" {z.name!r}" if z.name else ""
            print(f"  {z.identifier}{name}: {z.restriction}; {_band(z)}; {z.describe_time()} -> {state}")
        blocking = sorted(i for i in hits if next(z for z in zf.zones if z.identifier == i).blocks(auth))
        print(
            f"  {len(hits)} apply {where}; {len(blocking)} close the airspace"
            + (f": {', '.join(blocking)}" if blocking else "")
        )
    return EXIT_OK
