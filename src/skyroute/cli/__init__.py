"""The ``skyroute`` command line: one module per command group.

:mod:`~skyroute.cli.common` (map options, the map-loading helper),
:mod:`~skyroute.cli.arguments` (``LAT,LON`` parsing, option types), :mod:`~skyroute.cli.plan`
(plan; the parsers of build and info), :mod:`~skyroute.cli.build` (build, info), :mod:`~skyroute.cli.demo`
(demo, fetch), :mod:`~skyroute.cli.bench` (bench), :mod:`~skyroute.cli.viz`
(render, view), :mod:`~skyroute.cli.serve` (serve), :mod:`~skyroute.cli.zones` (zones),
:mod:`~skyroute.cli.batch` (batch) and :mod:`~skyroute.cli.warm` (warm: compile the kernels ahead of
time; a first run shows one line while they compile).
Coordinates on the command line are ``LAT,LON`` (as map apps show them); every Python
API takes (lon, lat). Exit codes: 0 ok, 2 invalid input or usage (and others' operational
intents blocking every way out), 3 no route, 4 a route
failed the exact safety check (nothing written), 1 anything else. Coordinates with a
minus sign may follow their option directly (``--from -16.8,179.99``) or with ``=``
(``--from=-16.8,179.99``). Errors are one line; ``--debug`` adds a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

import skyroute
from skyroute._errors import (
    InvalidInputError,
    MapDataError,
    MissingDependencyError,
    NoRouteError,
    SkyrouteError,
    UnsafeRouteError,
)
from skyroute.cli import batch, bench, demo, plan, serve, viz, warm, zones
from skyroute.cli.common import (
    EXIT_ERROR,
    EXIT_INPUT,
    EXIT_NO_ROUTE,
    EXIT_UNSAFE,
    Progress,
    join_negative_coordinates,
    parse_latlon,
    positive_arg,
)

__all__ = ["main", "parse_latlon", "positive_arg"]

log = logging.getLogger("skyroute")


def _build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="skyroute",
        description="Risk-aware drone route planning over city maps (Larp Path Planner method).",
    )
    ap.add_argument("--version", action="version", version=f"skyroute {skyroute.__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--quiet", "-q", action="store_true", help="no progress bars or tables")
    common.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    demo.add_parsers(sub, common)
    plan.add_parsers(sub, common)
    bench.add_parser(sub, "bench", common)
    viz.add_parser(sub, "render", common)
    viz.add_parser(sub, "view", common)
    serve.add_parser(sub, common)
    zones.add_parser(sub, "zones", common)
    batch.add_parser(sub, "batch", common)
    warm.add_parser(sub, common)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``skyroute`` console script; returns the exit code."""
    parser = _build_parser()
    args = parser.parse_args(join_negative_coordinates(sys.argv[1:] if argv is None else argv))
    if not args.command:
        parser.print_help()
        return EXIT_INPUT
    debug = bool(getattr(args, "debug", False))
    logging.basicConfig(
        level=logging.DEBUG if debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    progress = Progress(bool(getattr(args, "quiet", False)))
    handler = getattr(args, "run", None)
    if handler is None:  # pragma: no cover - argparse guarantees a known command
        parser.error(f"unknown command {args.command!r}")
    from skyroute.airspace.deconflict import ConflictError

    try:
        # a first run compiles the kernels it uses: say so on stderr (once cached, nothing shows),
        # and compile the later stages' kernels in a background process meanwhile
        with warm.compile_line(enabled=not progress.quiet), warm.background_compile(args.command):
            return int(handler(args, progress))
    except ConflictError as exc:  # others' intents block every way out (issue 25: exit 2)
        return _fail(exc, EXIT_INPUT, debug)
    except NoRouteError as exc:
        return _fail(exc, EXIT_NO_ROUTE, debug)
    except UnsafeRouteError as exc:
        return _fail(exc, EXIT_UNSAFE, debug)
    except (InvalidInputError, MapDataError) as exc:
        return _fail(exc, EXIT_INPUT, debug)
    except MissingDependencyError as exc:
        return _fail(exc, EXIT_INPUT, debug)
    except SkyrouteError as exc:
        return _fail(exc, EXIT_ERROR, debug)
    except KeyboardInterrupt:
        print("skyroute: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        return _fail(exc, EXIT_ERROR, debug)


def _fail(exc: BaseException, code: int, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exception(exc)
    msg = str(exc).strip() or type(exc).__name__
    print(f"skyroute: error: {msg}", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
