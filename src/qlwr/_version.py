"""The package version, in a module of its own so that code anywhere in qlwr can read
it without importing the package root (which registers the Gymnasium env)."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
