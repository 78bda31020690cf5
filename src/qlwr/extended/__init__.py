"""Learning methods beyond the thesis, built on :mod:`qlwr.learn` and :mod:`qlwr.control`.

* :mod:`qlwr.extended.online_lwr`: Q-learning that acts on the LWR estimate while it
  learns (the thesis' first item of future work, 6.2).

They train through the same run folders as Q-learning (``TrainConfig.method``), so
``load_controller("table:DIR")`` and ``"lwr:DIR"`` load their tables.
"""
