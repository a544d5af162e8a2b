"""Each numba kernel is compiled for its one intended signature during the whole test suite.

A kernel called with another dtype, contiguity, writability or scalar type than before is
compiled again (another specialisation, seconds on a first run); ``tests/conftest.py`` moves
the check after every other test, so it sees everything the suite compiled.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from numba import njit

from skyroute.cli.warm import cmd_warm, compile_line
from skyroute.kernel_cache import (
    INTENDED_SIGNATURES,
    KERNEL_MODULES,
    KernelCompile,
    compile_listener,
    excess_signatures,
    kernel_dispatchers,
)


def _toy():  # a fresh dispatcher (not cached on disk), to show the check can fail
    @njit
    def add_one(x):  # type: ignore[no-untyped-def]
        return x + 1

    return add_one


def test_excess_signatures_reports_a_second_specialisation() -> None:
    toy = _toy()
    toy(np.zeros(3))
    assert excess_signatures({"toy": toy}) == {}
    toy(np.zeros(3, np.int32))  # another dtype: another specialisation
    found = excess_signatures({"toy": toy})
    assert list(found) == ["toy"]
    assert len(found["toy"]) == 2


def test_excess_signatures_reports_readonly_and_strided_arrays() -> None:
    toy = _toy()
    a = np.zeros(4)
    toy(a)
    a.setflags(write=False)
    toy(a)  # readonly: typed differently by numba
    toy(np.zeros(8)[::2])  # not C-contiguous
    assert len(excess_signatures({"toy": toy})["toy"]) == 3


def test_kernel_registry_lists_the_package_kernels() -> None:
    kernels = kernel_dispatchers()
    with_inline = kernel_dispatchers(include_inline=True)
    assert set(kernels) < set(with_inline)
    assert "skyroute.route._smoothing_kernels._walk" in kernels
    assert "skyroute.decomposition._kernels.build_subtrees" in kernels
    assert {name.rsplit(".", 1)[0] for name in with_inline} == set(KERNEL_MODULES)
    assert all(n in with_inline and v > 1 for n, v in INTENDED_SIGNATURES.items())


def test_compile_listener_sees_skyroute_compilations_only() -> None:
    def add_two(x):  # type: ignore[no-untyped-def]
        return x + 2

    add_two.__module__ = "skyroute._toy"  # counts as a package kernel
    theirs = _toy()  # this test module's: ignored
    ours = njit(add_two)
    seen: list[KernelCompile] = []
    with compile_listener(seen.append):
        theirs(1.5)
        ours(1.5)
        ours(2.5)  # already compiled: no event
    assert [(e.kernel, e.started, e.count) for e in seen] == [
        ("skyroute._toy.add_two", True, 1),
        ("skyroute._toy.add_two", False, 1),
    ]
    assert seen[0].total == len(kernel_dispatchers())
    ours(np.zeros(2))  # after the block: not seen
    assert len(seen) == 2


def test_compile_listener_refuses_a_non_callable() -> None:
    from skyroute._errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="callable"), compile_listener(None):  # type: ignore[arg-type]
        pass


@pytest.mark.after_all_tests
def test_every_kernel_has_its_intended_signatures() -> None:
    excess = excess_signatures()
    lines = [f"{name}: {len(sigs)} signatures\n    " + "\n    ".join(sigs) for name, sigs in excess.items()]
    assert not excess, "kernels compiled for more than their intended signatures:\n" + "\n".join(lines)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _package_toy():  # type: ignore[no-untyped-def]
    def add_three(x):  # type: ignore[no-untyped-def]
        return x + 3

    add_three.__module__ = "skyroute._toy"
    return njit(add_three)


def test_compile_line_on_a_terminal() -> None:
    out = _Terminal()
    toy = _package_toy()
    with compile_line(enabled=True, stream=out) as events:
        toy(1.0)
    text = out.getvalue()
    assert text.startswith(f"\rfirst run: compiling planning kernels, 1 of {len(kernel_dispatchers())}...")
    assert "first run: compiled 1 planning kernels in " in text
    assert text.endswith("(cached on disk from now on)\x1b[K\n")
    assert [e.started for e in events] == [True, False]


def test_compile_line_silent_off_a_terminal_quiet_or_when_cached() -> None:
    toy = _package_toy()
    pipe = io.StringIO()
    with compile_line(enabled=True, stream=pipe):
        toy(1.0)
    assert pipe.getvalue() == ""
    quiet = _Terminal()
    with compile_line(enabled=False, stream=quiet):
        toy(np.zeros(2))
    assert quiet.getvalue() == ""
    cached = _Terminal()
    with compile_line(enabled=True, stream=cached):
        toy(2.0)  # compiled above: nothing to say
    assert cached.getvalue() == ""


def test_warm_is_a_cli_command() -> None:
    from skyroute.cli import _build_parser

    args = _build_parser().parse_args(["warm", "-q"])
    assert args.run is cmd_warm


def test_readonly_is_one_array_type_without_copying() -> None:
    from skyroute.kernel_cache import readonly

    a = np.arange(6, dtype=np.int64)
    r = readonly(a, np.int64)
    assert not r.flags.writeable and a.flags.writeable  # the caller's array is unchanged
    assert np.shares_memory(r, a)
    s = readonly(np.arange(12.0)[::2], np.float64)  # strided: a contiguous copy
    assert s.flags.c_contiguous and not s.flags.writeable
    assert readonly(np.arange(3, dtype=np.int32), np.int64).dtype == np.int64
    toy = _toy()
    toy(readonly(a, np.int64))
    toy(readonly(r, np.int64))  # already read-only: the same type, no new specialisation
    assert excess_signatures({"toy": toy}) == {}
