"""Thesis 5.4: a network with more weights than sample points reproduces the Q-values
but, as a controller, cannot act correctly away from the sample points.

For every default table learned in arena1, two networks are fitted to its sample
points (the visited states' centroids and Q-values): the "oversized" one (about 1.5
weights per sample point, :class:`~qlwr.approx.MLPApproximator`) and, for reference,
the rule-of-thumb one (at most one weight per 10 sample points). Measured per table:

* how well each reproduces the samples: the share of sample points where its greedy
  action is the table's, and R^2 over all Q-values;
* the same share at the observations the table's own greedy runs meet (inputs that
  are not sample points);
* its steps to the first collision against the table's, LWR n = 2's and a random
  controller's, from the same start poses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qlwr.analysis.compare import compare
from qlwr.analysis.samples import Sample
from qlwr.analysis.text import seeds_text
from qlwr.control import LWRController, NNController, RandomController, TableController
from qlwr.study.agreement import greedy_actions, visited_observations
from qlwr.study.thesis_checks import _measure as ms
from qlwr.study.thesis_checks._study import Context, Study
from qlwr.study.thesis_checks._tables import tables

ARENA = "arena1"
FIT_AGREEMENT = 0.95
"""The share of sample points whose greedy action the network must reproduce."""
SIZES = {"oversized": "oversized network", "rule_of_thumb": "rule-of-thumb network"}


def fit_measures(run: Any, size: str, seed: int, budget: Any) -> tuple[Any, dict[str, Any]]:
    """Fit one network to a table's sample points; how it reproduces them and acts."""
    net = NNController.from_run(run, size=size, random_state=seed, max_iter=budget.nn_max_iter)
    x, q, _ = run.sample_points()
    pred = net.estimator.predict(x)
    sst = float(((q - q.mean(axis=0)) ** 2).sum())
    measures = {
        "weights": int(net.estimator.n_weights_),
        "sample_points": len(x),
        "converged": bool(getattr(net.estimator, "converged_", True)),
        "agreement_samples": float(np.mean(pred.argmax(axis=1) == q.argmax(axis=1))),
        "r2_samples": 1.0 - float(((pred - q) ** 2).sum()) / sst if sst > 0 else float("nan"),
    }
    return net, measures


def judge_network(
    agreement_samples: list[float], network: Sample, table: Sample, tau: float
) -> dict[str, Any]:
    """The verdict: the network reproduces the samples' greedy actions (seed mean minus
    :data:`FIT_AGREEMENT` above 0) and goes less far than the table (table - network >
    0), Holm across the two."""
    fit = ms.seed_mean(
        f"{network.label}'s agreement at the sample points",
        f"{FIT_AGREEMENT:.0%}",
        "agreement",
        [a - FIT_AGREEMENT for a in agreement_samples],
    )
    worse = compare(table, network, tau, rng=ms.BOOT_SEED)
    return ms.verdict_record(
        [fit, worse],
        [
            f"reproduces the table's greedy action at >= {FIT_AGREEMENT:.0%} of the sample points",
            "as a controller goes less far than the table",
        ],
    )


def run(ctx: Context) -> dict[str, Any]:
    """Fit, measure and judge on every default arena1 table."""
    b = ctx.budget
    runs = tables("default", ARENA, b, ctx.runs, ctx.log)
    per_seed: list[dict[str, Any]] = []
    nets: dict[str, list[Any]] = {s: [] for s in SIZES}
    for seed, r in enumerate(runs):
        world = r.config.world()
        table = TableController.from_run(r)
        obs = visited_observations(world, table, 2, b.agreement_steps, seed=ms.POSE_SEED)
        reference = greedy_actions(table, obs)
        row: dict[str, Any] = {"seed": seed, "observations": len(obs)}
        lwr = LWRController.from_run(r, power=2.0)
        row["lwr_agreement_visited"] = float(np.mean(greedy_actions(lwr, obs) == reference))
        for size in SIZES:
            ctx.log(f"thesis checks: fitting the {size} network to seed {seed}")
            net, m = fit_measures(r, size, seed, b)
            m["agreement_visited"] = float(np.mean(greedy_actions(net, obs) == reference))
            row[size] = m
            nets[size].append(net)
        per_seed.append(row)
    world_of = lambda i: runs[i].config.world()  # noqa: E731
    base = f"default__{ARENA}__at{b.steps}__in-{ARENA}"
    makers = {
        "table": (
            "Q-table",
            [lambda r=r: TableController.from_run(r) for r in runs],
        ),
        "lwr": ("LWR n=2", [lambda r=r: LWRController.from_run(r, power=2.0) for r in runs]),
        **{s: (SIZES[s], [lambda n=n: n for n in nets[s]]) for s in SIZES},
    }
    samples = {
        k: ms.sample(label, ms.first_collisions(ctx.evals, f"{k}__{base}", world_of, mk, b))
        for k, (label, mk) in makers.items()
    }
    rnd = ms.first_collisions(
        ctx.evals, f"random__in-{ARENA}", world_of, [lambda: RandomController()], b
    )
    samples["random"] = ms.sample("random", rnd, seeded=False)
    tau = float(b.cap)
    result = judge_network(
        [row["oversized"]["agreement_samples"] for row in per_seed],
        samples["oversized"],
        samples["table"],
        tau,
    )
    agree = {
        f"{s}_{k}": ms.member_record(
            ms.seed_mean(SIZES[s], "", k, [row[s][k] for row in per_seed]), 0.95, k
        )
        for s in SIZES
        for k in ("agreement_samples", "r2_samples", "agreement_visited")
    }
    agree["lwr_agreement_visited"] = ms.member_record(
        ms.seed_mean(
            "LWR n=2", "", "agreement_visited", [r["lwr_agreement_visited"] for r in per_seed]
        ),
        0.95,
        "agreement_visited",
    )
    drop = ms.seed_mean(
        "oversized network",
        "",
        "agreement at samples - at visited inputs",
        [
            row["oversized"]["agreement_samples"] - row["oversized"]["agreement_visited"]
            for row in per_seed
        ],
    )
    vs = {
        f"{a}_vs_{c}": ms.member_record(
            compare(samples[a], samples[c], tau, rng=ms.BOOT_SEED, paired=c != "random"),
            0.95,
            f"{a} - {c}",
        )
        for a, c in (("oversized", "random"), ("rule_of_thumb", "table"), ("lwr", "table"))
    }
    result["measured"] = {
        "per_seed": per_seed,
        "agreement": agree,
        "agreement_drop": ms.member_record(drop, 0.95, "samples - visited"),
        "rmst": {k: ms.rmst_of(s, tau) for k, s in samples.items()},
        "comparisons": vs,
    }
    return result


def fit_warnings(result: dict[str, Any]) -> list[str]:
    """Per network size, whether its fits converged on every table of a stored result.

    Examples
    --------
    >>> fit_warnings({"measured": {"per_seed": [
    ...     {"seed": 0, "oversized": {"converged": False}, "rule_of_thumb": {"converged": True}},
    ...     {"seed": 1, "oversized": {"converged": True}, "rule_of_thumb": {"converged": True}},
    ... ]}})
    ['oversized network: NOT CONVERGED on seed 0 (converged on 1 of 2)']
    """
    per_seed = result.get("measured", {}).get("per_seed", [])
    out = []
    for size, label in SIZES.items():
        fits = [(row["seed"], row[size].get("converged")) for row in per_seed if size in row]
        bad = [str(seed) for seed, ok in fits if ok is False]
        if bad:
            out.append(
                f"{label}: NOT CONVERGED on {seeds_text(bad)} "
                f"(converged on {len(fits) - len(bad)} of {len(fits)})"
            )
    return out


STUDY = Study(
    name="oversized-nn",
    section="5.4",
    statement=(
        "Faced with the failure of a reasonably-sized neural network to generate an "
        "acceptable approximation, an attempt was made with an unreasonably-sized network "
        "that had somewhat more weights than sample inputs. This network was able to "
        "reproduce the Q-values. However, when this network was used as a controller, it was, "
        "as expected, incapable of generating correct actions for any input that was not "
        "equal to the sample points used to train it."
    ),
    hypothesis=(
        "A network with about 1.5 weights per sample point, fitted to a default arena1 "
        "table's sample points, (1) reproduces them: its greedy action equals the table's at "
        f"more than {FIT_AGREEMENT:.0%} of the sample points (seed mean, interval above "
        f"{FIT_AGREEMENT:.0%}), and (2) as a controller goes less far to the first collision "
        "than the table whose values it learned (restricted mean table - network > 0). Both "
        "must hold (Holm across the two) for 'reproduced'; either lying wholly on the other "
        "side is 'contradicted'. Secondary: its agreement with the table's action at the "
        "inputs the table's runs meet (not sample points), against the same for LWR n = 2; "
        "the rule-of-thumb network; the network against a random controller."
    ),
    run=run,
    warnings=fit_warnings,
)
