"""Starter configs and the JSON Schema of the config files (``ptlum config``)."""

from __future__ import annotations

import msgspec

from ptlum.planner.reachable import SNAP_TOLERANCE

from .schema import ExperimentFile, SweepFile

__all__ = ["SCHEMA_KINDS", "json_schema", "config_template"]

#: The config kinds and their schema.
SCHEMA_KINDS = {"experiment": ExperimentFile, "sweep": SweepFile}

#: The paper's case each starter config copies its numbers from (docs/cases.md).
_STARTERS = {"pendubot": "sim1_pp", "acrobot": "sim3_pa"}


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

    Its numbers are those of a paper case (Simulation I's Pendubot, Simulation III's
    Acrobot), read from that case's config.

    Examples
    --------
    >>> from ptlum.experiments.config import config_from_text
    >>> config_from_text(config_template("acrobot")).system.value
    'acrobot'
    """
    if system not in _STARTERS:
        raise ValueError(f"unknown system {system!r}; expected one of {', '.join(_STARTERS)}")
    from ..paper import paper_case

    case = paper_case(_STARTERS[system])
    p, (q10, q20), (q1d, q2d), g = case.params, case.q0, case.qd, case.gains
    passive = "joint 2 (the elbow)" if system == "pendubot" else "joint 1 (the shoulder)"
    snap = (f"snap_to_reachable = true   # plan for the reachable q1d of q2d (the acrobot's q1 "
            f"follows q2)\nsnap_tolerance = {SNAP_TOLERANCE}      # ...moving q1d by at most "
            f"this (rad)\n") if system == "acrobot" else ""
    return f"""\
# ptlum experiment config: the {system}, {passive} passive.
# Every key and its range: `ptlum config schema`; units are SI (kg, m, rad, s, N m).
# The numbers are the paper's case {case.name} (docs/cases.md).
name = "my_{system}"
system = "{system}"            # "pendubot" | "acrobot"

[plant]                        # the true arm (also the model, unless [model] is given)
m1 = {p.m1!r}                       # link masses (kg)
m2 = {p.m2!r}
L1 = {p.L1!r}                       # link lengths (m); centres of mass at L/2
L2 = {p.L2!r}
J1 = {p.J1!r}                    # inertias about each centre of mass (kg m^2)
J2 = {p.J2!r}
implementation = "native"      # "native" | "fmu-cs" | "fmu-me" | "fmu" (a foreign FMU:
                               #   plant.fmu, [plant.variables])
max_step = 1e-3                # the plant's largest internal RK4 step (s)

[task]                         # rest to rest
q0 = [{q10!r}, {q20!r}]             # start [q1, q2] (rad)
qd = [{q1d!r}, {q2d!r}]           # target [q1, q2] (rad)
tf = {case.tf!r}                       # motion time (s), > orders (2 min_ramp + 0.01): 1.53
{snap}
[planner]
method = "default"             # default | pso | cmaes | de | polish | pso+polish | ...
seed = 0
tau_max = {case.tau_bound!r}                  # bound on the planned peak |tau_a| (N m)
# dq_max = 10.0                # bound on the planned peak |dq| (rad/s)
# tolerance = 1e-6             # h a plan must reach to count as landed
# objective = "land"           # land | peak_torque | effort | time (the least; time needs tau_max)
# orders = 3                   # the basis orders 1..K (docs/optimal.md)
# min_ramp = 0.25              # the shortest ramp (s)

[controller]                   # sliding-mode gains (docs/controller.md)
mu = {g.mu!r}                      # surface slope (1/s): errors decay like exp(-mu t)
phi = {g.phi!r}                     # reaching law, proportional (1/s)
eps = {g.eps!r}                     # reaching law, switching (rad/s^2)
zeta = {g.zeta!r}                    # boundary layer (rad/s)
# passive = "open-loop"        # open-loop (the paper's) | replan (docs/replanning.md)
# hold_gain = 1000.0           # the law's slope at rest (1/s); default 1 / step with
#                              #   replan, none with open-loop
# hold_mu = 2.0                # the surface's slope at rest (1/s); default 2 with replan,
#                              #   mu with open-loop (there it needs hold_gain)
# replan_times = [0.5, 1.0, 1.5, 2.0]  # replan: when (s); default tf x (1/6 .. 2/3)
# identity_window = 0.0        # replan: also fit the identities per window (s), taken when
#                              #   the fits disagree (unseen torque); 0: from the start only
# ratio_from_passive = true    # replan: the arm's ratios from the passive joint's identity
# max_delay = 0.05             # replan: the longest sensor delay to find and predict across (s)
# observer = true              # replan: estimate the state with the model-based observer
# identify_friction = true     # replan: identify b1, b2, cf1, cf2 too, and plan and
#                              #   control with them
# recovery = true              # replan: re-plan when the passive joint at rest drifts
#                              #   (default: true on the Pendubot, false on the Acrobot)
# recovery_time = 1.5          # replan: the time a recovery motion is given (s)
# recovery_tolerance = [5e-3, 5e-3]  # replan: off (rad) or drifting (rad/s) at rest,
#                              #   beyond which a recovery starts
# recovery_replans = [0.5]     # replan: re-plan a recovery from the moving state at these
#                              #   fractions of its time ([] for none)
# skip_on_track = false        # replan: keep a motion the passive joint still follows
# stop_when_lost = true        # replan: stop the active joint when a re-plan finds nothing
# lost_velocity = 0.25         #   and the passive joint moves this far (rad/s) off its motion
#                              #   (default: true on the Pendubot, false on the Acrobot)
# brake = true                 # replan: stop a lost motion by a swing that leaves the
#                              #   passive joint at rest too, where one keeps the margin

# [model]                      # what the planner and controller believe; default [plant]
# m1 = 0.2 ...                 # m1, m2, L1, L2, J1, J2, as in [plant]

# [imperfections]              # a real arm's (docs/imperfections.md); default none
# q_noise = 1e-3               # sensor noise on q (rad) and dq_noise on dq (rad/s)
# delay = 0.0                  # measurement delay (s, whole steps)
# torque_noise = 0.0           # actuator noise (N m); torque_response = 1.0 (first order)
# pulses = [[1, 2.0, 0.05, 0.5]]  # [joint, centre s, sigma s, amplitude N m]

[simulation]
duration = 5.0                 # simulated time (s), >= tf
step = 0.001                   # communication step (s)
"""
