"""The layout of a run log: its topics, their fields and schemas, its metadata keys.

One place for what the writer writes and the reader expects:

========================  ===========================  =======================================
topic                     schema                       content
========================  ===========================  =======================================
``/ptlum/state``          ``ptlum.State`` (JSON)       t, q1, q2, dq1, dq2 at every step
``/ptlum/control``        ``ptlum.Control`` (JSON)     tau1, tau2, S, e, de at every step
``/ptlum/reference``      ``ptlum.Reference`` (JSON)   q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p
``/ptlum/planner``        ``ptlum.PlannerProgress``    iteration, best_h, evaluations (t = 0)
``/ptlum/replan``         ``ptlum.Replan`` (JSON)      each re-plan of a ``replan`` run, at its t
``/joint_states``         ``foxglove.JointStates``     both joints, at ``visual_rate_hz``
``/tf``                   ``foxglove.FrameTransforms`` world -> link1 -> link2 -> tip
``/arm``                  ``foxglove.SceneUpdate``     a bar per link, the target's ghost
========================  ===========================  =======================================

The ``ptlum.*`` topics are JSON with a JSON Schema, so any reader decodes them; the
``foxglove.*`` topics are foxglove-sdk's typed (protobuf) messages, which Foxglove
draws. ``log_time`` is the simulation time in nanoseconds.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from ptlum.plant import STATE_NAMES
from ptlum.smc import OUTPUT_NAMES, REFERENCE_SIGNALS

__all__ = [
    "LOG_FORMAT", "METADATA_NAME", "METADATA_KEYS", "STATE_FIELDS", "CONTROL_FIELDS",
    "REFERENCE_FIELDS", "PLANNER_FIELDS", "TOPIC_STATE", "TOPIC_CONTROL", "TOPIC_REFERENCE",
    "TOPIC_PLANNER", "TOPIC_REPLAN", "REPLAN_FIELDS", "TOPIC_JOINT_STATES", "TOPIC_TF",
    "TOPIC_ARM", "FRAMES", "JSON_TOPICS",
    "schema_for_topic",
]

#: Version of the log layout (topics, fields, metadata keys), in the metadata. Version 2
#: writes the Foxglove topics as foxglove-sdk's typed (protobuf) messages.
LOG_FORMAT = "ptlum-log/2"
#: Name of the metadata record that describes the run.
METADATA_NAME = "ptlum"

TOPIC_STATE = "/ptlum/state"
TOPIC_CONTROL = "/ptlum/control"
TOPIC_REFERENCE = "/ptlum/reference"
TOPIC_PLANNER = "/ptlum/planner"
TOPIC_REPLAN = "/ptlum/replan"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_TF = "/tf"
TOPIC_ARM = "/arm"

STATE_FIELDS = ("t",) + STATE_NAMES
CONTROL_FIELDS = OUTPUT_NAMES
REFERENCE_FIELDS = REFERENCE_SIGNALS
PLANNER_FIELDS = ("iteration", "best_h", "evaluations")
REPLAN_FIELDS = ("t", "accepted", "reason", "compute_s", "predicted_peak", "h", "identified",
                 "windowed", "delay", "theta_a", "theta_b", "theta_d", "target_q1", "target_q2",
                 "b1", "b2", "cf1", "cf2", "stopped")

#: Frames of ``/tf``, root first: joint 1 sits at the world origin.
FRAMES = ("world", "link1", "link2", "tip")

#: Keys of the ``ptlum`` metadata record. Values are strings; those marked JSON
#: hold a JSON value. ``ptlum inspect`` needs ``target``, ``tf`` and ``system``.
METADATA_KEYS: dict[str, str] = {
    "log_format": f"layout version of the log, {LOG_FORMAT!r} (written by the writer)",
    "params": "JSON object m1, m2, L1, L2, J1, J2 of the plant (written by the writer)",
    "target": "JSON [q1d, q2d], target joint angles (rad)",
    "tf": "JSON number, planned motion time (s)",
    "system": "'pendubot' or 'acrobot'",
    "visual_rate_hz": "JSON number, rate of /joint_states and /tf (written by the writer)",
    "scene_rate_hz": "JSON number, rate of /arm (written by the writer)",
    "plant_implementation": "'native', 'fmu-cs', 'fmu-me' or 'fmu' (from the caller)",
    "case": "name of the case or preset, e.g. 'sim1_pp' (from the caller)",
    "config": "the experiment config's TOML text (from the caller; also attached)",
    "seed": "random seed of the planner (from the caller)",
    "git_revision": "revision of the ptlum source, when known (from the caller)",
    "sweep_sample": "JSON integer, the sample's index, in a sweep's log (from the caller)",
    "sweep_seed": "JSON integer, the sweep's seed, in a sweep's log (from the caller)",
    "ptlum_version": "installed ptlum version (filled in unless given)",
    "python_version": "Python version (filled in unless given)",
    "numpy_version": "numpy version (filled in unless given)",
    "foxglove_sdk_version": "foxglove-sdk version, the writer (filled in unless given)",
    "mcap_version": "mcap package version, the reader (filled in unless given)",
    "fmpy_version": "fmpy version (filled in unless given)",
    "control_version": "python-control version (filled in unless given)",
}

_MISSING_NOTE = " Left out when not finite."


def _flat_schema(title: str, description: str, fields: dict[str, tuple[str, str]],
                 required: Sequence[str]) -> dict:
    # "type" is always a single string: Foxglove's JSON Schema reader rejects lists.
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {name: {"type": kind, "description": text}
                       for name, (kind, text) in fields.items()},
        "required": list(required),
        "additionalProperties": False,
    }


#: topic -> JSON Schema of the ptlum topics, in the order the channels are made.
JSON_SCHEMAS: dict[str, dict] = {
    TOPIC_STATE: _flat_schema(
        "ptlum.State", "Arm state at one communication step.",
        {"t": ("number", "simulation time (s)"),
         "q1": ("number", "joint 1 angle (rad)." + _MISSING_NOTE),
         "q2": ("number", "joint 2 angle relative to link 1 (rad)." + _MISSING_NOTE),
         "dq1": ("number", "joint 1 velocity (rad/s)." + _MISSING_NOTE),
         "dq2": ("number", "joint 2 velocity (rad/s)." + _MISSING_NOTE)},
        required=["t"]),
    TOPIC_CONTROL: _flat_schema(
        "ptlum.Control", "Sliding-mode controller output and sliding variables at one step.",
        {"tau1": ("number", "joint 1 torque command (N m)." + _MISSING_NOTE),
         "tau2": ("number", "joint 2 torque command (N m)." + _MISSING_NOTE),
         "S": ("number", "sliding variable S = mu e + de." + _MISSING_NOTE),
         "e": ("number", "active-joint angle error q_a - q_a_ref (rad)." + _MISSING_NOTE),
         "de": ("number", "active-joint velocity error (rad/s)." + _MISSING_NOTE)},
        required=[]),
    TOPIC_REFERENCE: _flat_schema(
        "ptlum.Reference",
        "Planned trajectory at one step: active reference, passive prediction.",
        {"q_a_ref": ("number", "active-joint angle reference (rad)." + _MISSING_NOTE),
         "dq_a_ref": ("number", "active-joint velocity reference (rad/s)." + _MISSING_NOTE),
         "ddq_a_ref": ("number", "active-joint acceleration reference (rad/s^2)."
                       + _MISSING_NOTE),
         "q_p": ("number", "planned passive-joint angle (rad)." + _MISSING_NOTE),
         "dq_p": ("number", "planned passive-joint velocity (rad/s)." + _MISSING_NOTE)},
        required=[]),
    TOPIC_PLANNER: _flat_schema(
        "ptlum.PlannerProgress", "Progress of the planner that produced the run's plan.",
        {"iteration": ("integer", "planner iteration (generation), from 0 or 1"),
         "best_h": ("number", "best fitness h so far." + _MISSING_NOTE),
         "evaluations": ("integer", "fitness evaluations so far")},
        required=["iteration", "evaluations"]),
    TOPIC_REPLAN: _flat_schema(
        "ptlum.Replan", "One re-plan of a closed-loop (replan) run, at its time: whether its "
        "motion was taken, and the estimate it was made with.",
        {"t": ("number", "simulation time of the re-plan (s)"),
         "accepted": ("boolean", "its motion replaced the one being tracked"),
         "reason": ("string", "'planned', or why not"),
         "compute_s": ("number", "seconds the re-plan took"),
         "predicted_peak": ("number", "peak abs tau_a the identified model predicts (N m)"
                            " for the new motion; for a stop (stopped), the controller's "
                            "model for the stop. Left out when refused without a stop."),
         "h": ("number", "the new plan's h. Left out when refused."),
         "identified": ("boolean", "the estimate was identified (else the nominal model)"),
         "windowed": ("boolean", "the estimate is the identities' fit with an offset per "
                      "window, which disagreed with the fit from the start (torque the "
                      "identities do not see). Left out before this field existed."),
         "delay": ("number", "the sensors' delay the estimate and the observer took (s; 0 "
                   "until found). Left out before this field existed."),
         "theta_a": ("number", "estimated base parameter a (kg m^2)"),
         "theta_b": ("number", "estimated base parameter b (kg m^2)"),
         "theta_d": ("number", "estimated base parameter d (kg m^2)"),
         "target_q1": ("number", "the new plan's target q1 (rad). Left out when refused."),
         "target_q2": ("number", "the new plan's target q2 (rad). Left out when refused."),
         "b1": ("number", "the joint 1 viscous friction the re-plan used (N m s/rad; 0 "
                "until identified). Left out unless friction is identified."),
         "b2": ("number", "the joint 2 viscous friction, as b1 (N m s/rad)"),
         "cf1": ("number", "the joint 1 Coulomb friction, as b1 (N m)"),
         "cf2": ("number", "the joint 2 Coulomb friction, as b1 (N m)"),
         "stopped": ("number", "refused with the passive joint far off its motion: the "
                     "active joint was brought to rest in this many s instead "
                     "(stop_when_lost). Left out otherwise.")},
        required=["t", "accepted", "reason", "compute_s", "identified"]),
}
#: The JSON topics and their fields, for writer and reader.
JSON_TOPICS: dict[str, tuple[str, ...]] = {
    TOPIC_STATE: STATE_FIELDS, TOPIC_CONTROL: CONTROL_FIELDS,
    TOPIC_REFERENCE: REFERENCE_FIELDS, TOPIC_PLANNER: PLANNER_FIELDS,
    TOPIC_REPLAN: REPLAN_FIELDS,
}
_SCHEMA_TEXTS = {topic: json.dumps(schema) for topic, schema in JSON_SCHEMAS.items()}


def schema_for_topic(topic: str) -> dict:
    """The JSON Schema that ptlum registers for one of its JSON topics (a copy).

    Parameters
    ----------
    topic : str
        ``/ptlum/state``, ``/ptlum/control``, ``/ptlum/reference`` or ``/ptlum/planner``.

    Returns
    -------
    dict
        The schema; its ``title`` is the MCAP schema name.

    Examples
    --------
    >>> schema_for_topic("/ptlum/state")["title"]
    'ptlum.State'
    """
    return json.loads(_SCHEMA_TEXTS[topic])
