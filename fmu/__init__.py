"""The plant as a Functional Mock-up Unit (FMI 2.0 and 3.0, Model Exchange and Co-Simulation).

``fmu/src`` holds the C99 sources (``model.c``: the dynamics; ``fmu_common.c``: the
FMI logic both versions share; ``fmi2.c`` / ``fmi3.c``: the FMI 2.0 / 3.0 layers;
``config.h``: value references and defaults), ``fmu/modelDescription.xml`` and
``fmu/modelDescription3.xml`` the variables. :func:`build_fmu` compiles and zips
them (``ptlum fmu build``; ``fmi_version=3`` for FMI 3.0), :func:`ensure_fmu` does
so on demand, and :class:`FMUPlantCS` / :class:`FMUPlantME` run the FMU (of either
version, ``fmi_version=``) behind the interface of :class:`ptlum.plant.NativePlant`;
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
    DEFAULT_FMU3_PATH,
    DEFAULT_FMU_PATH,
    FMI_VERSIONS,
    FMU3_FILENAME,
    FMU_FILENAME,
    MODEL_IDENTIFIER,
    CompilerNotFoundError,
    FMUBuildError,
    UnsupportedFMIVersionError,
    build_fmu,
    check_fmi_version,
    default_fmu_path,
    ensure_fmu,
    fmu_is_current,
)
from .plants import IMPLEMENTATIONS, FMUPlantCS, FMUPlantME, check_implementation, make_plant

__all__ = [
    "build_fmu", "ensure_fmu", "fmu_is_current", "default_fmu_path",
    "CompilerNotFoundError", "FMUBuildError", "MODEL_IDENTIFIER", "FMU_FILENAME",
    "DEFAULT_FMU_PATH", "FMUPlantCS", "FMUPlantME", "make_plant", "check_implementation",
    "IMPLEMENTATIONS", "FMI_VERSIONS", "FMU3_FILENAME", "DEFAULT_FMU3_PATH",
    "UnsupportedFMIVersionError", "check_fmi_version",
]
