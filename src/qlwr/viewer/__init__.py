"""Interactive viewer of the simulator: ``qlwr view``.

Watch the robot, pause it, place it with the mouse, slow it down to one step a
second, toggle its IR rays (thesis 3.3, 3.4.6). :class:`ViewerApp` runs in a window
or headless; see ``docs/viewer.md``.
"""

from qlwr.viewer.app import ViewerApp
from qlwr.viewer.controllers import (
    CONTROLLER_NAMES,
    ForwardController,
    RandomController,
    make_controller,
)
from qlwr.viewer.panel import KEYS
from qlwr.viewer.recorder import Recorder
from qlwr.viewer.speed import SPEED_LADDER

__all__ = [
    "CONTROLLER_NAMES",
    "KEYS",
    "SPEED_LADDER",
    "ForwardController",
    "RandomController",
    "Recorder",
    "ViewerApp",
    "make_controller",
]
