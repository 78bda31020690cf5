"""Statistics over measured runs, below both the study and the experiments.

* :mod:`qlwr.analysis.stats`: hierarchical bootstrap, scipy's percentile bootstrap,
  Kaplan-Meier and log-rank, restricted mean, paired test.
* :mod:`qlwr.analysis.compare`: two conditions with the training seed as the unit
  (restricted-mean difference, seed-clustered bootstrap, Cox hazard ratio, Holm), the
  verdict rules and the stall rule's extent.
* :mod:`qlwr.analysis.plotting`: the one place matplotlib is set up (headless).

Nothing here imports :mod:`qlwr.study` or :mod:`qlwr.experiments`.
"""
