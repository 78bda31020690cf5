"""The controller interface: ``action = controller(observation)``.

A controller knows nothing about the simulator. It receives the observation the
robot's sensors give (the 4 IR readings, 0..255 ADC counts, then the 4 bump
switches, 0 or 1, as float64) and returns an action ``0..3`` (forward, turn left,
turn right, back up; :class:`qlwr.sim.robot.Action`). The same object could drive
a real robot from its sensor readings (thesis 3.5).

:class:`Controller` is the base class. A subclass only has to implement
:meth:`Controller.__call__`; such a controller is evaluated by a Python loop.
The built-in controllers (:mod:`qlwr.control.controllers`) are
:class:`KernelController`\\ s: they describe themselves as a
:class:`~qlwr.control.policy.ControllerSpec` and are run inside the compiled
evaluation kernels, with no Python per step; their ``__call__`` goes through the
same kernel, so both paths choose identical actions.
"""

from __future__ import annotations

import os
from typing import Any, ClassVar

import numpy as np

from qlwr.control.policy import ControllerSpec, _policy_action
from qlwr.sim.rng import make_state


class Controller:
    """Base class of every controller: maps an observation to an action.

    Subclasses implement :meth:`__call__`; the other methods have defaults.

    Attributes
    ----------
    name : str
        Short name (``"random"``, ``"lwr"``, ...), shown by the viewer.
    q_kind : str or None
        Which estimate :meth:`q_values` returns: ``"table"`` (a Q-table row) or
        ``"lwr"`` (a continuous approximation); ``None`` when there is none.

    Examples
    --------
    A controller that backs up while a switch is pressed and drives forward
    otherwise:

    >>> import numpy as np
    >>> class Cautious(Controller):
    ...     name = "cautious"
    ...     def __call__(self, obs):
    ...         return 3 if np.asarray(obs)[4:].any() else 0
    >>> Cautious()(np.zeros(8))
    0
    """

    name: str = "controller"
    q_kind: ClassVar[str | None] = None
    source: str | None = None
    """The run folder or file the controller came from, if any."""
    qsource: QValueSource | None = None
    """Q-value estimates for the viewer's panel (set by ``load_controller``)."""

    def __call__(self, obs: np.ndarray) -> int:
        """Return the action (``0..3``) to take on observation ``obs``."""
        raise NotImplementedError

    def q_values(self, obs: np.ndarray) -> np.ndarray | None:
        """The Q-value of every action on ``obs``, or ``None`` if the controller has none."""
        return None

    def kernel_spec(self) -> ControllerSpec | None:
        """The arrays that run this controller inside the numba kernels, or ``None``.

        ``None`` (the default) means the evaluation functions fall back to a Python
        loop that calls the controller once per step.
        """
        return None

    def save(self, path: os.PathLike[str] | str) -> None:
        """Save the controller to a ``.npz`` file (see ``docs/controllers.md``).

        Raises
        ------
        TypeError
            If the controller is not one of the built-in kinds.
        """
        from qlwr.control.io import save_controller

        save_controller(self, path)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class KernelController(Controller):
    """A controller that runs inside the numba kernels (the built-in ones).

    Subclasses build their :class:`~qlwr.control.policy.ControllerSpec` once, in
    ``__init__``, and pass it here; calling the controller evaluates
    :func:`~qlwr.control.policy._policy_action` on it.

    Parameters
    ----------
    spec
        The packed controller.
    n_obs
        Expected observation length (``None``: any length is accepted).
    seed
        Seed of the generator the random controller draws from when called
        directly (the evaluation kernels use each run's own generator instead).
    """

    kind: str = "kernel"
    """File kind of the controller (see :mod:`qlwr.control.io`)."""

    def __init__(self, spec: ControllerSpec, n_obs: int | None = None, seed: Any = None) -> None:
        self._spec = spec
        self._work, self._iwork = spec.new_work()
        self.n_obs = n_obs
        self.rng_state = make_state(seed)
        """The ``uint64[4]`` xoshiro state drawn from by direct calls (random kind)."""

    def kernel_spec(self) -> ControllerSpec:
        """The packed controller (see :mod:`qlwr.control.policy`)."""
        return self._spec

    @property
    def n_actions(self) -> int:
        """Number of actions the controller chooses from."""
        return self._spec.n_actions

    def _obs(self, obs: Any) -> np.ndarray:
        x = np.ascontiguousarray(obs, dtype=np.float64)
        n = self.n_obs
        if x.ndim != 1 or (n is not None and x.shape[0] != n):
            want = f"({n},)" if n is not None else "1-D"
            raise ValueError(f"obs: expected shape {want}, got {x.shape}")
        return x

    def _run(self, obs: Any) -> int:
        x = self._obs(obs)
        return int(_policy_action(x, self.rng_state, self._spec, self._work, self._iwork))

    def __call__(self, obs: np.ndarray) -> int:
        """Return the action (``0..3``) to take on observation ``obs``.

        Ties between equal Q-values go to the lowest action index.
        """
        return self._run(obs)

    def q_values(self, obs: np.ndarray) -> np.ndarray | None:
        """The Q-value of every action on ``obs`` (``None`` for random and forward)."""
        if self.q_kind is None:
            return None
        self._run(obs)
        return self._work[: self.n_actions].copy()

    def _file_params(self) -> dict[str, Any]:
        """JSON-ready parameters stored in a saved controller's header."""
        return {}

    def _file_arrays(self) -> dict[str, np.ndarray]:
        """Arrays stored in a saved controller file."""
        return {}

    def _file_quantizer(self) -> dict[str, Any] | None:
        """The quantiser as plain data, or ``None``."""
        return None

    @classmethod
    def _from_file(
        cls,
        params: dict[str, Any],
        quantizer: dict[str, Any] | None,
        arrays: dict[str, np.ndarray],
    ) -> KernelController:
        """Rebuild from what :meth:`_file_params` and friends stored."""
        raise NotImplementedError


class QValueSource:
    """Q-value estimates of a run for the viewer's panel: one table, one LWR row.

    Parameters
    ----------
    table
        A controller whose :meth:`~Controller.q_values` are the Q-table row.
    lwr
        A controller whose :meth:`~Controller.q_values` are the continuous estimate.
    """

    def __init__(self, table: Controller | None = None, lwr: Controller | None = None) -> None:
        self.table = table
        self.lwr = lwr

    def table_q(self, obs: np.ndarray) -> np.ndarray | None:
        """Q-value of each action from the Q-table, or ``None``."""
        return None if self.table is None else self.table.q_values(obs)

    def lwr_q(self, obs: np.ndarray) -> np.ndarray | None:
        """Q-value of each action from the LWR estimate, or ``None``."""
        return None if self.lwr is None else self.lwr.q_values(obs)

    def __repr__(self) -> str:
        return f"QValueSource(table={self.table!r}, lwr={self.lwr!r})"


__all__ = ["Controller", "KernelController", "QValueSource"]
