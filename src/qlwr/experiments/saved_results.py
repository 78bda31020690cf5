"""What a reproduction folder holds besides its store, as the report reads it: the
stages' JSON results and the record (``run.json``) of the notes and figures it gave
its report. Both the report and an export read these, so neither imports the other
for them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

RUN_FILE = "run.json"
"""The reproduction's record in its folder (:class:`qlwr.experiments.reproduce.RunRecord`)."""


def read_json(path: Path) -> Any:
    """A JSON file of the run folder, or None when it is not there."""
    import json

    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"{path}: not readable as JSON ({exc}); expected a file qlwr wrote"
        ) from None


def folder_results(folder: str | Path) -> dict[str, Any]:
    """What the report reads from a run folder besides its store.

    Parameters
    ----------
    folder
        The folder of the results store (a reproduction's ``--out``).

    Returns
    -------
    dict
        ``mechanism``: the content of ``mechanism.json`` (5.6), ``sensitivity``: that
        of ``sensitivity/sensitivity.json``, ``extended``: that of ``extended.json``
        (``--extended``); each None when the stage did not run.
    """
    from qlwr.experiments.extended import EXTENDED_FILE
    from qlwr.study.mechanism import MECHANISM_FILE
    from qlwr.study.sensitivity import SENSITIVITY_FILE

    folder = Path(folder)
    return {
        "mechanism": read_json(folder / MECHANISM_FILE),
        "sensitivity": read_json(folder / "sensitivity" / SENSITIVITY_FILE),
        "extended": read_json(folder / EXTENDED_FILE),
    }


def saved_report_context(folder: str | Path, sweep_id: str) -> dict[str, Any]:
    """The notes and run figures a reproduction gave its report, from its ``run.json``.

    ``qlwr report`` uses them to render the same report the reproduction wrote, and
    an export carries them so that its report is that one too.

    Returns
    -------
    dict
        ``notes`` (list of str) and ``figures`` (``{title: file name}`` of the figures
        drawn from the trained tables, in ``figures/``); empty without a ``run.json``
        of this sweep.
    """
    record = read_json(Path(folder) / RUN_FILE)
    if not isinstance(record, dict) or record.get("sweep_id") != sweep_id:
        return {"notes": [], "figures": {}}
    report = record.get("report") or {}
    return {"notes": list(report.get("notes", [])), "figures": dict(report.get("figures", {}))}


__all__ = ["RUN_FILE", "folder_results", "read_json", "saved_report_context"]
