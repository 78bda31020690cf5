"""The verdict on a claim from a family of comparisons, Holm-corrected, with its
reason: ``reproduced``, ``contradicted``, ``not shown`` or ``not judged``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from qlwr.analysis.compare import Comparison
from qlwr.analysis.rules import ALPHA
from qlwr.analysis.text import interval_text

REPRODUCED = "reproduced"
CONTRADICTED = "contradicted"
NOT_SHOWN = "not shown"
NOT_JUDGED = "not judged"
VERDICTS = (REPRODUCED, CONTRADICTED, NOT_SHOWN, NOT_JUDGED)
"""Every verdict a claim can get."""


@dataclass(frozen=True)
class Verdict:
    """A claim's verdict with the reason a reader needs."""

    verdict: str
    reason: str
    levels: tuple[float, ...] = ()
    """Per member, the confidence level of its Holm-corrected interval."""


def holm_levels(p_values: Sequence[float], alpha: float = ALPHA) -> tuple[list[float], list[bool]]:
    """Holm's step-down procedure (``statsmodels.stats.multitest.multipletests``).

    Returns
    -------
    levels, rejected : list
        Per member, the level ``1 - alpha / (m - rank + 1)`` of its interval (rank by
        ascending p-value), and whether Holm rejects it.
    """
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(p_values, dtype=np.float64)
    m = len(p)
    if m == 0:
        return [], []
    rejected = multipletests(p, alpha=alpha, method="holm")[0]
    rank = np.empty(m, dtype=np.int64)
    rank[np.argsort(p, kind="stable")] = np.arange(m)
    levels = [1.0 - alpha / (m - int(r)) for r in rank]
    return levels, [bool(x) for x in rejected]


def judge(
    members: Sequence[Comparison],
    direction: int = 1,
    null: float | Sequence[float] = 0.0,
    alpha: float = ALPHA,
    against: float | Sequence[float] | None = None,
) -> Verdict:
    """The verdict on a claim that every member of a family shows an effect.

    Parameters
    ----------
    members
        The family's comparisons (e.g. one per arena).
    direction
        +1: the claim is that ``a - b`` exceeds ``null``; -1: that it is below it.
    null
        The boundary of the claim (0 for "better"; minus a margin for "no worse"),
        one for all or one per member.
    alpha
        Familywise error rate (Holm across the members).
    against
        The boundary beyond which a member contradicts the claim (default 0; for a
        claim of "no worse" with a margin, the margin: only a member shown worse than
        that contradicts it).

    Returns
    -------
    Verdict
        ``reproduced`` when Holm rejects every member's null with its estimate on the
        claim's side; ``contradicted`` when some member's Holm interval lies wholly on
        the other side of ``against``; ``not judged`` (with the members' reasons) when some
        member cannot be judged and none contradicts; otherwise ``not shown``.
    """
    if direction not in (1, -1):
        raise ValueError(f"direction: expected +1 or -1, got {direction!r}")
    if not members:
        return Verdict(NOT_JUDGED, "nothing measured bears on it")

    def per_member(v: float | Sequence[float]) -> list[float]:
        return [float(v)] * len(members) if np.ndim(v) == 0 else [float(x) for x in v]

    nulls = per_member(null)
    bounds = per_member(0.0 if against is None else against)
    judged = [i for i, c in enumerate(members) if c.reason is None]
    levels = [1.0 - alpha] * len(members)
    rejected = [False] * len(members)
    if judged:
        lv, rj = holm_levels([members[i].p(nulls[i]) for i in judged], alpha)
        for i, level, r in zip(judged, lv, rj, strict=True):
            levels[i], rejected[i] = level, r
    against = [
        i for i in judged if direction * _side(members[i].interval(levels[i]), bounds[i]) < 0
    ]
    if against:
        names = ", ".join(interval_text(members[i], levels[i]) for i in against)
        return Verdict(CONTRADICTED, f"the other way: {names}", tuple(levels))
    unjudged = [i for i in range(len(members)) if members[i].reason is not None]
    if unjudged:
        why = "; ".join(dict.fromkeys(str(members[i].reason) for i in unjudged))
        return Verdict(NOT_JUDGED, why, tuple(levels))
    support = [rejected[i] and direction * (members[i].estimate - nulls[i]) > 0 for i in judged]
    if all(support):
        return Verdict(
            REPRODUCED, "every interval excludes no effect, Holm-corrected", tuple(levels)
        )
    weak = ", ".join(
        interval_text(members[i], levels[i])
        for i, ok in zip(judged, support, strict=True)
        if not ok
    )
    return Verdict(NOT_SHOWN, f"interval includes no effect: {weak}", tuple(levels))


def _side(interval: tuple[float, float], at: float) -> int:
    """+1 if the interval lies wholly above ``at``, -1 wholly below, else 0."""
    lo, hi = interval
    if lo > at:
        return 1
    if hi < at:
        return -1
    return 0
