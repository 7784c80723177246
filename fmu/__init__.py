"""The plant as a Functional Mock-up Unit (FMI 2.0, Model Exchange and Co-Simulation).

``fmu/src`` holds the C99 sources (``model.c``: the dynamics; ``fmi2.c``: the FMI
layer; ``config.h``: value references and defaults), ``fmu/modelDescription.xml``
the variables. :func:`build_fmu` compiles and zips them (``ptlum fmu build``),
:func:`ensure_fmu` does so on demand, and :class:`FMUPlantCS` / :class:`FMUPlantME`
run the FMU behind the interface of :class:`plant.NativePlant`;
:func:`make_plant` picks one of the three by name.

Examples
--------
>>> from ptlum.fmu import make_plant
>>> from ptlum.plant import presets
>>> case = presets["sim1_pp"]
>>> with make_plant("fmu-cs", case.params, case.system) as arm:
...     arm.reset(case.q0)
...     x = arm.step(1e-3, [0.1, 0.0])
"""

from .build import (
    DEFAULT_FMU_PATH,
    FMU_FILENAME,
    MODEL_IDENTIFIER,
    CompilerNotFoundError,
    FMUBuildError,
    build_fmu,
    default_fmu_path,
    ensure_fmu,
    fmu_is_current,
)
from .plants import IMPLEMENTATIONS, FMUPlantCS, FMUPlantME, make_plant

__all__ = [
    "build_fmu", "ensure_fmu", "fmu_is_current", "default_fmu_path",
    "CompilerNotFoundError", "FMUBuildError", "MODEL_IDENTIFIER", "FMU_FILENAME",
    "DEFAULT_FMU_PATH", "FMUPlantCS", "FMUPlantME", "make_plant", "IMPLEMENTATIONS",
]
