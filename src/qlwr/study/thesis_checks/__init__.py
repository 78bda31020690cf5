"""The thesis' experiments the reproduction lacked, one short study each.

=================  =======  ==================================================
name               section  what it tests
=================  =======  ==================================================
``backup``         4.1      a negative back-up reward: fast early, worse late
``side-ir``        3.2      the side IR sensors reduce the Q-values' chattering
``oversized-nn``   5.4      a network with more weights than samples fits them
                            but does not control
``other-arenas``   4.6      arena1's tables against arena2's and arena3's own
``corner-angles``  5.6      acute corners collect more collisions than obtuse
=================  =======  ==================================================

Each study is a :class:`~qlwr.study.thesis_checks._study.Study` in its own module
(:data:`STUDIES`); :func:`run_studies` trains the tables they share once
(:mod:`~qlwr.study.thesis_checks._tables`), runs each study and writes
``OUT/<name>.json``; :func:`summary_lines` renders their verdicts. The training seed
is the unit of replication throughout, and every verdict comes from
:func:`qlwr.analysis.verdicts.judge` with its reason and interval.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from qlwr._files import atomic_write_text
from qlwr.study.thesis_checks import backup, corner_angles, other_arenas, oversized_nn, side_ir
from qlwr.study.thesis_checks._budget import TINY, CheckBudget
from qlwr.study.thesis_checks._study import Context, Study

STUDIES: dict[str, Study] = {
    m.STUDY.name: m.STUDY for m in (backup, side_ir, oversized_nn, other_arenas, corner_angles)
}
"""The studies by name, in the order of ``docs/thesis-checks.md``."""

SUMMARY_FILE = "thesis-checks.md"


def result_path(out: Path, name: str) -> Path:
    """Where study ``name`` keeps its result."""
    return Path(out) / f"{name}.json"


def run_studies(
    out: Path,
    names: Sequence[str] | None = None,
    budget: CheckBudget | None = None,
    log: Callable[[str], None] = print,
    command: str = "",
) -> dict[str, dict[str, Any]]:
    """Run (or reuse) the named studies (default: all); write and return their results.

    A study whose ``OUT/<name>.json`` was measured with the same budget is not run
    again; the tables and runs it needs are reused from ``OUT/runs`` and ``OUT/evals``.
    """
    budget = budget or CheckBudget()
    chosen = list(STUDIES) if not names else list(names)
    unknown = [n for n in chosen if n not in STUDIES]
    if unknown:
        raise ValueError(f"study: unknown {unknown}; expected some of {list(STUDIES)}")
    ctx = Context(Path(out), budget, log)
    ctx.out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in chosen:
        path = result_path(ctx.out, name)
        if path.exists():
            old = json.loads(path.read_text())
            if old.get("budget") == budget.to_dict():
                log(f"thesis checks: {name}: already measured")
                results[name] = old
                continue
        study = STUDIES[name]
        log(f"thesis checks: {name} (thesis {study.section}) ...")
        t0 = time.perf_counter()
        got = study.run(ctx)
        results[name] = {
            "study": name,
            "section": study.section,
            "statement": study.statement,
            "hypothesis": study.hypothesis,
            "budget": budget.to_dict(),
            "command": command or f"qlwr study {name} --out {out}",
            "seconds": round(time.perf_counter() - t0, 1),
            **got,
        }
        atomic_write_text(path, json.dumps(results[name], indent=1, default=_plain) + "\n")
        log(f"thesis checks: {name}: {got['verdict']} ({got['reason']})")
    return results


def _plain(x: Any) -> Any:
    if hasattr(x, "item"):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


def _num(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:+,.0f}" if abs(x) >= 100 else f"{x:+.3g}"


def member_text(m: dict[str, Any]) -> str:
    """One member of a verdict: the claim, the estimate and its interval."""
    if m["estimate"] is None:
        return f"{m['claim']}: not judged ({m['reason']})"
    level = f"{m['level']:.1%}".replace(".0%", "%")
    text = (
        f"{m['claim']}: {m['a']}{' - ' + m['b'] if m['b'] else ''} {_num(m['estimate'])} "
        f"({level} CI {_num(m['low'])} to {_num(m['high'])}, {m['seeds']} seeds)"
    )
    if m.get("reason"):
        text += f"; not judged: {m['reason']}"
    return text


def summary_lines(results: dict[str, dict[str, Any]]) -> list[str]:
    """The Markdown table of the studies' verdicts (for ``report.md`` or the docs)."""
    lines = [
        "| study | thesis | verdict | reason | measured |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, r in results.items():
        members = "; ".join(member_text(m) for m in r["members"])
        study = STUDIES.get(name)
        warned = study.warnings(r) if study is not None and study.warnings is not None else []
        verdict = r["verdict"] + "".join(f" (**{w}**)" for w in warned)
        lines.append(f"| {name} | {r['section']} | {verdict} | {r['reason']} | {members} |")
    return lines


def load_results(out: Path) -> dict[str, dict[str, Any]]:
    """The studies' results found in ``out`` (in :data:`STUDIES` order)."""
    found = {}
    for name in STUDIES:
        p = result_path(Path(out), name)
        if p.exists():
            found[name] = json.loads(p.read_text())
    return found


__all__ = [
    "STUDIES",
    "TINY",
    "CheckBudget",
    "Context",
    "Study",
    "load_results",
    "run_studies",
    "summary_lines",
]
