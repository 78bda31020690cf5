"""The configuration study: does the learned behaviour do its task (thesis 4.1)?

* :mod:`~qlwr.study.acceptance`: the acceptance measures (coverage, stuck windows,
  stalled first-collision runs) and their bar;
* :mod:`~qlwr.study.diagnose`: the loops a greedy controller ends in;
* :mod:`~qlwr.study.tune`: the Optuna search over plausible configurations;
* :mod:`~qlwr.study.sensitivity`: each choice put back to the thesis' value.
"""
