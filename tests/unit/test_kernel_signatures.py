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


# --------------------------------------------------------------- recorded signatures, background
def test_recorded_signatures_read_as_numba_types() -> None:
    from numba.core import types

    from skyroute.kernel_cache import _type_from_repr, recorded_signatures

    rec = recorded_signatures()
    assert "skyroute.graph._astar_kernel.astar_kernel" in rec
    assert "skyroute.decomposition._kernels.build_subtrees" in rec
    for sigs in rec.values():
        for sig in sigs:
            assert all(isinstance(t, types.Type) for t in sig)
            assert tuple(_type_from_repr(repr(t)) for t in sig) == sig  # repr round trip
    assert _type_from_repr("Array(float64, 2, 'C', True, aligned=True)") == types.Array(
        types.float64, 2, "C", readonly=True
    )
    with pytest.raises(ValueError, match="not a numba type"):
        _type_from_repr("__import__('os').getcwd()")


def test_recorded_signatures_are_what_the_pipeline_compiles() -> None:
    """The package's kernel_signatures.json matches warm_kernels() (rerun
    scripts/record_kernel_signatures.py after changing a kernel's argument types)."""
    from skyroute.cli.warm import warm_kernels
    from skyroute.kernel_cache import recorded_signatures

    kernels = kernel_dispatchers()
    before = {name for name, d in kernels.items() if d.signatures}
    warm_kernels()
    rec = recorded_signatures()
    for name, d in kernels.items():
        if name in rec and d.signatures:
            assert [tuple(s) for s in d.signatures] == rec[name], name
    new = {name for name, d in kernels.items() if d.signatures} - before
    assert new <= set(rec), f"compiled by the pipeline but not recorded: {sorted(new - set(rec))}"
    assert all(name in kernels for name in rec)


def test_background_compile_starts_only_when_kernels_are_missing(monkeypatch) -> None:
    from skyroute.cli.warm import warm_kernels
    from skyroute.kernel_cache import BackgroundCompile

    warm_kernels()  # everything in the on-disk cache
    bg = BackgroundCompile()
    assert bg.start() is False and bg.process is None
    bg.stop()
    monkeypatch.setenv("SKYROUTE_BACKGROUND_COMPILE", "0")
    assert BackgroundCompile().start() is False


def test_background_process_fills_the_cache_and_a_call_waits_for_it(tmp_path, monkeypatch) -> None:
    """A real second process compiles a kernel into an empty cache; this process's first call of
    it waits for that and loads it instead of compiling (no compile event here)."""
    import os
    import subprocess
    import sys

    import numba.core.config

    from skyroute.graph import _adjacency_kernel
    from skyroute.kernel_cache import _BACKGROUND, BackgroundCompile, _cached, recorded_signatures

    name = "skyroute.graph._adjacency_kernel.bucket_table"
    sig = recorded_signatures()[name][0]
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(tmp_path))  # a fresh cache for new dispatchers
    fresh = njit(cache=True)(_adjacency_kernel.bucket_table.py_func)
    assert not _cached(fresh, sig)
    bg = BackgroundCompile()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    bg.process = subprocess.Popen([sys.executable, "-c", _BACKGROUND, name], env=env)
    bg._hook(fresh, [sig])
    seen: list[KernelCompile] = []
    try:
        with compile_listener(seen.append):
            fresh.compile(sig)  # as a call does: the cache first (waits), then compiling
    finally:
        bg.stop()
    assert bg.waited_s > 0.0
    assert _cached(fresh, sig)
    assert [e for e in seen if e.started] == []  # loaded, not compiled here
    codes = np.array([0, 3, 9], np.int64)
    codes.setflags(write=False)
    assert (
        fresh(codes, np.int64(2), np.int64(3)).tolist()
        == _adjacency_kernel.bucket_table(codes, np.int64(2), np.int64(3)).tolist()
    )
