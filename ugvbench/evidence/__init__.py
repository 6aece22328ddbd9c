"""The evidence: what a store or bundle holds, read, checked, exported and verified.

- :mod:`~ugvbench.evidence.results`: the complete runs of an experiment, loaded from a store or
  a bundle (every table hashed against its manifest), and which runs the report uses;
- :mod:`~ugvbench.evidence.windows`: the training tables at the report's resolution;
- :mod:`~ugvbench.evidence.bundle`: the results bundle (``ugvbench export``), written in one
  step and read checking every file;
- :mod:`~ugvbench.evidence.export`: a store as a bundle, or added to one;
- :mod:`~ugvbench.evidence.verify`: a bundle against runs made again;
- :mod:`~ugvbench.evidence.marl_eval`: the evaluations in marl-eval's raw-data JSON.

It depends on :mod:`ugvbench.experiment` (the store, the specs) and not on the report, which
reads results through it.
"""
