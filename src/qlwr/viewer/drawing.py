"""A frame of the viewer: the arena view (by :mod:`qlwr.sim.draw`), the overlays
over it (the drag line, PAUSED, a message) and the side panel.
"""

from __future__ import annotations

import textwrap
import time

import numpy as np

from qlwr.sim.draw import coverage_overlay, surface_array
from qlwr.sim.robot import ACTION_NAMES
from qlwr.sim.sensors import BUMP_NAMES
from qlwr.viewer.controllers import q_estimates, quantized_state
from qlwr.viewer.panel import ACCENT, PANEL_BG, TEXT, WARN, PanelInfo

MESSAGE_S = 4.0  # seconds a message stays on screen


class DrawingMixin:
    """The drawing of a :class:`~qlwr.viewer.app.ViewerApp`'s frames."""

    message: str
    _message_until: float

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

    def show_message(self, text: str, seconds: float = MESSAGE_S) -> None:
        """Show ``text`` over the arena view for a few seconds."""
        self.message = text
        self._message_until = time.monotonic() + seconds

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
