"""The viewer's input: its key bindings, the mouse that places and turns the robot,
and the window's close button.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from qlwr.viewer.panel import format_speed

DRAG_MIN_PX = 4  # mouse travel (pixels) before a drag sets the heading


class EventsMixin:
    """Pygame events turned into a :class:`~qlwr.viewer.app.ViewerApp`'s actions."""

    _drag: tuple[tuple[int, int], float, float] | None
    _mouse: tuple[int, int]

    @property
    def dragging(self) -> bool:
        """Whether the mouse button is held after placing the robot."""
        return self._drag is not None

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
