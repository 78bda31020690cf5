"""Thesis 5.6: "more acutely angled corners having more collisions, and obtusely angled
corners having much fewer collisions".

Arena1's default tables drive long runs (through every collision) in each of the
three arenas, as in the thesis' Figures 5-7 to 5-9. Each collision is put at the
wall point nearest the robot's centre and given to the corner within
:data:`CORNER_DIST_M` of it. A corner's angle is the angle between its two walls
(:func:`corner_table`): a 22-degree wedge and a 25-degree obstacle tip are both acute,
a box corner is 90 degrees, an octagon's 135. Per table, Kendall's tau between the
corners' angles and their collision counts over the corners of all three arenas;
the claim is that tau is negative.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from qlwr._files import atomic_write_text
from qlwr.control import TableController
from qlwr.control.evaluate import recovery_run, start_poses
from qlwr.sim import World
from qlwr.study.thesis_checks import _measure as ms
from qlwr.study.thesis_checks._study import Context, Study
from qlwr.study.thesis_checks._tables import tables

ARENAS = ("arena1", "arena2", "arena3")
CORNER_DIST_M = 0.10
"""A contact within this distance of a vertex is a collision at that corner."""
STRAIGHT_DEG = 10.0
"""A vertex within this many degrees of straight is not a corner."""
EXPOSURE_RADIUS_M = 0.30
"""Steps the robot's centre spends within this distance of a corner: its exposure."""


def corner_table(arena: Any) -> np.ndarray:
    """``(K, 4)``: ``x, y, angle_deg, convex`` of every corner of ``arena``.

    ``angle_deg`` is the angle between the two walls, ``min(phi, 360 - phi)`` for a
    free-space angle ``phi`` (:meth:`~qlwr.sim.Arena.corner_angles`); ``convex`` is 1
    for a corner that sticks out into free space (``phi > 180``). Near-straight
    vertices are left out.
    """
    c = arena.corner_angles()
    phi = c[:, 2]
    keep = np.abs(phi - 180.0) > STRAIGHT_DEG
    angle = np.minimum(phi, 360.0 - phi)
    return np.column_stack([c[keep, :2], angle[keep], (phi[keep] > 180.0).astype(float)])


def contact_points(arena: Any, xy: np.ndarray) -> np.ndarray:
    """The wall point nearest each robot position."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if not len(xy):
        return xy
    seg = arena.segments
    a, e = seg[None, :, :2], seg[None, :, 2:] - seg[None, :, :2]
    t = np.clip(((xy[:, None, :] - a) * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-300), 0, 1)
    foot = a + t[..., None] * e
    nearest = np.argmin(np.linalg.norm(xy[:, None, :] - foot, axis=-1), axis=1)
    return foot[np.arange(len(xy)), nearest]


def corner_counts(arena: Any, corners: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, int]:
    """Collisions at each corner (the nearest within :data:`CORNER_DIST_M` of the
    contact point), and how many collisions there were."""
    counts = np.zeros(len(corners), dtype=np.int64)
    contact = contact_points(arena, xy)
    if len(contact):
        d = np.linalg.norm(contact[:, None, :] - corners[None, :, :2], axis=-1)
        nearest = d.argmin(axis=1)
        near = d[np.arange(len(contact)), nearest] < CORNER_DIST_M
        np.add.at(counts, nearest[near], 1)
    return counts, len(contact)


def exposure(coverage: np.ndarray, extent: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Steps ending within :data:`EXPOSURE_RADIUS_M` of each corner (coverage grid)."""
    ny, nx = coverage.shape
    cx = extent[0] + (np.arange(nx) + 0.5) * (extent[1] - extent[0]) / nx
    cy = extent[2] + (np.arange(ny) + 0.5) * (extent[3] - extent[2]) / ny
    gx, gy = np.meshgrid(cx, cy)
    out = np.empty(len(corners))
    for k, (x, y) in enumerate(corners[:, :2]):
        out[k] = coverage[np.hypot(gx - x, gy - y) < EXPOSURE_RADIUS_M].sum()
    return out


def kendall(angle: np.ndarray, value: np.ndarray) -> float:
    """Kendall's tau-b of ``value`` against ``angle`` (NaN when either is constant)."""
    from scipy.stats import kendalltau

    if np.ptp(value) == 0 or np.ptp(angle) == 0:
        return math.nan
    return float(kendalltau(angle, value).statistic)


def judge_taus(taus: list[float]) -> dict[str, Any]:
    """The verdict: the seed mean of tau(angle, collisions) claimed below 0."""
    c = ms.seed_mean("Kendall tau(corner angle, collisions)", "0", "tau", taus)
    return ms.verdict_record([c], ["acute corners collect more collisions"], direction=-1)


def measure_seed(ctx: Context, run: Any, seed: int) -> dict[str, Any]:
    """Long runs of one table in every arena: per corner, collisions and exposure."""
    b = ctx.budget
    path = ctx.evals / f"corners__default__arena1__at{b.steps}__seed{seed}.json"
    key = {"runs": b.recovery_runs, "steps": b.recovery_steps}
    if path.exists() and json.loads(path.read_text()).get("key") == key:
        return json.loads(path.read_text())
    out: dict[str, Any] = {"key": key, "arenas": {}}
    table = TableController.from_run(run)
    for name in ARENAS:
        world = World(name, run.config.robot, run.config.sensors)
        corners = corner_table(world.arena)
        counts = np.zeros(len(corners), dtype=np.int64)
        expo = np.zeros(len(corners))
        total = steps = 0
        for k, pose in enumerate(start_poses(world, b.recovery_runs, seed=ms.POSE_SEED)):
            r = recovery_run(world, table, pose, b.recovery_steps, seed=ms.RUN_SEED + k)
            c, n = corner_counts(world.arena, corners, r.collision_xy)
            counts += c
            total += n
            steps += r.steps
            expo += exposure(r.coverage, r.extent, corners)
        out["arenas"][name] = {
            "angle_deg": corners[:, 2].tolist(),
            "convex": corners[:, 3].astype(int).tolist(),
            "collisions": counts.tolist(),
            "exposure_steps": expo.tolist(),
            "collisions_total": total,
            "steps": steps,
        }
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(out) + "\n")
    return out


def _pooled(
    seed_data: dict[str, Any], arenas=ARENAS, convex: bool | None = None
) -> tuple[np.ndarray, ...]:
    """Angles, counts and exposures of the corners of ``arenas`` (of one kind if
    ``convex`` is given)."""
    rows = [seed_data["arenas"][a] for a in arenas]
    angle = np.concatenate([r["angle_deg"] for r in rows])
    count = np.concatenate([r["collisions"] for r in rows]).astype(float)
    expo = np.concatenate([r["exposure_steps"] for r in rows])
    if convex is None:
        return angle, count, expo
    keep = np.concatenate([r["convex"] for r in rows]).astype(bool) == convex
    return angle[keep], count[keep], expo[keep]


def run(ctx: Context) -> dict[str, Any]:
    """Long runs of every arena1 table in the three arenas; judge tau."""
    runs = tables("default", "arena1", ctx.budget, ctx.runs, ctx.log)
    data = [measure_seed(ctx, r, s) for s, r in enumerate(runs)]
    taus, rate_taus, at_corner = [], [], []
    for d in data:
        angle, count, expo = _pooled(d)
        taus.append(kendall(angle, count))
        rate = np.where(expo > 0, count / np.maximum(expo, 1.0), 0.0)
        rate_taus.append(kendall(angle, rate))
        total = sum(d["arenas"][a]["collisions_total"] for a in ARENAS)
        at_corner.append(count.sum() / total if total else math.nan)
    result = judge_taus(taus)
    per_arena = {
        a: ms.member_record(
            ms.seed_mean("Kendall tau", "", a, [kendall(*_pooled(d, (a,))[:2]) for d in data]),
            0.95,
            a,
        )
        for a in ARENAS
    }
    by_kind = {
        kind: ms.member_record(
            ms.seed_mean(
                "Kendall tau", "", kind, [kendall(*_pooled(d, convex=flag)[:2]) for d in data]
            ),
            0.95,
            kind,
        )
        for kind, flag in (("convex corners", True), ("concave corners", False))
    }
    classes = _by_class(data)
    result["measured"] = {
        "tau_per_seed": taus,
        "tau_rate": ms.member_record(
            ms.seed_mean("Kendall tau", "", "tau(angle, collisions per step nearby)", rate_taus),
            0.95,
            "exposure-normalised",
        ),
        "tau_per_arena": per_arena,
        "tau_by_kind": by_kind,
        "share_at_corners": ms.member_record(
            ms.seed_mean("share", "", "collisions within 10 cm of a corner", at_corner),
            0.95,
            "share at corners",
        ),
        "by_class": classes,
        "collisions_total": [{a: d["arenas"][a]["collisions_total"] for a in ARENAS} for d in data],
    }
    _figure(ctx, data)
    return result


ANGLE_CLASSES = (
    (0.0, 60.0, "acute, < 60"),
    (60.0, 100.0, "near right, 60-100"),
    (100.0, 181.0, "obtuse, > 100"),
)


def _by_class(data: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Collisions per corner of each angle class, per million steps (seed mean)."""
    out = []
    for lo, hi, label in ANGLE_CLASSES:
        per_seed, corners = [], 0
        for d in data:
            n = hits = steps = 0.0
            for a in ARENAS:
                r = d["arenas"][a]
                ang = np.asarray(r["angle_deg"])
                sel = (ang >= lo) & (ang < hi)
                n += sel.sum()
                hits += np.asarray(r["collisions"])[sel].sum()
                steps += r["steps"]
            corners = int(n)
            per_seed.append(1e6 * hits / n / (steps / len(ARENAS)) if n else math.nan)
        out.append({"class": label, "corners": corners, "per_corner_per_million_steps": per_seed})
    return out


def _figure(ctx: Context, data: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for a, colour in zip(ARENAS, ("tab:blue", "tab:orange", "tab:green"), strict=True):
        r0 = data[0]["arenas"][a]
        mean = np.mean([d["arenas"][a]["collisions"] for d in data], axis=0)
        convex = np.asarray(r0["convex"], bool)
        ang = np.asarray(r0["angle_deg"])
        ax.scatter(
            ang[~convex], mean[~convex] + 0.1, marker="v", color=colour, label=f"{a} concave"
        )
        ax.scatter(
            ang[convex],
            mean[convex] + 0.1,
            marker="^",
            facecolor="none",
            edgecolor=colour,
            label=f"{a} convex",
        )
    ax.set_yscale("log")
    ax.set_xlabel("corner angle between the walls (degrees)")
    ax.set_ylabel("collisions at the corner + 0.1 (mean over tables)")
    ax.set_title(
        f"Collisions by corner angle: arena1 tables, {ctx.budget.recovery_runs} x "
        f"{ctx.budget.recovery_steps:,} steps per arena",
        fontsize=9,
    )
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    ctx.figures.mkdir(parents=True, exist_ok=True)
    fig.savefig(ctx.figures / "corner_angles.png", dpi=110)
    plt.close(fig)


STUDY = Study(
    name="corner-angles",
    section="5.6",
    statement=(
        "When the collision points of all three arenas are compared, it can be seen that all "
        "collisions were against corners, with more acutely angled corners having more "
        "collisions, and obtusely angled corners having much fewer collisions."
    ),
    hypothesis=(
        "In long greedy runs of arena1's default tables in the three arenas, a corner's "
        "collision count falls with the angle between its walls: per table, Kendall's tau "
        "between the corners' angles and their counts (all corners of the three arenas "
        "pooled) is negative; the seed mean's interval lying below 0 is 'reproduced', above 0 "
        "'contradicted'. Secondary: the same per arena and with the count divided by the "
        "steps spent within 30 cm of the corner; collisions per corner by angle class; the "
        "share of collisions at a corner; (added after the first result) the same for convex "
        "and for concave corners apart."
    ),
    run=run,
)
