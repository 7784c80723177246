"""What every local Dask worker starts with: imported once, by the forkserver the
workers are forked from (:func:`~.workers.prepare_local_workers`).

Importing it imports the simulation stack a sweep sample and a robustness run need, and
loads (or on a fresh machine compiles) the planner's kernels, which a sample otherwise
loads on its first call: 0.3 s per worker. It does nothing else.

python-control is named here, not left to the modules below: they import it only
where a system is built (``ptlum.plant``'s docstring), so without this line every
forked worker would import it (1.5-2.4 s) on its first sample.
"""

import control  # noqa: F401  (what every sample builds its systems with)

from ptlum.planner import kernel

from .. import robustness, run  # noqa: F401  (the simulation stack)
from . import sample  # noqa: F401

kernel.warm_up()
