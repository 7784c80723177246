"""ptlum: planning, sliding-mode control and FMI co-simulation of planar two-link
underactuated manipulators (the Pendubot and the Acrobot).

The toolkit installs one import name, ``ptlum``, with its layers as subpackages;
a layer imports only those before it in :data:`LAYERS` (``fmu`` sits beside
``plant``: neither needs the other's users)::

    ptlum.errors, ptlum.atomic    failures and atomic file output (the bottom)
    ptlum.plant                   the rigid-body model and its RK4 stepper
    ptlum.fmu                     the same plant as an FMU
    ptlum.planner                 basis-function trajectories, searched offline
    ptlum.smc                     the sliding-mode controller and the reference
    ptlum.experiments             configs, co-simulation, logs, reports, sweeps, CLI

This module stays small: importing any layer imports it first.
"""

__version__ = "0.2.0"

#: The layers, bottom first, and the layers each may import (besides ptlum's own
#: ``errors`` and ``atomic``). ``tests/test_packaging.py`` holds the code to it.
LAYERS: dict[str, tuple[str, ...]] = {
    "plant": (),
    "fmu": ("plant",),
    "planner": ("plant",),
    "smc": ("plant", "planner"),
    "experiments": ("plant", "fmu", "planner", "smc"),
}
