"""The interactive viewer: watch, pause, place the robot, slow down, show the IR rays.

The thesis' simulator earned its graphical interface by making bugs visible (3.3):
a robot escaping the arena or entering an obstacle is obvious on screen and
invisible in a log. :class:`ViewerApp` is a small state machine around a
:class:`~qlwr.sim.simulator.Simulator`: :meth:`ViewerApp.handle_event` takes pygame
events, :meth:`ViewerApp.update` advances the simulation by the speed setting and
:meth:`ViewerApp.render` returns the frame, so tests drive it with synthetic events
and no display. The arena view is drawn by :mod:`qlwr.sim.draw`, the same code as
the Gymnasium env's ``rgb_array`` mode; the side panel by :mod:`qlwr.viewer.panel`.
"""

from __future__ import annotations

import math
import os
import sys
import textwrap
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import atomic_output, check_png
from qlwr.control.base import Controller, QValueSource
from qlwr.sim.arena import list_arenas
from qlwr.sim.draw import Renderer, coverage_overlay, import_pygame, surface_array
from qlwr.sim.robot import ACTION_NAMES
from qlwr.sim.sensors import BUMP_NAMES
from qlwr.sim.simulator import Simulator
from qlwr.viewer.controllers import (
    CONTROLLER_NAMES,
    controller_label,
    make_controller,
    q_estimates,
    quantized_state,
)
from qlwr.viewer.panel import (
    ACCENT,
    PANEL_BG,
    PANEL_MIN_HEIGHT_PX,
    PANEL_WIDTH_PX,
    TEXT,
    WARN,
    Panel,
    PanelInfo,
    format_speed,
)
from qlwr.viewer.recorder import Recorder, ffmpeg_available, next_free_path

SPEED_LADDER: tuple[float, ...] = (
    1.0,
    2.0,
    5.0,
    10.0,
    20.0,
    50.0,
    100.0,
    200.0,
    500.0,
    1_000.0,
    2_000.0,
    5_000.0,
    10_000.0,
    20_000.0,
    50_000.0,
    math.inf,
)
"""Speeds in steps per second that ``+`` and ``-`` move through; ``inf`` is unlimited."""

DEFAULT_SPEED = 100.0  # steps per second (5x real time with the 50 ms control period)
FPS = 30  # frames per second of the window
FRAME_BUDGET_S = 0.7 / FPS  # seconds of each frame spent stepping at full speed
MAX_DT_S = 0.25  # longest wall-time gap made up for after a stall, in seconds
CHUNK_STEPS = 256  # steps between two looks at the clock
TRAIL_STEPS = 4000  # positions kept for the trail
MARKER_COUNT = 200  # recent collision points marked on the arena
HEAT_CELL_PX = 6  # side of a coverage cell in pixels
FLASH_S = 0.25  # seconds the robot stays red after a collision
MESSAGE_S = 4.0  # seconds a message stays on screen
DRAG_MIN_PX = 4  # mouse travel (pixels) before a drag sets the heading
RECORD_FPS = 15  # frames per second of recordings made from the window
RATE_WINDOW_S = 0.5  # seconds over which steps/s is measured


class _Trail:
    """The last ``capacity`` robot positions, kept in one array for drawing."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._buf = np.empty((2 * capacity, 2))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        self._n = 0

    def extend(self, xy: np.ndarray) -> None:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)[-self.capacity :]
        if self._n + len(xy) > len(self._buf):
            keep = self.capacity - len(xy)
            self._buf[:keep] = self._buf[self._n - keep : self._n]
            self._n = keep
        self._buf[self._n : self._n + len(xy)] = xy
        self._n += len(xy)

    def array(self) -> np.ndarray:
        """The positions, oldest first, as an ``(N, 2)`` view."""
        return self._buf[max(0, self._n - self.capacity) : self._n]


def _nearest_speed_index(speed: float) -> int:
    """Index of the ladder speed nearest to ``speed`` (in ratio)."""
    if not speed > 0:
        raise ValueError(f"speed: expected steps per second > 0 (or inf), got {speed}")
    if math.isinf(speed):
        return len(SPEED_LADDER) - 1
    finite = [s for s in SPEED_LADDER if math.isfinite(s)]
    return min(range(len(finite)), key=lambda k: abs(math.log(finite[k] / speed)))


def check_screenshot(path: str | os.PathLike, option: str = "--screenshot") -> Path:
    """Refuse a screenshot name that does not end in ``.png`` or names another file.

    Parameters
    ----------
    path
        Where the screenshot would go.
    option
        How error messages name it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If ``path`` does not end in ``.png``, is a folder, or is an existing file that
        is not a PNG image (a Q-table, a run record, ...); nothing is written.
    """
    return check_png(path, option=option)


class ViewerApp:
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
        :data:`SPEED_LADDER`; ``inf`` is unlimited).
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
        self.speed_index = _nearest_speed_index(float(speed))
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

    # ------------------------------------------------------------------ properties

    @property
    def speed(self) -> float:
        """Set speed in steps per second (``inf``: as fast as the machine goes)."""
        return SPEED_LADDER[self.speed_index]

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's pose ``(x_m, y_m, theta_rad)``."""
        return self.sim.pose

    @property
    def frame_size(self) -> tuple[int, int]:
        """``(width, height)`` of a frame in pixels: arena view plus side panel."""
        return self.canvas.get_size()

    @property
    def arena_rect(self) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the arena view inside a frame."""
        return (0, 0, *self.renderer.size)

    @property
    def panel_rect(self) -> tuple[int, int, int, int]:
        """``(x, y, width, height)`` of the side panel inside a frame."""
        return (self.size_px, 0, *self._panel_surface.get_size())

    @property
    def dragging(self) -> bool:
        """Whether the mouse button is held after placing the robot."""
        return self._drag is not None

    # ------------------------------------------------------------------ setup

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
        self.trail = _Trail(TRAIL_STEPS)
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

    # ------------------------------------------------------------------ simulation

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

    def set_speed_index(self, index: int) -> None:
        """Choose speed ``SPEED_LADDER[index]`` (clamped to the ladder)."""
        self.speed_index = min(max(int(index), 0), len(SPEED_LADDER) - 1)
        self._debt = 0.0

    # ------------------------------------------------------------------ events

    def _key_map(self) -> dict[int, Callable[[], Any]]:
        pg = self.pg
        faster = lambda: self._change_speed(+1)  # noqa: E731
        slower = lambda: self._change_speed(-1)  # noqa: E731
        actions: dict[tuple[int, ...], Callable[[], Any]] = {
            (pg.K_SPACE,): self.toggle_pause,
            (pg.K_PERIOD, pg.K_KP_PERIOD, pg.K_RIGHT): self.step_once,
            (pg.K_PLUS, pg.K_EQUALS, pg.K_KP_PLUS, pg.K_UP): faster,
            (pg.K_MINUS, pg.K_KP_MINUS, pg.K_DOWN): slower,
            (pg.K_r,): lambda: self._toggle("show_rays", "IR rays"),
            (pg.K_t,): lambda: self._toggle("show_trail", "trail"),
            (pg.K_h,): lambda: self._toggle("show_heat", "coverage heat"),
            (pg.K_c,): self.cycle_controller,
            (pg.K_a,): self.cycle_arena,
            (pg.K_s,): self._screenshot_key,
            (pg.K_v,): self._record_key,
            (pg.K_q, pg.K_ESCAPE): self.quit,
        }
        return {key: fn for keys, fn in actions.items() for key in keys}

    def handle_event(self, event: Any) -> None:
        """React to one pygame event (keys, mouse, window close).

        Parameters
        ----------
        event
            A ``pygame.event.Event``; synthetic events need only the attributes
            pygame gives them (``key`` for keys, ``pos`` and ``button`` for the mouse).
        """
        pg = self.pg
        kind = event.type
        if kind == pg.QUIT:
            self.quit()
        elif kind == pg.KEYDOWN:
            fn = self._keys.get(getattr(event, "key", None))
            if fn is None:
                fn = {
                    "+": self._keys[pg.K_PLUS],
                    "-": self._keys[pg.K_MINUS],
                    ".": self._keys[pg.K_PERIOD],
                }.get(getattr(event, "unicode", ""))
            if fn is not None:
                fn()
        elif kind == pg.MOUSEBUTTONDOWN and getattr(event, "button", 1) == 1:
            self._press(tuple(event.pos))
        elif kind == pg.MOUSEMOTION:
            self._mouse = tuple(event.pos)
            if self._drag is not None:
                self._drag_to(self._mouse)
        elif kind == pg.MOUSEBUTTONUP and getattr(event, "button", 1) == 1:
            if self._drag is not None:
                self._drag_to(tuple(event.pos))
                self._drag = None

    def _press(self, pos: tuple[int, int]) -> None:
        w, h = self.renderer.size
        if not (0 <= pos[0] < w and 0 <= pos[1] < h):
            return
        x, y = self.renderer.to_m(*pos)
        if not self.place_robot(x, y, self.sim.pose[2]):
            r = self.sim.world.robot.radius_m
            self.show_message(
                f"can't place the robot at ({x:.2f}, {y:.2f}) m: its body (radius {r} m) "
                "would overlap a wall or obstacle"
            )
            return
        self._drag = (pos, x, y)
        self._mouse = pos

    def _drag_to(self, pos: tuple[int, int]) -> None:
        assert self._drag is not None
        (px, py), x, y = self._drag
        self._mouse = pos
        dx, dy = pos[0] - px, pos[1] - py
        if math.hypot(dx, dy) < DRAG_MIN_PX:
            return
        self.place_robot(x, y, math.atan2(-dy, dx))  # screen y grows downwards

    def toggle_pause(self) -> None:
        """Pause or resume."""
        self.paused = not self.paused
        self._debt = 0.0

    def _change_speed(self, delta: int) -> None:
        self.set_speed_index(self.speed_index + delta)
        self.show_message(f"speed {format_speed(self.speed)}")

    def _toggle(self, attr: str, what: str) -> None:
        setattr(self, attr, not getattr(self, attr))
        self.show_message(f"{what} {'on' if getattr(self, attr) else 'off'}")

    def quit(self) -> None:
        """Stop the main loop (the window closes in :meth:`close`)."""
        self.running = False

    def show_message(self, text: str, seconds: float = MESSAGE_S) -> None:
        """Show ``text`` over the arena view for a few seconds."""
        self.message = text
        self._message_until = time.monotonic() + seconds

    # ------------------------------------------------------------------ output

    def panel_info(self) -> PanelInfo:
        """A snapshot of what the side panel shows."""
        sim = self.sim
        obs = sim.observation
        n_ir = sim.world.sensors.n_ir
        nxt = self.next_action()
        try:
            table_q, lwr_q = q_estimates(self.controller, obs, self.qsource)
        except Exception:  # a half-built estimator must not take the viewer down
            table_q = lwr_q = None
        try:
            state = quantized_state(self.controller, obs, self.quantizer)
        except Exception:  # as above: the panel shows "n/a"
            state = None
        period = sim.world.robot.control_period_s
        return PanelInfo(
            arena=sim.arena.name,
            controller=self.controller_name,
            paused=self.paused,
            speed=self.speed,
            measured=self.measured_rate,
            steps=self.steps,
            collisions=self.collisions,
            pose=sim.pose,
            ir=obs[:n_ir].tolist(),
            ir_names=[s.name for s in sim.world.sensors.ir],
            ir_max=sim.world.sensors.ir_max,
            bumps=obs[n_ir:].tolist(),
            bump_names=BUMP_NAMES[: len(obs) - n_ir],
            state=state,
            table_q=table_q,
            lwr_q=lwr_q,
            action_names=ACTION_NAMES,
            next_action=nxt,
            last_action=self.last_action,
            toggles={"r": self.show_rays, "t": self.show_trail, "h": self.show_heat},
            recording=self._recording_status(),
            real_time_steps=1.0 / period,
        )

    def _recording_status(self) -> str:
        if self.recorder is None:
            return ""
        return f"REC {self.recorder.seconds:.0f} s"

    def render(self) -> np.ndarray:
        """Draw the arena view and the side panel; return the frame, ``(H, W, 3)`` uint8."""
        sim = self.sim
        now = time.monotonic()
        heat = None
        if self.show_heat and self.heat.any():
            heat = coverage_overlay(self.heat)
        self.renderer.draw_surface(
            sim.robot.pose,
            sim.rays() if self.show_rays else None,
            sim.robot.obs,
            trail=self.trail.array() if self.show_trail else None,
            heat=heat,
            markers=np.asarray(self.markers) if self.markers else None,
            bumped=True if now < self._flash_until else None,
        )
        self.canvas.fill(PANEL_BG)
        self.canvas.blit(self.renderer.surface, (0, 0))
        self._draw_overlays(now)
        self.panel.draw(self._panel_surface, self.panel_info())
        self._frame_no += 1
        return surface_array(self.canvas)

    def _draw_overlays(self, now: float) -> None:
        pg, surf = self.pg, self.canvas
        if self._drag is not None:
            pg.draw.line(surf, ACCENT, self._drag[0], self._mouse, 2)
        if self.paused:
            img = self._font.render("PAUSED", True, TEXT)
            pg.draw.rect(surf, WARN, (6, 6, img.get_width() + 12, img.get_height() + 6), 0, 4)
            surf.blit(img, (12, 9))
        if self.message and now < self._message_until:
            w, h = self.renderer.size
            width_chars = max(20, (w - 24) // 8)
            lines = textwrap.wrap(self.message, width_chars)[:3]
            imgs = [self._font.render(line, True, TEXT) for line in lines]
            box_h = sum(i.get_height() for i in imgs) + 10
            top = h - box_h - 8
            pg.draw.rect(surf, PANEL_BG, (8, top, w - 16, box_h), 0, 4)
            y = top + 5
            for img in imgs:
                surf.blit(img, (14, y))
                y += img.get_height()

    def screenshot(self, path: str | os.PathLike | None = None) -> Path:
        """Render and save the current frame as a PNG; return its path.

        Without ``path`` the file goes to :attr:`out_dir` under the next free
        ``qlwr-<arena>-NNNN.png`` name, so no earlier screenshot is overwritten. A
        given ``path`` must end in ``.png`` and may only replace a PNG image
        (:func:`check_screenshot`).
        """
        if path is None:
            path = next_free_path(self.out_dir, f"qlwr-{self.sim.arena.name}", ".png")
        path = check_screenshot(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.render()
        # Written whole to a temporary file, then renamed over the target.
        with atomic_output(path, "wb") as fh:
            self.pg.image.save(self.canvas, fh, "png")
        return path

    def start_recording(
        self, path: str | os.PathLike | None = None, fps: float = RECORD_FPS
    ) -> Path:
        """Start recording frames (GIF or MP4 by suffix); return the file's path.

        Without ``path`` an MP4 is recorded when ``imageio-ffmpeg`` is installed, else
        a GIF. An MP4 asked for without ``imageio-ffmpeg`` falls back to a GIF, with a
        message.

        Raises
        ------
        ValueError
            If already recording, or imageio is missing.
        """
        if self.recorder is not None:
            raise ValueError(f"already recording to {self.recorder.path}")
        if path is None:
            suffix = ".mp4" if ffmpeg_available() else ".gif"
            path = next_free_path(self.out_dir, f"qlwr-{self.sim.arena.name}", suffix)
        self.recorder = Recorder(path, fps=fps, fallback_to_gif=True)
        self.show_message(self.recorder.note or f"recording {self.recorder.path}")
        return self.recorder.path

    def stop_recording(self) -> Path | None:
        """Finish the recording, if any; return its path."""
        if self.recorder is None:
            return None
        rec, self.recorder = self.recorder, None
        path = rec.close()
        self.show_message(f"saved {path} ({rec.n_frames} frames)")
        return path

    def record(self, frame: np.ndarray) -> None:
        """Add ``frame`` to the recording, if one is running; stop it when full."""
        if self.recorder is None:
            return
        if not self.recorder.add(frame):
            limit = self.recorder.max_frames
            path = self.stop_recording()
            self.show_message(
                f"recording stopped at its limit of {limit} frames: saved {path} "
                "(MP4 has no limit: pip install imageio-ffmpeg)"
            )

    def _screenshot_key(self) -> None:
        try:
            path = self.screenshot()
        except (OSError, ValueError) as exc:
            self.show_message(f"screenshot failed: {exc}")
            return
        self.show_message(f"saved {path}")

    def _record_key(self) -> None:
        try:
            if self.recorder is None:
                self.start_recording()
            else:
                self.stop_recording()
        except (OSError, ValueError) as exc:
            self.recorder = None
            self.show_message(f"recording failed: {exc}")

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
