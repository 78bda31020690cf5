"""The viewer's simulation: steps taken now, or as many as the speed setting owes
for a stretch of wall time, and the steps per second measured.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from qlwr.viewer.speed import SPEED_LADDER

CHUNK_STEPS = 256  # steps between two looks at the clock
MAX_DT_S = 0.25  # longest wall-time gap made up for after a stall, in seconds
FLASH_S = 0.25  # seconds the robot stays red after a collision
RATE_WINDOW_S = 0.5  # seconds over which steps/s is measured


class SteppingMixin:
    """Stepping a :class:`~qlwr.viewer.app.ViewerApp`'s robot by its controller, at its
    speed setting."""

    speed_index: int
    paused: bool
    running: bool
    frame_budget_s: float
    measured_rate: float
    steps: int
    collisions: int
    last_action: int | None

    @property
    def speed(self) -> float:
        """Set speed in steps per second (``inf``: as fast as the machine goes)."""
        return SPEED_LADDER[self.speed_index]

    def advance(self, n: int, budget_s: float | None = None) -> int:
        """Step the simulation ``n`` times now, paused or not.

        Parameters
        ----------
        n
            Steps to take.
        budget_s
            Stop early once this many seconds of wall time are used.

        Returns
        -------
        int
            Steps taken (fewer than ``n`` if the budget ran out or the controller
            failed; a failure pauses the viewer and shows the error).
        """
        done = 0
        start = time.perf_counter()
        while done < n:
            k = min(CHUNK_STEPS, n - done)
            got = self._run_chunk(k)
            done += got
            if got < k:
                break
            if budget_s is not None and time.perf_counter() - start >= budget_s:
                break
        return done

    def _run_chunk(self, n: int) -> int:
        sim, ctrl, pose, xy = self.sim, self.controller, self.sim.robot.pose, self._xy
        obs = sim.observation
        action = self._next_action
        collisions = 0
        done = 0
        try:
            for i in range(n):
                if action is None:
                    action = int(ctrl(obs))
                obs, hit = sim.step(action)
                self.last_action = action
                action = None
                xy[i, 0] = pose[0]
                xy[i, 1] = pose[1]
                if hit:
                    collisions += 1
                    self.markers.append((float(pose[0]), float(pose[1])))
                done = i + 1
        except Exception as exc:  # a controller bug pauses the viewer instead of closing it
            self.paused = True
            self.show_message(f"controller {self.controller_name} failed: {exc!r}")
        self._next_action = None
        self.steps += done
        self.collisions += collisions
        self._rate_steps += done
        if collisions:
            self._flash_until = time.monotonic() + FLASH_S
        if done:
            self.trail.extend(xy[:done])
            self._add_heat(xy[:done])
        return done

    def _add_heat(self, xy: np.ndarray) -> None:
        px = self.renderer.to_px_array(xy)
        rows, cols = self.heat.shape
        w, h = self.renderer.size
        ix = np.clip((px[:, 0] * cols / w).astype(np.int64), 0, cols - 1)
        iy = np.clip((px[:, 1] * rows / h).astype(np.int64), 0, rows - 1)
        np.add.at(self.heat, (iy, ix), 1)

    def update(self, dt: float) -> int:
        """Advance by the speed setting for ``dt`` seconds of wall time.

        At a finite speed the steps owed (``speed * dt``) are taken, fractions carried
        to the next call; at unlimited speed as many steps as fit in
        :attr:`frame_budget_s`. Nothing moves while paused or while the robot is
        being placed.

        Returns
        -------
        int
            Steps taken.
        """
        n = 0
        if self.paused or self._drag is not None or not self.running:
            self._debt = 0.0
        elif math.isinf(self.speed):
            n = self.advance(sys.maxsize, budget_s=self.frame_budget_s)
        else:
            self._debt += self.speed * min(max(float(dt), 0.0), MAX_DT_S)
            due = int(self._debt)
            if due:
                n = self.advance(due, budget_s=self.frame_budget_s)
            # Steps that did not fit are dropped, so the measured rate shows the limit.
            self._debt = self._debt - due if n == due else 0.0
        self._measure()
        return n

    def _measure(self) -> None:
        now = time.perf_counter()
        elapsed = now - self._rate_t0
        if elapsed >= RATE_WINDOW_S:
            self.measured_rate = self._rate_steps / elapsed
            self._rate_t0 = now
            self._rate_steps = 0

    def step_once(self) -> int:
        """Pause and take exactly one step; return 1 (0 if the controller failed)."""
        self.paused = True
        return self.advance(1)

    def next_action(self) -> int | None:
        """The action the controller chooses now (the next step's), or ``None`` on error."""
        if self._next_action is None:
            try:
                self._next_action = int(self.controller(self.sim.observation))
            except Exception as exc:  # shown, not raised: the viewer keeps running
                self.show_message(f"controller {self.controller_name} failed: {exc!r}")
                return None
        return self._next_action

    def set_speed_index(self, index: int) -> None:
        """Choose speed ``SPEED_LADDER[index]`` (clamped to the ladder)."""
        self.speed_index = min(max(int(index), 0), len(SPEED_LADDER) - 1)
        self._debt = 0.0
