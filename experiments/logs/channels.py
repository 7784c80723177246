"""A run's messages on foxglove-sdk channels: the ptlum topics and the Foxglove visuals.

:class:`RunChannels` lives in a foxglove ``Context``; whatever sinks that context has
(an MCAP file, :mod:`~ptlum.experiments.logs.writer`; a WebSocket server,
:mod:`~ptlum.experiments.logs.live`) receive every message it logs.

The ``ptlum.*`` messages are compact JSON whose numbers are orjson's shortest text
that reads back to the same double, so a log read back gives exactly the arrays the
run produced; a value that is not finite (a diverged run) cannot be a JSON number,
so its field is left out of that message and reads back as NaN. The Foxglove topics
(foxglove-sdk's typed messages) are drawn at ``visual_rate_hz`` (and ``/arm`` at
``scene_rate_hz``), never from a step whose angles or torques are not finite.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import foxglove
import numpy as np
import orjson
from foxglove.channels import FrameTransformsChannel, JointStatesChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    JointState,
    JointStates,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from ptlum.plant import PlantParams, System

from .topics import (
    CONTROL_FIELDS,
    JSON_SCHEMAS,
    PLANNER_FIELDS,
    REFERENCE_FIELDS,
    STATE_FIELDS,
    TOPIC_ARM,
    TOPIC_CONTROL,
    TOPIC_JOINT_STATES,
    TOPIC_PLANNER,
    TOPIC_REFERENCE,
    TOPIC_REPLAN,
    TOPIC_STATE,
    TOPIC_TF,
    schema_for_topic,
)

__all__ = ["RunChannels"]

_NS = 1_000_000_000
# A frame index k = floor(t * rate) is taken with this slack so that a step
# landing a hair below a frame time (0.009999999 s for 0.01 s) still opens it.
_FRAME_SLACK = 1e-6
# The columns of a step block: state, then control, then reference.
_STEP_FIELDS = STATE_FIELDS + CONTROL_FIELDS + REFERENCE_FIELDS
_STEP_TOPICS = ((TOPIC_STATE, 0, len(STATE_FIELDS)),
                (TOPIC_CONTROL, len(STATE_FIELDS), len(STATE_FIELDS) + len(CONTROL_FIELDS)),
                (TOPIC_REFERENCE, len(STATE_FIELDS) + len(CONTROL_FIELDS), len(_STEP_FIELDS)))


def _stamp(time_ns: int) -> Timestamp:
    sec, nsec = divmod(int(time_ns), _NS)
    return Timestamp(sec, nsec)


def _rotation_z(angle: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(angle / 2), w=math.cos(angle / 2))


def _color(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


_LINK_COLORS = ((0.20, 0.45, 0.80), (0.35, 0.70, 0.95))
_ACTIVE_JOINT = (0.15, 0.70, 0.30)     # motor: green
_PASSIVE_JOINT = (0.95, 0.55, 0.10)    # free joint: orange
_UNKNOWN_JOINT = (0.60, 0.60, 0.60)
_TIP = (0.85, 0.15, 0.15)
_TARGET = (0.70, 0.70, 0.70, 0.35)


def _bar(x: float, y: float, angle: float, length: float, width: float, color) -> CubePrimitive:
    return CubePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=0.0),
                                   orientation=_rotation_z(angle)),
                         size=Vector3(x=length, y=width, z=width), color=_color(*color))


def _scene_entities(params: PlantParams, system: System | None,
                    target: tuple[float, float] | None):
    """(frame, id, locked, cubes, cylinders, spheres) of the /arm scene.

    The links are drawn in their own frames (frame_locked), so /tf alone moves them:
    every /arm message is the same scene, repeated only so that a seek finds one.
    """
    L1, L2 = params.L1, params.L2
    width = 0.04 * (L1 + L2)
    hub, height = 1.8 * width, 1.3 * width
    joints = [_UNKNOWN_JOINT, _UNKNOWN_JOINT]
    if system is not None:
        joints[system.active], joints[system.passive] = _ACTIVE_JOINT, _PASSIVE_JOINT
    identity = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

    def hub_at_origin(color):
        return CylinderPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0),
                                           orientation=identity),
                                 size=Vector3(x=hub, y=hub, z=height), bottom_scale=1.0,
                                 top_scale=1.0, color=_color(*color))

    tip = SpherePrimitive(pose=Pose(position=Vector3(x=L2, y=0.0, z=0.0), orientation=identity),
                          size=Vector3(x=1.2 * width, y=1.2 * width, z=1.2 * width),
                          color=_color(*_TIP))
    entities = [
        ("link1", "link1", True, [_bar(L1 / 2, 0.0, 0.0, L1, width, _LINK_COLORS[0])],
         [hub_at_origin(joints[0])], []),
        ("link2", "link2", True, [_bar(L2 / 2, 0.0, 0.0, L2, width, _LINK_COLORS[1])],
         [hub_at_origin(joints[1])], [tip]),
    ]
    if target is not None:
        q1, q2 = target
        elbow = (L1 * math.cos(q1), L1 * math.sin(q1))
        entities.append((
            "world", "target", False,
            [_bar(L1 / 2 * math.cos(q1), L1 / 2 * math.sin(q1), q1, L1, width, _TARGET),
             _bar(elbow[0] + L2 / 2 * math.cos(q1 + q2), elbow[1] + L2 / 2 * math.sin(q1 + q2),
                  q1 + q2, L2, width, _TARGET)], [], []))
    return entities


def _number_texts(block: np.ndarray) -> list[bytes]:
    """orjson's text of every number of ``block`` (row-major), in one C call: the
    shortest digits that parse back to the same double."""
    text = orjson.dumps(np.ascontiguousarray(block, dtype=np.float64).ravel(),
                        option=orjson.OPT_SERIALIZE_NUMPY)
    return text[1:-1].split(b",")


@functools.cache
def _template(fields: tuple[str, ...]) -> bytes:
    return ("{" + ",".join(f'"{name}":%b' for name in fields) + "}").encode()


@contextlib.contextmanager
def _collector_paused():
    """Pause the cyclic garbage collector while a block's messages are made and logged.

    A block makes tens of thousands of short-lived objects that hold no cycles; in a
    fresh process, with the scientific stack just imported, the full collections they
    trigger cost 55-70 ms of a 5 s log (measured), more than the messages themselves.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


class _FrameClock:
    """Which steps draw a Foxglove frame (and which of those the scene), block by block.

    A frame is drawn at the first drawable step (angles and torques finite) at or after
    each multiple of 1 / rate, and at the last step of the run if it is drawable; a
    scene likewise, among the frames, at its own rate.
    """

    def __init__(self, visual_rate_hz: float, scene_rate_hz: float):
        self.visual_rate_hz, self.scene_rate_hz = visual_rate_hz, scene_rate_hz
        self._last_frame = self._last_scene = -1

    @staticmethod
    def _first_of_each(index: np.ndarray, previous: int) -> np.ndarray:
        """Where a sequence of interval numbers enters a new interval."""
        new = np.empty(index.size, dtype=bool)
        if index.size:
            new[0] = index[0] != previous
            new[1:] = index[1:] != index[:-1]
        return new

    def frames(self, time: np.ndarray, drawable: np.ndarray,
               final: bool) -> tuple[np.ndarray, np.ndarray]:
        candidates = np.flatnonzero(drawable)
        frame = np.floor(time[candidates] * self.visual_rate_hz
                         + _FRAME_SLACK).astype(np.int64)
        opens = self._first_of_each(frame, self._last_frame)
        if final and candidates.size and candidates[-1] == time.size - 1:
            opens[-1] = True
        visual = candidates[opens]
        if visual.size:
            self._last_frame = int(frame[opens][-1])
        scene_frame = np.floor(time[visual] * self.scene_rate_hz + _FRAME_SLACK).astype(np.int64)
        scene = self._first_of_each(scene_frame, self._last_scene)
        if visual.size:
            if final:
                scene[-1] = True
            self._last_scene = int(scene_frame[-1])
        return visual, scene


def _columns(values: Mapping[str, Any], names: Sequence[str], rows: int,
             what: str) -> np.ndarray:
    missing = [n for n in names if n not in values]
    unknown = [k for k in values if k not in names]
    if missing or unknown:
        raise ValueError(f"{what}: missing {missing or 'none'}, unknown {unknown or 'none'}; "
                         f"expected the fields {list(names)}")
    out = np.empty((rows, len(names)))
    for j, name in enumerate(names):
        column = np.asarray(values[name], dtype=float)
        if column.shape != (rows,):
            raise ValueError(f"{what}[{name!r}] has shape {column.shape}; expected ({rows},)")
        out[:, j] = column
    return out


class RunChannels:
    """A run's channels in one foxglove ``Context``, and the messages of its steps.

    Parameters
    ----------
    context : foxglove.Context
        Every sink of this context (an MCAP writer, a WebSocket server) receives the
        messages.
    params : PlantParams
        The plant; its lengths draw the arm.
    system : System or None
        Colours the active joint green and the passive one orange in ``/arm``.
    target : (float, float), optional
        Target joint angles (rad): a ghost arm in ``/arm``.
    visual_rate_hz, scene_rate_hz : float
        Rates of ``/joint_states`` and ``/tf``, and of ``/arm``.
    """

    def __init__(self, context: foxglove.Context, *, params: PlantParams,
                 system: System | None = None, target: Sequence[float] | None = None,
                 visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0):
        for name, rate in (("visual_rate_hz", visual_rate_hz), ("scene_rate_hz", scene_rate_hz)):
            if not (rate > 0 and math.isfinite(rate)):
                raise ValueError(f"{name} must be finite and > 0, got {rate!r}")
        self.params, self.system = params, system
        self.context = context     # a context that is garbage collected closes its channels
        self._json = {
            topic: foxglove.Channel(topic, schema=foxglove.Schema(
                name=schema["title"], encoding="jsonschema",
                data=json.dumps(schema_for_topic(topic)).encode()),
                message_encoding="json", context=context)
            for topic, schema in JSON_SCHEMAS.items()}
        self._joints = JointStatesChannel(TOPIC_JOINT_STATES, context=context)
        self._tf = FrameTransformsChannel(TOPIC_TF, context=context)
        self._arm = SceneUpdateChannel(TOPIC_ARM, context=context)
        self._clock = _FrameClock(float(visual_rate_hz), float(scene_rate_hz))
        self._scene = _scene_entities(params, system, None if target is None else
                                      (float(target[0]), float(target[1])))
        self._last_ns = -1

    def close(self) -> None:
        """Unregister the channels from their context."""
        for channel in (*self._json.values(), self._joints, self._tf, self._arm):
            channel.close()

    def log_planner(self, history: Iterable[Sequence[float]]) -> None:
        """The planner's progress (iteration, best_h, evaluations), at log_time 0."""
        channel = self._json[TOPIC_PLANNER]
        for iteration, best_h, evaluations in history:
            message = {PLANNER_FIELDS[0]: int(iteration), PLANNER_FIELDS[2]: int(evaluations)}
            if math.isfinite(best_h):
                message[PLANNER_FIELDS[1]] = float(best_h)
            channel.log(orjson.dumps(message), log_time=0)

    def log_replan(self, event: Mapping[str, Any]) -> None:
        """One re-plan (a :class:`ptlum.smc.replan.ReplanEvent` as a dict), at its time;
        call it between the step blocks it falls between, to keep time order."""
        theta = event.get("theta") or [math.nan] * 3
        target = event.get("target") or [math.nan, math.nan]
        values = {"t": event["t"], "accepted": bool(event["accepted"]),
                  "reason": str(event["reason"]), "compute_s": event["compute_s"],
                  "predicted_peak": event.get("predicted_peak"), "h": event.get("h"),
                  "identified": bool(event["identified"]),
                  "windowed": bool(event.get("windowed", False)),
                  "delay": float(event.get("delay", 0.0)), "theta_a": theta[0],
                  "theta_b": theta[1], "theta_d": theta[2], "target_q1": target[0],
                  "target_q2": target[1], "stopped": event.get("stopped")}
        if event.get("friction") is not None:
            values.update(zip(("b1", "b2", "cf1", "cf2"), event["friction"], strict=True))
        message = {key: (float(value) if not isinstance(value, bool | str) else value)
                   for key, value in values.items()
                   if value is not None and (isinstance(value, bool | str)
                                             or math.isfinite(value))}
        log_ns = int(round(float(event["t"]) * _NS))
        if log_ns < self._last_ns:
            raise ValueError("a re-plan must be logged in time order with the steps")
        self._last_ns = log_ns
        self._json[TOPIC_REPLAN].log(orjson.dumps(message), log_time=log_ns)

    def log_steps(self, time, state, control: Mapping[str, Any], reference: Mapping[str, Any],
                  *, final: bool = True) -> None:
        """Log a block of steps, in time order: the three ptlum topics at every step and
        the Foxglove frames where they fall.

        Parameters
        ----------
        time : array_like, shape (T,)
            Simulation time (s), non-decreasing, >= 0, not before an earlier block.
        state : array_like, shape (T, 4)
        control : mapping of :data:`CONTROL_FIELDS` to arrays of shape (T,)
        reference : mapping of :data:`REFERENCE_FIELDS` to arrays of shape (T,)
        final : bool, default True
            The block ends the run (its last step draws a frame).
        """
        time = np.asarray(time, dtype=float)
        state = np.asarray(state, dtype=float)
        if time.ndim != 1 or state.shape != (time.size, 4):
            raise ValueError(f"time must be (T,) and state (T, 4); got {time.shape} and "
                             f"{state.shape}")
        if time.size == 0:
            return
        block = np.hstack([time[:, None], state,
                           _columns(control, CONTROL_FIELDS, time.size, "control"),
                           _columns(reference, REFERENCE_FIELDS, time.size, "reference")])
        if not np.all(np.isfinite(time)) or np.any(time < 0):
            raise ValueError("step times must be finite and >= 0")
        time_ns = np.rint(time * _NS).astype(np.int64)
        if time_ns[0] < self._last_ns or np.any(np.diff(time_ns) < 0):
            raise ValueError("step times must not decrease")
        self._last_ns = int(time_ns[-1])
        finite = np.isfinite(block)
        drawable = finite[:, 1:5].all(axis=1) & finite[:, 5:7].all(axis=1)
        visual, scene = self._clock.frames(time, drawable, final)
        with _collector_paused():
            messages = [self._messages(block[:, a:b], finite[:, a:b], _STEP_FIELDS[a:b])
                        for _, a, b in _STEP_TOPICS]
            # The bytes go to the channel's own base.log: Channel.log only checks the type
            # and encoding of what is already JSON bytes (a third of the logging time).
            logs = [self._json[topic].base.log for topic, _, _ in _STEP_TOPICS]
            frames = dict(zip(visual.tolist(), zip(block[visual].tolist(), scene.tolist(),
                                                   strict=True), strict=True))
            for k, log_time in enumerate(time_ns.tolist()):
                for log, texts in zip(logs, messages, strict=True):
                    log(texts[k], log_time, None)
                if k in frames:
                    self._log_frame(*frames[k], log_time)

    @staticmethod
    def _messages(columns: np.ndarray, finite: np.ndarray,
                  fields: tuple[str, ...]) -> list[bytes]:
        texts = _number_texts(columns)
        width = len(fields)
        template = _template(fields)
        messages = [template % tuple(texts[i:i + width]) for i in range(0, len(texts), width)]
        for k in np.flatnonzero(~finite.all(axis=1)).tolist():
            # A value that is not finite has no JSON number: its field is left out.
            messages[k] = orjson.dumps({name: value for name, value, ok in zip(
                fields, columns[k].tolist(), finite[k].tolist(), strict=True) if ok})
        return messages

    def _log_frame(self, row: list[float], with_scene: bool, log_time: int) -> None:
        _, q1, q2, dq1, dq2, tau1, tau2 = row[:7]
        stamp = _stamp(log_time)
        self._joints.log(JointStates(timestamp=stamp, joints=[
            JointState(name="joint1", position=q1, velocity=dq1, effort=tau1),
            JointState(name="joint2", position=q2, velocity=dq2, effort=tau2)]),
            log_time=log_time)
        zero = Vector3(x=0.0, y=0.0, z=0.0)
        self._tf.log(FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id="world", child_frame_id="link1",
                           translation=zero, rotation=_rotation_z(q1)),
            FrameTransform(timestamp=stamp, parent_frame_id="link1", child_frame_id="link2",
                           translation=Vector3(x=self.params.L1, y=0.0, z=0.0),
                           rotation=_rotation_z(q2)),
            FrameTransform(timestamp=stamp, parent_frame_id="link2", child_frame_id="tip",
                           translation=Vector3(x=self.params.L2, y=0.0, z=0.0),
                           rotation=_rotation_z(0.0))]), log_time=log_time)
        if with_scene:
            self._arm.log(SceneUpdate(entities=[
                SceneEntity(timestamp=stamp, frame_id=frame, id=name, frame_locked=locked,
                            cubes=cubes, cylinders=cylinders, spheres=spheres)
                for frame, name, locked, cubes, cylinders, spheres in self._scene]),
                log_time=log_time)
