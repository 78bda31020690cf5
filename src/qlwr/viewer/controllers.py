"""What the viewer can drive the robot with, and what it can ask a controller.

The viewer drives a :class:`qlwr.control.Controller`, or any callable ``obs ->
action`` with the same interface: ``obs`` is the float64 observation (the 4 IR
readings, 0..255 ADC counts, then the 4 bump switches, 0 or 1) and the action an
``int`` in ``0..3`` (:class:`~qlwr.sim.robot.Action`). Optionally it has

- ``q_values(obs) -> float64[4]``: the Q-value of every action in this state;
- ``state_of(obs) -> int``: the quantised (table) state of the observation;
- ``q_kind``: ``"table"`` or ``"lwr"``, which panel row ``q_values`` belongs to
  (default: ``"lwr"`` for a controller named ``lwr``, else ``"table"``);
- ``qsource``: a :class:`qlwr.control.QValueSource` (or any object with its
  ``table_q`` and ``lwr_q`` methods) for both panel rows.

Two controllers are built in: ``random`` (seeded) and ``forward`` (always action 0).
Trained ones (``table``, ``lwr`` or the path of a saved run) come from
``qlwr.control.load_controller``, when that is installed.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.control.base import Controller, QValueSource
from qlwr.control.controllers import ForwardController, RandomController
from qlwr.sim.robot import N_ACTIONS

BUILTIN_CONTROLLERS: tuple[str, ...] = ("random", "forward")
"""Controllers that need nothing trained."""

TRAINED_CONTROLLERS: tuple[str, ...] = ("table", "lwr")
"""Controllers loaded through ``qlwr.control.load_controller``."""

CONTROLLER_NAMES: tuple[str, ...] = BUILTIN_CONTROLLERS + TRAINED_CONTROLLERS
"""The names ``qlwr view --controller`` knows (a path is accepted too)."""

_NEEDS = {
    "table": "a trained Q-table",
    "lwr": "a trained LWR estimate of the Q-function",
}


def _control_loader() -> Any | None:
    """``qlwr.control.load_controller`` if it is installed, else ``None``."""
    try:
        module = importlib.import_module("qlwr.control")
    except ModuleNotFoundError as exc:
        if exc.name in ("qlwr.control", "qlwr"):
            return None
        raise ValueError(f"importing qlwr.control failed: {exc}") from exc
    except ImportError as exc:
        raise ValueError(f"importing qlwr.control failed: {exc}") from exc
    return getattr(module, "load_controller", None)


def _missing_loader_message(spec: str) -> str:
    later = "this install has no qlwr.control.load_controller to load it yet"
    if spec in _NEEDS:
        return f"controller {spec!r} needs {_NEEDS[spec]}: run `qlwr train` first ({later})"
    if not Path(spec).exists():
        return (
            f"controller {spec!r}: expected one of {', '.join(CONTROLLER_NAMES)} "
            "or the path of a saved controller or run; no such file"
        )
    return f"controller {spec!r}: loading a saved controller needs qlwr.control ({later})"


def make_controller(spec: str, seed: int | None = None) -> Controller:
    """Build the controller named by ``spec``.

    Parameters
    ----------
    spec
        ``"random"``, ``"forward"``, ``"table"``, ``"lwr"`` or the path of a saved
        controller or run.
    seed
        Seed of the ``random`` controller.

    Returns
    -------
    Controller
        A callable ``obs -> action``.

    Raises
    ------
    ValueError
        If a trained controller is asked for and cannot be loaded (not trained yet,
        or ``qlwr.control`` not installed); the message says what to do.
    """
    spec = str(spec)
    if spec == "random":
        return RandomController(seed)
    if spec == "forward":
        return ForwardController()
    loader = _control_loader()
    if loader is None:
        raise ValueError(_missing_loader_message(spec))
    try:
        controller = loader(spec)
    except (OSError, KeyError, ValueError) as exc:
        hint = f" (needs {_NEEDS[spec]}: run `qlwr train` first)" if spec in _NEEDS else ""
        named = f"controller {spec!r}: "
        text = str(exc) if str(exc).startswith(named) else f"{named}{exc}"  # named once
        raise ValueError(f"{text}{hint}") from exc
    if not callable(controller):
        raise ValueError(
            f"controller {spec!r}: qlwr.control.load_controller returned "
            f"{type(controller).__name__}; expected a callable obs -> action"
        )
    return controller


def controller_label(controller: Controller, spec: str) -> str:
    """Short name of a controller for the panel: its ``name``, else the spec."""
    name = getattr(controller, "name", None)
    if isinstance(name, str) and name:
        return name
    return Path(spec).name if spec not in CONTROLLER_NAMES else spec


def load_qsource(path: str) -> QValueSource:
    """Load the Q-table and LWR estimate of a saved run for the panel.

    Parameters
    ----------
    path
        Folder or file of a training run.

    Raises
    ------
    ValueError
        If ``qlwr.control.load_qsource`` is not available or cannot load ``path``.
    """
    try:
        module = importlib.import_module("qlwr.control")
    except ImportError as exc:
        raise ValueError(
            f"run {path!r}: showing a run's Q-values needs qlwr.control ({exc})"
        ) from exc
    loader = getattr(module, "load_qsource", None)
    if loader is None:
        raise ValueError(f"run {path!r}: this install has no qlwr.control.load_qsource yet")
    try:
        return loader(path)
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"run {path!r}: {exc}") from exc


def _as_q(values: Any) -> np.ndarray | None:
    if values is None:
        return None
    q = np.asarray(values, dtype=np.float64).reshape(-1)
    return q if q.shape == (N_ACTIONS,) else None


def q_estimates(
    controller: Controller, obs: np.ndarray, qsource: QValueSource | None = None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Q-values of each action in ``obs``, from the table and from LWR.

    Looks in ``qsource`` first, then in the controller's ``qsource``, then in
    the controller itself (``table_q``/``lwr_q``, or ``q_values`` filed under its
    ``q_kind``).

    Returns
    -------
    table_q, lwr_q : ndarray of shape (4,) or None
        ``None`` where nothing provides that estimate.
    """
    table = lwr = None
    for src in (qsource, getattr(controller, "qsource", None), controller):
        if src is None:
            continue
        if table is None and hasattr(src, "table_q"):
            table = _as_q(src.table_q(obs))
        if lwr is None and hasattr(src, "lwr_q"):
            lwr = _as_q(src.lwr_q(obs))
    if hasattr(controller, "q_values"):
        kind = getattr(controller, "q_kind", None)
        if kind is None:
            kind = "lwr" if getattr(controller, "name", None) == "lwr" else "table"
        if kind == "lwr" and lwr is None:
            lwr = _as_q(controller.q_values(obs))
        elif kind != "lwr" and table is None:
            table = _as_q(controller.q_values(obs))
    return table, lwr


def quantized_state(controller: Controller, obs: np.ndarray, quantizer: Any | None) -> int | None:
    """The table state of ``obs``: the controller's ``state_of``, else the quantizer's.

    Returns ``None`` when neither is available.
    """
    if hasattr(controller, "state_of"):
        return int(controller.state_of(obs))
    if quantizer is not None and hasattr(quantizer, "encode"):
        return int(quantizer.encode(obs))
    return None
