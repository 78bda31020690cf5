"""The interactive viewer: watch, pause, place the robot, slow down, show the IR rays.

The thesis' simulator earned its graphical interface by making bugs visible (3.3):
a robot escaping the arena or entering an obstacle is obvious on screen and
invisible in a log. :class:`ViewerApp` is a small state machine around a
:class:`~qlwr.sim.simulator.Simulator`: :meth:`ViewerApp.handle_event` takes pygame
events, :meth:`ViewerApp.update` advances the simulation by the speed setting and
:meth:`ViewerApp.render` returns the frame, so tests drive it with synthetic events
and no display. The arena view is drawn by :mod:`qlwr.sim.draw`, the same code as
the Gymnasium env's ``rgb_array`` mode; the side panel by :mod:`qlwr.viewer.panel`.

This module holds the window and its main loop; the application's parts are mixed in
from one module each:

* :mod:`qlwr.viewer.scene`: the arena, the controller and the robot's placing;
* :mod:`qlwr.viewer.stepping`: steps by the speed setting (:mod:`qlwr.viewer.speed`);
* :mod:`qlwr.viewer.events`: keys and mouse;
* :mod:`qlwr.viewer.drawing`: the frame, its overlays and the side panel;
* :mod:`qlwr.viewer.capture`: screenshots and recordings.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.control.base import QValueSource
from qlwr.sim.arena import list_arenas
from qlwr.sim.draw import import_pygame
from qlwr.viewer.capture import RECORD_FPS, CaptureMixin
from qlwr.viewer.controllers import CONTROLLER_NAMES
from qlwr.viewer.drawing import DrawingMixin
from qlwr.viewer.events import EventsMixin
from qlwr.viewer.panel import PANEL_MIN_HEIGHT_PX, PANEL_WIDTH_PX, Panel
from qlwr.viewer.recorder import Recorder
from qlwr.viewer.scene import SceneMixin
from qlwr.viewer.speed import DEFAULT_SPEED, nearest_speed_index
from qlwr.viewer.stepping import CHUNK_STEPS, SteppingMixin

FPS = 30  # frames per second of the window
FRAME_BUDGET_S = 0.7 / FPS  # seconds of each frame spent stepping at full speed


class ViewerApp(SceneMixin, SteppingMixin, EventsMixin, DrawingMixin, CaptureMixin):
    """An interactive (or headless) view of one robot in an arena.

    Parameters
    ----------
    arena
        Shipped arena name or path of an arena file.
    controller
        ``"random"``, ``"forward"``, ``"table"``, ``"lwr"`` or a path (see
        :func:`~qlwr.viewer.controllers.make_controller`).
    seed
        Seed of the start pose, the sensor noise and the random controller.
    headless
        Draw off-screen only; no window and no display needed.
    size_px
        Side of the square arena view in pixels; the side panel is added on the right.
    speed
        Initial speed in steps per second (rounded to the nearest of
        :data:`~qlwr.viewer.speed.SPEED_LADDER`; ``inf`` is unlimited).
    out_dir
        Folder for screenshots and recordings started from the keyboard.
    qsource
        Optional source of table and LWR Q-values for the panel: a
        :class:`~qlwr.control.QValueSource`, or any object with its ``table_q`` and
        ``lwr_q`` methods.
    controllers
        Specs that ``c`` cycles through (default: :data:`CONTROLLER_NAMES`).
    pose
        Start pose ``(x_m, y_m, theta_rad)``; default a random free pose.
    show_rays, show_trail, show_heat
        Initial state of the IR-ray, trail and coverage-heat toggles.

    Raises
    ------
    ValueError
        If the arena or the controller cannot be loaded, the pose is not free, or a
        window is asked for and there is no display.

    Examples
    --------
    >>> app = ViewerApp("arena1", "forward", seed=0)
    >>> app.advance(10)
    10
    >>> app.render().shape
    (600, 940, 3)
    """

    def __init__(
        self,
        arena: str | os.PathLike = "arena1",
        controller: str = "random",
        *,
        seed: int | None = 0,
        headless: bool = True,
        size_px: int = 600,
        speed: float = DEFAULT_SPEED,
        out_dir: str | os.PathLike = ".",
        qsource: QValueSource | None = None,
        controllers: Sequence[str] | None = None,
        pose: tuple[float, float, float] | None = None,
        show_rays: bool = True,
        show_trail: bool = True,
        show_heat: bool = False,
        preset: Any = None,
    ) -> None:
        from qlwr.presets import load_preset

        self.preset = load_preset(preset)
        if size_px < 100:
            raise ValueError(f"size_px: expected at least 100 pixels, got {size_px}")
        self.pg = pg = import_pygame()
        self.seed = seed
        self.headless = bool(headless)
        self.size_px = int(size_px)
        self.out_dir = Path(out_dir)
        self.qsource = qsource
        self.show_rays = bool(show_rays)
        self.show_trail = bool(show_trail)
        self.show_heat = bool(show_heat)
        self.speed_index = nearest_speed_index(float(speed))
        self.paused = False
        self.running = True
        self.frame_budget_s = FRAME_BUDGET_S
        self.message = ""
        self._message_until = 0.0
        self._flash_until = 0.0
        self._drag: tuple[tuple[int, int], float, float] | None = None
        self._mouse: tuple[int, int] = (0, 0)
        self._debt = 0.0  # steps owed at a finite speed, carried between frames
        self._frame_no = 0
        self._last_tick: float | None = None
        self._rate_t0 = time.perf_counter()
        self._rate_steps = 0
        self.measured_rate = 0.0
        self.recorder: Recorder | None = None
        self._xy = np.empty((CHUNK_STEPS, 2))

        height = max(self.size_px, PANEL_MIN_HEIGHT_PX)
        size = (self.size_px + PANEL_WIDTH_PX, height)
        self.window = None
        if not self.headless:
            try:
                pg.display.init()
                driver = pg.display.get_driver()
                # SDL falls back to an invisible driver when there is no display; a
                # window nobody can see (or close) is only wanted when asked for.
                if driver in ("offscreen", "dummy") and os.environ.get("SDL_VIDEODRIVER") != driver:
                    pg.display.quit()
                    raise pg.error(f"no display found (SDL picked the {driver!r} driver)")
                self.window = pg.display.set_mode(size)
            except pg.error as exc:
                raise ValueError(
                    f"cannot open a window ({exc}); use --headless for runs without a display"
                ) from exc
        self.canvas = pg.Surface(size)
        self.panel = Panel(pg, PANEL_WIDTH_PX, height)
        self._panel_surface = self.canvas.subsurface(
            pg.Rect(self.size_px, 0, PANEL_WIDTH_PX, height)
        )
        self._font = pg.font.Font(None, 20)
        self.quantizer = self.preset.quantizer

        arena_spec = os.fspath(arena)
        self.arena_specs: list[str] = list_arenas()
        if arena_spec not in self.arena_specs:
            self.arena_specs.insert(0, arena_spec)
        self.controller_specs: list[str] = list(controllers or CONTROLLER_NAMES)
        if controller not in self.controller_specs:
            self.controller_specs.insert(0, controller)
        self.set_controller(controller)
        self.set_arena(arena_spec, pose=pose)
        self._keys = self._key_map()

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's pose ``(x_m, y_m, theta_rad)``."""
        return self.sim.pose

    # ------------------------------------------------------------------ main loop

    def tick(self, dt: float | None = None) -> bool:
        """One frame: handle window events, advance, draw, record, show.

        Parameters
        ----------
        dt
            Seconds since the last frame (default: measured from the clock).

        Returns
        -------
        bool
            ``False`` once the user has quit.
        """
        now = time.perf_counter()
        if dt is None:
            dt = 0.0 if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        if self.window is not None:
            for event in self.pg.event.get():
                self.handle_event(event)
        if not self.running:
            return False
        self.update(dt)
        frame = self.render()
        if self.recorder is not None and self._frame_no % max(1, round(FPS / RECORD_FPS)) == 0:
            self.record(frame)
        if self.window is not None:
            self.window.blit(self.canvas, (0, 0))
            self.pg.display.flip()
        return self.running

    def run(self) -> None:
        """Run the window until the user quits, then close it."""
        clock = self.pg.time.Clock()
        try:
            while self.tick():
                clock.tick(FPS)
        finally:
            self.close()

    def close(self) -> None:
        """Finish any recording and close the window."""
        self.stop_recording()
        if self.window is not None:
            self.pg.display.quit()
            self.window = None
