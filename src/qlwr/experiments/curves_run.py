"""``qlwr curves``: the learning curves on their own, without the thesis' pipeline.

The same stage as ``qlwr reproduce --extended --curves``
(:func:`~qlwr.experiments.curves.curves_stage`) into a folder of its own:
``OUT/results.sqlite`` (the sweep ``curves``), ``OUT/runs/`` (one training run per
method and seed, with its snapshots), ``OUT/curves.json``, ``OUT/report.md`` and
``OUT/figures/learning_curves.png``.
Resumable with ``resume=True``: the runs continue from their checkpoints and the
sweep from its stored chunks.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from qlwr.experiments.curves import CurvesPlan, curves_section, curves_stage
from qlwr.experiments.protocol import ProtocolConfig

STORE_FILE = "results.sqlite"
REPORT_FILE = "report.md"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_curves(
    out: Path,
    cfg: ProtocolConfig,
    plan: CurvesPlan,
    cluster: str | None = None,
    resume: bool = False,
    command: Sequence[str] | str | None = None,
) -> Path:
    """Train, evaluate and report the learning curves into ``out``; the report's path.

    Raises
    ------
    ValueError
        ValueError
        If ``out`` already holds a store and ``resume`` is false.
    StoreError
        If the stored sweep's settings differ from these (before any training).
    """
    from qlwr._files import atomic_write_text
    from qlwr.experiments.reproduce import executor_for, refuse_without_resume
    from qlwr.sweeps.progress import ProgressPrinter
    from qlwr.sweeps.runner import code_version

    store_path = out / STORE_FILE
    refuse_without_resume(store_path, resume)
    out.mkdir(parents=True, exist_ok=True)
    with executor_for(cluster) as executor:
        result = curves_stage(
            store_path,
            cfg,
            plan,
            out / "runs",
            executor,
            code_version(),
            _log,
            ProgressPrinter(every_s=5.0, label="learning curves' runs"),
        )
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    figs: dict[str, str] = {}
    lines = ["# Learning curves at equal experience", ""]
    if command:
        shown = command if isinstance(command, str) else " ".join(command)
        lines += [f"Command: `{shown}`", ""]
    lines += [_protocol_line(cfg, plan, result), *curves_section(result, figs, fig_dir)]
    lines += [f"![{title}](figures/{name})" for title, name in figs.items()] + [""]
    report = out / REPORT_FILE
    atomic_write_text(report, "\n".join(lines))
    _log(f"curves: wall time {json.dumps(result['wall_seconds'])}")
    return report


def _protocol_line(cfg: ProtocolConfig, plan: CurvesPlan, result: dict[str, Any]) -> str:
    wall = result.get("wall_seconds", {})
    return (
        f"Preset `{cfg.preset}`, arena {cfg.arenas[0]}, seeds {', '.join(map(str, cfg.seeds))}; "
        f"budgets {', '.join(f'{b:,}' for b in plan.budgets)} env steps "
        f"(limits: {', '.join(f'{m} {n:,}' for m, n in sorted(plan.limits.items()))}); "
        f"{cfg.runs} first-collision runs per controller and seed, capped at "
        f"{cfg.max_steps:,} steps; one {cfg.recovery_steps:,}-step recovery run per seed. "
        f"Wall time: {wall.get('training', 0):,.0f} s training, "
        f"{wall.get('evaluation', 0):,.0f} s evaluation."
    )


__all__ = ["REPORT_FILE", "STORE_FILE", "run_curves"]
