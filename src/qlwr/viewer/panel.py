"""The viewer's side panel: sensor readings, state, Q-values, counters and keys.

The panel draws a :class:`PanelInfo` snapshot and knows nothing of the simulator,
so what it shows is exactly what the app put in the snapshot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PANEL_WIDTH_PX = 340
PANEL_MIN_HEIGHT_PX = 600

PANEL_BG = (30, 32, 38)
TEXT = (228, 228, 228)
DIM = (150, 152, 162)
ACCENT = (110, 170, 255)
GOOD = (120, 210, 120)
WARN = (245, 100, 90)
BAR_BG = (58, 60, 68)
BAR_IR = (225, 175, 70)  # deliberately not draw.RAY, so ray pixels stay countable
RULE = (70, 72, 82)

KEYS: tuple[tuple[str, str], ...] = (
    ("space", "pause / resume"),
    (". or right", "one step (pauses)"),
    ("+ - up down", "slower / faster"),
    ("r", "IR rays on / off"),
    ("t", "trail on / off"),
    ("h", "coverage heat on / off"),
    ("c", "next controller"),
    ("a", "next arena"),
    ("s", "screenshot (PNG)"),
    ("v", "start / stop recording"),
    ("q or Esc", "quit"),
    ("mouse", "press: place robot, drag: heading"),
)
"""The keys, as shown on screen: ``(keys, what they do)``."""


@dataclass
class PanelInfo:
    """What the side panel shows, one frame's worth.

    Parameters
    ----------
    arena, controller
        Names of the arena and the controller.
    paused
        Whether the simulation is paused.
    speed
        Set speed in steps per second (``inf``: as fast as possible).
    measured
        Measured steps per second.
    steps, collisions
        Counters since the last reset.
    pose
        ``(x_m, y_m, theta_rad)``.
    ir, ir_names, ir_max
        Raw IR readings, their sensor names and the ADC maximum.
    bumps, bump_names
        Bump switch states (0/1) and their names.
    state
        Quantised table state, or ``None`` when not available.
    table_q, lwr_q
        Q-value of every action from the table and from LWR, or ``None``.
    action_names
        Names of the actions, in action order.
    next_action
        The action the controller chooses in this state (the next step's).
    last_action
        The action of the last step, or ``None``.
    toggles
        On/off state by key: ``{"r": True, ...}``.
    recording
        Short recording status (``""`` when not recording).
    real_time_steps
        Steps per second that correspond to real time (1 / control period).
    """

    arena: str = ""
    controller: str = ""
    paused: bool = False
    speed: float = 0.0
    measured: float = 0.0
    steps: int = 0
    collisions: int = 0
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ir: Sequence[float] = ()
    ir_names: Sequence[str] = ()
    ir_max: float = 255.0
    bumps: Sequence[float] = ()
    bump_names: Sequence[str] = ()
    state: int | None = None
    table_q: np.ndarray | None = None
    lwr_q: np.ndarray | None = None
    action_names: Sequence[str] = ()
    next_action: int | None = None
    last_action: int | None = None
    toggles: dict[str, bool] = field(default_factory=dict)
    recording: str = ""
    real_time_steps: float = 20.0


def format_speed(steps_per_s: float) -> str:
    """``"100 steps/s"``, or ``"unlimited"`` for ``inf``."""
    if math.isinf(steps_per_s):
        return "unlimited"
    return f"{steps_per_s:,.0f} steps/s"


def _short(name: str) -> str:
    """``front_left`` -> ``FL``, ``bump_back`` -> ``B``."""
    parts = [p for p in name.split("_") if p != "bump"]
    return "".join(p[0].upper() for p in parts) or name[:2]


class Panel:
    """Draws a :class:`PanelInfo` into a rectangle of a pygame surface.

    Parameters
    ----------
    pg
        The pygame module (fonts must be initialisable).
    width_px, height_px
        Size of the panel in pixels.
    """

    LINE_PX = 17  # line height of the body font

    def __init__(self, pg: Any, width_px: int = PANEL_WIDTH_PX, height_px: int = 600) -> None:
        self.pg = pg
        pg.font.init()
        self.width = int(width_px)
        self.height = int(height_px)
        self.font = pg.font.Font(None, 19)
        self.small = pg.font.Font(None, 16)
        self.title = pg.font.Font(None, 24)
        self.help_rect = pg.Rect(0, 0, 0, 0)
        """Where the list of keys went in the last :meth:`draw`, in panel coordinates."""

    def _text(self, surf, pos, text, color=TEXT, font=None) -> int:
        img = (font or self.font).render(text, True, color)
        surf.blit(img, pos)
        return img.get_width()

    def _rule(self, surf, y: int, label: str) -> int:
        self._text(surf, (10, y), label.upper(), DIM, self.small)
        w = self.small.size(label.upper())[0]
        self.pg.draw.line(surf, RULE, (16 + w, y + 6), (self.width - 10, y + 6), 1)
        return y + 16

    def draw(self, surf, info: PanelInfo) -> None:
        """Draw ``info`` over the whole of ``surf`` (a surface of the panel's size)."""
        surf.fill(PANEL_BG)
        y = self._header(surf, info, 8)
        y = self._sensors(surf, info, y + 6)
        y = self._values(surf, info, y + 6)
        self._keys(surf, info, y + 6)

    def _header(self, surf, info: PanelInfo, y: int) -> int:
        self._text(surf, (10, y), "qlwr viewer", TEXT, self.title)
        if info.recording:
            w = self.font.size(info.recording)[0]
            self.pg.draw.circle(surf, WARN, (self.width - w - 22, y + 9), 5)
            self._text(surf, (self.width - w - 10, y + 3), info.recording, WARN)
        y += 26
        self._text(surf, (10, y), "arena", DIM)
        self._text(surf, (90, y), info.arena)
        y += self.LINE_PX
        self._text(surf, (10, y), "controller", DIM)
        self._text(surf, (90, y), info.controller)
        y += self.LINE_PX
        status, colour = ("PAUSED", WARN) if info.paused else ("RUNNING", GOOD)
        self._text(surf, (10, y), status, colour)
        speed = format_speed(info.speed)
        if not math.isinf(info.speed) and info.real_time_steps > 0:
            speed += f"  ({info.speed / info.real_time_steps:g}x real time)"
        self._text(surf, (90, y), speed)
        y += self.LINE_PX
        self._text(surf, (10, y), "measured", DIM)
        self._text(surf, (90, y), f"{info.measured:,.0f} steps/s")
        y += self.LINE_PX
        self._text(surf, (10, y), "step", DIM)
        self._text(surf, (90, y), f"{info.steps:,}")
        self._text(surf, (180, y), "collisions", DIM)
        self._text(surf, (260, y), f"{info.collisions:,}")
        y += self.LINE_PX
        x, yy, th = info.pose
        self._text(surf, (10, y), "pose", DIM)
        self._text(surf, (90, y), f"x {x:.3f} m   y {yy:.3f} m   {math.degrees(th):+.1f} deg")
        return y + self.LINE_PX

    def _sensors(self, surf, info: PanelInfo, y: int) -> int:
        pg = self.pg
        y = self._rule(surf, y, "IR sensors (raw ADC)")
        bar_x, bar_w = 110, 160
        for name, value in zip(info.ir_names, info.ir, strict=False):
            self._text(surf, (10, y), name, DIM)
            pg.draw.rect(surf, BAR_BG, (bar_x, y + 2, bar_w, 11))
            frac = min(max(float(value) / info.ir_max, 0.0), 1.0) if info.ir_max > 0 else 0.0
            if frac > 0:
                pg.draw.rect(surf, BAR_IR, (bar_x, y + 2, max(1, round(frac * bar_w)), 11))
            self._text(surf, (bar_x + bar_w + 8, y), f"{float(value):5.0f}")
            y += self.LINE_PX
        self._text(surf, (10, y), "bumps", DIM)
        x = bar_x
        for name, value in zip(info.bump_names, info.bumps, strict=False):
            on = float(value) > 0
            label = _short(name)
            w = max(26, self.small.size(label)[0] + 8)
            pg.draw.rect(surf, WARN if on else BAR_BG, (x, y + 1, w, 14), border_radius=3)
            self._text(surf, (x + 4, y + 2), label, TEXT if on else DIM, self.small)
            x += w + 6
        y += self.LINE_PX
        self._text(surf, (10, y), "state", DIM)
        self._text(surf, (bar_x, y), "n/a" if info.state is None else f"{info.state}")
        return y + self.LINE_PX

    def _values(self, surf, info: PanelInfo, y: int) -> int:
        pg = self.pg
        y = self._rule(surf, y, "Q-values")
        col0, col_w = 80, 62
        for k, name in enumerate(info.action_names):
            x = col0 + k * col_w
            if k == info.next_action:
                pg.draw.rect(surf, ACCENT, (x - 3, y - 1, col_w - 4, 3 * self.LINE_PX + 1), 1)
            self._text(surf, (x, y), name, ACCENT if k == info.next_action else DIM)
        y += self.LINE_PX
        for label, q in (("table", info.table_q), ("LWR", info.lwr_q)):
            self._text(surf, (10, y), label, DIM)
            if q is None:
                self._text(surf, (col0, y), "n/a", DIM)
            else:
                best = int(np.argmax(q))
                for k, v in enumerate(q):
                    self._text(
                        surf, (col0 + k * col_w, y), f"{v:7.2f}", GOOD if k == best else TEXT
                    )
            y += self.LINE_PX
        names = info.action_names
        nxt = names[info.next_action] if info.next_action is not None else "n/a"
        last = names[info.last_action] if info.last_action is not None else "-"
        self._text(surf, (10, y + 2), "action", DIM)
        self._text(surf, (col0, y + 2), nxt, ACCENT)
        self._text(surf, (col0 + 2 * col_w, y + 2), "last", DIM)
        self._text(surf, (col0 + 2 * col_w + 40, y + 2), last)
        return y + self.LINE_PX + 2

    def _keys(self, surf, info: PanelInfo, y: int) -> None:
        y = self._rule(surf, y, "keys")
        top = y
        line = 15
        for keys, what in KEYS:
            if y + line > self.height:
                break
            self._text(surf, (10, y), keys, ACCENT, self.small)
            self._text(surf, (100, y), what, TEXT, self.small)
            key = keys[0]
            if key in info.toggles:
                on = info.toggles[key]
                self._text(surf, (290, y), "on" if on else "off", GOOD if on else DIM, self.small)
            y += line
        self.help_rect = self.pg.Rect(0, top, self.width, y - top)
