"""The package's compiled (numba) kernels: which there are, their compilations, where they are cached.

Every kernel is ``@njit(cache=True, nogil=True)``: compiled lazily, on its first call (only the kernels a
command uses), for one set of argument types, and written to numba's on-disk cache, which later
processes (service and batch workers, Ray tasks, the next command) load instead of compiling.
numba keeps the cache beside each module (``__pycache__``) when that folder is writable, else in
a per-user folder (``~/.cache/numba`` on Linux, numba's ``_UserWideCacheLocator``), or in
``$NUMBA_CACHE_DIR`` when set: an install into a read-only ``site-packages`` is cached per user.
A first run therefore compiles; :func:`compile_listener` lets a front end say so while it
happens (the library itself never prints), and ``skyroute warm`` compiles ahead of time.

Each dispatcher is meant to hold one signature; :data:`INTENDED_SIGNATURES` lists the
documented exceptions (the test suite checks this at its end, ``tests/unit/test_kernel_signatures.py``).
"""

from __future__ import annotations

import contextlib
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
    "INTENDED_SIGNATURES",
    "KERNEL_MODULES",
    "KernelCompile",
    "compile_listener",
    "excess_signatures",
    "kernel_dispatchers",
    "readonly",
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
