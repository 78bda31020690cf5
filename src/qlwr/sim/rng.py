"""A small counter-free PRNG (xoshiro256**) whose state is an explicit array.

The kernels draw their randomness (exploration, noise) from a ``uint64[4]`` state
array that the caller owns. That keeps every kernel a pure function of its inputs,
lets a checkpoint store the exact generator state, and makes a resumed run
bit-identical to an uninterrupted one. numba's own ``np.random`` state lives
per thread inside the compiled module and cannot be saved or passed around.
"""

from __future__ import annotations

import numpy as np

from qlwr._numba import jit_step

_U53 = 1.0 / 9007199254740992.0  # 2**-53


def make_state(seed: int | np.random.SeedSequence | None) -> np.ndarray:
    """Return a fresh ``uint64[4]`` generator state from ``seed``.

    Parameters
    ----------
    seed
        An integer, a :class:`numpy.random.SeedSequence` or ``None`` (fresh entropy).
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    state = ss.generate_state(4, dtype=np.uint64)
    if not state.any():  # the all-zero state is the one fixed point of xoshiro
        state[0] = np.uint64(0x9E3779B97F4A7C15)
    return state


def make_states(seed: int | np.random.SeedSequence | None, n: int) -> np.ndarray:
    """Return ``n`` independent generator states as a ``(n, 4)`` uint64 array."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return (
        np.vstack([make_state(child) for child in ss.spawn(n)])
        if n
        else np.zeros((0, 4), np.uint64)
    )


@jit_step
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@jit_step
def _next_u64(s):
    """Advance state ``s`` (uint64[4]) in place and return the next 64-bit output."""
    result = _rotl(s[1] * np.uint64(5), 7) * np.uint64(9)
    t = s[1] << np.uint64(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], 45)
    return result


@jit_step
def rand_uniform(s):
    """A float64 uniform on [0, 1) with 53 random bits."""
    return float(_next_u64(s) >> np.uint64(11)) * _U53


@jit_step
def rand_int(s, n):
    """An integer uniform on ``0 .. n - 1`` (n < 2**53)."""
    return int(rand_uniform(s) * n)


@jit_step
def rand_normal(s):
    """A standard normal deviate (Box-Muller, one of the pair)."""
    u1 = 1.0 - rand_uniform(s)  # (0, 1]
    u2 = rand_uniform(s)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


@jit_step
def _fill_uniform(s, out):
    for i in range(out.shape[0]):
        out[i] = rand_uniform(s)
