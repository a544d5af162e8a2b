"""``skyroute serve``: the planning service and the web planner on uvicorn (needs skyroute[serve]).

``skyroute serve [MAP ...] [map options] [--host 127.0.0.1] [--port 8000]``. Maps
(building maps with ``--altitude``, or saved builds) load and decompose at
start-up; with none, the embedded default map. Binds to 127.0.0.1 unless told
otherwise; binding beyond loopback needs an API key (``--api-key`` or the
``SKYROUTE_API_KEY`` environment variable), sent by clients in the
``X-API-Key`` header. CORS is off unless ``--cors-origin`` names origins.

``--levels 30,60,90`` serves the maps with flight levels (issue 24): a route request that names no
``levels`` of its own is a 3D route over the map's stack (given once: every map's; repeated: one
per MAP, in order); ``--altitude`` (the map's cells layer and the export check) defaults to the
lowest level.

Planning runs in ``--threads N`` threads of one process (default: one per CPU core this
process may use): the compiled planning kernels release Python's GIL (numba ``nogil``), so
the threads plan in parallel over one copy of each map. ``--max-queue`` bounds the planning
requests waiting for a thread (beyond it: 503 with ``Retry-After`` at once) and
``--rate-limit`` the requests a second of each client (429 beyond it).

``--workers N`` runs N uvicorn worker processes instead (:func:`worker_app` is their app
factory). Each worker loads the maps (a saved build is a
file they all read); live zones posted to any worker are recorded in one store file
per map (:class:`~skyroute.serve.ZoneStore`) that every worker follows before it plans.
``/metrics`` counts the requests of the worker that answers it (one process's figures).

USS interfaces (InterUSS flight_planning v1 at ``/flight_planning/v1``): on an airspace store,
``--store sqlite:///path.db`` or ``--store postgresql://user@host/db`` (the ``uss`` extra), by
default the SQLite file ``skyroute-airspace.db`` in ``$SKYROUTE_STATE_DIR`` or else the working
directory (``--store none``: no USS interfaces). Replicas on one PostgreSQL share it. Bearer
tokens (RS256 JWTs) are verified with ``--auth-public-key PEM`` (optionally
``--auth-audience``); without a key the USS interfaces are served only on a loopback address
(and the log says they are open).
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import logging
import os
import re
import tempfile
from pathlib import Path
from typing import Any

from skyroute._errors import InvalidInputError, MissingDependencyError
from skyroute.cli.common import (
    EXIT_OK,
    Progress,
    add_map_options,
    count_arg,
    is_saved_build,
    load_map,
    positive_arg,
)

__all__ = ["add_parser", "cmd_serve", "is_loopback", "served_maps", "uss_parts", "worker_app"]

log = logging.getLogger(__name__)

API_KEY_ENV = "SKYROUTE_API_KEY"
_CONFIG_ENV = "SKYROUTE_SERVE_CONFIG"  # the arguments, for worker processes (see worker_app)
_KEY_ENV = "SKYROUTE_SERVE_WORKER_KEY"  # the API key, for worker processes (never in the config)
STATE_DIR_ENV = "SKYROUTE_STATE_DIR"
DEFAULT_STORE_FILE = "skyroute-airspace.db"


def add_parser(sub: Any, common: argparse.ArgumentParser) -> None:
    """Register ``serve`` on the CLI's subparsers."""
    p = sub.add_parser(
        "serve", parents=[common], help="run the planning service and web planner (skyroute[serve])"
    )
    p.add_argument(
        "maps",
        metavar="MAP",
        nargs="*",
        help="building maps or saved builds (default: the embedded Helsinki map)",
    )
    add_map_options(p, altitude_required=False)
    p.add_argument(
        "--levels",
        action="append",
        default=None,
        metavar="M,M,...",
        help="serve the maps with these flight levels [m above ground] ('default': "
        "30,45,60,90,120): requests without their own levels get 3D routes over them; once "
        "for every map or once per MAP in order",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    p.add_argument("--port", type=int, default=8000, help="TCP port (default 8000)")
    p.add_argument(
        "--api-key",
        default=None,
        help=f"key clients send in the X-API-Key header (or set ${API_KEY_ENV}); "
        "required when --host is not a loopback address",
    )
    p.add_argument(
        "--cors-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="allow browser calls from this origin (repeatable; default: CORS off)",
    )
    p.add_argument(
        "--max-batch",
        type=positive_arg("--max-batch"),
        default=None,
        help="most pairs per batch request (default 100)",
    )
    p.add_argument(
        "--threads",
        type=positive_arg("--threads"),
        default=None,
        help="planning threads per process (default: one per CPU core); the planning "
        "kernels release the GIL: threads plan in parallel over one copy of each map",
    )
    p.add_argument(
        "--max-queue",
        type=_nonnegative_int_arg,
        default=None,
        metavar="N",
        help="planning requests that may wait for a thread (default 4 per thread); "
        "beyond it requests get 503 with Retry-After at once",
    )
    p.add_argument(
        "--max-queue-wait",
        type=positive_arg("--max-queue-wait"),
        default=None,
        metavar="S",
        help="longest wait [s] of an admitted request for a planning thread "
        "(default 0.1), expected at admission from the measured cost and checked again "
        "when a thread takes it; longer, and it gets 503 at once or before it plans",
    )
    p.add_argument(
        "--rate-limit",
        type=positive_arg("--rate-limit"),
        default=None,
        metavar="R",
        help="requests/s each client (API key and address) may send to /v1 on average, "
        "in bursts of one second's worth; beyond it 429 with Retry-After (default none)",
    )
    p.add_argument(
        "--workers",
        type=count_arg,
        default=None,
        help="service processes (uvicorn workers; default 1, the threads share the maps); "
        "each loads the maps, live zones are shared",
    )
    p.add_argument(
        "--store",
        default=None,
        metavar="URL",
        help="airspace store of the USS interfaces: sqlite:///PATH.db or postgresql://... "
        f"(default: sqlite in ${STATE_DIR_ENV} or the working directory, {DEFAULT_STORE_FILE}; "
        "'none': no USS interfaces)",
    )
    p.add_argument(
        "--auth-public-key",
        default=None,
        metavar="PEM",
        help="RSA public key (PEM file) verifying the USS interfaces' bearer tokens (RS256); "
        "without one they are served on loopback only",
    )
    p.add_argument(
        "--auth-audience",
        default=None,
        metavar="AUD",
        help="audience (aud) the bearer tokens must carry (default: not checked)",
    )
    p.set_defaults(run=cmd_serve)


def uss_parts(args: argparse.Namespace) -> tuple[Any, Any]:
    """(airspace store or None, token verifier or None) of ``--store`` / ``--auth-public-key``."""
    from skyroute.store import open_store

    url = getattr(args, "store", None)
    key = getattr(args, "auth_public_key", None)
    if url is not None and url.lower() == "none":
        return None, None
    verifier = None
    if key is not None:
        from skyroute.serve.auth import TokenVerifier

        verifier = TokenVerifier.from_file(key, audience=getattr(args, "auth_audience", None))
    elif not is_loopback(args.host):
        log.warning(
            "no --auth-public-key: the USS interfaces (/flight_planning/v1) are not served on %s "
            "(only on a loopback address without authentication)",
            args.host,
        )
        return None, None
    if url is None:
        url = f"sqlite:///{Path(os.environ.get(STATE_DIR_ENV) or '.') / DEFAULT_STORE_FILE}"
    store = open_store(url)
    log.info("airspace store: %r%s", store, "" if verifier else " (USS interfaces open: loopback only)")
    return store, verifier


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


def served_maps(
    args: argparse.Namespace, progress: Progress | None, *, zone_dir: Path | None = None
) -> list[Any]:
    """The :class:`~skyroute.serve.ServedMap` objects of ``skyroute serve``'s arguments.

    Each map (default: the embedded one at its default altitude and radius) is
    loaded as every command loads maps (:func:`~skyroute.cli.common.load_map`).
    With ``zone_dir``, the live zones of each map are recorded in a
    :class:`~skyroute.serve.ZoneStore` file there (shared by worker processes).
    """
    from skyroute.map import DEFAULT_MAP_ALTITUDE_M, DEFAULT_MAP_RADIUS_M, default_map_path
    from skyroute.serve import ServedMap, ZoneStore

    paths = list(args.maps)
    default = not paths
    if default:
        paths = [str(default_map_path())]
        if args.altitude is None:
            args.altitude = DEFAULT_MAP_ALTITUDE_M
        if args.radius is None and args.center is None:
            args.radius = DEFAULT_MAP_RADIUS_M
    stacks = _map_levels(args, len(paths))
    served: list[ServedMap] = []
    taken: set[str] = set()
    altitude = args.altitude
    for path, stack in zip(paths, stacks, strict=True):
        if not Path(path).is_file():
            raise InvalidInputError(f"{path}: no such file")
        args.map = path
        if stack is not None and altitude is None and not is_saved_build(path):
            args.altitude = stack.lowest_m  # the map's 2D layer: the lowest level, the most blocked
        try:
            geo, dec = load_map(args, progress)
        finally:
            args.altitude = altitude
        ident = "helsinki" if default else _map_id(path, taken)
        store = ZoneStore(zone_dir / f"{ident}.zones.json") if zone_dir is not None else None
        try:
            served.append(ServedMap(ident, geo, dec, zone_store=store, levels=stack))
        except InvalidInputError as exc:
            raise InvalidInputError(f"{path}: --levels: {exc}") from exc
        log.info(
            "map %s: %s, %d leaves%s",
            ident,
            path,
            len(dec),
            "" if stack is None else f", flight levels {stack.text()} m",
        )
    return served


def _map_levels(args: argparse.Namespace, n_maps: int) -> list[Any]:
    """One FlightLevels (or None) per map from ``--levels`` (given once: all maps; else once per map)."""
    from skyroute.map.level import FlightLevels, parse_levels

    given = getattr(args, "levels", None) or []
    if not given:
        return [None] * n_maps
    if len(given) not in (1, n_maps):
        raise InvalidInputError(
            f"--levels: give it once (every map) or once per MAP ({n_maps}), got {len(given)}"
        )
    stacks = [FlightLevels() if str(t).strip() == "default" else parse_levels(str(t)) for t in given]
    return stacks * n_maps if len(stacks) == 1 else stacks


def _limits(args: argparse.Namespace) -> Any:
    from skyroute.serve import ServiceLimits

    return ServiceLimits(
        **({"max_batch": int(args.max_batch)} if args.max_batch else {}),
        **({"planning_threads": int(args.threads)} if args.threads else {}),
        **({"max_queue": int(args.max_queue)} if getattr(args, "max_queue", None) is not None else {}),
        **({"max_queue_wait_s": float(args.max_queue_wait)} if getattr(args, "max_queue_wait", None) else {}),
        **({"rate_limit_per_s": float(args.rate_limit)} if getattr(args, "rate_limit", None) else {}),
    )


def _nonnegative_int_arg(text: str) -> int:
    """argparse type of ``--max-queue``: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"--max-queue must be an integer >= 0, got {text!r}")
    return value


def _api_key(args: argparse.Namespace) -> str | None:
    key = args.api_key or os.environ.get(API_KEY_ENV) or None
    if not is_loopback(args.host) and key is None:
        raise InvalidInputError(
            f"--host {args.host} accepts connections from other machines: give an API key "
            f"(--api-key KEY or ${API_KEY_ENV}); clients send it in the X-API-Key header"
        )
    if key is not None and len(key) < 8:
        raise InvalidInputError("the API key must be at least 8 characters")
    return key


def worker_app() -> Any:
    """The app factory of ``skyroute serve --workers N``: each uvicorn worker process builds its app.

    Reads the command's arguments from ``$SKYROUTE_SERVE_CONFIG`` (set by
    :func:`cmd_serve`), loads the maps itself and shares live zones with the
    other workers through the zone store files of the run.
    """
    import numba

    from skyroute.serve.app import create_app

    # one worker process per core: numba's own threads on top would oversubscribe the cores
    # (its parallel kernels slow down many-fold when their threads wait for a core)
    numba.set_num_threads(1)
    config = json.loads(os.environ[_CONFIG_ENV])
    args = argparse.Namespace(**config["args"])
    key = os.environ.get(_KEY_ENV) or None
    served = served_maps(args, None, zone_dir=Path(config["zone_dir"]))
    log.info("worker %d: %d map(s) loaded", os.getpid(), len(served))
    store, auth = uss_parts(args)
    return create_app(
        served, limits=_limits(args), api_key=key, cors_origins=args.cors_origin, store=store, auth=auth
    )


def cmd_serve(args: argparse.Namespace, progress: Progress) -> int:
    """Load the maps, then serve them until interrupted (in ``--workers`` processes)."""
    try:
        import uvicorn

        from skyroute.serve.app import create_app
    except ImportError as exc:
        raise MissingDependencyError(
            getattr(exc, "name", None) or "fastapi", "serve", "skyroute serve"
        ) from exc

    if not 0 < args.port < 65536:
        raise InvalidInputError(f"--port must be in 1..65535, got {args.port!r}")
    key = _api_key(args)
    workers = int(args.workers or 1)
    log_level = "warning" if args.quiet else "info"
    shown = f"[{args.host}]" if ":" in args.host else args.host
    if workers == 1:
        served = served_maps(args, progress)
        store, auth = uss_parts(args)
        app = create_app(
            served, limits=_limits(args), api_key=key, cors_origins=args.cors_origin, store=store, auth=auth
        )
        if not args.quiet:
            names = ", ".join(m.map_id for m in served)
            print(
                f"skyroute serve: {len(served)} map(s) ({names}) at http://{shown}:{args.port}/  "
                "(Ctrl-C stops)"
            )
        uvicorn.run(app, host=args.host, port=args.port, log_level=log_level)
        return EXIT_OK
    # several processes: each loads the maps (checked here first, so a bad map fails once, now);
    # live zones are shared through one store file per map in a folder of this run
    served = served_maps(argparse.Namespace(**vars(args)), progress)
    names = ", ".join(m.map_id for m in served)
    del served
    with tempfile.TemporaryDirectory(prefix="skyroute-serve-") as zone_dir:
        plain = {k: v for k, v in vars(args).items() if k not in ("run", "api_key")}
        os.environ[_CONFIG_ENV] = json.dumps({"args": plain, "zone_dir": zone_dir})
        if key is not None:
            os.environ[_KEY_ENV] = key
        if not args.quiet:
            print(
                f"skyroute serve: {names} at http://{shown}:{args.port}/ in {workers} worker processes "
                "(Ctrl-C stops)"
            )
        uvicorn.run(
            "skyroute.cli.serve:worker_app",
            factory=True,
            workers=workers,
            host=args.host,
            port=args.port,
            log_level=log_level,
        )
    return EXIT_OK
