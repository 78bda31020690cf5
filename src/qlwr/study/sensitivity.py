"""Sensitivity of the verdicts to each choice the configuration study made.

Each variant is the ``default`` preset with one group of settings put back to the
thesis' literal value (the step length, the turn angle, the noise, the front IR
fans, the reward schedule), plus the two presets themselves. For every variant we
train tables (several seeds, resumable run folders), then measure, in arena1:

* whether the behaviour does its task (:func:`qlwr.study.acceptance.measure`);
* whether LWR n = 2 beats the table to the first collision, in steps and in metres,
  as a restricted-mean difference over the same start poses with the training seed as
  the unit (:func:`qlwr.analysis.compare.compare`), Holm-corrected across variants.

``sensitivity.json`` keeps every number; :func:`sensitivity_lines` renders the
table for ``report.md``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.analysis.compare import compare
from qlwr.analysis.rules import ALPHA, MIN_SEEDS
from qlwr.analysis.samples import Sample
from qlwr.presets import Preset, load_preset
from qlwr.study.acceptance import AcceptanceBudget, measure

SENSITIVITY_FILE = "sensitivity.json"


def _with(base: Preset, name: str, **parts: Any) -> Preset:
    return replace(base, name=name, description=f"default with {name} as in the thesis", **parts)


def variants(default: Preset | None = None, literal: Preset | None = None) -> dict[str, Preset]:
    """``{name: preset}``: the default, each single reversion to the thesis, the thesis."""
    d = default or load_preset("default")
    lit = literal or load_preset("thesis-literal")
    r = d.robot
    out = {
        d.name: d,
        "5 mm steps": _with(d, "5 mm steps", robot=replace(r, control_period_s=0.05)),
        "3.8-degree turns": _with(
            d, "3.8-degree turns", robot=replace(r, turn_rad=lit.robot.turn_step_rad)
        ),
        "no noise": _with(
            d,
            "no noise",
            robot=replace(r, motion_noise=0.0, turn_noise_rad=0.0),
            sensors=replace(d.sensors, ir_noise=0.0),
        ),
        "thesis front fans": _with(
            d,
            "thesis front fans",
            sensors=replace(d.sensors, ir=lit.sensors.ir[:2] + d.sensors.ir[2:]),
        ),
        "thesis rewards": _with(
            d,
            "thesis rewards",
            qlearning=replace(d.qlearning, rewards=dict(lit.qlearning.rewards)),
        ),
        "thesis-literal": lit,
    }
    # A choice the base already shares with the thesis has no variant of its own.
    same = lambda p: {**p.to_dict(), "name": "", "description": ""}  # noqa: E731
    return {k: p for k, p in out.items() if k in (d.name, "thesis-literal") or same(p) != same(d)}


def measure_variant(runs: list[Any], budget: AcceptanceBudget) -> dict[str, Any]:
    """Acceptance and LWR-versus-table results of one variant's trained runs (arena1)."""
    accs = [measure(r, r.config.world(), budget) for r in runs]
    out: dict[str, Any] = {"seeds": len(accs), "accepted": all(a.accepted for a in accs)}
    for key in ("table", "lwr"):
        out[key] = {k: float(np.mean([getattr(a, key)[k] for a in accs])) for k in accs[0].table}
    for measure_name in ("steps", "metres"):
        lw = np.concatenate([getattr(a.lwr_runs, measure_name) for a in accs])
        tb = np.concatenate([getattr(a.table_runs, measure_name) for a in accs])
        c = compare(
            _sample("LWR n=2", [a.lwr_runs for a in accs], measure_name),
            _sample("Q-table", [a.table_runs for a in accs], measure_name),
            float(budget.max_steps) if measure_name == "steps" else None,
            measure_name,
            rng=0,
        )
        out[f"lwr_vs_table_{measure_name}"] = {
            "lwr_mean": float(lw.mean()),
            "table_mean": float(tb.mean()),
            "difference": c.estimate,
            "low": c.low,
            "high": c.high,
            "p_value": c.p_value,
            "seeds": c.seeds,
            "reason": c.reason,
        }
    return out


def _sample(label: str, per_seed: list[Any], measure_name: str) -> Sample:
    """First-collision runs of one controller, one entry per training seed."""
    seeds = {}
    for seed, runs in enumerate(per_seed):
        t = np.asarray(getattr(runs, measure_name), dtype=np.float64)
        seeds[seed] = (np.arange(len(t)), t, ~np.asarray(runs.censored, dtype=bool))
    cens = np.concatenate([np.asarray(r.censored, dtype=bool) for r in per_seed])
    return Sample(label, seeds, float(cens.mean()) if len(cens) else math.nan)


def lwr_wins(result: dict[str, Any], measure_name: str, p_adjusted: float | None = None) -> str:
    """The verdict on "LWR beats the table" for one variant, by the report's rules
    (:mod:`qlwr.analysis.compare`): the restricted-mean difference with the training
    seed as the unit, its p-value Holm-adjusted across the table's variants
    (``p_adjusted``, default the variant's own).

    Returns
    -------
    str
        ``"yes"``, ``"no (table better)"``, ``"not shown"`` (the interval includes no
        difference) or ``"not judged (REASON)"``.
    """
    r = result[f"lwr_vs_table_{measure_name}"]
    if "difference" not in r:
        # Measured before the seed-level rules: only the number of seeds can be judged.
        seeds = int(result.get("seeds", 0))
        if seeds < MIN_SEEDS:
            return f"not judged ({seeds} seeds; at least {MIN_SEEDS} needed)"
        return "not judged (no seed-level result recorded; measure again)"
    if r.get("reason"):
        return f"not judged ({r['reason']})"
    p = r["p_value"] if p_adjusted is None else p_adjusted
    if p < ALPHA:
        return "yes" if r["difference"] > 0 else "no (table better)"
    return "not shown"


def run_sensitivity(
    out_dir: Path,
    train_steps: int,
    seeds: tuple[int, ...] = (0, 1),
    workers: int | None = None,
    budget: AcceptanceBudget | None = None,
    names: list[str] | None = None,
    log: Callable[[str], None] = print,
    base: str | Preset | None = None,
) -> dict[str, Any]:
    """Train (or reuse) and measure every variant of ``base`` (default: the ``default``
    preset); write and return ``sensitivity.json``."""
    from qlwr._files import atomic_write_text
    from qlwr.learn.parallel import train_many
    from qlwr.learn.trainer import TrainConfig, load_run

    budget = budget or AcceptanceBudget()
    chosen = variants(load_preset(base))
    if names:
        unknown = sorted(set(names) - set(chosen))
        if unknown:
            raise ValueError(f"variants: unknown {unknown}; expected some of {list(chosen)}")
        chosen = {k: v for k, v in chosen.items() if k in names}
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / SENSITIVITY_FILE
    results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    for name, preset in chosen.items():
        key = {
            "train_steps": train_steps,
            "seeds": list(seeds),
            "budget": vars(budget),
            "preset": preset.to_dict(),
        }
        if name in results and results[name].get("key") == key:
            log(f"sensitivity: {name}: already measured")
            continue
        folder = out_dir / "runs" / name.replace(" ", "-")
        configs = [
            TrainConfig.from_preset(preset, arena="arena1", steps=train_steps, seed=s)
            for s in seeds
        ]
        log(f"sensitivity: {name}: training {len(seeds)} seeds x {train_steps:,} updates ...")
        train_many(configs, folder, resume=True, workers=workers)
        runs = [load_run(folder / c.run_name) for c in configs]
        log(f"sensitivity: {name}: measuring ...")
        results[name] = {"key": key, "preset": preset.to_dict(), **measure_variant(runs, budget)}
        # What resumes the study: written whole or not at all.
        atomic_write_text(path, json.dumps(results, indent=1) + "\n")
    return results


def _interval_text(r: dict[str, Any], unit: str) -> str:
    if "difference" not in r or not math.isfinite(r["difference"]):
        return ""
    return (
        f" ({r['difference']:+,.1f}{unit}, 95% CI {r['low']:+,.1f} to {r['high']:+,.1f}, "
        f"{r['seeds']} seeds)"
    )


def sensitivity_lines(results: dict[str, Any]) -> list[str]:
    """The Markdown table of the report's sensitivity section: the verdicts are
    Holm-corrected across the variants, per measure."""

    def pct(x: float) -> str:
        return f"{x:.0%}" if math.isfinite(x) else "n/a"

    lines = [
        "| variant | accepted | LWR coverage / stuck | table coverage / stuck | stalled "
        "(table, LWR) | first collision, steps: LWR vs table | metres: LWR vs table "
        "| LWR beats table: steps | metres |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    adjusted = {}
    for measure_name in ("steps", "metres"):
        judged = [
            (name, r[f"lwr_vs_table_{measure_name}"]["p_value"])
            for name, r in results.items()
            if "difference" in r[f"lwr_vs_table_{measure_name}"]
            and not r[f"lwr_vs_table_{measure_name}"].get("reason")
        ]
        if judged:
            from statsmodels.stats.multitest import multipletests

            p = multipletests([x for _, x in judged], method="holm")[1]
            adjusted[measure_name] = {n: float(q) for (n, _), q in zip(judged, p, strict=True)}
    for name, r in results.items():
        s, m = r["lwr_vs_table_steps"], r["lwr_vs_table_metres"]
        lines.append(
            f"| {name} | {'yes' if r['accepted'] else 'no'} | "
            f"{pct(r['lwr']['coverage'])} / {pct(r['lwr']['stuck_fraction'])} | "
            f"{pct(r['table']['coverage'])} / {pct(r['table']['stuck_fraction'])} | "
            f"{pct(r['table']['stalled_fraction'])}, {pct(r['lwr']['stalled_fraction'])} | "
            f"{s['lwr_mean']:,.0f} vs {s['table_mean']:,.0f}{_interval_text(s, '')} | "
            f"{m['lwr_mean']:.1f} vs {m['table_mean']:.1f}{_interval_text(m, ' m')} | "
            f"{lwr_wins(r, 'steps', adjusted.get('steps', {}).get(name))} | "
            f"{lwr_wins(r, 'metres', adjusted.get('metres', {}).get(name))} |"
        )
    return lines
