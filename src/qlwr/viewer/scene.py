"""What the viewer shows: its arena, its controller, the robot's pose, and the
counters, trail, collision markers and coverage heat that restart with them.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from qlwr.control.base import Controller
from qlwr.sim.draw import Renderer
from qlwr.sim.simulator import Simulator
from qlwr.viewer.controllers import controller_label, make_controller
from qlwr.viewer.trail import Trail

TRAIL_STEPS = 4000  # positions kept for the trail
MARKER_COUNT = 200  # recent collision points marked on the arena
HEAT_CELL_PX = 6  # side of a coverage cell in pixels


class SceneMixin:
    """The arena and controller of a :class:`~qlwr.viewer.app.ViewerApp`, switched and
    cycled, and the placing of its robot."""

    sim: Simulator
    renderer: Renderer
    controller: Controller
    heat: np.ndarray
    trail: Trail
    markers: deque[tuple[float, float]]

    def set_arena(self, spec: str, pose: tuple[float, float, float] | None = None) -> None:
        """Switch to arena ``spec`` (name or path); counters, trail and heat restart.

        Raises
        ------
        ValueError
            If the arena cannot be loaded or ``pose`` is not free in it.
        """
        sim = Simulator(spec, self.preset.robot, self.preset.sensors, seed=self.seed)
        if pose is not None:
            sim.reset(pose=pose)
        self.sim = sim
        self.arena_spec = spec
        self.renderer = Renderer(sim.world, size_px=self.size_px)
        rows = max(1, self.size_px // HEAT_CELL_PX)
        self.heat = np.zeros((rows, rows), dtype=np.int64)
        self.trail = Trail(TRAIL_STEPS)
        self.trail.extend(sim.robot.pose[:2])
        self.markers: deque[tuple[float, float]] = deque(maxlen=MARKER_COUNT)
        self._reset_counters()
        if self.window is not None:
            self.pg.display.set_caption(f"qlwr view - {sim.arena.name}")

    def set_controller(self, spec: str) -> None:
        """Drive with controller ``spec``; the counters restart.

        Raises
        ------
        ValueError
            If the controller cannot be loaded (see
            :func:`~qlwr.viewer.controllers.make_controller`).
        """
        self.controller: Controller = make_controller(spec, seed=self.seed)
        self.controller_spec = spec
        self.controller_name = controller_label(self.controller, spec)
        if hasattr(self, "sim"):
            self._reset_counters()

    def _reset_counters(self) -> None:
        self.steps = 0
        self.collisions = 0
        self.last_action: int | None = None
        self._next_action: int | None = None
        self._debt = 0.0

    def cycle_arena(self) -> None:
        """Switch to the next arena of :attr:`arena_specs`."""
        k = (self.arena_specs.index(self.arena_spec) + 1) % len(self.arena_specs)
        try:
            self.set_arena(self.arena_specs[k])
        except ValueError as exc:
            self.show_message(str(exc))
            return
        self.show_message(f"arena {self.sim.arena.name}")

    def cycle_controller(self) -> None:
        """Switch to the next controller of :attr:`controller_specs` that loads.

        Controllers that cannot be loaded (e.g. not trained yet) are skipped, and
        the first reason is shown.
        """
        specs = self.controller_specs
        start = specs.index(self.controller_spec) if self.controller_spec in specs else -1
        skipped: list[str] = []
        for k in range(1, len(specs) + 1):
            spec = specs[(start + k) % len(specs)]
            if spec == self.controller_spec:
                break
            try:
                self.set_controller(spec)
            except ValueError as exc:
                skipped.append(str(exc))
                continue
            break
        text = f"controller {self.controller_name}"
        if skipped:
            text += f" (skipped: {skipped[0]})"
        self.show_message(text)

    def place_robot(self, x: float, y: float, theta: float) -> bool:
        """Put the robot at ``(x, y)`` heading ``theta``; ``False`` if not free there."""
        try:
            self.sim.reset(pose=(x, y, theta))
        except ValueError:
            return False
        self._next_action = None
        self._flash_until = 0.0
        self.trail.clear()
        self.trail.extend(self.sim.robot.pose[:2])
        return True
