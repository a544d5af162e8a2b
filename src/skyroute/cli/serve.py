"""``skyroute serve``: the planning service and the web planner on uvicorn (needs skyroute[serve]).

``skyroute serve [MAP ...] [map options] [--host 127.0.0.1] [--port 8000]``. Maps
(building maps with ``--altitude``, or saved builds) load and decompose at
start-up; with none, the embedded default map. Binds to 127.0.0.1 unless told
otherwise; binding beyond loopback needs an API key (``--api-key`` or the
``SKYROUTE_API_KEY`` environment variable), sent by clients in the
``X-API-Key`` header. CORS is off unless ``--cors-origin`` names origins.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import os
import re
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.cli.common import EXIT_OK, Progress, add_map_options, load_map, positive_arg

__all__ = ["add_parser", "cmd_serve", "is_loopback"]

log = logging.getLogger(__name__)

API_KEY_ENV = "SKYROUTE_API_KEY"


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``serve`` on the CLI's subparsers."""
    p = sub.add_parser(
        "serve", parents=[common], help="run the planning service and web planner (skyroute[serve])"
    )
    p.add_argument("maps", metavar="MAP", nargs="*",
                   help="building maps or saved builds (default: the embedded Helsinki map)")  # fmt: skip
    add_map_options(p, altitude_required=False)
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument("--api-key", default=None,
                   help=f"key clients send in the X-API-Key header (or set ${API_KEY_ENV}); "
                   "required when --host is not a loopback address")  # fmt: skip
    p.add_argument("--cors-origin", action="append", default=[], metavar="ORIGIN",
                   help="allow browser calls from this origin (repeatable; default: CORS off)")  # fmt: skip
    p.add_argument("--max-batch", type=positive_arg("--max-batch"), default=None,
                   help="most pairs per batch request (default 100)")  # fmt: skip
    p.add_argument("--threads", type=positive_arg("--threads"), default=None,
                   help="planning threads (default: one per CPU core, at least 2)")  # fmt: skip
    p.set_defaults(run=cmd_serve)


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine (127.0.0.0/8, ::1, localhost).

    Examples
    --------
    >>> is_loopback("127.0.0.1"), is_loopback("localhost"), is_loopback("0.0.0.0")
    (True, True, False)
    """
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _map_id(path: str, taken: set[str]) -> str:
    stem = Path(path).name.split(".")[0] or "map"
    base = re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip("-._")[:56] or "map"
    ident, k = base, 2
    while ident in taken:
        ident, k = f"{base}-{k}", k + 1
    taken.add(ident)
    return ident


def cmd_serve(args: argparse.Namespace, progress: Progress) -> int:
    """Load the maps, then serve them until interrupted."""
    try:
        import uvicorn

        from skyroute.serve.app import create_app
    except ImportError as exc:
        raise MissingDependencyError(
            getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve"
        ) from exc
    from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path
    from skyroute.serve import ServedMap, ServiceLimits

    if not 0 < args.port < 65536:
        raise InvalidInputError(f"--port must be in 1..65535, got {args.port!r}")
    key = args.api_key or os.environ.get(API_KEY_ENV) or None
    if not is_loopback(args.host) and key is None:
        raise InvalidInputError(
            f"--host {args.host} accepts connections from other machines: give an API key "
            f"(--api-key KEY or ${API_KEY_ENV}); clients send it in the X-API-Key header"
        )
    if key is not None and len(key) < 8:
        raise InvalidInputError("the API key must be at least 8 characters")
    paths = list(args.maps)
    default = not paths
    if default:
        paths = [str(default_map_path())]
        if args.altitude is None:
            args.altitude = DEFAULT_MAP_ALTITUDE_M
        if args.radius is None and args.center is None:
            args.radius = DEFAULT_MAP_RADIUS_M
    served: list[ServedMap] = []
    taken: set[str] = set()
    for path in paths:
        if not Path(path).is_file():
            raise InvalidInputError(f"{path}: no such file")
        args.map = path
        geo, dec = load_map(args, progress)
        ident = "helsinki" if default else _map_id(path, taken)
        served.append(ServedMap(ident, geo, dec))
        log.info("map %s: %s, %d leaves", ident, path, len(dec))
    limits = ServiceLimits(
        **({"max_batch": int(args.max_batch)} if args.max_batch else {}),
        **({"planning_threads": int(args.threads)} if args.threads else {}),
    )
    app = create_app(served, limits=limits, api_key=key, cors_origins=args.cors_origin)
    if not args.quiet:
        shown = f"[{args.host}]" if ":" in args.host else args.host
        names = ", ".join(m.map_id for m in served)
        print(
            f"skyroute serve: {len(served)} map(s) ({names}) at http://{shown}:{args.port}/  (Ctrl-C stops)"
        )
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning" if args.quiet else "info")
    return EXIT_OK
