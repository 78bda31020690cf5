"""The learning methods, one declaration module each, and their registry.

* :mod:`~qlwr.learn.methods.registry`: :class:`Method`, :class:`CliOption`,
  :class:`Variant`, :func:`register_method`, :func:`get_method`, :func:`methods`.
* :mod:`~qlwr.learn.methods.qlearning`, :mod:`~qlwr.learn.methods.sarsa_lambda`,
  :mod:`~qlwr.learn.methods.iterated_vq`: the tabular methods of :mod:`qlwr.learn`;
  online LWR declares itself in :mod:`qlwr.extended.online_lwr_method` and DQN in
  :mod:`qlwr.baselines.dqn_method`.

See ``docs/extended.md`` ("Adding a method").
"""

from __future__ import annotations

from qlwr.learn.methods.registry import (
    ENTRY_POINT_GROUP,
    CliOption,
    Method,
    Variant,
    get_method,
    method_names,
    methods,
    register_method,
    unregister_method,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "CliOption",
    "Method",
    "Variant",
    "get_method",
    "method_names",
    "methods",
    "register_method",
    "unregister_method",
]
