"""The plant as a Functional Mock-up Unit (FMI 2.0, Model Exchange and Co-Simulation).

``fmu/src`` holds the C99 sources (``model.c``: the dynamics; ``fmi2.c``: the FMI
layer; ``config.h``: value references and defaults), ``fmu/modelDescription.xml``
the variables. :func:`build_fmu` compiles and zips them (``ptlum fmu build``),
:func:`ensure_fmu` does so on demand, and :class:`FMUPlantCS` / :class:`FMUPlantME`
run the FMU behind the interface of :class:`ptlum.plant.NativePlant`;
:func:`make_plant` picks one of the three by name.

Examples
--------
>>> from ptlum.fmu import make_plant
>>> from ptlum.plant import PlantParams
>>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
>>> with make_plant("pendubot", arm, "fmu-cs") as plant:
...     plant.reset((2.8, 1.9))
...     x = plant.step(1e-3, [0.1, 0.0])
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
from .plants import IMPLEMENTATIONS, FMUPlantCS, FMUPlantME, check_implementation, make_plant

__all__ = [
    "build_fmu", "ensure_fmu", "fmu_is_current", "default_fmu_path",
    "CompilerNotFoundError", "FMUBuildError", "MODEL_IDENTIFIER", "FMU_FILENAME",
    "DEFAULT_FMU_PATH", "FMUPlantCS", "FMUPlantME", "make_plant", "check_implementation",
    "IMPLEMENTATIONS",
]
