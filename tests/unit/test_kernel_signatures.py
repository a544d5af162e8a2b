"""Each numba kernel is compiled for its one intended signature during the whole test suite.

A kernel called with another dtype, contiguity, writability or scalar type than before is
compiled again (another specialisation, seconds on a first run); ``tests/conftest.py`` moves
the check after every other test, so it sees everything the suite compiled.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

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
