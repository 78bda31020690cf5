"""Saving and loading controllers, and building them from short specs.

File format (one ``.npz`` archive, read with ``np.load(path, allow_pickle=False)``):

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
    SHA-256 on loading.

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
path of a run folder (an LWR controller with the thesis' parameters).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any
from urllib.parse import parse_qsl

import numpy as np

from qlwr.control.base import Controller, KernelController, QValueSource
from qlwr.control.controllers import CONTROLLER_TYPES, LWRController, TableController
from qlwr.learn.checkpoint import atomic_write_bytes
from qlwr.learn.trainer import QTABLE_FILE, RUN_FILE

FORMAT_NAME = "qlwr-controller"
FORMAT_VERSION = 1
"""Version of the controller file layout; bumped whenever a reader could misread it."""

HEADER_KEY = "header"
RUNS_DIR = "runs"
"""Folder searched for the most recent run when a spec names a kind alone."""
RUN_ENV = "QLWR_RUN"
"""Environment variable naming the run used by the specs ``"table"``, ``"lwr"``, ..."""

RUN_KINDS: tuple[str, ...] = ("table", "lwr", "kernel", "knn", "nn")
"""Controller kinds built from a training run."""


class ControllerFileError(ValueError):
    """A controller file is unreadable, corrupt, or of an unknown kind or version."""

    def __init__(self, path: os.PathLike[str] | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):
        # Rebuilt from its parts, so that it crosses a process boundary as itself.
        return (type(self), (self.path, self.problem))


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


def _digest(arr: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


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
    from qlwr import __version__

    path = Path(path)
    arrays = {name: np.ascontiguousarray(a) for name, a in controller._file_arrays().items()}
    for name, arr in arrays.items():
        if name == HEADER_KEY or arr.dtype.hasobject:
            raise ValueError(f"save: array {name!r} cannot be stored")
    info: dict[str, Any] = {"qlwr": __version__}
    source = getattr(controller, "source", None)
    if source is not None:
        info["source"] = str(source)
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "kind": kind,
        "name": controller.name,
        "params": _to_json(controller._file_params()),
        "quantizer": _to_json(controller._file_quantizer()),
        "arrays": {
            name: {"dtype": a.dtype.str, "shape": list(a.shape), "sha256": _digest(a)}
            for name, a in arrays.items()
        },
        "info": info,
    }
    text = json.dumps(header, sort_keys=True, allow_nan=False)
    blob = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **{HEADER_KEY: blob}, **arrays)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _read_archive(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            names = list(npz.files)
            if HEADER_KEY not in names:
                raise ControllerFileError(
                    path, f"no {HEADER_KEY!r} member: not a saved qlwr controller"
                )
            raw = npz[HEADER_KEY]
            arrays = {name: npz[name] for name in names if name != HEADER_KEY}
    except ControllerFileError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise ControllerFileError(
            path, f"not a readable .npz archive (truncated or corrupt?): {exc}"
        ) from exc
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ControllerFileError(path, f"{HEADER_KEY}: expected a 1-D uint8 array of JSON")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ControllerFileError(path, f"{HEADER_KEY} is not valid JSON: {exc}") from exc
    if not isinstance(header, dict):
        raise ControllerFileError(path, f"{HEADER_KEY}: expected a JSON object")
    return header, arrays


def _check_header(path: Path, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> str:
    if header.get("format") != FORMAT_NAME:
        raise ControllerFileError(
            path, f"format {header.get('format')!r}, expected {FORMAT_NAME!r}"
        )
    version = header.get("version")
    if version != FORMAT_VERSION:
        raise ControllerFileError(
            path,
            f"format version {version!r}, expected {FORMAT_VERSION}; written by another "
            "version of qlwr",
        )
    kind = header.get("kind")
    if kind not in CONTROLLER_TYPES:
        raise ControllerFileError(
            path, f"unknown controller kind {kind!r}; expected one of {', '.join(CONTROLLER_TYPES)}"
        )
    described = header.get("arrays")
    if not isinstance(described, dict):
        raise ControllerFileError(path, f"{HEADER_KEY}: 'arrays' must be an object")
    missing = sorted(set(described) - set(arrays))
    if missing:
        raise ControllerFileError(path, f"missing member(s) {missing}")
    extra = sorted(set(arrays) - set(described))
    if extra:
        raise ControllerFileError(path, f"unexpected member(s) {extra}")
    for name, meta in described.items():
        arr = arrays[name]
        if not isinstance(meta, dict):
            raise ControllerFileError(path, f"{HEADER_KEY}: arrays.{name} must be an object")
        if arr.dtype.str != meta.get("dtype") or list(arr.shape) != meta.get("shape"):
            raise ControllerFileError(
                path,
                f"member {name!r} is {arr.dtype.str}{list(arr.shape)}, expected "
                f"{meta.get('dtype')}{meta.get('shape')}",
            )
        if "sha256" in meta and _digest(arr) != meta["sha256"]:
            raise ControllerFileError(path, f"member {name!r} fails its SHA-256 check (corrupt)")
    return kind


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
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    header, arrays = _read_archive(path)
    kind = _check_header(path, header, arrays)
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
    known = (*RUN_KINDS, "random", "forward")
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
        saved controller, or a run folder.

    Returns
    -------
    Controller

    Raises
    ------
    FileNotFoundError
        If the run or file does not exist.
    ValueError
        If the spec is malformed, an option is unknown, or the file is bad
        (:class:`ControllerFileError`).

    Examples
    --------
    >>> load_controller("forward").name
    'forward'
    >>> load_controller("random?seed=3").seed
    3
    """
    spec = str(spec)
    kind, rest, kwargs = _split_spec(spec)
    if kind in ("random", "forward"):
        if rest:
            raise ValueError(f"controller {spec!r}: {kind} takes no run")
        cls = CONTROLLER_TYPES[kind]
        allowed = {"seed"} if kind == "random" else set()
        _check_options(spec, kwargs, allowed)
        return cls(**kwargs)
    if kind is None:
        path = Path(rest)
        if path.is_file():
            if kwargs:
                raise ValueError(f"controller {spec!r}: a saved controller takes no options")
            return load_controller_file(path)
        if not path.is_dir():
            raise FileNotFoundError(
                f"controller {spec!r}: expected random, forward, {', '.join(RUN_KINDS)} "
                "(optionally KIND:RUN_DIR), a saved controller file or a run folder; "
                "no such file or folder"
            )
        kind = "lwr"
    run_dir = Path(rest) if rest else default_run()
    return _from_run(spec, kind, run_dir, kwargs)


def _check_options(spec: str, kwargs: dict[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        accepted = ", ".join(sorted(allowed)) or "none"
        raise ValueError(f"controller {spec!r}: unknown option(s) {unknown}; accepted: {accepted}")


def _from_run(spec: str, kind: str, run_dir: Path, kwargs: dict[str, Any]) -> Controller:
    import inspect

    from qlwr.learn.trainer import load_run

    cls = CONTROLLER_TYPES[kind]
    params = inspect.signature(cls.from_run).parameters  # type: ignore[attr-defined]
    named = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    allowed = {n for n, p in params.items() if n != "run_or_dir" and p.kind in named}
    if kind == "nn":
        allowed |= {"activation", "solver", "alpha", "max_iter", "tol", "oversize_factor"}
    _check_options(spec, kwargs, allowed)
    run = load_run(run_dir)
    controller = cls.from_run(run, **kwargs)  # type: ignore[attr-defined]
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
    from qlwr.learn.trainer import load_run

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
