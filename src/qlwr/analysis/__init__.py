"""Statistics over measured runs, below both the study and the experiments.

Conditions are compared with the training seed as the unit of replication: the runs
of one Q-table share the table, so every comparison resamples training seeds first,
then start poses within each drawn seed, and tests the seed-level variation. The
measure is the time until task failure (thesis 4.4), right-censored at the step cap;
the estimand the restricted mean survival time (RMST). From the bottom up:

* :mod:`qlwr.analysis.stats`: hierarchical bootstrap, scipy's percentile bootstrap,
  Kaplan-Meier and log-rank, restricted mean, paired test.
* :mod:`qlwr.analysis.rmst`: the restricted mean of one sample;
  :mod:`qlwr.analysis.samples`: a condition's runs per seed (:class:`Sample`), with
  the stall rule; :mod:`qlwr.analysis.rules`: the familywise error rate, the fewest
  seeds and the ceiling rule.
* :mod:`qlwr.analysis.bootstrap`: the seed-clustered bootstrap of restricted means
  and the t intervals on its standard error; :mod:`qlwr.analysis.cox`: a Cox hazard
  ratio clustered on the seed (lifelines).
* :mod:`qlwr.analysis.compare`: two conditions (:class:`Comparison`), contrasts of
  several cells' gains.
* :mod:`qlwr.analysis.text`: comparisons in words; :mod:`qlwr.analysis.verdicts`: the
  verdict on a claim from a family of comparisons, Holm-corrected.
* :mod:`qlwr.analysis.plotting`: the one place matplotlib is set up (headless).

Nothing here imports :mod:`qlwr.study` or :mod:`qlwr.experiments`.
"""
