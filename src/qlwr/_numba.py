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

The kernels on the per-step path (a step of the simulator, a learner's update, a
controller's action, and the loops over them) are compiled by :func:`jit_step` and
:func:`jit_parallel_step`, without numba's reference-counting runtime (NRT). With it,
every array a helper receives, slices or returns is counted by atomic increments and
decrements, and numba's pruning of those counts does not reach across the helpers'
loops and branches: the training kernel compiled without them ran 2.1x faster, bit for
bit (BENCHMARKS.md, "Now"). Such a kernel
must not allocate (numba refuses to compile an allocation there) and must not return
an array; it may call a kernel that allocates and frees its own scratch. Kernels that
allocate per run (a controller's work arrays, say) do so in a thin wrapper compiled
with the runtime and hand the arrays to a step kernel. ``tests/test_step_runtime.py``
checks both rules and that no step kernel's machine code counts references.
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

JIT_OPTIONS: dict[str, bool] = {"cache": True, "nogil": True, "fastmath": False, "_nrt": True}
"""Options shared by every serial kernel. The runtime is asked for explicitly: numba
compiles a kernel that leaves it unset with its first caller's setting, so a kernel
that allocates would otherwise fail to compile when first called from a step kernel."""

STEP_OPTIONS: dict[str, bool] = {**JIT_OPTIONS, "_nrt": False}
"""The options of a kernel on the per-step path: no reference-counting runtime."""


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


def jit_step(func=None, **overrides):
    """Decorate ``func`` as a serial kernel on the per-step path (no NRT; see above)."""
    return jit(func, **{**STEP_OPTIONS, **overrides})


def jit_parallel_step(func=None, **overrides):
    """Decorate ``func`` as a parallel kernel on the per-step path (no NRT)."""
    return jit_parallel(func, **{**STEP_OPTIONS, **overrides})


def uses_runtime(kernel) -> bool:
    """Whether the numba dispatcher ``kernel`` is compiled with the NRT."""
    return kernel.targetoptions.get("_nrt", True) is not False


def sets_runtime(kernel) -> bool:
    """Whether ``kernel`` states its runtime setting rather than inheriting its caller's."""
    return "_nrt" in kernel.targetoptions


def jit_parallel(func=None, **overrides):
    """Decorate ``func`` as a parallel (``prange``) numba kernel."""
    options = {**JIT_OPTIONS, "parallel": True, **overrides}
    if func is None:
        return numba.njit(**options)
    return numba.njit(**options)(func)
