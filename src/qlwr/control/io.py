"""Saving and loading controllers, and building them from short specs.

File format: one checksummed ``.npz`` archive in qlwr's layout (:mod:`qlwr._files`;
read with ``np.load(path, allow_pickle=False)``, sealed with a whole-file SHA-256 as
its zip comment; files written before the seal, and hand-written ones, load without
it):

``header``
    A uint8 array holding UTF-8 JSON::

        {"format": "qlwr-controller", "version": 1,
         "kind": "lwr",                 # random forward table lwr kernel knn nn
         "name": "lwr",
         "params": {...},               # the kind's parameters (below)
         "quantizer": {...} or null,    # Quantizer.to_dict()
         "arrays": {"X": {"dtype": "<f8", "shape": [n, 5], "sha256": "..."}, ...},
         "info": {...}}                 # provenance: qlwr version, source run

    Non-finite floats in ``params`` are the strings ``"inf"``, ``"-inf"``, ``"nan"``
    (so the header is strict JSON).
every other member
    An array listed in ``header["arrays"]``, checked against its dtype, shape and
    SHA-256 on loading (the digest may be left out of a hand-written, unsealed file).

Per kind: ``random`` has ``params = {"seed", "n_actions"}`` and no arrays;
``forward`` nothing; ``table`` the array ``q`` (states x actions) and the quantiser;
``lwr``, ``kernel``, ``knn`` and ``nn`` the estimator's
``export_arrays()`` (:mod:`qlwr.approx`): its arrays as members, its scalars in
``params["estimator"]``, and the quantiser.

Specs accepted by :func:`load_controller`: ``"random"`` (optionally
``"random?seed=3"``), ``"forward"``, ``"KIND:RUN_DIR"`` for the kinds ``table``,
``lwr``, ``kernel``, ``knn`` and ``nn`` with optional ``?name=value&...`` keyword
arguments of the kind's ``from_run`` (``"lwr:runs/a1?power=1.5&degree=1"``), a kind
alone (``"lwr"``: the run named by the ``QLWR_RUN`` environment variable, else the
most recently written run below ``./runs``), the path of a saved controller, or the
path of a run folder (an LWR controller with the thesis' parameters). ``"dqn:RUN_DIR"``
(or the path of such a folder) loads the policy of a DQN run written by
:func:`qlwr.baselines.dqn.train_dqn`; it needs the optional extra ``qlwr[deep]``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

import numpy as np

from qlwr._files import FileFormatError, NpzFormat, read_npz, write_npz
from qlwr.control.base import Controller, KernelController, QValueSource
from qlwr.control.controllers import CONTROLLER_TYPES, LWRController, TableController
from qlwr.control.registry import (
    build_controller,
    check_options,
    get_controller_kind,
    kind_names,
    run_folder_kind,
)
from qlwr.learn.run_folder import QTABLE_FILE, RUN_FILE

FORMAT_NAME = "qlwr-controller"
FORMAT_VERSION = 1
"""Version of the controller file layout; bumped whenever a reader could misread it."""

HEADER_KEY = "header"
RUNS_DIR = "runs"
"""Folder searched for the most recent run when a spec names a kind alone."""
RUN_ENV = "QLWR_RUN"
"""Environment variable naming the run used by the specs ``"table"``, ``"lwr"``, ..."""


class ControllerFileError(FileFormatError):
    """A controller file is unreadable, corrupt, or of an unknown kind or version."""


CONTROLLER_FILES = NpzFormat(
    name=FORMAT_NAME,
    version=FORMAT_VERSION,
    key=HEADER_KEY,
    what="a saved qlwr controller",
    error=ControllerFileError,
    label=repr(HEADER_KEY),
    # Controller files were written without the whole-file checksum before it was
    # added; they still load, with their members checked against the header.
    accept_unsealed=True,
)
"""The family of saved controller files."""


# --------------------------------------------------------------------------- JSON helpers
def _to_json(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_json(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return value


_NON_FINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def _from_json(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json(v) for v in value]
    if isinstance(value, str) and value in _NON_FINITE:
        return _NON_FINITE[value]
    return value


# --------------------------------------------------------------------------- files
def save_controller(controller: Controller, path: os.PathLike[str] | str) -> Path:
    """Write ``controller`` to ``path`` (atomically; see the module docstring).

    Parameters
    ----------
    controller
        A built-in controller (:data:`~qlwr.control.controllers.CONTROLLER_TYPES`).
    path
        Target file, conventionally ending in ``.npz``; its folder must exist.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    TypeError
        If the controller is not a built-in kind (a custom Python controller has no
        file format).
    """
    kind = getattr(controller, "kind", None)
    if not isinstance(controller, KernelController) or kind not in CONTROLLER_TYPES:
        raise TypeError(
            f"save: only the built-in controllers ({', '.join(CONTROLLER_TYPES)}) can be "
            f"saved, got {type(controller).__name__}"
        )
    from qlwr._version import __version__

    path = Path(path)
    arrays = {name: np.ascontiguousarray(a) for name, a in controller._file_arrays().items()}
    info: dict[str, Any] = {"qlwr": __version__}
    source = getattr(controller, "source", None)
    if source is not None:
        info["source"] = str(source)
    header = {
        "kind": kind,
        "name": controller.name,
        "params": _to_json(controller._file_params()),
        "quantizer": _to_json(controller._file_quantizer()),
        "info": info,
    }
    write_npz(path, arrays, header, CONTROLLER_FILES)
    return path


def load_controller_file(path: os.PathLike[str] | str) -> KernelController:
    """Load a controller written by :func:`save_controller`.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ControllerFileError
        If the file is not a readable archive, not a controller, of an unknown kind
        or version, fails a checksum, or its contents do not make a controller.
    """
    path = Path(path)
    arrays, header = read_npz(path, CONTROLLER_FILES)
    kind = header.get("kind")
    if kind not in CONTROLLER_TYPES:
        raise ControllerFileError(
            path, f"unknown controller kind {kind!r}; expected one of {', '.join(CONTROLLER_TYPES)}"
        )
    params = _from_json(header.get("params") or {})
    quantizer = header.get("quantizer")
    if not isinstance(params, dict) or not isinstance(quantizer, (dict, type(None))):
        raise ControllerFileError(path, f"{HEADER_KEY}: 'params' and 'quantizer' must be objects")
    try:
        controller = CONTROLLER_TYPES[kind]._from_file(params, quantizer, arrays)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        problem = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ControllerFileError(path, f"cannot rebuild the {kind} controller: {problem}") from exc
    controller.source = (header.get("info") or {}).get("source")
    return controller


# --------------------------------------------------------------------------- specs
def find_latest_run(root: os.PathLike[str] | str = RUNS_DIR) -> Path:
    """The run folder below ``root`` whose ``qtable.npz`` was written last.

    Folders up to three levels below ``root`` (and ``root`` itself) count as runs
    when they hold ``qtable.npz`` and ``run.json``.

    Raises
    ------
    FileNotFoundError
        If there is no finished run below ``root``.
    """
    root = Path(root)
    found: list[tuple[float, str, Path]] = []
    if root.is_dir():
        for depth in range(4):
            pattern = "*/" * depth + QTABLE_FILE
            for q in root.glob(pattern):
                if (q.parent / RUN_FILE).is_file():
                    found.append((q.stat().st_mtime, str(q.parent), q.parent))
    if not found:
        raise FileNotFoundError(
            f"{root}: no finished training run (a folder with {QTABLE_FILE} and {RUN_FILE}); "
            f"run `qlwr train --out {root}/NAME` or set {RUN_ENV}=RUN_DIR"
        )
    return max(found)[2]


def default_run() -> Path:
    """The run that a kind alone (``"lwr"``) refers to: ``$QLWR_RUN``, else the latest one.

    Raises
    ------
    FileNotFoundError
        If ``QLWR_RUN`` names no folder, or it is unset and ``./runs`` has no run.
    """
    env = os.environ.get(RUN_ENV)
    if env:
        path = Path(env)
        if not path.is_dir():
            raise FileNotFoundError(f"{RUN_ENV}={env}: no such run folder")
        return path
    return find_latest_run(RUNS_DIR)


def _parse_value(text: str) -> Any:
    low = text.strip().lower()
    if low in ("none", "null"):
        return None
    if low in ("true", "false"):
        return low == "true"
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _split_spec(spec: str) -> tuple[str | None, str, dict[str, Any]]:
    """``(kind or None, run folder or path, keyword arguments)`` of a spec string."""
    known = kind_names()
    body, query = spec, ""
    if "?" in spec:
        body, _, query = spec.rpartition("?")
    head, colon, tail = body.partition(":")
    if colon and head in known:
        kind, rest = head, tail
    elif body in known:
        kind, rest = body, ""
    else:
        kind, rest = None, body
    kwargs: dict[str, Any] = {}
    if query:
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
        except ValueError as exc:
            raise ValueError(
                f"controller {spec!r}: malformed options {query!r}; expected name=value&..."
            ) from exc
        twice = sorted({k for k, _ in pairs if [n for n, _ in pairs].count(k) > 1})
        if twice:
            raise ValueError(
                f"controller {spec!r}: option(s) {twice} given more than once; expected "
                "each option once"
            )
        kwargs = {k: _parse_value(v) for k, v in pairs}
    return kind, rest, kwargs


def load_controller(spec: str) -> Controller:
    """Build the controller named by ``spec`` (see the module docstring for the forms).

    Controllers built from a run carry a ``qsource`` attribute with the run's
    Q-table and LWR estimates, for the viewer's panel.

    Parameters
    ----------
    spec
        ``"random"``, ``"forward"``, ``"table:RUN_DIR"``, ``"lwr:RUN_DIR?power=2"``,
        ``"lwr"`` (``$QLWR_RUN`` or the latest run under ``./runs``), the path of a
        saved controller, a run folder, or ``"dqn:RUN_DIR"``.

    Returns
    -------
    Controller

    Raises
    ------
    FileNotFoundError
        If the run or file does not exist.
    ValueError
        If the spec is malformed, an option is unknown, or the file is bad
        (:class:`ControllerFileError`); for ``dqn``, also if the extra ``qlwr[deep]``
        is missing (:class:`qlwr.baselines.MissingExtraError`, one line naming it).

    Examples
    --------
    >>> load_controller("forward").name
    'forward'
    >>> load_controller("random?seed=3").seed
    3
    """
    spec = str(spec)
    kind, rest, kwargs = _split_spec(spec)
    if kind is None:
        path = Path(rest)
        if path.is_file():
            if kwargs:
                raise ValueError(f"controller {spec!r}: a saved controller takes no options")
            return load_controller_file(path)
        if not path.is_dir():
            raise FileNotFoundError(
                f"controller {spec!r}: expected {', '.join(kind_names())} (optionally "
                "KIND:RUN_DIR), a saved controller file or a run folder; no such file or folder"
            )
        kind = run_folder_kind(path)
    needs_run = get_controller_kind(kind).needs_run
    if not needs_run:
        if rest:
            raise ValueError(f"controller {spec!r}: {kind} takes no run")
        return build_controller(kind, label=spec, **kwargs)
    own_runs = get_controller_kind(kind).own_runs is not None
    if own_runs and not rest:
        summary = get_controller_kind(kind).summary
        raise ValueError(f"controller {spec!r}: expected {kind}:RUN_DIR, the folder of {summary}")
    run_dir = Path(rest) if rest else default_run()
    if own_runs:
        return build_controller(kind, run_dir, label=spec, **kwargs)
    return _with_qsource(spec, kind, run_dir, kwargs)


def _with_qsource(spec: str, kind: str, run_dir: Path, kwargs: dict[str, Any]) -> Controller:
    """A controller built from a Q-table run, with the run's table and LWR estimates
    (``qsource``) for the viewer's panel."""
    from qlwr.learn.run_folder import load_run

    declared = get_controller_kind(kind)
    check_options(spec, kwargs, declared.options())
    declared.check(spec, kwargs)
    run = load_run(run_dir)
    controller = build_controller(kind, run, label=spec, **kwargs)
    controller.source = str(run_dir)
    table = controller if kind == "table" else TableController(run.q, run.quantizer)
    lwr = controller if kind == "lwr" else None
    if kind == "table":
        try:
            lwr = LWRController.from_run(run)
        except ValueError:  # too few sample points for the thesis' 10 neighbours
            lwr = None
    controller.qsource = QValueSource(table=table, lwr=lwr)
    return controller


def load_qsource(path: os.PathLike[str] | str) -> QValueSource:
    """The Q-table and LWR estimates of a run (or one saved controller) for the viewer.

    Parameters
    ----------
    path
        A run folder (or its ``qtable.npz``): both rows, the LWR one with the
        thesis' parameters; or a saved controller file: its own row.

    Raises
    ------
    FileNotFoundError
        If nothing exists at ``path``.
    ValueError
        If the run or file cannot be loaded.
    """
    from qlwr.learn.run_folder import load_run

    p = Path(path)
    if p.is_file() and p.name != QTABLE_FILE:
        ctrl = load_controller_file(p)
        if ctrl.q_kind == "table":
            return QValueSource(table=ctrl)
        return QValueSource(lwr=ctrl if ctrl.q_kind is not None else None)
    run_dir = p.parent if p.is_file() else p
    if not run_dir.is_dir():
        raise FileNotFoundError(f"{p}: no such run folder or controller file")
    run = load_run(run_dir)
    table = TableController(run.q, run.quantizer)
    try:
        lwr: Controller | None = LWRController.from_run(run)
    except ValueError:
        lwr = None
    return QValueSource(table=table, lwr=lwr)


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "RUN_ENV",
    "ControllerFileError",
    "default_run",
    "find_latest_run",
    "load_controller",
    "load_controller_file",
    "load_qsource",
    "save_controller",
]
