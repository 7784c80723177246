"""The physics of the test arm FMUs (``foreign_arm_fmu*.py``), packed into each FMU.

Written apart from ptlum (no ptlum import): a planar two-link arm without gravity,
centres of mass at mid-link, viscous friction b1, b2 on the joints, fixed-step RK4.
The interface is in degrees: the shoulder measured from 90 degrees, the elbow with the
opposite sign.

    M(q) ddq + H(q, dq) + diag(b1, b2) dq = tau
"""

import math

DEG = math.pi / 180.0
#: The arm's parameters (SI) and their defaults.
PARAMETERS = {"arm_mass_1": 1.0, "arm_mass_2": 1.0, "arm_length_1": 1.0,
              "arm_length_2": 1.0, "arm_inertia_1": 0.1, "arm_inertia_2": 0.1,
              "b1": 0.0, "b2": 0.0, "dt": 1e-3}
_PARAMETER_UNITS = ("kg", "kg", "m", "m", "kg.m2", "kg.m2", "N.m.s/rad", "N.m.s/rad", "s")
#: The FMU's real variables by causality: (name, unit). Plus an integer ``fail_after``.
VARIABLES = {
    "parameter": [*zip(PARAMETERS, _PARAMETER_UNITS, strict=True),
                  ("shoulder_start", "deg"), ("elbow_start", "deg")],
    "output": [("shoulder_deg", "deg"), ("elbow_deg", "deg"), ("shoulder_rate", "deg/s"),
               ("elbow_rate", "deg/s")],
    "input": [(name, "N.m") for name in ("motor_torque_1", "motor_torque_2", "ext_torque_1",
                                         "ext_torque_2")],
}


def attributes(causality, variability, initial):
    """The causality, variability and initial of each kind of variable, in an exporter's
    enums (pythonfmu's Fmi2*, pythonfmu3's Fmi3*)."""
    return {"parameter": {"causality": causality.parameter, "variability": variability.fixed},
            "output": {"causality": causality.output, "variability": variability.continuous,
                       "initial": initial.calculated},
            "input": {"causality": causality.input, "variability": variability.continuous}}


def set_defaults(p):
    """Every variable of ``p`` at its default."""
    for names in VARIABLES.values():
        for name, _unit in names:
            setattr(p, name, PARAMETERS.get(name, 0.0))
    p.fail_after, p.steps = -1, 0


def derivative(p, x, tau1, tau2):
    """dx/dt of x = [q1, q2, dq1, dq2] (SI) for the parameters ``p`` (attributes)."""
    q1, q2, w1, w2 = x
    l1, l2 = p.arm_length_1 / 2, p.arm_length_2 / 2
    a = (p.arm_inertia_1 + p.arm_inertia_2 + p.arm_mass_1 * l1 * l1
         + p.arm_mass_2 * (p.arm_length_1 ** 2 + l2 * l2))
    b = p.arm_mass_2 * p.arm_length_1 * l2
    d = p.arm_inertia_2 + p.arm_mass_2 * l2 * l2
    c, s = math.cos(q2), math.sin(q2)
    m11, m12, m22 = a + 2 * b * c, d + b * c, d
    r1 = tau1 + b * s * (w2 * w2 + 2 * w1 * w2) - p.b1 * w1
    r2 = tau2 - b * s * w1 * w1 - p.b2 * w2
    det = m11 * m22 - m12 * m12
    return (w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


def initialise(p):
    """Exit of initialisation: the pose from the start parameters, the rates at rest."""
    p.shoulder_deg, p.elbow_deg = p.shoulder_start, p.elbow_start
    p.shoulder_rate = p.elbow_rate = 0.0
    p.steps = 0


def step(p, step_size, log) -> bool:
    """One communication step of ``p``; False (after ``log``) once ``fail_after`` is spent."""
    p.steps += 1
    if 0 <= p.fail_after < p.steps:
        log(f"{type(p).__name__}: the elbow motor overheated")
        return False
    advance(p, p.motor_torque_1 + p.ext_torque_1, p.motor_torque_2 + p.ext_torque_2,
            step_size)
    return True


def _add(x, h, k):
    return [xi + h * ki for xi, ki in zip(x, k, strict=True)]


def advance(p, tau1, tau2, step_size):
    """Advance the degree outputs of ``p`` by ``step_size``: RK4 substeps of at most p.dt."""
    x = ((p.shoulder_deg + 90.0) * DEG, -p.elbow_deg * DEG,
         p.shoulder_rate * DEG, -p.elbow_rate * DEG)
    n = max(1, math.ceil(step_size / p.dt - 1e-9))
    h = step_size / n
    for _ in range(n):
        k1 = derivative(p, x, tau1, tau2)
        k2 = derivative(p, _add(x, h / 2, k1), tau1, tau2)
        k3 = derivative(p, _add(x, h / 2, k2), tau1, tau2)
        k4 = derivative(p, _add(x, h, k3), tau1, tau2)
        x = [xi + h / 6 * (a + 2 * b + 2 * c + d)
             for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)]
    p.shoulder_deg, p.elbow_deg = x[0] / DEG - 90.0, -x[1] / DEG
    p.shoulder_rate, p.elbow_rate = x[2] / DEG, -x[3] / DEG
