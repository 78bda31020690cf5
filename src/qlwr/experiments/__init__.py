"""The thesis' evaluation protocol and its reproduction, on the sweeps of :mod:`qlwr.sweeps`.

- :mod:`qlwr.experiments.protocol`: :class:`~qlwr.experiments.protocol.ProtocolConfig`,
  the conditions, their chunks and the work functions the workers run.
- :mod:`qlwr.experiments.reproduce`: train, evaluate, recovery and report, each stage
  resumable; :mod:`~qlwr.experiments.reproduce_design` for a design of several cells.
- :mod:`qlwr.experiments.extended` and :mod:`qlwr.experiments.curves`: the stages
  beyond the thesis (every registered method; the learning curves).
- :mod:`qlwr.experiments.results`, :mod:`~qlwr.experiments.claims` and
  :mod:`~qlwr.experiments.report`: a store read back as condition groups, the claims
  judged on them, and the report.

The results store, the runner and the executors are :mod:`qlwr.sweeps`.
"""
