"""The package's compiled (numba) kernels: which there are, their compilations, where they are cached.

Every kernel is ``@njit(cache=True, nogil=True)``: compiled lazily, on its first call (only the kernels a
command uses), for one set of argument types, and written to numba's on-disk cache, which later
processes (service and batch workers, Ray tasks, the next command) load instead of compiling.
numba keeps the cache beside each module (``__pycache__``) when that folder is writable, else in
a per-user folder (``~/.cache/numba`` on Linux, numba's ``_UserWideCacheLocator``), or in
``$NUMBA_CACHE_DIR`` when set: an install into a read-only ``site-packages`` is cached per user.
A first run therefore compiles; :func:`compile_listener` lets a front end say so while it
happens (the library itself never prints), and ``skyroute warm`` compiles ahead of time. The
argument types each kernel is compiled for are recorded in the package (:data:`SIGNATURES_FILE`),
so that a first run of the CLI can compile part of the kernels in a background process
(:class:`BackgroundCompile`) before the calls that need them.

Each dispatcher is meant to hold one signature; :data:`INTENDED_SIGNATURES` lists the
documented exceptions (the test suite checks this at its end, ``tests/unit/test_kernel_signatures.py``).
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import logging
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

__all__ = [
    "BACKGROUND_KERNELS",
    "INTENDED_SIGNATURES",
    "KERNEL_MODULES",
    "SIGNATURES_FILE",
    "BackgroundCompile",
    "KernelCompile",
    "background_wait_s",
    "compile_listener",
    "compile_recorded",
    "excess_signatures",
    "kernel_dispatchers",
    "readonly",
    "recorded_signatures",
    "signature_record",
]

log = logging.getLogger(__name__)

KERNEL_MODULES = (
    "skyroute.field.kernels",
    "skyroute.decomposition.morton",
    "skyroute.decomposition._cell_bound_kernels",
    "skyroute.decomposition._kernels",
    "skyroute.decomposition._update_kernel",
    "skyroute.graph._adjacency_kernel",
    "skyroute.graph._cost_kernel",
    "skyroute.graph._update_kernel",
    "skyroute.graph._landmarks_kernel",
    "skyroute.graph._heap_kernel",
    "skyroute.graph._astar_kernel",
    "skyroute.graph._level_kernel",
    "skyroute.route._smoothing_kernels",
    "skyroute.route._planner_kernels",
)
"""The modules that define numba kernels (each beside the module that wraps it)."""

INTENDED_SIGNATURES: dict[str, int] = {}
"""Kernels (``module.name``) meant to be compiled for more than one signature, and how many.
Every other kernel is compiled for one set of argument types."""


@dataclass(frozen=True)
class KernelCompile:
    """One compilation of a skyroute kernel (numba's ``numba:compile`` event).

    ``kernel`` is ``module.name``; ``started`` is True when it begins and False when it ends
    (then ``seconds`` is its duration [s], nested compilations included); ``count`` numbers the
    compilations seen by the listener (1, 2, ...) and ``total`` is how many kernels the package
    has (so ``count`` may stay below it: only the kernels a command calls are compiled).
    """

    kernel: str
    started: bool
    count: int
    total: int
    seconds: float = 0.0


def _is_dispatcher(obj: Any) -> bool:
    from numba.core.dispatcher import Dispatcher

    return isinstance(obj, Dispatcher)


def kernel_dispatchers(*, include_inline: bool = False) -> dict[str, Any]:
    """Every numba dispatcher the package defines, by ``module.name`` (imports the kernel modules).

    Parameters
    ----------
    include_inline
        Also return the ``inline="always"`` helpers (numba inlines them into their callers'
        code, so they are normally never compiled on their own).

    Returns
    -------
    dict
        ``{"skyroute.route._smoothing_kernels._walk": <CPUDispatcher>, ...}``, sorted by name.
    """
    found: dict[str, Any] = {}
    for name in KERNEL_MODULES:
        mod = importlib.import_module(name)
        for obj in vars(mod).values():
            if not _is_dispatcher(obj) or obj.py_func.__module__ != name:
                continue
            if not include_inline and obj.targetoptions.get("inline", "never") == "always":
                continue
            found[f"{name}.{obj.py_func.__name__}"] = obj
    return dict(sorted(found.items()))


def excess_signatures(dispatchers: dict[str, Any] | None = None) -> dict[str, list[str]]:
    """The kernels compiled (in this process) for more signatures than intended, with them.

    Parameters
    ----------
    dispatchers
        ``{name: dispatcher}`` to check; by default every kernel of the package
        (:func:`kernel_dispatchers`, inline helpers included).

    Returns
    -------
    dict
        ``{name: [signature, ...]}`` for each dispatcher holding more than
        ``INTENDED_SIGNATURES.get(name, 1)`` signatures; empty when every kernel has its one.
    """
    if dispatchers is None:
        dispatchers = kernel_dispatchers(include_inline=True)
    return {
        name: [str(sig) for sig in d.signatures]
        for name, d in dispatchers.items()
        if len(d.signatures) > INTENDED_SIGNATURES.get(name, 1)
    }


def readonly(a: Any, dtype: DTypeLike) -> NDArray[Any]:
    """``a`` as a C-contiguous, read-only array of ``dtype``, the one form a kernel's input takes.

    numba compiles a kernel again for each array type it meets, and a read-only array (a
    memory-mapped build, a decomposition's frozen leaves) is another type than a writable one:
    wrappers pass every array a kernel only reads through this. No copy when ``a`` already has
    the dtype and is contiguous (a read-only view of it otherwise shares its memory); the
    caller's array is not changed.
    """
    out = np.ascontiguousarray(a, dtype=dtype)
    if out.flags.writeable:
        out = out.view()
        out.setflags(write=False)
    return out


_lock = threading.Lock()


@contextlib.contextmanager
def compile_listener(callback: Callable[[KernelCompile], None]) -> Iterator[None]:
    """Call ``callback`` when a skyroute kernel starts and ends compiling, inside the block.

    Kernels loaded from the on-disk cache are not compiled, so a later run calls nothing.
    The callback runs under numba's compiler lock: it must be quick and must not compile.

    Parameters
    ----------
    callback
        Receives a :class:`KernelCompile` at the start and at the end of each compilation.

    Raises
    ------
    InvalidInputError
        If ``callback`` is not callable.

    Examples
    --------
    >>> from skyroute.kernel_cache import compile_listener
    >>> seen = []
    >>> with compile_listener(seen.append):
    ...     pass
    >>> seen
    []
    """
    if not callable(callback):
        from skyroute._errors import InvalidInputError

        raise InvalidInputError(f"callback must be callable, got {callback!r}")
    import numba.core.event as ev

    total = len(kernel_dispatchers())
    state = {"count": 0}
    starts: list[float] = []

    def _name(event: Any) -> str | None:
        d = event.data.get("dispatcher") if event.data else None
        mod = getattr(getattr(d, "py_func", None), "__module__", "") or ""
        return f"{mod}.{d.py_func.__name__}" if mod.startswith("skyroute.") else None

    class _Listener(ev.Listener):  # type: ignore[misc]
        def on_start(self, event: Any) -> None:
            name = _name(event)
            if name is None:
                return
            with _lock:
                state["count"] += 1
                count = state["count"]
                starts.append(time.perf_counter())
            callback(KernelCompile(name, True, count, total))

        def on_end(self, event: Any) -> None:
            name = _name(event)
            if name is None:
                return
            with _lock:
                seconds = time.perf_counter() - starts.pop() if starts else 0.0
                count = state["count"]
            log.debug("compiled %s in %.2f s", name, seconds)
            callback(KernelCompile(name, False, count, total, seconds))

    listener = _Listener()
    ev.register("numba:compile", listener)
    try:
        yield
    finally:
        ev.unregister("numba:compile", listener)


# ------------------------------------------------------------ recorded signatures, compiled ahead
SIGNATURES_FILE = "kernel_signatures.json"
"""The package data file listing each kernel's argument types (``scripts/record_kernel_signatures.py``
writes it; ``tests/unit/test_kernel_signatures.py`` checks it against what the commands compile)."""

BACKGROUND_KERNELS = (
    "skyroute.decomposition._kernels.build_subtrees",
    "skyroute.graph._astar_kernel.",
    "skyroute.graph._heap_kernel.",
    "skyroute.route.",
    "skyroute.field.kernels.gradient",
)
"""The kernels (``module.name`` prefixes) a first run compiles in a background process while it
compiles the others itself: the tree build (first needed after the field's kernels), the search,
smoothing and refinement (after the graph's); about half of the compile time each on the demo
and on ``skyroute plan`` (``benchmarks/bench_cold_start.py``). The landmark kernels (``build
--landmarks``) are left to the commands that use them."""


def _type_from_repr(text: str) -> Any:
    """A numba type from its ``repr`` (``Array(float64, 2, 'C', True, aligned=True)``, ``int64``):
    names of ``numba.core.types``, calls of them and constants only (never ``eval``)."""
    import ast

    from numba.core import types

    names = dict(vars(types), bool=types.boolean)

    def value(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Name) and node.id in names:
            return names[node.id]
        if isinstance(node, ast.Call):
            return value(node.func)(*map(value, node.args), **{k.arg: value(k.value) for k in node.keywords})
        raise ValueError(f"not a numba type: {text!r}")

    return value(ast.parse(text, mode="eval").body)


@functools.cache
def recorded_signatures() -> dict[str, list[tuple[Any, ...]]]:
    """Each kernel's recorded argument types (numba types), by ``module.name``, in compile order.

    Read (once: do not modify the result) from the package's :data:`SIGNATURES_FILE`; empty when
    it is absent or unreadable (then nothing is compiled ahead of use, and every kernel compiles
    on its first call as before).
    """
    import json
    from importlib import resources

    try:
        data = json.loads(resources.files("skyroute").joinpath(SIGNATURES_FILE).read_text("utf-8"))
        return {
            name: [tuple(_type_from_repr(t) for t in sig) for sig in sigs]
            for name, sigs in data["kernels"].items()
        }
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        log.debug("no recorded kernel signatures: %s", exc)
        return {}


def compile_recorded(prefixes: tuple[str, ...] = ("skyroute.",)) -> int:
    """Compile (or load from the cache) every recorded kernel of modules starting with ``prefixes``.

    Returns how many signatures were made ready. This is what the background process of a first
    run executes: the same machine code, in the same on-disk cache, as the commands' calls compile.
    """
    kernels = kernel_dispatchers()
    n = 0
    for name, sigs in recorded_signatures().items():
        if name.startswith(prefixes) and name in kernels:
            for sig in sigs:
                kernels[name].compile(sig)
                n += 1
    return n


def signature_record(order: list[str]) -> dict[str, Any]:
    """The :data:`SIGNATURES_FILE` document of the kernels compiled in this process, in ``order``.

    ``{"numba": version, "kernels": {"module.name": [[repr of each argument type], ...]}}``
    (``scripts/record_kernel_signatures.py`` writes it after ``skyroute warm``'s pipeline).
    """
    import numba

    kernels = kernel_dispatchers()
    names = [n for n in order if n in kernels] + sorted(set(kernels) - set(order))
    return {
        "numba": numba.__version__,
        "kernels": {
            n: [[repr(t) for t in sig] for sig in kernels[n].signatures]
            for n in names
            if kernels[n].signatures
        },
    }


_waited = {"s": 0.0}  # seconds this process's calls spent waiting for a background compile


def background_wait_s() -> float:
    """Seconds [s] this process's kernel calls have waited for a background compile (a first run
    of the CLI; see :class:`BackgroundCompile`): compile time that ran in another process."""
    return _waited["s"]


_BACKGROUND = (
    "import sys; from skyroute.kernel_cache import compile_recorded; compile_recorded(tuple(sys.argv[1:]))"
)
"""The background process's program: compile the recorded kernels named on its command line."""


def _cached(dispatcher: Any, sig: tuple[Any, ...]) -> bool:
    """Whether the on-disk cache holds ``sig`` for ``dispatcher`` (numba's index file; False when
    that cannot be read)."""
    try:
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # numba internals: any failure means "compile as usual"
        return False


class BackgroundCompile:
    """The later-stage kernels compiled by another process while this one works (a first run).

    :meth:`start` launches a Python process compiling the recorded kernels of
    :data:`BACKGROUND_KERNELS` that the on-disk cache lacks (nothing when none is missing, when the
    machine has one core, or ``SKYROUTE_BACKGROUND_COMPILE=0``); until it ends, this process's
    first call of one of those kernels waits for its machine code to appear in the cache and
    loads it (no kernel is compiled twice). If the background process fails, the call compiles
    as usual. :meth:`stop` ends it (what it wrote is kept: numba writes cache files atomically).
    ``waited_s`` is the time [s] calls spent waiting.
    """

    def __init__(self) -> None:
        self.process: Any = None
        self.waited_s = 0.0
        self._hooked: list[Any] = []

    def start(self) -> bool:
        import os
        import subprocess
        import sys

        if os.environ.get("SKYROUTE_BACKGROUND_COMPILE", "1") == "0" or (os.cpu_count() or 1) < 2:
            return False
        kernels = kernel_dispatchers()
        todo = {
            name: [s for s in sigs if not _cached(kernels[name], s)]
            for name, sigs in recorded_signatures().items()
            if name.startswith(BACKGROUND_KERNELS) and name in kernels
        }
        todo = {name: sigs for name, sigs in todo.items() if sigs}
        if not todo:
            return False
        self.process = subprocess.Popen(
            [sys.executable, "-c", _BACKGROUND, *sorted(todo)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name, sigs in todo.items():
            self._hook(kernels[name], sigs)
        log.debug("compiling %d kernels in a background process (pid %d)", len(todo), self.process.pid)
        return True

    def _hook(self, dispatcher: Any, sigs: list[tuple[Any, ...]]) -> None:
        cache = dispatcher._cache
        load = cache.load_overload

        def load_or_wait(sig: Any, target_context: Any) -> Any:
            t0 = time.perf_counter()
            while True:
                done = self.process.poll() is not None
                cres = load(sig, target_context)
                if cres is not None or done or tuple(sig) not in sigs:
                    waited = time.perf_counter() - t0
                    self.waited_s += waited
                    _waited["s"] += waited
                    return cres
                time.sleep(0.02)

        cache.load_overload = load_or_wait
        self._hooked.append(cache)

    def stop(self) -> None:
        for cache in self._hooked:
            with contextlib.suppress(AttributeError):
                del cache.load_overload  # the class's method again
        self._hooked.clear()
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            with contextlib.suppress(Exception):
                self.process.wait(timeout=5)
        self.process = None
