"""What every local Dask worker starts with: imported once, by the forkserver the
workers are forked from (:func:`~.workers.prepare_local_workers`).

Importing it imports the simulation stack a sweep sample and a robustness run need, and
loads (or on a fresh machine compiles) the planner's kernels, which a sample otherwise
loads on its first call: 0.3 s per worker. It does nothing else.
"""

from ptlum.planner import kernel

from .. import robustness, run  # noqa: F401  (the simulation stack)
from . import sample  # noqa: F401

kernel.warm_up()
