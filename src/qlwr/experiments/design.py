"""A multi-cell design: several configurations (cells) evaluated in one store.

A design file (TOML) has the evaluation fields every cell shares at its top level
and one ``[[cells]]`` table per cell::

    name = "thesis-scale"
    arenas = ["arena1", "arena2", "arena3"]   # the first is where tables are learned
    runs = 300                # start poses per table and arena
    max_steps = 100_000       # cap of a run (censored beyond)
    base_seed = 20_240_611    # seed of the start poses, shared by every cell
    recovery_steps = 300_000  # optional: length of a recovery run
    recovery_runs = 4         # optional: recovery runs per table and controller
    n_neighbors = 10          # optional: neighbours of LWR
    chunk_size = 50           # optional: runs per work chunk

    [contrasts]               # optional: linear contrasts of the cells' LWR gains
    fans = { "a" = 0.5, "b" = -0.5 }

    [[cells]]
    name = "primary-200M"
    preset = "cells/thesis-fans-thesis-rewards.toml"  # shipped name or path (from here)
    train_steps = 200_000_000
    seeds = [0, 1, 2]
    extends = "..."            # optional: an earlier cell whose runs these continue
    train_in = { arena2 = [0, 1] }   # optional: tables also learned in other arenas
    powers = [0.5, 1.0, 2.0]   # optional (default [2.0]): LWR powers n, degree 0, in
                               # the first arena (the others: table and LWR n = 2)
    degrees = [0, 1]           # optional (default [0]): 1 adds degree 1 at n = 2
    nn_sizes = ["rule_of_thumb"]   # optional: neural-network approximators
    agreement_powers = [2.0]   # optional: powers of the action agreement (4.4)
    recovery = true            # optional: recovery runs (table, LWR n = 2) in arena 1
    input_maps = ["log"]       # optional: LWR n = 2 also on these scales of the readings
    eval_preset = "cells/q.toml"   # optional: evaluate with this robot (same sensors)
    tables_from = "../other/runs/cell"   # optional: evaluate the finished tables there
                               # (trained with this cell's preset and budget) and train none

:func:`load_design` checks the whole file, loads every preset and arena and maps each
cell to a :class:`~qlwr.experiments.protocol.ProtocolConfig` before anything is
trained; a problem is one line naming the file and the field.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from qlwr.experiments.protocol import ProtocolConfig

DESIGN_FORMAT = "qlwr design"
"""``format`` of a design's record (:meth:`Design.to_dict`)."""

_REQUIRED_TOP = ("name", "arenas", "runs", "max_steps", "base_seed", "cells")
_OPTIONAL_TOP = (
    "description",
    "recovery_steps",
    "recovery_runs",
    "n_neighbors",
    "chunk_size",
    "contrasts",
)
_REQUIRED_CELL = ("name", "preset", "train_steps", "seeds")
_OPTIONAL_CELL = (
    "description",
    "extends",
    "train_in",
    "powers",
    "degrees",
    "nn_sizes",
    "agreement_powers",
    "recovery",
    "input_maps",
    "eval_preset",
    "tables_from",
)
_SHARED_INTS = {
    "runs": 1,
    "max_steps": 1,
    "base_seed": 0,
    "recovery_steps": 0,
    "recovery_runs": 1,
    "n_neighbors": 1,
    "chunk_size": 1,
}
_SHARED_OPTIONAL = ("recovery_steps", "recovery_runs", "n_neighbors", "chunk_size")
_LINEAR_POWERS = (2.0,)
"""The powers evaluated with degree 1 (the preregistration's n = 2)."""


class DesignError(ValueError):
    """A design file that cannot be run; the message names the file and the field."""


@dataclass(frozen=True)
class Cell:
    """One configuration of a design, with the protocol that evaluates it."""

    name: str
    """The cell's name: its run folders are ``runs/<name>/``."""
    preset: str
    """The preset as the design file gives it (a shipped name or a relative path)."""
    train_steps: int
    seeds: tuple[int, ...]
    protocol: ProtocolConfig
    """The cell's protocol; its ``preset`` is the shipped name or the resolved path."""
    preset_values: dict[str, Any] = field(default_factory=dict)
    """The preset's name, robot, sensors, learner and quantiser (``Preset.to_dict``
    without its description)."""
    extends: str | None = None
    """An earlier cell whose finished runs this cell's seeds continue."""
    fields: dict[str, Any] = field(default_factory=dict)
    """The cell's table as the file gives it (without the description)."""
    tables_from: Path | None = None
    """A folder of finished run folders this cell evaluates instead of training its own
    (``None``: the cell trains into ``runs/<name>/``)."""

    def to_dict(self) -> dict[str, Any]:
        """The cell as recorded: its fields and its preset's values."""
        return {**self.fields, "preset_values": self.preset_values}


@dataclass(frozen=True)
class Design:
    """A parsed design file (see the module docstring)."""

    path: Path
    name: str
    shared: dict[str, Any]
    """The top-level evaluation fields, as given (without ``description``)."""
    cells: tuple[Cell, ...]
    description: str = ""
    contrasts: dict[str, dict[str, float]] = field(default_factory=dict)
    """``{name: {cell: weight}}``: linear contrasts of the cells' LWR-minus-table gains
    in the first arena, judged together with Holm (the preregistration's H10)."""

    def cell(self, name: str) -> Cell:
        """The cell called ``name``."""
        for c in self.cells:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """The design as stored with its sweep and compared on ``--resume``: the shared
        fields and, per cell (a mapping by name, so that differences name the cell),
        its fields and its preset's values. Descriptions are free text, left out."""
        return {
            "format": DESIGN_FORMAT,
            "name": self.name,
            "shared": dict(self.shared),
            "order": [c.name for c in self.cells],
            "cells": {c.name: c.to_dict() for c in self.cells},
            **({"contrasts": self.contrasts} if self.contrasts else {}),
        }


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return (_is_int(v) or isinstance(v, float)) and math.isfinite(v)


class _Checker:
    """Raises :class:`DesignError` naming the file and a field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> None:
        raise DesignError(f"{self.path}: {where}: {problem}")

    def keys(self, where: str, table: dict, required: tuple, optional: tuple) -> None:
        for key in table:
            if key not in required + optional:
                self.fail(
                    f"{where}{key}",
                    f"unknown key; expected some of {', '.join(sorted(required + optional))}",
                )
        for key in required:
            if key not in table:
                self.fail(f"{where}{key}", "missing; every design needs it")

    def int_at_least(self, where: str, value: Any, low: int) -> int:
        if not _is_int(value) or value < low:
            self.fail(where, f"expected an integer >= {low:,}, got {value!r}")
        return int(value)

    def seeds(self, where: str, value: Any) -> tuple[int, ...]:
        if not (isinstance(value, list) and value and all(_is_int(v) and v >= 0 for v in value)):
            self.fail(where, f"expected a non-empty list of integers >= 0, got {value!r}")
        if len(set(value)) != len(value):
            self.fail(where, f"expected distinct seeds, got {value!r}")
        return tuple(int(v) for v in value)

    def numbers(self, where: str, value: Any) -> tuple[float, ...]:
        if not (isinstance(value, list) and value and all(_is_num(v) and v > 0 for v in value)):
            self.fail(where, f"expected a non-empty list of numbers > 0, got {value!r}")
        return tuple(float(v) for v in value)


def load_design(path: str | Path) -> Design:
    """Read and check a design file; load its presets and arenas.

    Parameters
    ----------
    path
        The design's TOML file. Preset paths in it are relative to its folder.

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        (a ValueError) for an unreadable file, an unknown key, a missing or bad field,
        a bad preset or arena, duplicate cell names, or an ``extends`` that names no
        earlier cell of the same configuration; one line ``FILE: FIELD: problem``.
    """
    path = Path(path)
    check = _Checker(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DesignError(f"{path}: cannot read the design file: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(f"{path}: TOML syntax: {exc}") from None
    check.keys("", data, _REQUIRED_TOP, _OPTIONAL_TOP)
    if not (isinstance(data["name"], str) and data["name"]):
        check.fail("name", f"expected a non-empty string, got {data['name']!r}")
    arenas = data["arenas"]
    if not (isinstance(arenas, list) and arenas and all(isinstance(a, str) for a in arenas)):
        check.fail("arenas", f"expected a non-empty list of arena names, got {arenas!r}")
    if len(set(arenas)) != len(arenas):
        check.fail("arenas", f"expected distinct arenas, got {arenas!r}")
    _check_arenas(check, arenas)
    shared: dict[str, Any] = {"arenas": list(arenas)}
    for key, low in _SHARED_INTS.items():
        if key in data:
            shared[key] = check.int_at_least(key, data[key], low)
    cells_data = data["cells"]
    if not (isinstance(cells_data, list) and cells_data):
        check.fail("cells", "expected one or more [[cells]] tables")
    cells: list[Cell] = []
    for i, table in enumerate(cells_data):
        cells.append(_cell(check, f"cells[{i}].", table, shared, cells, path.parent))
    description = data.get("description", "")
    if not isinstance(description, str):
        check.fail("description", f"expected a string, got {description!r}")
    contrasts = _contrasts(check, data.get("contrasts", {}), [c.name for c in cells])
    return Design(path, data["name"], shared, tuple(cells), description, contrasts)


def _contrasts(check: _Checker, table: Any, names: list[str]) -> dict[str, dict[str, float]]:
    """``[contrasts]``: each a table of cell names and finite weights."""
    if not isinstance(table, dict):
        check.fail("contrasts", f"expected a table of contrasts, got {table!r}")
    out = {}
    for name, weights in table.items():
        where = f"contrasts.{name}"
        if not (isinstance(weights, dict) and weights):
            check.fail(where, f"expected a table of cell = weight, got {weights!r}")
        for cell, w in weights.items():
            if cell not in names:
                check.fail(f"{where}.{cell}", f"no such cell; expected one of {', '.join(names)}")
            if not _is_num(w):
                check.fail(f"{where}.{cell}", f"expected a finite number, got {w!r}")
        out[str(name)] = {str(c): float(w) for c, w in weights.items()}
    return out


def _check_arenas(check: _Checker, arenas: list[str]) -> None:
    from qlwr.sim.arena import load_arena

    for i, arena in enumerate(arenas):
        try:
            load_arena(arena)
        except (ValueError, OSError) as exc:
            check.fail(f"arenas[{i}]", str(exc))


def _cell(
    check: _Checker,
    where: str,
    table: Any,
    shared: dict[str, Any],
    earlier: list[Cell],
    folder: Path,
) -> Cell:
    """One ``[[cells]]`` table, checked and mapped to its protocol."""
    if not isinstance(table, dict):
        check.fail(where.rstrip("."), "expected a table ([[cells]])")
    check.keys(where, table, _REQUIRED_CELL, _OPTIONAL_CELL)
    name = table["name"]
    if not (isinstance(name, str) and name and "/" not in name and name not in (".", "..")):
        check.fail(f"{where}name", f"expected a folder name (no '/'), got {name!r}")
    if any(c.name == name for c in earlier):
        check.fail(f"{where}name", f"duplicate cell name {name!r}; every cell needs its own")
    preset_text = table["preset"]
    if not (isinstance(preset_text, str) and preset_text):
        check.fail(f"{where}preset", f"expected a preset name or path, got {preset_text!r}")
    preset_ref, preset = _preset(check, f"{where}preset", preset_text, folder)
    train_steps = check.int_at_least(f"{where}train_steps", table["train_steps"], 1)
    seeds = check.seeds(f"{where}seeds", table["seeds"])
    arenas = shared["arenas"]
    changes: dict[str, Any] = {}
    if "train_in" in table:
        changes.update(_train_in(check, f"{where}train_in", table["train_in"], arenas, seeds))
    powers = (2.0,)
    if "powers" in table:
        powers = check.numbers(f"{where}powers", table["powers"])
    degrees: tuple[int, ...] = (0,)
    if "degrees" in table:
        d = table["degrees"]
        if not (isinstance(d, list) and d and all(_is_int(v) and v in (0, 1) for v in d)):
            check.fail(f"{where}degrees", f"expected a non-empty list of 0 and/or 1, got {d!r}")
        degrees = tuple(dict.fromkeys(int(v) for v in d))
    nn_sizes: tuple[str, ...] = ()
    if "nn_sizes" in table:
        n = table["nn_sizes"]
        if not (isinstance(n, list) and all(v in ("rule_of_thumb", "oversized") for v in n)):
            check.fail(
                f"{where}nn_sizes", f"expected 'rule_of_thumb' and/or 'oversized', got {n!r}"
            )
        nn_sizes = tuple(n)
    maps: tuple[str, ...] = ()
    if "input_maps" in table:
        m = table["input_maps"]
        if not (isinstance(m, list) and all(isinstance(v, str) for v in m)):
            check.fail(f"{where}input_maps", f"expected a list of map names, got {m!r}")
        maps = tuple(m)
    eval_ref = None
    if "eval_preset" in table:
        text = table["eval_preset"]
        if not (isinstance(text, str) and text):
            check.fail(f"{where}eval_preset", f"expected a preset name or path, got {text!r}")
        eval_ref, _ = _preset(check, f"{where}eval_preset", text, folder)
    tables_from = None
    if "tables_from" in table:
        text = table["tables_from"]
        if not (isinstance(text, str) and text):
            check.fail(f"{where}tables_from", f"expected a folder path, got {text!r}")
        tables_from = (folder / text).resolve()
        if not tables_from.is_dir():
            check.fail(f"{where}tables_from", f"expected a folder of run folders, no {tables_from}")
        if "extends" in table or "train_in" in table:
            check.fail(f"{where}tables_from", "does not combine with extends or train_in")
    agreement: tuple[float, ...] = ()
    if "agreement_powers" in table:
        agreement = check.numbers(f"{where}agreement_powers", table["agreement_powers"])
    recovery = table.get("recovery", False)
    if not isinstance(recovery, bool):
        check.fail(f"{where}recovery", f"expected true or false, got {recovery!r}")
    extends = table.get("extends")
    if extends is not None:
        _check_extends(check, f"{where}extends", extends, earlier, preset, train_steps)
    if "description" in table and not isinstance(table["description"], str):
        check.fail(f"{where}description", f"expected a string, got {table['description']!r}")
    try:
        protocol = ProtocolConfig(
            arenas=tuple(arenas),
            seeds=seeds,
            train_steps=train_steps,
            train_in_each_arena=bool(changes),
            runs=shared["runs"],
            max_steps=shared["max_steps"],
            base_seed=shared["base_seed"],
            powers=powers,
            degrees=degrees,
            linear_powers=_LINEAR_POWERS if 1 in degrees else None,
            control_powers=(2.0,),
            gaussian_bandwidths=(),
            nn_sizes=nn_sizes,
            approximators=(),
            preset=preset_ref,
            recovery_arenas=(arenas[0],) if recovery else (),
            full_arenas=(arenas[0],),
            agreement_powers=agreement,
            cell=name,
            input_maps=maps,
            eval_preset=eval_ref,
            **{k: shared[k] for k in _SHARED_OPTIONAL if k in shared},
            **changes,
        )
    except ValueError as exc:  # what the fields above cannot express alone
        check.fail(where.rstrip("."), str(exc))
    fields = {k: v for k, v in table.items() if k != "description"}
    values = {k: v for k, v in preset.to_dict().items() if k != "description"}
    return Cell(
        name, preset_text, train_steps, seeds, protocol, values, extends, fields, tables_from
    )


def _preset(check: _Checker, where: str, text: str, folder: Path) -> tuple[str, Any]:
    """The preset's reference for the workers (a shipped name or an absolute path) and
    the preset itself."""
    from qlwr.presets import list_presets, load_preset

    ref = text if text in list_presets() else str((folder / text).resolve())
    try:
        preset = load_preset(ref)
    except (ValueError, OSError) as exc:
        raise DesignError(f"{check.path}: {where}: {exc}") from None
    return ref, preset


def _train_in(
    check: _Checker, where: str, value: Any, arenas: list[str], seeds: tuple[int, ...]
) -> dict[str, Any]:
    """``train_in``: the same seeds learned in every arena but the first."""
    others = arenas[1:]
    if not isinstance(value, dict):
        check.fail(where, f"expected a table of arena = [seeds], got {value!r}")
    if not others:
        check.fail(where, "the design has one arena; there is no other arena to learn in")
    if sorted(value) != sorted(others):
        check.fail(
            where,
            f"expected every arena but the first ({', '.join(others) or 'none'}), "
            f"got {', '.join(value) or 'none'}",
        )
    lists = {arena: check.seeds(f"{where}.{arena}", v) for arena, v in value.items()}
    first = lists[others[0]]
    for arena, s in lists.items():
        if s != first:
            check.fail(f"{where}.{arena}", f"expected the same seeds as {others[0]} {list(first)}")
        missing = sorted(set(s) - set(seeds))
        if missing:
            check.fail(f"{where}.{arena}", f"seeds {missing} are not among the cell's seeds")
    return {"control_seeds": first}


def _check_extends(
    check: _Checker,
    where: str,
    name: Any,
    earlier: list[Cell],
    preset: Any,
    train_steps: int,
) -> None:
    """An extended cell: earlier, of the same configuration, trained no further."""
    from qlwr.learn.trainer import TrainConfig

    names = [c.name for c in earlier]
    if not isinstance(name, str) or name not in names:
        check.fail(
            where,
            f"expected the name of an earlier cell ({', '.join(names) or 'none'}), got {name!r}",
        )
    source = earlier[names.index(name)]
    ours = TrainConfig.from_preset(preset, steps=train_steps).to_dict()
    theirs = TrainConfig.from_preset(source.protocol.preset, steps=train_steps).to_dict()
    differing = sorted(k for k in ours if ours[k] != theirs[k])
    if differing:
        check.fail(
            where,
            f"cell {name!r} learns with another configuration ({', '.join(differing)}); "
            "a cell extends runs of its own preset only",
        )
    if source.train_steps > train_steps:
        check.fail(
            where,
            f"cell {name!r} trains {source.train_steps:,} updates, more than this cell's "
            f"{train_steps:,}; a run is extended to more updates, never fewer",
        )
