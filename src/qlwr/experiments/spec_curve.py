"""A specification curve: the thesis' comparison, LWR n = 2 minus the Q-table, under each
of several specifications (choices the thesis leaves open made one way or another),
as Simonsohn, Simmons and Nelson propose; the robustness addendum of
``docs/preregistration-robustness.md``.

A curve file (TOML) names the stores that hold each specification's runs::

    name = "robustness"
    cap = 100_000                 # the runs' step cap (the restriction time)
    reference = "reference"       # the specification the others change one choice of
    arenas = ["arena1", "arena2", "arena3"]   # default arenas, first the training one

    [[specs]]
    name = "reference"
    choice = "reference"          # the choice it changes ("reference" for none)
    value = "as primary-200M"     # what the choice is made to
    store = "eval/results.sqlite" # relative to this file
    cell = "primary-200M"         # the design cell whose conditions are read
    input_map = "log"             # optional: LWR on this scale of the readings
    arenas = ["arena1-quad", "arena2-quad", "arena3-quad"]   # optional
    hypothesis = "R2"             # optional: R2 (a metric) or R3 (evaluation noise)

:func:`load_curve` checks the file; :func:`measure_curve` compares, per specification
and arena position, LWR (k = 10, 1/d^2, degree 0) with the table of the same tables,
with stalls scored from their onset (the primary scoring) and as censored (today's),
seed-clustered intervals; a specification whose store or cell is missing, or whose
onsets were not recorded, is "not evaluated yet" or "not judged" with the reason.
:func:`write_curve` writes ``curve.md``, ``curve.json`` and ``curve.png``.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from qlwr.analysis.compare import Comparison, compare, gain_contrasts
from qlwr.analysis.samples import sample_of
from qlwr.analysis.verdicts import holm_levels

AHEAD, BEHIND, LEVEL, NOT_JUDGED, NOT_EVALUATED = (
    "ahead",
    "behind",
    "level",
    "not judged",
    "not evaluated yet",
)
SCORINGS = ("onset", "censored")
"""The scorings of a stalled run: a failure at its onset (primary), or censored."""
HYPOTHESES = ("R2", "R3")
RNG_SEED = 0
CURVE_FILES = ("curve.md", "curve.json", "curve.png")
"""What :func:`write_curve` writes into its folder."""


class CurveError(ValueError):
    """A curve file that cannot be read; the message names the file and the field."""


@dataclass(frozen=True)
class Spec:
    """One specification of the curve."""

    name: str
    choice: str
    value: str
    store: Path
    cell: str
    arenas: tuple[str, ...]
    input_map: str | None = None
    hypothesis: str | None = None
    store_text: str = ""
    """The store as the curve file names it (relative to the file)."""


@dataclass(frozen=True)
class Curve:
    """A parsed curve file."""

    path: Path
    name: str
    cap: int
    reference: str
    specs: tuple[Spec, ...]

    def spec(self, name: str) -> Spec:
        """The specification called ``name``."""
        return next(s for s in self.specs if s.name == name)


@dataclass
class Point:
    """One specification in one arena position, under one scoring."""

    spec: str
    arena: str
    position: int
    scoring: str
    verdict: str
    reason: str = ""
    estimate: float = math.nan
    low: float = math.nan
    high: float = math.nan
    rmst_lwr: float = math.nan
    rmst_table: float = math.nan
    seeds: int = 0
    stalled_lwr: float = math.nan
    stalled_table: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """The point's fields."""
        return dict(vars(self))


@dataclass
class CurveResult:
    """What :func:`measure_curve` found."""

    curve: Curve
    points: list[Point] = field(default_factory=list)
    hypotheses: list[dict[str, Any]] = field(default_factory=list)

    def at(self, spec: str, position: int, scoring: str = "onset") -> Point:
        """The point of ``spec`` in arena position ``position`` under ``scoring``."""
        return next(
            p
            for p in self.points
            if p.spec == spec and p.position == position and p.scoring == scoring
        )


# --------------------------------------------------------------------------- the file
_TOP = ("name", "cap", "reference", "arenas", "specs")
_SPEC_REQUIRED = ("name", "choice", "value", "store", "cell")
_SPEC_OPTIONAL = ("input_map", "arenas", "hypothesis")


def load_curve(path: str | Path) -> Curve:
    """Read and check a curve file (see the module docstring).

    Raises
    ------
    CurveError
        For a missing file, bad TOML, a missing or unknown key or a value of the wrong
        kind; one line naming the file and the field. Stores are not opened here: a
        store not written yet is a specification not evaluated yet.
    """
    path = Path(path)

    def fail(where: str, problem: str) -> CurveError:
        return CurveError(f"{path}: {where}: {problem}")

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise CurveError(f"{path}: cannot read the curve file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CurveError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - set(_TOP))
    if unknown:
        raise fail(unknown[0], f"unknown key; expected some of {', '.join(_TOP)}")
    for key in _TOP:
        if key not in data:
            raise fail(key, "missing")
    cap = data["cap"]
    if not (isinstance(cap, int) and not isinstance(cap, bool) and cap >= 1):
        raise fail("cap", f"expected an integer >= 1 (the runs' step cap), got {cap!r}")
    arenas = _names(data["arenas"], "arenas", fail)
    specs_raw = data["specs"]
    if not (isinstance(specs_raw, list) and specs_raw):
        raise fail("specs", "expected one or more [[specs]] tables")
    specs: list[Spec] = []
    for i, s in enumerate(specs_raw):
        where = f"specs[{i}]"
        if not isinstance(s, dict):
            raise fail(where, "expected a table ([[specs]])")
        extra = sorted(set(s) - set(_SPEC_REQUIRED) - set(_SPEC_OPTIONAL))
        if extra:
            raise fail(f"{where}.{extra[0]}", "unknown key")
        for key in _SPEC_REQUIRED:
            if key not in s:
                raise fail(f"{where}.{key}", "missing")
            if not (isinstance(s[key], str) and s[key]):
                raise fail(f"{where}.{key}", f"expected a non-empty string, got {s[key]!r}")
        if any(p.name == s["name"] for p in specs):
            raise fail(f"{where}.name", f"duplicate specification {s['name']!r}")
        own = _names(s["arenas"], f"{where}.arenas", fail) if "arenas" in s else arenas
        if len(own) != len(arenas):
            raise fail(f"{where}.arenas", f"expected {len(arenas)} arenas, one per position")
        imap = s.get("input_map")
        if imap is not None:
            from qlwr.control.input_maps import INPUT_MAPS

            if imap not in INPUT_MAPS[1:]:
                raise fail(
                    f"{where}.input_map",
                    f"expected one of {', '.join(INPUT_MAPS[1:])}, got {imap!r}",
                )
        hyp = s.get("hypothesis")
        if hyp is not None and hyp not in HYPOTHESES:
            raise fail(
                f"{where}.hypothesis", f"expected one of {', '.join(HYPOTHESES)}, got {hyp!r}"
            )
        specs.append(
            Spec(
                s["name"],
                s["choice"],
                s["value"],
                (path.parent / s["store"]).resolve(),
                s["cell"],
                own,
                imap,
                hyp,
                s["store"],
            )
        )
    ref = data["reference"]
    if not any(s.name == ref for s in specs):
        raise fail("reference", f"expected the name of a specification, got {ref!r}")
    name = data["name"]
    if not (isinstance(name, str) and name):
        raise fail("name", f"expected a non-empty string, got {name!r}")
    return Curve(path, name, cap, ref, tuple(specs))


def _names(value: Any, where: str, fail) -> tuple[str, ...]:
    if not (isinstance(value, list) and value and all(isinstance(v, str) and v for v in value)):
        raise fail(where, f"expected a non-empty list of arena names, got {value!r}")
    return tuple(value)


# --------------------------------------------------------------------------- measuring
def _groups(store: Path, cache: dict[Path, Any]) -> tuple[list, dict] | None:
    """The store's condition groups and its design record (cached), or None when there
    is no store yet."""
    if store not in cache:
        if not store.exists():
            cache[store] = None
        else:
            from qlwr.experiments.results import load_groups
            from qlwr.sweeps.store import ResultsStore

            with ResultsStore(store, readonly=True) as st:
                config = st.sweep("reproduce")["config"]
                design = config.get("design") if isinstance(config, dict) else None
                cache[store] = (
                    load_groups(st, "reproduce"),
                    design if isinstance(design, dict) else {},
                )
    return cache[store]


def _incomplete(design: dict, spec: Spec, *groups) -> str | None:
    """Why a cell's runs cannot be read as its result yet: a seed of the cell, or a run
    of the design's per table, not stored (a cell is read only once it is complete)."""
    cells = design.get("cells", {})
    runs = design.get("shared", {}).get("runs")
    if spec.cell not in cells or runs is None:
        return None  # not a design's store: take the runs as they are
    want = set(cells[spec.cell].get("seeds", []))
    for g in groups:
        have = {s for s, r in g.seeds.items() if len(r.steps) == runs}
        if have != want:
            return (
                f"the evaluation of cell {spec.cell!r} is not complete "
                f"({len(have)} of {len(want)} seeds with all {runs} runs)"
            )
    return None


def _pair(groups: list, spec: Spec, arena: str, train_arena: str, input_map: str | None):
    """The LWR and table groups of ``spec`` in ``arena`` (either may be None)."""
    from qlwr.experiments.results import table_and_lwr

    mine = [g for g in groups if g.params.get("cell") == spec.cell]
    table, lwr = table_and_lwr(mine, arena, train_arena, input_map)
    return lwr, table


def _stall_share(group, onset: bool) -> float:
    """Share of the group's runs that stalled (recorded onset, or the stall rule)."""
    if onset:
        vals = [np.asarray(r.stall_onset) > 0 for r in group.seeds.values()]
        return float(np.concatenate(vals).mean()) if vals else math.nan
    return group.stalled_fraction()


def _verdict(c: Comparison) -> str:
    if c.reason is not None:
        return NOT_JUDGED
    if c.low > 0:
        return AHEAD
    if c.high < 0:
        return BEHIND
    return LEVEL


def _samples(spec: Spec, position: int, scoring: str, cache, input_map="spec"):
    """``(lwr sample, table sample, lwr group, table group)`` or a reason string."""
    found = _groups(spec.store, cache)
    if found is None:
        return f"no store {spec.store_text or spec.store} yet"
    groups, design = found
    arena = spec.arenas[position]
    imap = spec.input_map if input_map == "spec" else input_map
    lwr, table = _pair(groups, spec, arena, spec.arenas[0], imap)
    if lwr is None or table is None:
        return f"cell {spec.cell!r} has no {'LWR' if lwr is None else 'table'} runs in {arena}"
    unfinished = _incomplete(design, spec, lwr, table)
    if unfinished is not None:
        return unfinished
    try:
        a = sample_of(lwr, stalls_from_onset=scoring == "onset")
        b = sample_of(table, stalls_from_onset=scoring == "onset")
    except ValueError as exc:
        return str(exc)
    return a, b, lwr, table


def measure_curve(curve: Curve) -> CurveResult:
    """Every specification in every arena position under both scorings, and the
    hypotheses R2 and R3 of the addendum.

    Returns
    -------
    CurveResult
    """
    cache: dict[Path, Any] = {}
    out = CurveResult(curve)
    for spec in curve.specs:
        for pos, arena in enumerate(spec.arenas):
            for scoring in SCORINGS:
                got = _samples(spec, pos, scoring, cache)
                if isinstance(got, str):
                    verdict = (
                        NOT_EVALUATED
                        if got.startswith(("no store", "cell ", "the evaluation"))
                        else NOT_JUDGED
                    )
                    out.points.append(Point(spec.name, arena, pos, scoring, verdict, got))
                    continue
                a, b, lwr, table = got
                try:
                    c = compare(a, b, float(curve.cap), rng=RNG_SEED, cox=False)
                except ValueError as exc:  # a cell part way through its evaluation
                    reason = f"its runs are not all stored yet ({exc})"
                    out.points.append(Point(spec.name, arena, pos, scoring, NOT_EVALUATED, reason))
                    continue
                out.points.append(
                    Point(
                        spec.name,
                        arena,
                        pos,
                        scoring,
                        _verdict(c),
                        c.reason or "",
                        c.estimate,
                        c.low,
                        c.high,
                        c.rmst_a,
                        c.rmst_b,
                        c.seeds,
                        _stall_share(lwr, scoring == "onset"),
                        _stall_share(table, scoring == "onset"),
                    )
                )
    out.hypotheses = _hypotheses(curve, cache)
    return out


def _hypotheses(curve: Curve, cache) -> list[dict[str, Any]]:
    """R2 (a metric against counts, paired) and R3 (evaluation without noise against
    the reference, a contrast of the gains) in the first arena, stalls from onset."""
    ref = curve.spec(curve.reference)
    rows: list[dict[str, Any]] = []
    r2: list[tuple[Spec, Comparison]] = []
    for spec in curve.specs:
        if spec.hypothesis == "R2":
            mapped = _samples(spec, 0, "onset", cache)
            counts = _samples(spec, 0, "onset", cache, input_map=None)
            if isinstance(mapped, str) or isinstance(counts, str):
                reason = mapped if isinstance(mapped, str) else counts
                rows.append(_hyp_row("R2", spec, None, NOT_EVALUATED, reason))
                continue
            try:
                c = compare(mapped[0], counts[0], float(curve.cap), rng=RNG_SEED, cox=False)
            except ValueError as exc:
                rows.append(_hyp_row("R2", spec, None, NOT_EVALUATED, str(exc)))
                continue
            r2.append((spec, c))
        elif spec.hypothesis == "R3":
            quiet = _samples(spec, 0, "onset", cache)
            base = _samples(ref, 0, "onset", cache)
            if isinstance(quiet, str) or isinstance(base, str):
                reason = quiet if isinstance(quiet, str) else base
                rows.append(_hyp_row("R3", spec, None, NOT_EVALUATED, reason))
                continue
            try:
                (c,) = gain_contrasts(
                    {"quiet": quiet[:2], "ref": base[:2]},
                    {"R3": {"quiet": 1.0, "ref": -1.0}},
                    float(curve.cap),
                    rng=RNG_SEED,
                )
            except ValueError as exc:
                rows.append(_hyp_row("R3", spec, None, NOT_EVALUATED, str(exc)))
                continue
            rows.append(_hyp_row("R3", spec, c, _hyp_verdict(c, c.low, c.high), c.reason or ""))
    if r2:
        levels, _ = holm_levels([c.p() for _, c in r2])
        for (spec, c), level in zip(r2, levels, strict=True):
            lo, hi = c.interval(level)
            row = _hyp_row("R2", spec, c, _hyp_verdict(c, lo, hi), c.reason or "")
            row.update(low=lo, high=hi, level=level)
            rows.append(row)
    return rows


def _hyp_verdict(c: Comparison, lo: float, hi: float) -> str:
    if c.reason is not None:
        return NOT_JUDGED
    if lo > 0:
        return "reproduced"
    if hi < 0:
        return "contradicted"
    return "not shown"


def _hyp_row(name: str, spec: Spec, c: Comparison | None, verdict: str, reason: str) -> dict:
    row: dict[str, Any] = {"hypothesis": name, "spec": spec.name, "verdict": verdict}
    if reason:
        row["reason"] = reason
    if c is not None:
        row.update(estimate=c.estimate, low=c.low, high=c.high, seeds=c.seeds, level=0.95)
    return row


# --------------------------------------------------------------------------- summary
def summary(result: CurveResult, scoring: str = "onset") -> dict[str, Any]:
    """Per arena position: how many specifications have LWR ahead, behind, level, not
    judged or not evaluated; and the choices that decide the sign (an alternative that
    turns the reference's "behind" into "ahead" or the other way round) or move it
    (between a sign and "level")."""
    curve = result.curve
    out: dict[str, Any] = {"scoring": scoring, "positions": []}
    for pos in range(len(curve.specs[0].arenas)):
        points = [p for p in result.points if p.position == pos and p.scoring == scoring]
        counts = {
            v: sum(p.verdict == v for p in points)
            for v in (AHEAD, BEHIND, LEVEL, NOT_JUDGED, NOT_EVALUATED)
        }
        ref = result.at(curve.reference, pos, scoring).verdict
        decides, moves = [], []
        for p in points:
            spec = curve.spec(p.spec)
            if spec.name == curve.reference or p.verdict not in (AHEAD, BEHIND, LEVEL):
                continue
            if {p.verdict, ref} == {AHEAD, BEHIND}:
                decides.append(f"{spec.choice}: {spec.value}")
            elif p.verdict != ref and ref in (AHEAD, BEHIND, LEVEL):
                moves.append(f"{spec.choice}: {spec.value} ({ref} -> {p.verdict})")
        out["positions"].append(
            {
                "position": pos + 1,
                "reference": ref,
                "counts": counts,
                "decides": decides,
                "moves": moves,
            }
        )
    return out


# --------------------------------------------------------------------------- writing
def _fmt(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:+,.0f}"


def _pct(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}%"


def curve_markdown(result: CurveResult) -> str:
    """The curve as a report: per arena position the specifications sorted by estimate,
    under both scorings, the summary and the hypotheses."""
    curve = result.curve
    lines = [
        f"# Specification curve: {curve.name}",
        "",
        "LWR n = 2 (k = 10, weights 1/d^2, degree 0) minus the greedy Q-table, in restricted "
        f"mean steps to the first failure (tau = {curve.cap:,}), the same tables and start "
        "poses for both, 95% intervals from the training seeds (docs/preregistration-"
        "robustness.md). A stalled run (2,000 steps within 0.17 m) fails at its onset in "
        "the primary scoring and is censored in today's. Each specification changes one "
        f"choice of `{curve.reference}`.",
        "",
    ]
    for scoring in SCORINGS:
        title = "stalls from their onset (primary)" if scoring == "onset" else "stalls censored"
        s = summary(result, scoring)
        lines += [f"## Summary, {title}", ""]
        for row in s["positions"]:
            c = row["counts"]
            lines.append(
                f"- Arena {row['position']}: LWR ahead in {c[AHEAD]}, behind in {c[BEHIND]}, "
                f"level in {c[LEVEL]} specifications; not judged {c[NOT_JUDGED]}, not "
                f"evaluated yet {c[NOT_EVALUATED]}. Reference: {row['reference']}. Choices "
                f"that decide the sign: {'; '.join(row['decides']) or 'none'}. Choices that "
                f"move it: {'; '.join(row['moves']) or 'none'}."
            )
        lines.append("")
    for scoring in SCORINGS:
        title = "stalls from their onset" if scoring == "onset" else "stalls censored"
        for pos in range(len(curve.specs[0].arenas)):
            pts = [p for p in result.points if p.position == pos and p.scoring == scoring]
            pts.sort(key=lambda p: (math.isnan(p.estimate), p.estimate))
            lines += [
                f"## Arena {pos + 1}, {title}",
                "",
                "| specification | choice | value | arena | LWR - table | 95% CI | verdict "
                "| seeds | stalled LWR / table |",
                "| --- | --- | --- | --- | ---: | --- | --- | ---: | --- |",
            ]
            for p in pts:
                spec = curve.spec(p.spec)
                ci = "-" if math.isnan(p.low) else f"{_fmt(p.low)} to {_fmt(p.high)}"
                verdict = p.verdict + (f" ({p.reason})" if p.reason else "")
                stalled = f"{_pct(p.stalled_lwr)} / {_pct(p.stalled_table)}"
                lines.append(
                    f"| {p.spec} | {spec.choice} | {spec.value} | {p.arena} "
                    f"| {_fmt(p.estimate)} | {ci} | {verdict} | {p.seeds} | {stalled} |"
                )
            lines.append("")
    lines += ["## Hypotheses R2 and R3 (arena 1, stalls from their onset)", ""]
    if not result.hypotheses:
        lines.append("No specification of the curve tests them.")
    for h in result.hypotheses:
        if "estimate" in h:
            lines.append(
                f"- {h['hypothesis']} ({h['spec']}): {h['verdict']}, {_fmt(h['estimate'])} steps "
                f"({100 * h['level']:.1f}% CI {_fmt(h['low'])} to {_fmt(h['high'])}, "
                f"{h['seeds']} seeds){'; ' + h['reason'] if h.get('reason') else ''}."
            )
        else:
            lines.append(
                f"- {h['hypothesis']} ({h['spec']}): {h['verdict']}: {h.get('reason', '')}."
            )
    lines += [
        "",
        "R2: the LWR controller with the specification's metric minus LWR in counts, on the "
        "same tables and poses (Holm across the metrics). R3: the gain without evaluation "
        "noise minus the reference's gain, each cell's seeds resampled on their own (the "
        "tables are the same, so the interval is conservative).",
        "",
    ]
    return "\n".join(lines)


def plot_curve(result: CurveResult, path: Path, scoring: str = "onset") -> Path:
    """The specification-curve plot: per arena position, the estimates and intervals
    sorted, coloured by verdict, and under them which choice each specification
    changes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = result.curve
    n_pos = len(curve.specs[0].arenas)
    choices = list(dict.fromkeys(s.choice for s in curve.specs))
    colours = {AHEAD: "#2a7f3f", BEHIND: "#b2182b", LEVEL: "#555555", NOT_JUDGED: "#d9a21b"}
    fig, axes = plt.subplots(
        2,
        n_pos,
        figsize=(4.2 * n_pos, 6.2),
        gridspec_kw={"height_ratios": [3, 1.6]},
        squeeze=False,
    )
    for pos in range(n_pos):
        pts = [
            p
            for p in result.points
            if p.position == pos and p.scoring == scoring and not math.isnan(p.estimate)
        ]
        pts.sort(key=lambda p: p.estimate)
        top, bottom = axes[0][pos], axes[1][pos]
        xs = np.arange(len(pts))
        for x, p in zip(xs, pts, strict=True):
            col = colours.get(p.verdict, "#999999")
            top.errorbar(
                x,
                p.estimate,
                yerr=[[p.estimate - p.low], [p.high - p.estimate]],
                fmt="o",
                color=col,
                capsize=3,
            )
            bottom.scatter(x, choices.index(curve.spec(p.spec).choice), marker="s", color=col, s=40)
        top.axhline(0.0, color="black", lw=0.8)
        top.set_title(f"arena {pos + 1}")
        top.set_xticks(xs)
        top.set_xticklabels([])
        top.set_xlim(-0.6, max(len(pts), 1) - 0.4)
        if pos == 0:
            top.set_ylabel("LWR - table (steps, 95% CI)")
        bottom.set_yticks(range(len(choices)))
        bottom.set_yticklabels(choices if pos == 0 else [], fontsize=8)
        bottom.set_ylim(len(choices) - 0.5, -0.5)
        bottom.set_xlim(-0.6, max(len(pts), 1) - 0.4)
        bottom.set_xticks(xs)
        bottom.set_xticklabels([curve.spec(p.spec).value for p in pts], rotation=90, fontsize=7)
        bottom.grid(axis="y", color="#dddddd")
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=v) for v, c in colours.items()]
    title = "stalls scored from their onset" if scoring == "onset" else "stalls censored"
    fig.suptitle(f"{curve.name}: LWR n = 2 minus the Q-table, {title}", x=0.01, y=0.99, ha="left")
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.01, 0.955),
        ncol=4,
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.91))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_curve(result: CurveResult, out: str | Path) -> Path:
    """Write ``curve.md``, ``curve.json`` and ``curve.png`` into ``out``; the report.

    Raises
    ------
    ValueError
        Before writing, if ``out`` is a folder of another command (it holds a
        ``run.json`` or a results store), or holds the curve file or a store read.
    """
    from qlwr._files import atomic_write_text

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: an existing file, not a folder (nothing was written)")
    for other in ("run.json", "results.sqlite"):
        if (out / other).exists():
            raise ValueError(
                f"--out {out}: holds {other}, the folder of another command; expected a "
                "folder of its own for the curve (nothing was written)"
            )
    inputs = [result.curve.path.resolve(), *(s.store for s in result.curve.specs)]
    for name in CURVE_FILES:
        if (out / name).resolve() in inputs:
            raise ValueError(f"--out {out}: {name} is an input of the curve (nothing was written)")
    out.mkdir(parents=True, exist_ok=True)
    data = {
        "format": "qlwr specification curve",
        "name": result.curve.name,
        "cap": result.curve.cap,
        "reference": result.curve.reference,
        "points": [p.to_dict() for p in result.points],
        "summary": {s: summary(result, s) for s in SCORINGS},
        "hypotheses": result.hypotheses,
    }
    text = json.dumps(_plain(data), indent=1, allow_nan=False)
    atomic_write_text(out / "curve.json", text + "\n")
    plot_curve(result, out / "curve.png")
    report = out / "curve.md"
    atomic_write_text(report, curve_markdown(result))
    return report


def _plain(value: Any) -> Any:
    """``value`` with NaN as None and numpy scalars as Python ones (strict JSON)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


__all__ = [
    "Curve",
    "CurveError",
    "CurveResult",
    "Point",
    "Spec",
    "curve_markdown",
    "load_curve",
    "measure_curve",
    "plot_curve",
    "summary",
    "write_curve",
]
