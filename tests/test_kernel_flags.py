"""Every compiled kernel states its fast-math flags.

numba compiles a kernel that does not state ``fastmath`` with the flags of the first
kernel that calls it (``Flags.inherit_if_not_set("fastmath")``), and keeps that code as
the kernel's one overload of the signature, in memory and in the cache. A kernel left
unstated would then give different bits depending on which caller compiled it first: a
law's step run alone, or first inside the fast-math physics tick. Stating the flags
(``fastmath=False`` for the exact kernels) makes each kernel's code its own.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numba as nb
import numpy as np
import pytest

import redundancy

PACKAGE = Path(redundancy.__file__).resolve().parent
DECORATOR = re.compile(r"nb\.njit\(([^()]*)\)")


def test_every_njit_in_the_package_states_fastmath() -> None:
    seen, missing = 0, []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        for m in DECORATOR.finditer(text):
            seen += 1
            if "fastmath" not in m.group(1):
                line = text.count("\n", 0, m.start()) + 1
                missing.append(f"{path.relative_to(PACKAGE)}:{line}")
        # a decorator spelled another way would escape the scan
        assert "numba.njit" not in text and "@njit" not in text, path
    assert seen > 20  # the scan found the kernels
    assert not missing, f"njit without a fastmath flag: {missing}"


def _fast_math_code(kernel: object) -> bool:
    """Whether any compiled overload of ``kernel`` has fast-math float instructions."""
    overloads = kernel.overloads.values()  # type: ignore[attr-defined]
    return any(" fast " in r.library.get_llvm_str() or "reassoc" in r.library.get_llvm_str()
               for r in overloads)  # fmt: skip


@pytest.mark.skipif(
    os.environ.get("NUMBA_DISABLE_JIT", "0") != "0",
    reason="numba's pure-Python mode compiles nothing",
)
def test_a_stated_flag_is_not_inherited() -> None:
    # the property the scan relies on: a callee that states fastmath=False keeps exact
    # code when a fast-math kernel compiles it first; one that states nothing does not
    def total(x):  # type: ignore[no-untyped-def]
        s = 0.0
        for v in x:
            s += v
        return s

    stated = nb.njit(fastmath=False)(total)
    unstated = nb.njit(total)

    @nb.njit(fastmath=True)
    def calls_stated(x):  # type: ignore[no-untyped-def]
        return stated(x)

    @nb.njit(fastmath=True)
    def calls_unstated(x):  # type: ignore[no-untyped-def]
        return unstated(x)

    x = np.linspace(-1.0, 1.0, 101)
    calls_stated(x)  # each callee compiled first by its fast-math caller
    calls_unstated(x)
    assert not _fast_math_code(stated)
    assert _fast_math_code(unstated)  # numba's inheritance, which the scan guards against
