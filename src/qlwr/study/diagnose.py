"""Find the loops a greedy controller falls into, and the Q-values that hold it there.

From many start poses the controller drives the run's own robot (through
collisions, as in a recovery run) for ``n_steps``. The last ``tail_steps`` of a run
are examined. A run is *trapped* when the robot's centre stayed within one body
diameter over the tail (the stuck rule of :func:`qlwr.control.recovery_run`). A
trap is named by its (table state, action) pairs:

* **periodic**: the tail's sequence of pairs repeats with a period
  ``p <= max_period`` at 90% or more of its positions; the loop is the ``p`` pairs,
  rotated to start at the smallest, so the same loop met from two starts is counted
  once (noise-free robots mostly end this way);
* otherwise, with noise, the *support*: the fewest pairs that make up 90% of the
  tail's steps, sorted.

For each distinct trap: how many runs ended in it, where (the mean position of the
runs' tails), and for every state of it its table Q-values and the action taken.
A deterministic controller without noise that enters such a loop never leaves it
(thesis 4.1 calls the behaviours spinning in place and advance-retreat).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.control.evaluate import start_poses
from qlwr.sim.robot import ACTION_NAMES
from qlwr.sim.simulator import Simulator

PERIODIC_SHARE = 0.9
"""A tail is periodic with period ``p`` if ``seq[i] == seq[i + p]`` at this share of
its positions (noise may break a few)."""


@dataclass
class Loop:
    """One distinct cycle of (state, action) pairs and the runs that ended in it."""

    cycle: tuple[tuple[int, int], ...]
    periodic: bool
    runs: int = 0
    positions: list[tuple[float, float]] = field(default_factory=list)

    @property
    def length(self) -> int:
        """Steps per turn of a periodic loop; pairs in the support of another trap."""
        return len(self.cycle)

    def describe(self) -> str:
        """The cycle as ``state:action`` pairs."""
        return " ".join(f"{s}:{ACTION_NAMES[a]}" for s, a in self.cycle)


@dataclass
class Diagnosis:
    """Result of :func:`diagnose`."""

    controller: str
    n_runs: int
    n_steps: int
    trapped_runs: int
    periodic_runs: int
    loops: list[Loop]
    q_values: dict[int, list[float]]
    """Table Q-values of every state that occurs in a loop."""
    arena: Any = None

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``diagnose.json``."""
        return {
            "controller": self.controller,
            "n_runs": self.n_runs,
            "n_steps": self.n_steps,
            "trapped_runs": self.trapped_runs,
            "periodic_runs": self.periodic_runs,
            "loops": [
                {
                    "pairs": [[s, ACTION_NAMES[a]] for s, a in lp.cycle],
                    "periodic": lp.periodic,
                    "length": lp.length,
                    "runs": lp.runs,
                    "mean_position_m": np.mean(lp.positions, axis=0).round(3).tolist(),
                }
                for lp in self.loops
            ],
            "q_values": {str(s): [round(v, 4) for v in q] for s, q in self.q_values.items()},
        }

    def summary(self, top: int = 8) -> str:
        """A few lines for the terminal."""
        lines = [
            f"{self.controller}: {self.n_runs} runs of {self.n_steps:,} steps; "
            f"{self.trapped_runs} ended trapped (within one body diameter over the last "
            f"steps), {self.periodic_runs} of them in an exact (state, action) loop; "
            f"{len(self.loops)} distinct traps"
        ]
        for lp in self.loops[:top]:
            x, y = np.mean(lp.positions, axis=0)
            kind = f"loop of {lp.length}" if lp.periodic else f"{lp.length} pairs"
            lines.append(f"  {lp.runs:>3} runs, {kind}, near ({x:.2f}, {y:.2f}) m: {lp.describe()}")
            for s in dict.fromkeys(s for s, _ in lp.cycle):
                q = ", ".join(
                    f"{n} {v:.2f}" for n, v in zip(ACTION_NAMES, self.q_values[s], strict=True)
                )
                lines.append(f"        state {s}: {q}")
        return "\n".join(lines)


def find_period(seq: np.ndarray, max_period: int) -> int:
    """The smallest period ``p <= max_period`` of ``seq`` (see :data:`PERIODIC_SHARE`), or 0."""
    n = len(seq)
    for p in range(1, min(max_period, n // 2) + 1):
        if np.mean(seq[p:] == seq[:-p]) >= PERIODIC_SHARE:
            return p
    return 0


def canonical_cycle(pairs: list[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
    """``pairs`` rotated to start at its smallest rotation (one name per loop)."""
    rotations = [tuple(pairs[i:] + pairs[:i]) for i in range(len(pairs))]
    return min(rotations)


def support(pairs: list[tuple[int, int]], share: float = PERIODIC_SHARE) -> tuple:
    """The fewest distinct pairs that make up ``share`` of ``pairs``, sorted."""
    counts = Counter(pairs).most_common()
    need = share * len(pairs)
    out, total = [], 0
    for pair, n in counts:
        out.append(pair)
        total += n
        if total >= need:
            break
    return tuple(sorted(out))


def diagnose(
    run: Any,
    controller: Any,
    n_runs: int = 64,
    n_steps: int = 6_000,
    tail_steps: int = 2_000,
    max_period: int = 200,
    seed: int = 0,
    world: Any = None,
) -> Diagnosis:
    """Drive ``controller`` from ``n_runs`` start poses and collect the loops it ends in.

    Parameters
    ----------
    run
        The trained run (``TrainResult``): its world, quantiser and Q-table.
    controller
        Any controller ``obs -> action`` (``name`` used in the report).
    n_runs, n_steps
        Start poses, and steps per run.
    tail_steps
        Steps at the end of a run that are examined.
    max_period
        Longest loop looked for.
    seed
        Seed of the start poses and of the simulator's noise.
    world
        Where to drive (default: the run's own world).
    """
    if not 1 <= tail_steps <= n_steps:
        raise ValueError(f"tail_steps: expected 1..n_steps ({n_steps}), got {tail_steps}")
    world = world or run.config.world()
    qz = run.quantizer
    diameter = 2.0 * world.robot.radius_m
    sim = Simulator(world, seed=seed)
    loops: dict[tuple, Loop] = {}
    trapped = periodic = 0
    for pose in start_poses(world, n_runs, seed=seed):
        sim.reset(tuple(pose))
        obs = sim.observation
        states = np.empty(tail_steps, dtype=np.int64)
        actions = np.empty(tail_steps, dtype=np.int64)
        xy = np.empty((tail_steps, 2))
        for t in range(n_steps):
            a = int(controller(obs))
            k = t - (n_steps - tail_steps)
            if k >= 0:
                states[k] = int(qz.encode(obs))
                actions[k] = a
            obs, _ = sim.step(a)
            if k >= 0:
                xy[k] = sim.pose[:2]
        if np.ptp(xy, axis=0).max() >= diameter:
            continue
        trapped += 1
        pairs = [(int(s), int(a)) for s, a in zip(states, actions, strict=True)]
        p = find_period(states * 8 + actions, max_period)
        periodic += bool(p)
        key = canonical_cycle(pairs[-p:]) if p else support(pairs)
        lp = loops.setdefault((bool(p), key), Loop(key, bool(p)))
        lp.runs += 1
        lp.positions.append(tuple(xy.mean(axis=0)))
    ordered = sorted(loops.values(), key=lambda lp: (-lp.runs, lp.length))
    qv = {s: run.q[s].tolist() for lp in ordered for s, _ in lp.cycle}
    name = getattr(controller, "name", type(controller).__name__)
    return Diagnosis(name, n_runs, n_steps, trapped, periodic, ordered, qv, world.arena)


def loop_figure(diagnosis: Diagnosis, path: Path, title: str = "") -> Path:
    """Where the traps are: one marker per trapped run, one colour per trap."""
    from qlwr.analysis.plotting import ZORDER_DATA, draw_arena, pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.4, 5))
    draw_arena(ax, diagnosis.arena)
    colours = plt.get_cmap("tab10")
    for i, lp in enumerate(diagnosis.loops[:10]):
        xy = np.array(lp.positions)
        ax.scatter(
            xy[:, 0],
            xy[:, 1],
            s=30,
            color=colours(i),
            zorder=ZORDER_DATA + 2,
            label=f"{lp.runs} runs, {lp.length} {'steps' if lp.periodic else 'pairs'}",
            edgecolor="k",
            linewidth=0.4,
        )
    if diagnosis.loops:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="trap")
    d = diagnosis
    ax.set_title(
        title or f"{d.controller}: where {d.trapped_runs} of {d.n_runs} runs end trapped",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def write_diagnosis(diagnosis: Diagnosis, out_dir: Path) -> tuple[Path, Path]:
    """``out_dir/diagnose-<controller>.json`` and ``.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"diagnose-{diagnosis.controller}"
    js = out_dir / f"{stem}.json"
    js.write_text(json.dumps(diagnosis.to_dict(), indent=1) + "\n", encoding="utf-8")
    png = loop_figure(diagnosis, out_dir / f"{stem}.png")
    return js, png
