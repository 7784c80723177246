"""Starter configs and the JSON Schema of the config files (``ptlum config``)."""

from __future__ import annotations

import msgspec

from ptlum.planner.reachable import SNAP_TOLERANCE

from .schema import ExperimentFile, SweepFile

__all__ = ["SCHEMA_KINDS", "json_schema", "config_template"]

#: The config kinds and their schema.
SCHEMA_KINDS = {"experiment": ExperimentFile, "sweep": SweepFile}

_ARMS = {
    # The paper's Simulation I Pendubot and Simulation III Acrobot (docs/cases.md).
    "pendubot": dict(m=(0.2, 0.5), L=(0.5, 0.8), J=(0.0042, 0.0267), q0=(2.80, 1.90),
                     qd=(2.010, 0.940), tau_max=3.0, gains=(0.20, 1.00, 1.30, 0.01),
                     passive="joint 2 (the elbow) is passive"),
    "acrobot": dict(m=(1.0, 1.0), L=(1.0, 1.0), J=(0.0833, 0.0833), q0=(0.36, 0.92),
                    qd=(0.800, -0.520), tau_max=3.0, gains=(0.23, 1.16, 1.22, 0.01),
                    passive="joint 1 (the shoulder) is passive"),
}


def json_schema(kind: str = "experiment") -> dict:
    """The JSON Schema of a config kind, for editors (e.g. Taplo's ``#:schema``).

    Examples
    --------
    >>> schema = json_schema("experiment")
    >>> schema["$defs"]["PlantSection"]["properties"]["m1"]["exclusiveMinimum"]
    0
    """
    if kind not in SCHEMA_KINDS:
        raise ValueError(f"unknown config kind {kind!r}; expected one of "
                         f"{', '.join(SCHEMA_KINDS)}")
    return msgspec.json.schema(SCHEMA_KINDS[kind])


def config_template(system: str = "pendubot") -> str:
    """A commented starter experiment config for ``system``; it loads as it is.

    Examples
    --------
    >>> from ptlum.experiments.config import config_from_text
    >>> config_from_text(config_template("acrobot")).system.value
    'acrobot'
    """
    if system not in _ARMS:
        raise ValueError(f"unknown system {system!r}; expected one of {', '.join(_ARMS)}")
    arm = _ARMS[system]
    snap = (f"snap_to_reachable = true   # plan for the reachable q1d of q2d (the acrobot's q1 "
            f"follows q2)\nsnap_tolerance = {SNAP_TOLERANCE}      # ...moving q1d by at most "
            f"this (rad)\n") if system == "acrobot" else ""
    mu, phi, eps, zeta = arm["gains"]
    return f"""\
# ptlum experiment config: a {system}, {arm['passive']}.
# Every key and its range: `ptlum config schema`; units are SI (kg, m, rad, s, N m).
name = "my_{system}"
system = "{system}"            # "pendubot" | "acrobot"

[plant]                        # the true arm (and, today, the model of it)
m1 = {arm['m'][0]}                       # link masses (kg)
m2 = {arm['m'][1]}
L1 = {arm['L'][0]}                       # link lengths (m); centres of mass at L/2
L2 = {arm['L'][1]}
J1 = {arm['J'][0]}                    # inertias about each centre of mass (kg m^2)
J2 = {arm['J'][1]}
implementation = "native"      # "native" | "fmu-cs" | "fmu-me"
max_step = 1e-3                # the plant's largest internal RK4 step (s)

[task]                         # rest to rest
q0 = [{arm['q0'][0]:.2f}, {arm['q0'][1]:.2f}]             # start [q1, q2] (rad)
qd = [{arm['qd'][0]:.3f}, {arm['qd'][1]:.3f}]           # target [q1, q2] (rad)
tf = 3.0                       # motion time (s), > 1.53
{snap}
[planner]
method = "default"             # default | pso | cmaes | de | polish | pso+polish | ...
seed = 0
tau_max = {arm['tau_max']}                  # bound on the planned peak |tau_a| (N m)
# dq_max = 10.0                # bound on the planned peak |dq| (rad/s)
# tolerance = 1e-6             # h a plan must reach to count as landed

[controller]                   # sliding-mode gains (docs/controller.md)
mu = {mu}                      # surface slope (1/s): errors decay like exp(-mu t)
phi = {phi}                     # reaching law, proportional (1/s)
eps = {eps}                     # reaching law, switching (rad/s^2)
zeta = {zeta}                    # boundary layer (rad/s)

[simulation]
duration = 5.0                 # simulated time (s), >= tf
step = 0.001                   # communication step (s)
"""
