"""Gymnasium wrapper exposing the Q-table's discrete states.

:class:`DiscreteStateWrapper` maps the continuous observation of ``qlwr/TJPro-v0``
(IR readings, then switches) to the state index of a
:class:`~qlwr.learn.quantize.Quantizer`, so that tabular agents from other libraries
learn on exactly the states of :mod:`qlwr.learn.qlearning`.

The env returns float32 observations. With the default integer IR readings (ADC
counts) float32 is exact and the wrapper gives the kernel's state bit for bit; with
``ir_integer=False`` a reading within one float32 rounding step of a threshold may
fall on the other side of it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from qlwr.learn.quantize import Quantizer, _state_of


class DiscreteStateWrapper(gym.ObservationWrapper):
    """Replace the observation by its discrete state index.

    Parameters
    ----------
    env
        An environment whose observations are IR readings followed by switch states,
        such as ``gymnasium.make("qlwr/TJPro-v0")``.
    quantizer
        The state quantiser; default: the env's preset's (``env.unwrapped.preset``),
        else :class:`Quantizer` () (512 states).

    Examples
    --------
    >>> import gymnasium as gym, qlwr
    >>> env = DiscreteStateWrapper(gym.make("qlwr/TJPro-v0"))
    >>> env.observation_space
    Discrete(512)
    >>> state, info = env.reset(seed=0)
    >>> 0 <= state < 512
    True
    """

    def __init__(self, env: gym.Env, quantizer: Quantizer | None = None) -> None:
        super().__init__(env)
        preset = getattr(env.unwrapped, "preset", None)
        self.quantizer = quantizer or (preset.quantizer if preset is not None else Quantizer())
        shape = env.observation_space.shape
        if shape != (self.quantizer.n_obs,):
            raise ValueError(
                f"env: observation shape {shape} does not match the quantiser, which reads "
                f"{self.quantizer.n_ir} IR and {self.quantizer.n_bump} bump values"
            )
        self.observation_space = spaces.Discrete(self.quantizer.n_states)
        self._buf = np.zeros(self.quantizer.n_obs)

    def observation(self, observation) -> int:
        """The state index of ``observation``."""
        self._buf[:] = observation
        return int(_state_of(self._buf, self.quantizer.kernel_args()))
