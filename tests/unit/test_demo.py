"""The demo's own report of its first run's compile time (skyroute.demo)."""

from __future__ import annotations

from skyroute.demo import _CompileClock
from skyroute.kernel_cache import KernelCompile


def _event(kernel: str, started: bool, seconds: float = 0.0) -> KernelCompile:
    return KernelCompile(kernel, started, 1, 30, seconds)


def test_compile_clock_counts_outermost_compilations_once() -> None:
    clock = _CompileClock()
    for e in [
        _event("skyroute.a.build", True),
        _event("skyroute.a.cell", True),  # nested: inside build's 3 s
        _event("skyroute.a.cell", False, 1.0),
        _event("skyroute.a.build", False, 3.0),
        _event("skyroute.b.search", True),
        _event("skyroute.b.search", False, 2.0),
    ]:
        clock(e)
    assert clock.kernels == 3
    assert clock.compiled_s == 5.0
    assert clock.seconds == 5.0  # no background compile waited for in this process


def test_compile_clock_is_zero_when_nothing_compiles() -> None:
    clock = _CompileClock()
    assert clock.kernels == 0 and clock.seconds == 0.0
