"""One function per figure of the report (thesis numbering in the names)."""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.analysis import stats
from qlwr.analysis.plotting import (
    ZORDER_DATA,
    draw_arena,
)
from qlwr.analysis.plotting import pyplot as _plt
from qlwr.experiments.results import ConditionGroup, find


def _legend(ax: Any, **kwargs: Any) -> None:
    """A legend of the axes' labelled artists, or none when nothing is labelled (as
    when a sweep holds no runs of a kind), without matplotlib's warning."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kwargs)


def _say_left_out(ax: Any, left_out: Sequence[str]) -> None:
    """Name, inside the axes, the series a figure could not draw and why (a sweep
    stopped part-way holds conditions without runs), or that it drew nothing."""
    if not left_out:
        return
    drawn = bool(ax.lines or ax.collections or ax.patches)
    text = textwrap.fill("not drawn: " + "; ".join(left_out), 70 if drawn else 50)
    if not drawn:
        text = "nothing to draw yet\n" + text
    ax.text(
        0.5 if not drawn else 0.01,
        0.5 if not drawn else 0.01,
        text,
        transform=ax.transAxes,
        ha="center" if not drawn else "left",
        va="center" if not drawn else "bottom",
        fontsize=9 if not drawn else 6,
        color="0.25",
    )


def _log_scale(ax: Any, axis: str, positive: Sequence[float]) -> None:
    """A log scale on ``axis`` ("x" or "y") when the data drawn has a positive value;
    otherwise the linear axis stays (matplotlib cannot log-scale nothing)."""
    if any(np.isfinite(v) and v > 0 for v in positive):
        (ax.set_xscale if axis == "x" else ax.set_yscale)("log")


def fig_arenas(arenas: Sequence, path: os.PathLike) -> Path:
    """Figs 4-1, 4-6, 4-7: the arenas."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(arenas), figsize=(4.2 * len(arenas), 4.4))
    for ax, arena in zip(np.atleast_1d(axes), arenas, strict=True):
        draw_arena(ax, arena)
        ax.set_title(f"{arena.name} ({arena.n_segments} segments)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_coverage(arena, counts: np.ndarray, extent, path: os.PathLike, title: str) -> Path:
    """Fig. 4-2: where the robot went, as visit counts on a grid."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.4, 5))
    draw_arena(ax, arena)
    shown = np.ma.masked_where(counts <= 0, np.log10(np.maximum(counts, 1)))
    im = ax.imshow(
        shown,
        origin="lower",
        extent=tuple(extent),
        cmap="viridis",
        zorder=ZORDER_DATA,
        interpolation="nearest",
    )
    fig.colorbar(im, ax=ax, label="log10 visits", shrink=0.8)
    ax.set_title(textwrap.fill(title, 48), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _mean_ci(group: ConditionGroup, rng) -> tuple[float, float, float]:
    by_seed = [s for s in group.steps_by_seed() if len(s)]
    if not by_seed:
        return np.nan, np.nan, np.nan
    if len(by_seed) == 1:
        return stats.bootstrap_ci_flat(by_seed[0], n_boot=1000, rng=rng)
    return stats.bootstrap_ci(by_seed, n_boot=1000, rng=rng)


def _why_not(g: ConditionGroup, mean: float) -> str:
    """Why a group's mean is not on a log axis: it has no runs, or it is 0."""
    return f"{g.label} (no runs)" if not np.isfinite(mean) else f"{g.label} (mean {mean:g} steps)"


def fig_power(
    groups: list[ConditionGroup], arena: str, train_arena: str, path: os.PathLike
) -> Path:
    """Fig. 4-4: mean steps to the first collision against the weighting power n."""
    plt = _plt()
    rng = np.random.default_rng(0)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    drawn: list[float] = []
    left_out: list[str] = []
    for degree, colour in ((0, "C0"), (1, "C1")):
        lwr = [
            g
            for g in find(groups, controller="lwr", arena=arena, train_arena=train_arena)
            if g.degree == degree and g.kernel == "inverse_distance" and g.experiment != "recovery"
        ]
        lwr.sort(key=lambda g: g.power)
        ci = np.array([_mean_ci(g, rng) for g in lwr]).reshape(-1, 3)
        ok = np.isfinite(ci[:, 0]) & (ci[:, 0] > 0)
        left_out += [_why_not(g, m) for g, m, k in zip(lwr, ci[:, 0], ok, strict=True) if not k]
        if not ok.any():
            continue
        ns = np.array([g.power for g in lwr])[ok]
        ax.plot(ns, ci[ok, 0], "o-", color=colour, label=f"LWR degree {degree}")
        ax.fill_between(ns, ci[ok, 1], ci[ok, 2], color=colour, alpha=0.2)
        drawn += ci[ok, 0].tolist()
    styles = {"table": ("k", "--"), "random": ("C2", ":"), "nn": ("C3", "-.")}
    for controller, (colour, ls) in styles.items():
        for g in find(groups, controller=controller, arena=arena):
            if g.experiment == "recovery" or (
                controller != "random" and g.train_arena != train_arena
            ):
                continue
            if controller == "nn" and g.params.get("size") != "rule_of_thumb":
                continue
            m, lo, hi = _mean_ci(g, rng)
            if not (np.isfinite(m) and m > 0):
                left_out.append(_why_not(g, m))
                continue
            ax.axhline(m, color=colour, ls=ls, label=g.label)
            ax.axhspan(lo, hi, color=colour, alpha=0.08)
            drawn.append(m)
    ax.set_xlabel("weighting power n  (w = 1 / d^n)")
    ax.set_ylabel("mean steps to first collision")
    _log_scale(ax, "y", drawn)
    _say_left_out(ax, left_out)
    ax.set_title(f"{arena}, Q-tables learned in {train_arena}")
    _legend(ax, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _bar_with_ci(ax, x: float, row: dict, width: float, color: str, label: str | None) -> None:
    """One bar of ``row["mean"]`` with its 95% CI (``lo``, ``hi``) as an error bar."""
    ax.bar(x, row["mean"], width, color=color, label=label)
    err = [[row["mean"] - row["lo"]], [row["hi"] - row["mean"]]]
    ax.errorbar(x, row["mean"], yerr=err, color="k", capsize=3)


def fig_arena_comparison(rows: list[dict], path: os.PathLike) -> Path:
    """Fig. 4-5: table against LWR in every arena (rows: arena, label, mean, lo, hi)."""
    plt = _plt()
    arenas = sorted({r["arena"] for r in rows})
    labels = list(dict.fromkeys(r["label"] for r in rows))
    width = 0.8 / max(1, len(labels))
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    left_out: list[str] = []
    for j, label in enumerate(labels):
        labelled = False
        for i, arena in enumerate(arenas):
            r = [x for x in rows if x["arena"] == arena and x["label"] == label]
            if not r:
                continue
            if not np.isfinite(r[0]["mean"]):
                left_out.append(f"{label} in {arena} (no runs)")
                continue
            _bar_with_ci(ax, i + j * width, r[0], width, f"C{j}", None if labelled else label)
            labelled = True
    ax.set_xticks(np.arange(len(arenas)) + width * (len(labels) - 1) / 2, arenas)
    ax.set_ylabel("mean steps to first collision (95% CI)")
    # Above the axes: bars near the cap reach the top corner, where a legend would sit.
    _legend(ax, fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=len(labels))
    _say_left_out(ax, left_out)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_collisions(arena, points: dict[str, np.ndarray], path: os.PathLike) -> Path:
    """Figs 5-7 to 5-9: where the first collisions happened."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.4, 5))
    draw_arena(ax, arena)
    left_out = []
    for j, (label, xy) in enumerate(points.items()):
        if len(xy):
            ax.scatter(xy[:, 0], xy[:, 1], s=6, color=f"C{j + 3}", alpha=0.6, label=label)
        else:
            left_out.append(f"{label} (no collision recorded)")
    corners = arena.corner_angles()
    acute = corners[corners[:, 2] < 45]
    if len(acute):
        ax.scatter(acute[:, 0], acute[:, 1], marker="x", color="k", s=30, label="acute corners")
    _legend(ax, fontsize=7, loc="upper right")
    _say_left_out(ax, left_out)
    ax.set_title(f"first-collision positions, {arena.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_survival(
    groups: list[ConditionGroup], path: os.PathLike, title: str, measure: str = "steps"
) -> Path:
    """Kaplan-Meier survival to the first collision, one curve per group, over
    ``measure``: ``"steps"`` (the thesis' time) or ``"metres"`` travelled (a robot
    turning in place survives forever in steps, not in metres).

    Each curve starts at 1 at the axis' left end (1 step or 1 cm) and ends at the
    group's longest run (a group whose runs are all censored is a flat line at 1); a
    group without runs is named in the figure as not drawn."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    # The log axis starts at 1 step or 1 cm: a run that collided at once shows there.
    floor = 1.0 if measure == "steps" else 0.01
    drawn: list[float] = []
    left_out = []
    for j, g in enumerate(groups):
        x, cens = g.all_steps() if measure == "steps" else g.all_metres()
        keep = np.isfinite(x)
        x, cens = np.maximum(x[keep], floor), cens[keep]
        if not len(x):
            left_out.append(f"{g.label} (no runs)")
            continue
        t, s, lo, hi = stats.kaplan_meier(x, cens)
        t = np.concatenate([[floor], t, [x.max()]])
        s, lo, hi = (np.concatenate([[1.0], a, [a[-1] if len(a) else 1.0]]) for a in (s, lo, hi))
        ax.step(t, s, where="post", color=f"C{j}", label=g.label)
        ax.fill_between(t, lo, hi, step="post", color=f"C{j}", alpha=0.12)
        drawn += t.tolist()
    _log_scale(ax, "x", drawn)
    _say_left_out(ax, left_out)
    ax.set_xlabel(measure)
    ax.set_ylabel("fraction of runs without a collision")
    ax.set_ylim(0, 1.02)
    ax.set_title(title)
    _legend(ax, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_boundary(
    x: np.ndarray,
    table_q: np.ndarray,
    lwr_q: np.ndarray,
    names: Sequence[str],
    thresholds: Sequence[float],
    path: os.PathLike,
    xlabel: str,
) -> Path:
    """Fig. 5-10: Q-values of two actions along a line crossing state boundaries."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for j, name in enumerate(names):
        ax.plot(x, table_q[:, j], color=f"C{j}", ls="--", label=f"{name}: Q-table")
        ax.plot(x, lwr_q[:, j], color=f"C{j}", label=f"{name}: LWR n=2")
    for t in thresholds:
        ax.axvline(t, color="grey", lw=0.8, ls=":")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("Q-value")
    ax.set_title("boundary smoothing: the table steps, LWR blends neighbouring states")
    _legend(ax, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_switch_points(result: dict, path: os.PathLike) -> Path:
    """Where each controller's greedy action leaves forward, per line through input
    space (one marker per controller and line; the thresholds as dotted lines)."""
    plt = _plt()
    points = result["switch_points"]
    lines = list(points)
    names = list(next(iter(points.values())))
    fig, ax = plt.subplots(figsize=(8, 0.45 * len(lines) + 1.8))
    for j, name in enumerate(names):
        ys = np.arange(len(lines)) + (j - (len(names) - 1) / 2) * 0.09
        xs = np.array([points[line][name] for line in lines], dtype=float)
        marker = "s" if name == "table" else "o"
        ax.scatter(
            xs,
            ys,
            marker=marker,
            s=36 if name == "table" else 22,
            color=f"C{j}",
            label=name,
            zorder=3,
            edgecolor="k",
            linewidth=0.3,
        )
    for t in result["thresholds"][0]:
        ax.axvline(t, color="grey", lw=0.8, ls=":")
    ax.set_yticks(np.arange(len(lines)), lines, fontsize=8)
    ax.set_xlim(0, 255)
    ax.invert_yaxis()
    ax.set_xlabel("reading (IR counts) at which the greedy action stops being forward")
    _legend(ax, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_methods(result: dict, path: os.PathLike) -> Path:
    """The learning methods beyond the thesis (``qlwr reproduce --extended``): mean steps
    to the first collision with 95% CIs per method and controller, and, when iterated
    VQ ran, its table after each episode, next to the final averaged tables."""
    plt = _plt()
    rows = result["rows"]
    episodes = result.get("episodes") or []
    ncols = 2 if episodes else 1
    fig, axes = plt.subplots(1, ncols, figsize=(12 if episodes else 7.5, 4.8), squeeze=False)
    ax = axes[0, 0]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    width = 0.8 / max(1, len(controllers))
    labelled: set[str] = set()
    left_out: list[str] = []
    for j, ctrl in enumerate(controllers):
        for i, method in enumerate(methods):
            r = next((x for x in rows if (x["method"], x["controller"]) == (method, ctrl)), None)
            if r is None:
                continue
            if not np.isfinite(r["mean"]):
                left_out.append(f"{method}, {ctrl} (no runs)")
                continue
            _bar_with_ci(ax, i + j * width, r, width, f"C{j}", None if ctrl in labelled else ctrl)
            labelled.add(ctrl)
    ticks = np.arange(len(methods)) + width * (len(controllers) - 1) / 2
    ax.set_xticks(ticks, methods, fontsize=8, rotation=25, ha="right")
    ax.set_ylabel("mean steps to first collision (95% CI)")
    ax.set_title("learning methods, the same protocol", fontsize=10)
    if labelled:
        _legend(ax, fontsize=8)
    _say_left_out(ax, left_out)
    if episodes:
        ax = axes[0, 1]
        for k, method in enumerate(dict.fromkeys(r["method"] for r in episodes)):
            mine = [r for r in episodes if r["method"] == method]
            e = np.array([r["episode"] for r in mine])
            mean = np.array([r["mean"] for r in mine])
            yerr = [
                mean - np.array([r["lo"] for r in mine]),
                np.array([r["hi"] for r in mine]) - mean,
            ]
            color = f"C{k + 3}"
            ax.errorbar(e, mean, yerr=yerr, marker="o", capsize=3, color=color)
            ax.plot([], [], color=color, marker="o", label=f"{method}: last table of each episode")
            final = next(
                (r for r in rows if (r["method"], r["controller"]) == (method, "Q-table")), None
            )
            if final is not None and np.isfinite(final["mean"]):
                err = [[final["mean"] - final["lo"]], [final["hi"] - final["mean"]]]
                ax.errorbar(
                    e.max() + 0.25,
                    final["mean"],
                    yerr=err,
                    marker="s",
                    capsize=3,
                    color=color,
                    mfc="white",
                    ls="none",
                    label=f"{method}: average of its last saved tables",
                )
        base = next(
            (
                r
                for r in rows
                if r["method"].startswith("Q-learning") and r["controller"] == "Q-table"
            ),
            None,
        )
        if base is not None and np.isfinite(base["mean"]):
            ax.axhline(
                base["mean"],
                color="C0",
                ls="--",
                lw=1,
                label=f"{base['method']}: average of its last saved tables",
            )
        ax.set_xticks(sorted({r["episode"] for r in episodes}))
        ax.set_xlabel("episode (0: the grid of levels; then Voronoi cells of the centroids)")
        ax.set_ylabel("mean steps to first collision (95% CI)")
        ax.set_title("iterated VQ: the table after each episode", fontsize=10)
        ax.set_ylim(bottom=0)
        _legend(ax, fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_curves(result: dict, path: os.PathLike) -> Path:
    """Learning curves at equal experience (:mod:`qlwr.experiments.curves`): per
    controller, the restricted mean steps to the first collision and the collisions
    per 10,000 steps in recovery runs against env steps, with 95% CIs."""
    plt = _plt()
    rows = result["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    curves = list(dict.fromkeys((r["method"], r["controller"]) for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    budgets = sorted({r["budget"] for r in rows})
    # Curves of one budget sit side by side: a small offset in log space keeps the
    # error bars apart.
    spread = 0.06 * np.linspace(-1, 1, len(curves)) if len(curves) > 1 else np.zeros(1)
    for k, (method, controller) in enumerate(curves):
        mine = sorted(
            (r for r in rows if (r["method"], r["controller"]) == (method, controller)),
            key=lambda r: r["budget"],
        )
        x = np.array([r["budget"] for r in mine], dtype=float) * 10 ** spread[k]
        style = {
            "color": f"C{methods.index(method) % 10}",
            "marker": "o" if controller != "LWR n=2" else "s",
            "ls": "-" if controller != "LWR n=2" else "--",
            "capsize": 3,
            "label": f"{method}, {controller}",
        }
        for ax, key, lo, hi in (
            (axes[0], "mean", "lo", "hi"),
            (axes[1], "collisions_per_10k", "collisions_lo", "collisions_hi"),
        ):
            y = np.array([r[key] for r in mine], dtype=float)
            err = np.array(
                [
                    [r[key] - r[lo] if np.isfinite(r[lo]) else 0.0 for r in mine],
                    [r[hi] - r[key] if np.isfinite(r[hi]) else 0.0 for r in mine],
                ]
            )
            ax.errorbar(x, y, yerr=np.maximum(err, 0.0), **style)
    for ax in axes:
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(budgets, [f"{b:.0e}".replace("e+0", "e") for b in budgets])
        ax.set_xlabel("env steps of experience (updates of a table, transitions of a network)")
    axes[0].set_ylabel("restricted mean steps to first collision (95% CI)")
    axes[0].set_ylim(bottom=0)
    axes[0].set_title("further is better", fontsize=10)
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[1].set_ylim(bottom=0)
    axes[1].set_ylabel("collisions per 10,000 steps, recovery runs (95% CI)")
    axes[1].set_title("fewer is better", fontsize=10)
    _legend(axes[0], fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
