"""The one place where numba options for qlwr's kernels are set.

Every hot kernel is decorated with :func:`jit` (or :func:`jit_parallel` for kernels
that use ``numba.prange``). ``cache=True`` stores compiled machine code next to the
sources, so the compile cost (a few seconds per kernel) is paid once per machine;
``qlwr warmup`` pays it up front.

``fastmath`` stays off: the kernels are compared bit-for-bit against their NumPy
reference twins and resumed training must be bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import numba

JIT_OPTIONS: dict[str, bool] = {"cache": True, "nogil": True, "fastmath": False}
"""Options shared by every serial kernel."""


def jit(func=None, **overrides):
    """Decorate ``func`` as a serial numba kernel with the project's options."""
    options = {**JIT_OPTIONS, **overrides}
    if func is None:
        return numba.njit(**options)
    return numba.njit(**options)(func)


def jit_parallel(func=None, **overrides):
    """Decorate ``func`` as a parallel (``prange``) numba kernel."""
    options = {**JIT_OPTIONS, "parallel": True, **overrides}
    if func is None:
        return numba.njit(**options)
    return numba.njit(**options)(func)
