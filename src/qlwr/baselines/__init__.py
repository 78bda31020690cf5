"""Modern baselines beside the thesis' method, trained on the same robot and rewards.

* :mod:`qlwr.baselines.dqn`: Stable-Baselines3 DQN on the Gymnasium env
  ``qlwr/TJPro-v0`` (the raw 8-number observation), and its policy as a controller
  that runs through :mod:`qlwr.control.evaluate` like every other condition.

The deep baselines need the optional extra ``qlwr[deep]`` (Stable-Baselines3 and a
CPU build of PyTorch, about 1 GB installed), so nothing here imports them until a
baseline is trained or loaded; :func:`require_deep` is the one place that does, and
turns their absence into a one-line :class:`MissingExtraError`. See
``docs/baselines.md``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

DEEP_EXTRA = "qlwr[deep]"
"""The optional extra that the deep baselines need."""

_DEEP_MODULES = ("torch", "stable_baselines3")


class MissingExtraError(ImportError, ValueError):
    """An optional extra that a feature needs is not installed.

    An :class:`ImportError`, because that is what went wrong, and a
    :class:`ValueError`, because the request cannot be served as asked: the ``qlwr``
    commands, the viewer and :func:`qlwr.control.load_controller` report a
    ``ValueError`` as one line, so a missing extra never ends in a traceback.
    """


def require_deep() -> ModuleType:
    """Import the deep-learning extra, or say in one line how to install it.

    Returns
    -------
    module
        ``stable_baselines3`` (``torch`` is imported too).

    Raises
    ------
    MissingExtraError
        If PyTorch or Stable-Baselines3 is not installed; the message names
        ``pip install qlwr[deep]``.

    Examples
    --------
    >>> try:
    ...     sb3 = require_deep()
    ... except MissingExtraError as exc:
    ...     print(exc)  # doctest: +SKIP
    the deep baselines need the optional extra qlwr[deep] ...
    """
    for name in _DEEP_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            # Only the absence of the extra itself is turned into the hint; any other
            # failure inside an installed package keeps its traceback, which says more.
            missing = (exc.name or "").partition(".")[0]
            if missing not in _DEEP_MODULES:
                raise
            raise MissingExtraError(
                f"the deep baselines need the optional extra {DEEP_EXTRA} "
                f"(Stable-Baselines3 and PyTorch; {missing} is not installed): "
                f"pip install {DEEP_EXTRA}"
            ) from None
    return importlib.import_module("stable_baselines3")


__all__ = ["DEEP_EXTRA", "MissingExtraError", "require_deep"]
