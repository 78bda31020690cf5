"""Controllers: ``action = controller(observation)``, independent of the simulator.

* :class:`Controller`: the interface (``__call__``, ``q_values``, ``name``, ``save``,
  ``kernel_spec``); subclass it to write your own.
* Built-in controllers, all of which run inside the compiled evaluation kernels:
  :class:`RandomController`, :class:`ForwardController`, :class:`TableController`
  (quantise, then argmax over the Q-table row), :class:`LWRController` (argmax of the
  LWR estimate, the thesis' controller), :class:`KernelRegressionController`,
  :class:`KNNController` and :class:`NNController`.
* :func:`build_controller` builds one of any registered kind
  (:class:`ControllerKind`, :func:`register_controller_kind`); :func:`load_controller`
  does it from a short spec (``"lwr:runs/a1?power=2"``), and
  :func:`save_controller` / :func:`load_controller_file` store it in one ``.npz``.
* :func:`first_collision_runs`, :func:`recovery_run` and :func:`start_poses`
  evaluate controllers in the simulator (thesis 4.4, 5.5).

See ``docs/controllers.md``.
"""

from __future__ import annotations

from qlwr.control.base import Controller, KernelController, QValueSource
from qlwr.control.controllers import (
    CONTROLLER_TYPES,
    ApproximatorController,
    ForwardController,
    KernelRegressionController,
    KNNController,
    LWRController,
    NNController,
    RandomController,
    TableController,
)
from qlwr.control.evaluate import (
    FirstCollisions,
    RecoveryResult,
    first_collision_runs,
    recovery_run,
    start_poses,
)
from qlwr.control.io import (
    ControllerFileError,
    load_controller,
    load_controller_file,
    load_qsource,
    save_controller,
)
from qlwr.control.policy import ControllerSpec
from qlwr.control.registry import (
    ControllerKind,
    build_controller,
    get_controller_kind,
    register_controller_kind,
)

__all__ = [
    "CONTROLLER_TYPES",
    "ApproximatorController",
    "Controller",
    "ControllerFileError",
    "ControllerKind",
    "ControllerSpec",
    "FirstCollisions",
    "ForwardController",
    "KNNController",
    "KernelController",
    "KernelRegressionController",
    "LWRController",
    "NNController",
    "QValueSource",
    "RandomController",
    "RecoveryResult",
    "TableController",
    "build_controller",
    "first_collision_runs",
    "get_controller_kind",
    "load_controller",
    "load_controller_file",
    "load_qsource",
    "recovery_run",
    "register_controller_kind",
    "save_controller",
    "start_poses",
]
