"""The test arm of ``foreign_arm_fmu.py`` exported by pythonfmu3 as FMI 3.0 Co-Simulation.

The same variables, units and physics (``foreign_arm_physics.py``), through another
exporter and FMI version: Float64 variables, units declared with pythonfmu3's own
``UnitDefinitions``, an Int32 ``fail_after``.
"""

from foreign_arm_physics import DEG, VARIABLES, attributes, initialise, set_defaults, step
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Initial, Fmi3Slave, Fmi3Variability, Int32
from pythonfmu3.enums import Fmi3Status
from pythonfmu3.unit import Unit


class DegreeArm3(Fmi3Slave):
    description = "planar two-link arm with joint friction, angles in degrees (FMI 3.0)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_units([
            Unit("deg", rad=1, factor=DEG), Unit("deg/s", rad=1, s=-1, factor=DEG),
            Unit("N.m", kg=1, m=2, s=-2), Unit("kg", kg=1), Unit("m", m=1),
            Unit("kg.m2", kg=1, m=2), Unit("s", s=1),
            Unit("N.m.s/rad", kg=1, m=2, s=-1, rad=-1)])
        set_defaults(self)
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        kinds = attributes(Fmi3Causality, Fmi3Variability, Fmi3Initial)
        for kind, names in VARIABLES.items():
            for name, unit in names:
                self.register_variable(Float64(name, unit=unit, **kinds[kind]))
        self.register_variable(Int32("fail_after", **kinds["parameter"]))

    def exit_initialization_mode(self):
        initialise(self)

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return step(self, step_size, lambda text: self.log(text, status=Fmi3Status.error))
