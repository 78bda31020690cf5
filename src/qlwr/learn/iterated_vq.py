"""Iterated vector quantisation: learning episodes with the states redrawn in between
(thesis 6.2).

The thesis learned one Q-table over the grid of IR levels and then moved each
state's sample point to the centroid of the inputs observed in it: one step of
Lloyd's algorithm, taken after learning. Its future work proposes several learning
episodes instead, with the state boundaries recomputed by vector quantisation
between them. Here a run of ``steps`` updates is cut into ``episodes`` equal
episodes (the last one takes the remainder):

1. episode 0 learns on the grid, exactly as :class:`~qlwr.learn.qlearning.QLearner`;
2. at the end of an episode every state that was observed in it gets as its point
   the mean of the IR readings observed in it (states not observed keep the point
   they had, states never observed have none);
3. the next episode's states are the Voronoi cells of those points, within each
   bump code (the quantiser's nearest-centroid mode, computed in the kernel with
   no Python per step); cell ``i`` belongs to the point of state ``i``, so row ``i``
   of the Q-table carries over to it and learning simply continues;
4. the centroid sums restart, so the next centroids are the means over the new cells:
   one Lloyd iteration per episode, on the observations the current policy makes.

After the last episode the run is what every tabular run is: a Q-table, the
centroids of its (Voronoi) states for LWR, and its partition, which
``load_run(DIR).quantizer`` carries, so ``table:DIR`` quantises as the table was
learned. Each episode's partition, centroids, visits and final Q-table go to
``vq.npz`` (:func:`load_episodes`, :func:`episode_result`), and ``run.json``
summarises how far the points moved from one episode to the next.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.learn.checkpoint import load_npz
from qlwr.learn.qlearning import ARRAY_NAMES, CNT_STATE, QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim import World

VQ_FILE = "vq.npz"
"""Per-episode arrays of an iterated-VQ run folder."""


MAX_EPISODES = 1_000
"""The most episodes of a run: vq.npz keeps every episode's partition and table."""


@dataclass(frozen=True)
class IteratedVQConfig:
    """Parameters of iterated vector quantisation.

    Raises
    ------
    ValueError
        If ``episodes`` is not an integer >= 1.
    """

    episodes: int = 4
    """Learning episodes; the states are redrawn between consecutive ones (1: the
    thesis' single episode on the grid)."""

    def __post_init__(self) -> None:
        e = self.episodes
        if isinstance(e, bool) or not isinstance(e, (int, np.integer)) or e < 1:
            raise ValueError(f"episodes: expected an integer >= 1, got {e!r}")
        if e > MAX_EPISODES:
            raise ValueError(f"episodes: expected an integer <= {MAX_EPISODES:,}, got {e!r}")


@dataclass
class VQEpisodes:
    """The per-episode record of an iterated-VQ run (``vq.npz``)."""

    ends: np.ndarray
    """``(E,)`` the step at which each episode ended."""
    points: np.ndarray
    """``(E, S, n_ir)`` the points whose Voronoi cells were episode ``e``'s states
    (all NaN for episode 0: the grid)."""
    centroids: np.ndarray
    """``(E, S, n_ir)`` mean IR readings observed per state during episode ``e``
    (NaN where none)."""
    visits: np.ndarray
    """``(E, S)`` observations per state during episode ``e``."""
    q: np.ndarray
    """``(E, S, A)`` the Q-table at the end of episode ``e``."""

    def __len__(self) -> int:
        return int(self.ends.shape[0])

    def movement(self) -> list[dict[str, Any]]:
        """How far the sample points moved: per episode ``e >= 1``, the distance from
        each state's centroid in episode ``e - 1`` to its centroid in episode ``e``
        (IR units), over the states observed in both."""
        out = []
        for e in range(1, len(self)):
            both = (self.visits[e - 1] > 0) & (self.visits[e] > 0)
            d = np.linalg.norm(self.centroids[e][both] - self.centroids[e - 1][both], axis=1)
            out.append(
                {
                    "episode": e,
                    "states": int(both.sum()),
                    "mean": float(d.mean()) if d.size else None,
                    "median": float(np.median(d)) if d.size else None,
                    "max": float(d.max()) if d.size else None,
                }
            )
        return out


class IteratedVQLearner(QLearner):
    """Q-learning in episodes whose states are the Voronoi cells of the previous
    episode's centroids.

    Parameters
    ----------
    world, quantizer, config, seed
        As for :class:`~qlwr.learn.qlearning.QLearner`; ``quantizer`` is the grid of
        the first episode.
    steps
        The run's total steps, cut into the episodes.
    vq
        The number of episodes.
    **options
        ``start_pose``, ``coverage_cell_m``, ``collision_cap``, ``sample_cap``: as for
        :class:`~qlwr.learn.qlearning.QLearner`.

    Examples
    --------
    >>> learner = IteratedVQLearner(
    ...     World("arena1"), Quantizer(), QLearningConfig(), seed=0, steps=3000,
    ...     vq=IteratedVQConfig(episodes=3),
    ... )
    >>> learner.run(3000)
    >>> learner.episodes_done, learner.quantizer.nearest
    (3, True)
    """

    array_names = (
        *ARRAY_NAMES,
        "vq_done",
        "vq_points",
        "vq_ends",
        "vq_episode_points",
        "vq_episode_centroids",
        "vq_episode_visits",
        "vq_episode_q",
    )

    def __init__(
        self,
        world: World,
        quantizer: Quantizer,
        config: QLearningConfig,
        seed: int,
        steps: int,
        vq: IteratedVQConfig | None = None,
        **options: Any,
    ) -> None:
        if quantizer.nearest:
            raise ValueError("quantizer: expected the grid of levels for the first episode")
        super().__init__(world, quantizer, config, seed, **options)
        self.vq = vq or IteratedVQConfig()
        n_ep = self.vq.episodes
        if not isinstance(steps, (int, np.integer)) or steps < n_ep:
            raise ValueError(f"steps: expected an integer >= episodes ({n_ep}), got {steps!r}")
        self.grid = quantizer
        self.total_steps = int(steps)
        s, n_ir = self.ir_sum.shape
        self.vq_done = np.zeros(1, dtype=np.int64)
        self.vq_points = np.full((s, n_ir), np.nan)
        self.vq_ends = np.zeros(n_ep, dtype=np.int64)
        self.vq_episode_points = np.full((n_ep, s, n_ir), np.nan)
        self.vq_episode_centroids = np.full((n_ep, s, n_ir), np.nan)
        self.vq_episode_visits = np.zeros((n_ep, s), dtype=np.int64)
        self.vq_episode_q = np.zeros((n_ep, *self.q.shape))

    @property
    def episodes_done(self) -> int:
        """Episodes completed so far."""
        return int(self.vq_done[0])

    def episode_end(self, e: int) -> int:
        """The step at which episode ``e`` ends."""
        n_ep = self.vq.episodes
        return self.total_steps if e == n_ep - 1 else (e + 1) * (self.total_steps // n_ep)

    def _call(self, n: int) -> None:
        if n == 0:  # warmup: compile without a step
            super()._call(0)
            return
        while n > 0:
            e = self.episodes_done
            if e >= self.vq.episodes:
                raise ValueError(f"n_steps: the run ends at step {self.total_steps}")
            if self.step == self.episode_end(e):
                # Episode e ended in an earlier call. Its states are redrawn only now,
                # when the next one starts, so that what the run shows at that step
                # (its outputs, a snapshot) is episode e as it ended.
                self._close_episode(e)
                continue
            todo = min(n, self.episode_end(e) - self.step)
            super()._call(todo)
            n -= todo
            if self.step == self.total_steps:
                self._close_episode(e)  # the last: nothing to redraw

    def _close_episode(self, e: int) -> None:
        """Record episode ``e``; unless it was the last, redraw the states for the next."""
        centroids = self.centroids()
        self.vq_ends[e] = self.step
        self.vq_episode_points[e] = self.vq_points
        self.vq_episode_centroids[e] = centroids
        self.vq_episode_visits[e] = self.visits
        self.vq_episode_q[e] = self.q
        self.vq_done[0] = e + 1
        if e + 1 == self.vq.episodes:
            return  # the last episode's sums stay: they are the run's centroids
        seen = self.visits > 0
        self.vq_points[seen] = centroids[seen]
        self._use_points()
        self.ir_sum[...] = 0.0
        self.visits[...] = 0
        self.counters[CNT_STATE] = self.quantizer.encode(self.obs)

    def _use_points(self) -> None:
        has = ~np.isnan(self.vq_points[:, 0])
        self.quantizer = self.grid.with_points(self.vq_points if has.any() else None)

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore a saved state, including the current partition."""
        super().load_state_arrays(arrays)
        self._use_points()

    def episodes(self) -> VQEpisodes:
        """The record of the episodes completed so far."""
        k = self.episodes_done
        return VQEpisodes(
            ends=self.vq_ends[:k].copy(),
            points=self.vq_episode_points[:k].copy(),
            centroids=self.vq_episode_centroids[:k].copy(),
            visits=self.vq_episode_visits[:k].copy(),
            q=self.vq_episode_q[:k].copy(),
        )

    def method_summary(self) -> dict[str, Any]:
        """Episodes, their ends and states with a point, and the points' movement."""
        ep = self.episodes()
        return {
            "episodes": self.vq.episodes,
            "episodes_done": len(ep),
            "episode_ends": ep.ends.tolist(),
            "states_observed": [int((v > 0).sum()) for v in ep.visits],
            "movement": ep.movement(),
        }

    def method_outputs(self) -> dict[str, tuple[str, dict[str, np.ndarray]]]:
        """``vq.npz``: the arrays of :class:`VQEpisodes`."""
        ep = self.episodes()
        arrays = {
            "ends": ep.ends,
            "points": ep.points,
            "centroids": ep.centroids,
            "visits": ep.visits,
            "q": ep.q,
        }
        return {VQ_FILE: ("vq", arrays)}


def load_episodes(run_dir: os.PathLike[str] | str) -> VQEpisodes:
    """Read ``vq.npz`` of an iterated-VQ run folder.

    Raises
    ------
    FileNotFoundError
        If the folder holds no ``vq.npz`` (not a finished iterated-VQ run).
    """
    path = Path(run_dir) / VQ_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path}: missing; expected a finished `--method iterated-vq` run")
    arrays, _ = load_npz(path, kind="vq", required=("ends", "points", "centroids", "visits", "q"))
    return VQEpisodes(**{k: arrays[k] for k in ("ends", "points", "centroids", "visits", "q")})


def episode_result(run: Any, episodes: VQEpisodes, e: int) -> Any:
    """The run as it stood at the end of episode ``e``: that episode's Q-table,
    partition, centroids and visits in place of the final ones (a
    :class:`~qlwr.learn.trainer.TrainResult` for ``TableController.from_run`` and
    ``LWRController.from_run``)."""
    if not 0 <= e < len(episodes):
        raise ValueError(f"episode: expected 0..{len(episodes) - 1}, got {e!r}")
    pts = episodes.points[e]
    return replace(
        run,
        q=episodes.q[e],
        q_last=episodes.q[e],
        centroids=episodes.centroids[e],
        visits=episodes.visits[e],
        points=None if np.isnan(pts[:, 0]).all() else pts,
    )


__all__ = [
    "VQ_FILE",
    "IteratedVQConfig",
    "IteratedVQLearner",
    "VQEpisodes",
    "episode_result",
    "load_episodes",
]
