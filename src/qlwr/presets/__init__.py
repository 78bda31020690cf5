"""The shipped presets (``default.toml``, ``thesis-literal.toml``, package data) and the
preset API, which lives in :mod:`qlwr.learn.presets` (a preset configures the learner
and its world, and :class:`~qlwr.learn.TrainConfig` starts from one).
"""

from __future__ import annotations

from qlwr.learn.presets import (
    DEFAULT_PRESET,
    PRESETS_PACKAGE,
    Preset,
    PresetError,
    list_presets,
    load_preset,
    preset_from_dict,
    preset_from_record,
)

__all__ = [
    "DEFAULT_PRESET",
    "PRESETS_PACKAGE",
    "Preset",
    "PresetError",
    "list_presets",
    "load_preset",
    "preset_from_dict",
    "preset_from_record",
]
