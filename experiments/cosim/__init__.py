"""The co-simulation: the fixed-step master (:mod:`~.master`), the continuous loop it
is measured against (:mod:`~.continuous`), and a run's summary (:mod:`~.summary`)."""

from .continuous import continuous_response
from .master import CosimResult, CoSimulation, communication_points, cosimulate
from .summary import SETTLE_ANGLE, SETTLE_SPEED, settling_time, summarize

__all__ = ["CosimResult", "CoSimulation", "cosimulate", "communication_points",
           "continuous_response", "summarize", "settling_time", "SETTLE_ANGLE",
           "SETTLE_SPEED"]
