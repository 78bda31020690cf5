"""When a comparison can be judged: the familywise error rate, the fewest training
seeds, and the ceiling rule."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from qlwr.analysis.samples import Sample

ALPHA = 0.05
"""Familywise error rate of a claim's family."""
MIN_SEEDS = 3
"""Fewer training seeds than this in a condition: not judged."""
CEILING_CENSORED = 0.25
"""The better condition censored at the cap in more of its runs than this: not judged
(the difference is the cap's as much as the controllers')."""


def too_few_seeds(k: int) -> str | None:
    """Why ``k`` training seeds cannot be judged (None if they can)."""
    if k < MIN_SEEDS:
        return f"{k} training seed{'s' if k != 1 else ''} (at least {MIN_SEEDS} needed)"
    return None


def seeds_reason(*samples: Sample) -> str | None:
    """Why samples with too few training seeds cannot be judged (None if they can).

    A condition without a training seed (random, always forward) has none to count.
    """
    seeded = [s.n_seeds for s in samples if s.n_seeds]
    return too_few_seeds(min(seeded)) if seeded else None


def ceiling_reason(best: Sample) -> str | None:
    """The ceiling rule: ``best`` censored at the cap above :data:`CEILING_CENSORED`."""
    if best.censored_fraction > CEILING_CENSORED:
        return (
            f"ceiling at the cap: {best.censored_fraction:.0%} of {best.label}'s runs reach "
            f"it (at most {CEILING_CENSORED:.0%} to judge)"
        )
    return None
