"""The one place where numba options for qlwr's kernels are set.

Every hot kernel is decorated with :func:`jit` (or :func:`jit_parallel` for kernels
that use ``numba.prange``). ``cache=True`` stores compiled machine code next to the
sources, so the compile cost (a few seconds per kernel) is paid once per machine;
``qlwr warmup`` pays it up front.

Compiled code is cached under a folder named after a digest of the package's
sources. numba's own cache key only looks at the file that defines a kernel, so a
kernel that calls into another module (the trainer calls the simulator's step)
would otherwise keep running stale machine code after that module changed. The
cache lives in ``qlwr/__pycache__/numba/<digest>``, or under ``$QLWR_NUMBA_CACHE_DIR``
(or numba's own ``$NUMBA_CACHE_DIR``) when set.

``fastmath`` stays off: the kernels are compared bit-for-bit against their NumPy
reference twins and resumed training must be bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_digest() -> str:
    """A short digest of every Python source file of the package."""
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _configure_cache() -> None:
    base = os.environ.get("QLWR_NUMBA_CACHE_DIR") or numba.config.CACHE_DIR
    root = Path(base) if base else Path(__file__).parent / "__pycache__" / "numba"
    numba.config.CACHE_DIR = str(root / source_digest())


_configure_cache()

# The parallel kernels run on numba's OpenMP layer. GNU OpenMP's default lets idle
# threads spin at every barrier, which is fast on an idle machine and disastrous on a
# shared one: with a training job on both cores, one step of 256 robots took 16 ms
# instead of 1.4 ms (BENCHMARKS.md). Passive waiting (threads sleep) keeps the shared
# case at 1.5 ms and costs nothing measurable idle. A user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

JIT_OPTIONS: dict[str, bool] = {"cache": True, "nogil": True, "fastmath": False}
"""Options shared by every serial kernel."""


def jit(func=None, **overrides):
    """Decorate ``func`` as a serial numba kernel with the project's options."""
    options = {**JIT_OPTIONS, **overrides}
    if func is None:
        return numba.njit(**options)
    return numba.njit(**options)(func)


def jit_inline(func=None, **overrides):
    """Decorate ``func`` as a serial kernel that numba inlines into every caller.

    For the helpers a kernel calls once or more per step with packed arguments (the
    NamedTuples of a world's, a robot's, a learner's or a controller's arrays). Called
    as a function, such a helper receives every array of each tuple across the call,
    which cost the literal robot's single-robot kernel about 15% of its rate; inlined,
    that kernel runs 30% faster and its trainer 40% (BENCHMARKS.md, "Packed arguments
    inlined"). The arithmetic is the same (the result hashes of ``qlwr bench
    --hashes`` do not change); compiling takes longer (``qlwr warmup``: about 46 s of
    CPU before, 78 s after).
    """
    return jit(func, inline="always", **overrides)


def jit_parallel(func=None, **overrides):
    """Decorate ``func`` as a parallel (``prange``) numba kernel."""
    options = {**JIT_OPTIONS, "parallel": True, **overrides}
    if func is None:
        return numba.njit(**options)
    return numba.njit(**options)(func)
