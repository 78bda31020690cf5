"""qlwr: Q-learning with locally weighted regression on a simulated TJ Pro robot."""

from __future__ import annotations

__version__ = "0.1.0"

from qlwr.env import register as _register

_register()
