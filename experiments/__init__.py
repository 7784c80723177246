"""Experiments: what a user runs, built on the layers below.

Subpackages by concern:

- :mod:`~ptlum.experiments.config`: the config files' schema, validation and template;
- :mod:`~ptlum.experiments.cosim`: the co-simulation master, its continuous yardstick,
  and a run's summary;
- :mod:`~ptlum.experiments.logs`: MCAP run logs (written through foxglove-sdk, read
  with mcap) and the live view;
- :mod:`~ptlum.experiments.reports`: the run figure, a log's summary, sweep reports;
- :mod:`~ptlum.experiments.sweeps`: Monte Carlo robustness sweeps on Dask;
- :mod:`~ptlum.experiments.paper`: the paper's six cases and their reproduction;
- :mod:`~ptlum.experiments.cli`: the ``ptlum`` command line (the only argparse);

and two modules: :mod:`~ptlum.experiments.planning` (a config's plan) and
:mod:`~ptlum.experiments.run` (one run and its folder).
"""
