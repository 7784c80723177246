"""A two-link arm exported by pythonfmu (FMI 2.0 Co-Simulation), for test_foreign_fmu.py.

Unlike ptlum's FMU on purpose: other variable names, angles in degrees (the shoulder
measured from 90 degrees, the elbow with the opposite sign), the initial pose set by
parameters (``shoulder_start``, ``elbow_start``; the outputs are "calculated"), viscous
friction b1, b2 on each joint (N m s/rad), and a fixed-step RK4 at 1 ms (``dt``) inside
``do_step`` (``foreign_arm_physics.py``, packed beside this file). ``fail_after = N``
makes the N+1-th step fail with a logged error.
"""

from xml.etree.ElementTree import Element, SubElement

from foreign_arm_physics import DEG, VARIABLES, attributes, initialise, set_defaults, step
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

UNITS = {"deg": {"rad": "1", "factor": repr(DEG)},
         "deg/s": {"rad": "1", "s": "-1", "factor": repr(DEG)},
         "N.m": {"kg": "1", "m": "2", "s": "-2"}, "kg": {"kg": "1"}, "m": {"m": "1"},
         "kg.m2": {"kg": "1", "m": "2"}, "s": {"s": "1"},
         "N.m.s/rad": {"kg": "1", "m": "2", "s": "-1", "rad": "-1"}}


class _UnitReal(Real):
    """pythonfmu's Real with a declared unit."""

    def __init__(self, name, unit, **kwargs):
        super().__init__(name, **kwargs)
        self._unit = unit

    def to_xml(self):
        node = super().to_xml()
        node[0].attrib["unit"] = self._unit
        return node


class DegreeArm(Fmi2Slave):
    description = "planar two-link arm with joint friction, angles in degrees"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        set_defaults(self)
        kinds = attributes(Fmi2Causality, Fmi2Variability, Fmi2Initial)
        for kind, names in VARIABLES.items():
            for name, unit in names:
                self.register_variable(_UnitReal(name, unit, **kinds[kind]))
        self.register_variable(Integer("fail_after", **kinds["parameter"]))

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        units = Element("UnitDefinitions")
        for name, base in UNITS.items():
            SubElement(SubElement(units, "Unit", name=name), "BaseUnit", base)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)
        return root

    def exit_initialization_mode(self):
        initialise(self)

    def do_step(self, current_time, step_size):
        return step(self, step_size, lambda text: self.log(text, status=Fmi2Status.error))
