"""qlwr: Q-learning with locally weighted regression on a simulated TJ Pro robot."""

from __future__ import annotations

from qlwr._version import __version__
from qlwr.env import register as _register

_register()

__all__ = ["__version__"]
