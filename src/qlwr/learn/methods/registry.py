"""The registry of learning methods: what each method declares, and how it is found.

A method is one :class:`Method` record in a module of its own (its name, its typed
configuration, its learner, its ``qlwr train`` options, its checks, the tables the
extended stage trains with it). The code that trains, warms up, benchmarks and
compares methods iterates :func:`methods`; it never branches on a method's name.

The built-in methods are named here by entry-point strings (``"module:ATTRIBUTE"``,
as ``gymnasium.register`` takes them), so this module imports none of them: online
LWR builds on :mod:`qlwr.control` and DQN and PPO on the optional extra ``qlwr[deep]``, both
above :mod:`qlwr.learn`. A method's declaration module stays light (no numba, no
PyTorch): the command line reads every method's options when it starts. Another
package adds a method with :func:`register_method` in the process that uses it, or
through the ``qlwr.methods`` entry-point group of its distribution, which the worker
processes of ``qlwr train --seeds`` and of the sweeps find too.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import argparse

    from qlwr.learn.qlearning import QLearner
    from qlwr.learn.train_config import TrainConfig
    from qlwr.sim.world import World

ENTRY_POINT_GROUP = "qlwr.methods"
"""The entry-point group through which an installed distribution adds methods."""


@dataclass(frozen=True)
class CliOption:
    """One ``qlwr train`` option of a method, setting a field of its configuration."""

    flag: str
    """The option as typed, e.g. ``"--lambda"``; unique across all methods."""
    field: str
    """The field of the method's configuration dataclass it sets."""
    type: Callable[[str], Any] = str
    """Converts the typed text (``float``, :func:`qlwr._counts.parse_count`, ...)."""
    help: str = ""
    """The help line (``qlwr train --help``)."""
    choices: tuple[str, ...] | None = None
    """The values accepted, if a fixed set."""
    lowest: int | None = None
    """The smallest integer accepted, checked before anything runs."""

    @property
    def dest(self) -> str:
        """The attribute of the parsed arguments (``--trace-cutoff``: ``trace_cutoff``)."""
        return self.flag.lstrip("-").replace("-", "_")


@dataclass(frozen=True)
class Variant:
    """One table per seed that the extended stage trains with a method."""

    label: str
    """The report's name of the variant, e.g. ``"SARSA(lambda=0.9)"``."""
    config: Any = None
    """The method's configuration; ``None``: its defaults."""


def _no_check(config: TrainConfig) -> None:
    """A method without checks beyond its configuration's own."""


@dataclass(frozen=True)
class Method:
    """A learning method, as :class:`~qlwr.learn.train_config.TrainConfig` and the
    command line know it.

    A tabular method has a ``learner``: it trains through
    :class:`~qlwr.learn.trainer.Trainer` into a run folder that ``table:DIR`` and
    ``lwr:DIR`` load. A method without one (DQN) has a ``train_command`` of its own.
    """

    name: str
    """``TrainConfig.method`` and ``qlwr train --method``; also in run folder names."""
    summary: str
    """What the method does, in a few words (``qlwr train --help``)."""
    learner: Callable[[TrainConfig, World], QLearner] | None = None
    """Builds the run's learner, placed at its start pose (a
    :class:`~qlwr.learn.qlearning.QLearner` or subclass)."""
    config_type: type | None = None
    """The frozen dataclass of the method's parameters (``TrainConfig.method_config``);
    ``None`` for a method without parameters."""
    config_key: str | None = None
    """Where ``TrainConfig.to_dict`` keeps the parameters (default: the name)."""
    options: tuple[CliOption, ...] = ()
    """Its ``qlwr train`` options."""
    check: Callable[[TrainConfig], None] = _no_check
    """Raises ``ValueError`` for a configuration the method cannot train (named by
    field), beyond what its configuration dataclass checks itself."""
    run_label: Callable[[TrainConfig], str] | None = None
    """The method's part of the run folder name (default: the name)."""
    fixed_steps: str | None = None
    """Why a run of the method cannot change its steps when resumed (its schedule
    depends on them); ``None``: it can be extended."""
    benchmarks: str | None = None
    """A module that registers the method's ``qlwr bench`` entries when imported."""
    variants: tuple[Variant, ...] = ()
    """The tables the extended stage (``qlwr reproduce --extended``) trains with it."""
    episodes: Callable[[TrainConfig], int] | None = None
    """For a method that learns in episodes and keeps each episode's table: how many,
    so the extended stage evaluates each."""
    summary_keys: tuple[str, ...] = ("abs_q_sum",)
    """Entries of a run's ``run.json`` summary that the extended stage keeps, in order."""
    train_command: Callable[[argparse.Namespace], int] | None = None
    """``qlwr train --method NAME`` for a method without a ``learner``."""

    @property
    def tabular(self) -> bool:
        """True for a method that trains through the trainer into a Q-table."""
        return self.learner is not None

    @property
    def key(self) -> str:
        """Where ``TrainConfig.to_dict`` keeps the method's parameters."""
        return self.config_key or self.name

    def label(self, config: TrainConfig) -> str:
        """The method's part of ``config.run_name``."""
        return self.name if self.run_label is None else self.run_label(config)

    def default_config(self) -> Any:
        """The method's parameters with their defaults (``None`` if it has none)."""
        return None if self.config_type is None else self.config_type()


# Name -> a loaded Method, or the entry-point string that loads it. The order is the
# order of the command line's help, of `qlwr warmup` and of the extended stage.
_REGISTRY: dict[str, Method | str] = {
    "qlearning": "qlwr.learn.methods.qlearning:METHOD",
    "sarsa-lambda": "qlwr.learn.methods.sarsa_lambda:METHOD",
    "online-lwr": "qlwr.extended.online_lwr_method:METHOD",
    "iterated-vq": "qlwr.learn.methods.iterated_vq:METHOD",
    "dqn": "qlwr.baselines.dqn_method:METHOD",
    "ppo": "qlwr.baselines.ppo_method:METHOD",
}
_entry_points_read = False


def register_method(method: Method | str, name: str | None = None, replace: bool = False) -> None:
    """Add a learning method to the registry.

    Parameters
    ----------
    method
        The :class:`Method`, or an entry-point string ``"module:ATTRIBUTE"`` naming
        it (imported when the method is first used).
    name
        The method's name; required with a string, else ``method.name``.
    replace
        Allow replacing a method of the same name.

    Raises
    ------
    ValueError
        If the name is taken (and ``replace`` is false), or a string is given
        without a name.

    Examples
    --------
    >>> from dataclasses import replace
    >>> toy = replace(get_method("qlearning"), name="toy-doc", summary="Q-learning again")
    >>> register_method(toy)
    >>> get_method("toy-doc").summary
    'Q-learning again'
    >>> unregister_method("toy-doc")
    """
    _read_entry_points()
    if isinstance(method, str):
        if name is None:
            raise ValueError(f"register_method: {method!r}: name the method (name=...)")
    else:
        if name is not None and name != method.name:
            raise ValueError(f"register_method: name {name!r} differs from {method.name!r}")
        name = method.name
    if name in _REGISTRY and not replace:
        raise ValueError(f"register_method: a method {name!r} is already registered")
    if isinstance(method, Method):
        _check_flags(method)
    _REGISTRY[name] = method


def unregister_method(name: str) -> None:
    """Remove a method from the registry (tests; a built-in one returns only by reimport)."""
    _REGISTRY.pop(name, None)


def get_method(name: str) -> Method:
    """The method registered as ``name``, its declaration imported on first use.

    Raises
    ------
    ValueError
        If no method of that name is registered (the message lists the names).
    """
    _read_entry_points()
    entry = _REGISTRY.get(name)
    if entry is None:
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(_REGISTRY)}")
    if isinstance(entry, str):
        entry = _load(name, entry)
        _check_flags(entry)
        _REGISTRY[name] = entry
    return entry


def methods(tabular: bool | None = None) -> list[Method]:
    """Every registered method in registration order (only the tabular ones, or only
    the others, when ``tabular`` is given)."""
    _read_entry_points()
    found = [get_method(name) for name in list(_REGISTRY)]
    return [m for m in found if tabular is None or m.tabular == tabular]


def method_names(tabular: bool | None = None) -> tuple[str, ...]:
    """The names of :func:`methods`."""
    return tuple(m.name for m in methods(tabular))


def _load(name: str, target: str) -> Method:
    module_name, _, attr = target.partition(":")
    module = importlib.import_module(module_name)
    method = getattr(module, attr or "METHOD")
    if not isinstance(method, Method) or method.name != name:
        raise TypeError(f"method {name!r}: {target} is not the Method named {name!r}")
    return method


def _check_flags(method: Method) -> None:
    """Refuse a method whose option flags another registered method already uses."""
    mine = {o.flag for o in method.options}
    for other in _REGISTRY.values():
        if isinstance(other, Method) and other.name != method.name:
            shared = mine & {o.flag for o in other.options}
            if shared:
                raise ValueError(
                    f"method {method.name!r}: option(s) {sorted(shared)} already belong to "
                    f"method {other.name!r}"
                )


def _read_entry_points() -> None:
    """Add the methods of installed distributions (group ``qlwr.methods``), once."""
    global _entry_points_read
    if _entry_points_read:
        return
    _entry_points_read = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        _REGISTRY.setdefault(ep.name, ep.value)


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
