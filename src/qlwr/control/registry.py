"""The registry of controller kinds, and the one way to build a controller.

A kind (``table``, ``lwr``, ``dqn``, ...) is one :class:`ControllerKind` record: its
name, the options it accepts, how it is built (from a loaded training run, from a
run folder of its own, or from nothing), and how a protocol payload names its
options. :func:`build_controller` builds any of them; a spec string
(:func:`qlwr.control.load_controller`, ``"lwr:DIR?power=2"``) and a payload dict
(:func:`qlwr.experiments.factory.controller_from_payload`) both end there.

The built-in kinds of :mod:`qlwr.control` are declared in :mod:`qlwr.control.kinds`;
the deep baselines' in :mod:`qlwr.baselines.dqn_kind` and
:mod:`qlwr.baselines.ppo_kind`, found by their entry-point strings
so that :mod:`qlwr.control` never imports :mod:`qlwr.baselines`. Another package
adds a kind with :func:`register_controller_kind`.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from qlwr.control.base import Controller
    from qlwr.learn.run_folder import TrainResult


@dataclass(frozen=True)
class ControllerKind:
    """A kind of controller, as spec strings, payloads and :func:`build_controller` know it."""

    name: str
    """The kind's name: ``KIND`` in ``"KIND:RUN_DIR"``, a payload's ``controller``."""
    summary: str
    """What it is, in a few words (``"a DQN run"``)."""
    build: Callable[..., Controller]
    """``build(run, **options)``: ``run`` is a loaded
    :class:`~qlwr.learn.run_folder.TrainResult` for a kind built from a Q-table run,
    the run folder for one with ``own_runs``, and absent for one that needs no run."""
    options: Callable[[], frozenset[str]] = frozenset
    """The option names accepted (``?name=value`` in a spec), asked when checking."""
    needs_run: bool = True
    """Built from a run (``"KIND:RUN_DIR"``); else from its options alone."""
    own_runs: str | None = None
    """For a kind trained into run folders of its own: the file that marks one (a run
    folder holding it and no Q-table is of this kind). ``build`` then gets the folder."""
    from_payload: Callable[[dict[str, Any]], dict[str, Any]] = lambda p: {}
    """The build options named by a protocol payload (its defaults included)."""
    check: Callable[[str, dict[str, Any]], None] = lambda label, options: None
    """Raises ``ValueError`` (naming ``label``) for options that ``build`` would misread."""


_REGISTRY: dict[str, ControllerKind | str] = {
    "random": "qlwr.control.kinds:RANDOM",
    "forward": "qlwr.control.kinds:FORWARD",
    "table": "qlwr.control.kinds:TABLE",
    "lwr": "qlwr.control.kinds:LWR",
    "kernel": "qlwr.control.kinds:KERNEL",
    "knn": "qlwr.control.kinds:KNN",
    "nn": "qlwr.control.kinds:NN",
    "dqn": "qlwr.baselines.dqn_kind:KIND",
    "ppo": "qlwr.baselines.ppo_kind:KIND",
}
"""Name -> kind, or the entry-point string that loads it, in the order error messages list."""

DEFAULT_RUN_KIND = "lwr"
"""The kind a bare run folder of Q-table run stands for (the thesis' controller)."""


def register_controller_kind(kind: ControllerKind | str, name: str | None = None) -> None:
    """Add a controller kind (or an entry-point string ``"module:ATTRIBUTE"`` naming one).

    Raises
    ------
    ValueError
        If the name is taken, or a string is given without a name.
    """
    name = kind.name if isinstance(kind, ControllerKind) else name
    if name is None:
        raise ValueError(f"register_controller_kind: {kind!r}: name the kind (name=...)")
    if name in _REGISTRY:
        raise ValueError(f"register_controller_kind: a kind {name!r} is already registered")
    _REGISTRY[name] = kind


def unregister_controller_kind(name: str) -> None:
    """Remove a kind from the registry (tests)."""
    _REGISTRY.pop(name, None)


def kind_names() -> tuple[str, ...]:
    """The registered kinds' names, without loading their declarations."""
    return tuple(_REGISTRY)


def get_controller_kind(name: str) -> ControllerKind:
    """The kind registered as ``name``, its declaration imported on first use.

    Raises
    ------
    ValueError
        If no kind of that name is registered.
    """
    entry = _REGISTRY.get(name)
    if entry is None:
        raise ValueError(
            f"unknown controller kind {name!r}; expected one of {', '.join(_REGISTRY)}"
        )
    if isinstance(entry, str):
        module_name, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module_name), attr)
        if not isinstance(entry, ControllerKind) or entry.name != name:
            raise TypeError(f"controller kind {name!r}: {_REGISTRY[name]} is not that kind")
        _REGISTRY[name] = entry
    return entry


def run_folder_kind(path: Path) -> str:
    """The kind a run folder stands for: the kind whose own run folders it is marked
    as, else :data:`DEFAULT_RUN_KIND`."""
    from qlwr.learn.run_folder import QTABLE_FILE

    if not (path / QTABLE_FILE).is_file():
        for name in _REGISTRY:
            kind = get_controller_kind(name)
            if kind.own_runs and (path / kind.own_runs).is_file():
                return name
    return DEFAULT_RUN_KIND


def check_options(label: str, options: dict[str, Any], allowed: frozenset[str] | set[str]) -> None:
    """Refuse options a kind does not accept, naming ``label`` and the accepted ones."""
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        accepted = ", ".join(sorted(allowed)) or "none"
        raise ValueError(f"controller {label!r}: unknown option(s) {unknown}; accepted: {accepted}")


def build_controller(
    kind: str,
    run: TrainResult | os.PathLike[str] | str | None = None,
    label: str | None = None,
    **options: Any,
) -> Controller:
    """Build a controller of ``kind``: the one way every caller does.

    Parameters
    ----------
    kind
        A registered kind's name (:func:`kind_names`).
    run
        For a kind built from a run: the run folder, or its loaded
        :class:`~qlwr.learn.run_folder.TrainResult`; ``None`` for a kind that needs none.
    label
        How errors name the request (a spec string); default the kind.
    **options
        The kind's options (``power=2.0``, ``k=5``, ...).

    Returns
    -------
    Controller
        For a kind built from a run folder, with ``source`` set to the folder.

    Raises
    ------
    ValueError
        If the kind is unknown, an option is unknown or misread, or a run is missing
        or given where none is taken.
    """
    spec = get_controller_kind(kind)
    label = kind if label is None else label
    check_options(label, options, spec.options())
    spec.check(label, options)
    if not spec.needs_run:
        if run is not None:
            raise ValueError(f"controller {label!r}: {kind} takes no run")
        return spec.build(**options)
    if run is None:
        raise ValueError(f"controller {label!r}: expected {kind}:RUN_DIR, the folder of a run")
    if spec.own_runs is not None:
        return spec.build(run, **options)
    if isinstance(run, (str, os.PathLike)):
        from qlwr.learn.run_folder import load_run

        source: str | None = str(run)
        run = load_run(run)
    else:
        source = None
    controller = spec.build(run, **options)
    if source is not None:
        controller.source = source
    return controller


__all__ = [
    "DEFAULT_RUN_KIND",
    "ControllerKind",
    "build_controller",
    "check_options",
    "get_controller_kind",
    "kind_names",
    "register_controller_kind",
    "run_folder_kind",
    "unregister_controller_kind",
]
