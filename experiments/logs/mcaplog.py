"""Run logs in MCAP: one self-describing ``log.mcap`` per run, for Foxglove and for ptlum.

A log holds, with ``log_time`` = simulation time in nanoseconds:

========================  =====================  ==========================================
topic                     schema (JSON Schema)   content
========================  =====================  ==========================================
``/ptlum/state``          ``ptlum.State``        t, q1, q2, dq1, dq2 at every step
``/ptlum/control``        ``ptlum.Control``      tau1, tau2, S, e, de at every step
``/ptlum/reference``      ``ptlum.Reference``    q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p
``/ptlum/planner``        ``ptlum.PlannerProgress``  iteration, best_h, evaluations (log_time 0)
``/joint_states``         ``foxglove.JointStates``   both joints, at ``visual_rate_hz``
``/tf``                   ``foxglove.FrameTransforms``  world -> link1 -> link2 -> tip
``/arm``                  ``foxglove.SceneUpdate``   cube per link, target ghost; ``scene_rate_hz``
========================  =====================  ==========================================

plus the metadata record ``ptlum`` (:data:`METADATA_KEYS`) and attachments (the
config TOML, the plan JSON). Every message is compact JSON whose numbers are
the shortest text that reads back to the same double (orjson's, which reads
back bit for bit like Python's ``repr``), so a log read back gives exactly the
arrays the run produced. A value that is not finite (a diverged run) cannot be
written as a JSON number: its field is left out of that message and reads back
as NaN.

Why this module frames the MCAP records itself: ``mcap.writer.Writer`` costs
about 6 us per message in Python, which is 100 ms for the 16 500 messages of a
5 s run at 1 ms, more than the run itself. Here a chunk is packed on one of two
worker threads shared by the process (:func:`_packing_pool`): orjson writes the
numbers of its block of steps in one C call, :mod:`experiments.mcap_records`
(compiled with numba, without the GIL) assembles its Message records, with the
Foxglove frame messages from compiled templates, and its MessageIndex records,
and zstd compresses them (without the GIL too). The writer's own thread only
chooses the frames, hands out the chunks and writes them to the file in order.
Every other record (header, schema, channel, statistics, summary, footer) is
serialised by the ``mcap`` package's own record classes, and the files are read
back by ``mcap``'s readers in the tests, index by index.

Examples
--------
>>> import tempfile, pathlib, numpy as np
>>> from ptlum.experiments.paper import paper_case
>>> case = paper_case("sim1_pp")
>>> t = np.linspace(0.0, 0.01, 11)
>>> x = np.zeros((11, 4)); x[:, :2] = case.q0
>>> zeros = np.zeros(11)
>>> control = dict.fromkeys(CONTROL_FIELDS, zeros)
>>> reference = dict.fromkeys(REFERENCE_FIELDS, zeros)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "log.mcap"
>>> _ = write_run_log(path, time=t, state=x, control=control, reference=reference,
...                   params=case.params, target=case.qd, tf=case.tf, system=case.system)
>>> log = read_run_log(path)
>>> bool(np.array_equal(log.state, x)), log.target, log.system.value
(True, (2.01, 0.94), 'pendubot')
"""

from __future__ import annotations

import collections
import contextlib
import functools
import io
import json
import math
import os
import platform
import struct
import sys
import threading
import zlib
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import mcap
import numpy as np
import orjson
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from ptlum.atomic import atomic_path
from ptlum.errors import UsageError
from ptlum.plant import PlantParams, System

from . import mcap_records

__all__ = [
    "LOG_FORMAT", "METADATA_NAME", "METADATA_KEYS", "STATE_FIELDS", "CONTROL_FIELDS",
    "REFERENCE_FIELDS", "PLANNER_FIELDS", "TOPIC_STATE", "TOPIC_CONTROL", "TOPIC_REFERENCE",
    "TOPIC_PLANNER", "TOPIC_JOINT_STATES", "TOPIC_TF", "TOPIC_ARM", "FRAMES",
    "RunLogWriter", "write_run_log", "read_run_log", "RunLog", "LogAttachment",
    "CorruptLogError", "schema_for_topic",
]

#: Version of the log layout (topics, fields, metadata keys), in the metadata.
LOG_FORMAT = "ptlum-log/1"
#: Name of the metadata record that describes the run.
METADATA_NAME = "ptlum"

TOPIC_STATE = "/ptlum/state"
TOPIC_CONTROL = "/ptlum/control"
TOPIC_REFERENCE = "/ptlum/reference"
TOPIC_PLANNER = "/ptlum/planner"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_TF = "/tf"
TOPIC_ARM = "/arm"

STATE_FIELDS = ("t", "q1", "q2", "dq1", "dq2")
CONTROL_FIELDS = ("tau1", "tau2", "S", "e", "de")
REFERENCE_FIELDS = ("q_a_ref", "dq_a_ref", "ddq_a_ref", "q_p", "dq_p")
PLANNER_FIELDS = ("iteration", "best_h", "evaluations")
# The columns of a step, as the writer buffers them: state, then control, then reference.
_STEP_FIELDS = STATE_FIELDS + CONTROL_FIELDS + REFERENCE_FIELDS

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
    "plant_implementation": "'native', 'fmu-cs' or 'fmu-me' (from the caller)",
    "case": "name of the case or preset, e.g. 'sim1_pp' (from the caller)",
    "config": "path of the experiment config as given (from the caller; file attached)",
    "seed": "random seed of the planner (from the caller)",
    "git_revision": "revision of the ptlum source, when known (from the caller)",
    "ptlum_version": "installed ptlum version (filled in unless given)",
    "python_version": "Python version (filled in unless given)",
    "numpy_version": "numpy version (filled in unless given)",
    "mcap_version": "mcap package version (filled in unless given)",
    "fmpy_version": "fmpy version (filled in unless given)",
    "control_version": "python-control version (filled in unless given)",
}

_NS = 1_000_000_000
# A frame index k = floor(t * rate) is taken with this slack so that a step
# landing a hair below a frame time (0.009999999 s for 0.01 s) still opens it.
_FRAME_SLACK = 1e-6


class CorruptLogError(UsageError):
    """A log that cannot be read: not MCAP, truncated, or failing a CRC check."""


class LogAttachment(NamedTuple):
    """An attachment of a log: its media type and its bytes."""

    media_type: str
    data: bytes


class _SchemaInfo(NamedTuple):
    name: str
    encoding: str
    data: bytes


# ---------------------------------------------------------------------------
# Schemas
# ---------------------------------------------------------------------------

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


_MISSING_NOTE = " Left out when not finite."

_STATE_SCHEMA = _flat_schema(
    "ptlum.State", "Arm state at one communication step.",
    {"t": ("number", "simulation time (s)"),
     "q1": ("number", "joint 1 angle (rad)." + _MISSING_NOTE),
     "q2": ("number", "joint 2 angle relative to link 1 (rad)." + _MISSING_NOTE),
     "dq1": ("number", "joint 1 velocity (rad/s)." + _MISSING_NOTE),
     "dq2": ("number", "joint 2 velocity (rad/s)." + _MISSING_NOTE)},
    required=["t"])
_CONTROL_SCHEMA = _flat_schema(
    "ptlum.Control", "Sliding-mode controller output and sliding variables at one step.",
    {"tau1": ("number", "joint 1 torque command (N m)." + _MISSING_NOTE),
     "tau2": ("number", "joint 2 torque command (N m)." + _MISSING_NOTE),
     "S": ("number", "sliding variable S = mu e + de." + _MISSING_NOTE),
     "e": ("number", "active-joint angle error q_a - q_a_ref (rad)." + _MISSING_NOTE),
     "de": ("number", "active-joint velocity error (rad/s)." + _MISSING_NOTE)},
    required=[])
_REFERENCE_SCHEMA = _flat_schema(
    "ptlum.Reference", "Planned trajectory at one step: active reference, passive prediction.",
    {"q_a_ref": ("number", "active-joint angle reference (rad)." + _MISSING_NOTE),
     "dq_a_ref": ("number", "active-joint velocity reference (rad/s)." + _MISSING_NOTE),
     "ddq_a_ref": ("number", "active-joint acceleration reference (rad/s^2)." + _MISSING_NOTE),
     "q_p": ("number", "planned passive-joint angle (rad)." + _MISSING_NOTE),
     "dq_p": ("number", "planned passive-joint velocity (rad/s)." + _MISSING_NOTE)},
    required=[])
_PLANNER_SCHEMA = _flat_schema(
    "ptlum.PlannerProgress", "Progress of the planner that produced the run's plan.",
    {"iteration": ("integer", "planner iteration (generation), from 0 or 1"),
     "best_h": ("number", "best fitness h so far." + _MISSING_NOTE),
     "evaluations": ("integer", "fitness evaluations so far")},
    required=["iteration", "evaluations"])

# The three Foxglove schemas below describe the subset of each well-known
# schema that ptlum writes, with Foxglove's names, field names and types
# (https://docs.foxglove.dev/docs/sdk/schemas). Foxglove recognises them by name.
_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0},
    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
    "required": ["sec", "nsec"]}
_DURATION = {"type": "object", "title": "duration", "properties": {
    "sec": {"type": "integer"},
    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
    "required": ["sec", "nsec"]}


def _numbers(title: str, names: str) -> dict:
    return {"title": title, "type": "object",
            "properties": {n: {"type": "number"} for n in names}, "required": list(names)}


_VECTOR3 = _numbers("foxglove.Vector3", "xyz")
_QUATERNION = _numbers("foxglove.Quaternion", "xyzw")
_COLOR = _numbers("foxglove.Color", "rgba")
_POSE = {"title": "foxglove.Pose", "type": "object",
         "properties": {"position": _VECTOR3, "orientation": _QUATERNION},
         "required": ["position", "orientation"]}
_UNUSED_PRIMITIVE = {"type": "object", "properties": {},
                     "description": "not written by ptlum; see the Foxglove schema"}

_JOINT_STATES_SCHEMA = {
    "title": "foxglove.JointStates",
    "description": "The state of a set of joints at a given time.",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "joints": {"type": "array", "items": {
            "title": "foxglove.JointState", "type": "object",
            "properties": {"name": {"type": "string"},
                           "position": {"type": "number", "description": "rad"},
                           "velocity": {"type": "number", "description": "rad/s"},
                           "acceleration": {"type": "number", "description": "rad/s^2"},
                           "effort": {"type": "number", "description": "N m"}},
            "required": ["name"]}},
    },
    "required": ["timestamp", "joints"],
}
_FRAME_TRANSFORMS_SCHEMA = {
    "title": "foxglove.FrameTransforms",
    "description": "An array of FrameTransform messages",
    "type": "object",
    "properties": {"transforms": {"type": "array", "items": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": _TIME,
                       "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"},
                       "translation": _VECTOR3,
                       "rotation": _QUATERNION},
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation",
                     "rotation"]}}},
    "required": ["transforms"],
}
_CUBE = {"title": "foxglove.CubePrimitive", "type": "object",
         "properties": {"pose": _POSE, "size": _VECTOR3, "color": _COLOR},
         "required": ["pose", "size", "color"]}
_SPHERE = {"title": "foxglove.SpherePrimitive", "type": "object",
           "properties": {"pose": _POSE, "size": _VECTOR3, "color": _COLOR},
           "required": ["pose", "size", "color"]}
_CYLINDER = {"title": "foxglove.CylinderPrimitive", "type": "object",
             "properties": {"pose": _POSE, "size": _VECTOR3,
                            "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"},
                            "color": _COLOR},
             "required": ["pose", "size", "bottom_scale", "top_scale", "color"]}
_SCENE_UPDATE_SCHEMA = {
    "title": "foxglove.SceneUpdate",
    "description": "An update to the entities displayed in a 3D scene",
    "type": "object",
    "properties": {
        "deletions": {"type": "array", "items": {
            "title": "foxglove.SceneEntityDeletion", "type": "object",
            "properties": {"timestamp": _TIME, "type": {"type": "integer"},
                           "id": {"type": "string"}},
            "required": ["timestamp", "type", "id"]}},
        "entities": {"type": "array", "items": {
            "title": "foxglove.SceneEntity", "type": "object",
            "properties": {
                "timestamp": _TIME,
                "frame_id": {"type": "string"},
                "id": {"type": "string"},
                "lifetime": _DURATION,
                "frame_locked": {"type": "boolean"},
                "metadata": {"type": "array", "items": {
                    "title": "foxglove.KeyValuePair", "type": "object",
                    "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
                    "required": ["key", "value"]}},
                "arrows": {"type": "array", "items": _UNUSED_PRIMITIVE},
                "cubes": {"type": "array", "items": _CUBE},
                "spheres": {"type": "array", "items": _SPHERE},
                "cylinders": {"type": "array", "items": _CYLINDER},
                "lines": {"type": "array", "items": _UNUSED_PRIMITIVE},
                "triangles": {"type": "array", "items": _UNUSED_PRIMITIVE},
                "texts": {"type": "array", "items": _UNUSED_PRIMITIVE},
                "models": {"type": "array", "items": _UNUSED_PRIMITIVE},
            },
            "required": ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                         "arrows", "cubes", "spheres", "cylinders", "lines", "triangles",
                         "texts", "models"]}},
    },
    "required": ["deletions", "entities"],
}

# topic -> JSON Schema, in the order the channels are registered
_SCHEMAS: dict[str, dict] = {
    TOPIC_STATE: _STATE_SCHEMA,
    TOPIC_CONTROL: _CONTROL_SCHEMA,
    TOPIC_REFERENCE: _REFERENCE_SCHEMA,
    TOPIC_PLANNER: _PLANNER_SCHEMA,
    TOPIC_JOINT_STATES: _JOINT_STATES_SCHEMA,
    TOPIC_TF: _FRAME_TRANSFORMS_SCHEMA,
    TOPIC_ARM: _SCENE_UPDATE_SCHEMA,
}


_SCHEMA_TEXTS = {topic: json.dumps(schema).encode() for topic, schema in _SCHEMAS.items()}


def schema_for_topic(topic: str) -> dict:
    """The JSON Schema that ptlum registers for ``topic`` (a copy).

    Parameters
    ----------
    topic : str
        One of the topics in the module's table, e.g. ``"/ptlum/state"``.

    Returns
    -------
    dict
        The schema; its ``title`` is the MCAP schema name.

    Examples
    --------
    >>> schema_for_topic("/tf")["title"]
    'foxglove.FrameTransforms'
    """
    return json.loads(_SCHEMA_TEXTS[topic])


# ---------------------------------------------------------------------------
# MCAP framing
# ---------------------------------------------------------------------------

_MAGIC = b"\x89MCAP0\r\n"
# zstd's level 1 with a smaller window and hash table: a chunk's repeats (the
# keys, the record prefixes) lie within a few hundred bytes, and the smaller
# tables stay in cache. Measured on a 5 s run's chunks: 13% faster than level 1
# and 2% smaller.
_ZSTD_PARAMETERS = dict(window_log=17, hash_log=12, chain_log=12, search_log=1, min_match=7,
                        target_length=0, strategy=zstandard.STRATEGY_FAST)
# Threads packing chunks: the machines ptlum targets have two cores or more.
_PACKING_THREADS = 2


class _StepChunk(NamedTuple):
    """A block of steps and its frames: :func:`mcap_records.step_records`' arguments,
    but for the numbers, still floats (orjson writes them on the worker thread)."""

    numbers: np.ndarray       # float64 (steps, width), C-contiguous: the steps
    width: int                # numbers per step
    keys: np.ndarray          # the steps' "name": texts and their spans
    key_starts: np.ndarray
    key_ends: np.ndarray
    fields: int               # numbers per step message
    with_steps: bool          # False: frames only (of a step written before)
    log_times: np.ndarray     # int64 (ns), per step
    frame_steps: np.ndarray   # int64: the steps that draw a frame
    frame_scene: np.ndarray   # bool: whether the frame also gets /arm
    frame_numbers: np.ndarray  # float64 (frames, frame_width): the frames' rotations
    frame_width: int
    literal: np.ndarray       # the frame templates (mcap_records.compile_template)
    pieces: np.ndarray
    template_pieces: np.ndarray
    channels: np.ndarray      # uint16: step channels, then the three frame channels
    sequences: np.ndarray     # int64, by channel id: the next sequence numbers (the job's own)


class _PayloadChunk(NamedTuple):
    """Ready-made payloads, as :func:`mcap_records.payload_records` takes them."""

    payload: np.ndarray
    payload_starts: np.ndarray
    payload_ends: np.ndarray
    channels: np.ndarray
    log_times: np.ndarray
    sequences: np.ndarray

    @classmethod
    def of(cls, messages: Sequence[bytes], channel: int, log_time: int,
           sequences: np.ndarray) -> _PayloadChunk:
        ends = np.cumsum(np.fromiter(map(len, messages), dtype=np.int64, count=len(messages)))
        starts = np.empty_like(ends)
        starts[:1] = 0
        starts[1:] = ends[:-1]
        return cls(np.frombuffer(b"".join(messages), dtype=np.uint8), starts, ends,
                   np.full(len(messages), channel, dtype=np.uint16),
                   np.full(len(messages), log_time, dtype=np.int64), sequences)


class _PackedChunk(NamedTuple):
    """A chunk's records, compressed, and what its Chunk record and indexes need."""

    compressed: bytes
    uncompressed_size: int
    uncompressed_crc: int
    start_time: int
    end_time: int
    message_indexes: bytes
    #: channel id -> offset of its message index from the first message index
    message_index_offsets: dict[int, int]


def _record(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


# Chunk record up to its data: opcode, record length, message start and end
# time, uncompressed size and CRC, compression ("zstd", length-prefixed) and
# the data's length.
_CHUNK_HEAD = struct.Struct("<BQQQQII4sQ")


@functools.lru_cache(maxsize=64)
def _schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    # The same few schemas begin every log: their records are made once per process.
    return _record(Schema(id=schema_id, data=data, encoding=encoding, name=name))


@functools.lru_cache(maxsize=64)
def _channel_record(channel_id: int, topic: str, message_encoding: str, schema_id: int) -> bytes:
    return _record(Channel(id=channel_id, topic=topic, message_encoding=message_encoding,
                           schema_id=schema_id, metadata={}))


# A zstd compressor may not be used by two threads at once; one per thread is
# reused, because a new one allocates (and first touches) its tables every time.
_COMPRESSORS = threading.local()


def _pack_chunk(job: _StepChunk | _PayloadChunk) -> _PackedChunk:
    """Assemble, index, compress and checksum a chunk: the writer's worker threads.

    The compiled assembly (numba), zstd and crc32 release the GIL, so two
    chunks are packed at once while the writer's thread prepares the next; the
    job holds the GIL only for orjson and a few Python lines, since a thread
    that wants it back while another runs Python may wait for it.
    """
    if isinstance(job, _StepChunk):
        # orjson holds the GIL, for about 0.3 ms a chunk: the one thing here that does.
        records, offsets, channels, log_times = mcap_records.step_records(
            _number_array(job.numbers), job.width, job.keys, job.key_starts, job.key_ends,
            job.fields, job.with_steps, job.log_times, job.frame_steps, job.frame_scene,
            _number_array(job.frame_numbers), job.frame_width, job.literal, job.pieces,
            job.template_pieces, job.channels, job.sequences)
    else:
        records, offsets = mcap_records.payload_records(
            job.payload, job.payload_starts, job.payload_ends, job.channels, job.log_times,
            job.sequences)
        channels, log_times = job.channels, job.log_times
    indexes, where = mcap_records.message_indexes(channels, log_times, offsets,
                                                  job.sequences.size - 1)
    compressor = getattr(_COMPRESSORS, "zstd", None)
    if compressor is None:
        compressor = _COMPRESSORS.zstd = zstandard.ZstdCompressor(
            compression_params=zstandard.ZstdCompressionParameters(**_ZSTD_PARAMETERS))
    return _PackedChunk(
        compressed=compressor.compress(records), uncompressed_size=records.size,
        uncompressed_crc=zlib.crc32(records), start_time=int(log_times.min()),
        end_time=int(log_times.max()), message_indexes=indexes.tobytes(),
        message_index_offsets={channel: offset for channel, offset
                               in enumerate(where.tolist()) if offset >= 0})


_POOL: tuple[int, ThreadPoolExecutor] | None = None
_POOL_LOCK = threading.Lock()


def _packing_pool() -> ThreadPoolExecutor:
    """The worker threads that pack chunks (:func:`_pack_chunk`), shared by all logs.

    Made once per process: starting a thread costs about a millisecond, and
    each keeps its zstd context. Only computation runs there (the file is
    written by the writer's own thread), so logs written at once share it
    safely. A process forked from this one makes its own (threads do not
    survive a fork).
    """
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL[0] != os.getpid():
            _POOL = (os.getpid(), ThreadPoolExecutor(max_workers=_PACKING_THREADS,
                                                     thread_name_prefix="ptlum-log"))
        return _POOL[1]


class _McapFile:
    """Append-only MCAP writer on a binary stream, with messages added a chunk at a time."""

    def __init__(self, stream, library: str):
        self._stream = stream
        self._position = 0
        self._data_crc = 0
        self._schemas: list[bytes] = []   # their records
        self._channels: list[bytes] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        # next sequence number of each channel, indexed by channel id (id 0 is not
        # used): also the channel's message count so far
        self._sequences = np.zeros(1, dtype=np.int64)
        self._start_time: int | None = None
        self._end_time = 0
        self._write(_MAGIC)
        self._write(_record(Header(profile="", library=library)))

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._position += len(data)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        record = _schema_record(schema_id, name, encoding, data)
        self._schemas.append(record)  # repeated in the summary
        self._write(record)
        return schema_id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel_id = len(self._channels) + 1
        record = _channel_record(channel_id, topic, message_encoding, schema_id)
        self._channels.append(record)  # repeated in the summary
        self._sequences = np.append(self._sequences, 0)
        self._write(record)
        return channel_id

    def reserve_sequences(self, counts: Mapping[int, int]) -> np.ndarray:
        """Sequence numbers for a chunk's messages: the next one of each channel.

        Chunks must reserve in the order they are added to the file; each
        channel's messages are numbered on from the previous chunk's.
        """
        starts = self._sequences.copy()
        for channel, count in counts.items():
            self._sequences[channel] += count
        return starts

    def add_chunk(self, packed: _PackedChunk) -> None:
        """Write a packed chunk's Chunk record, then its message indexes."""
        # The Chunk record's fields, then its data as it is: no copy of the data.
        compressed = packed.compressed
        head = _CHUNK_HEAD.pack(int(Opcode.CHUNK), _CHUNK_HEAD.size - 9 + len(compressed),
                                packed.start_time, packed.end_time, packed.uncompressed_size,
                                packed.uncompressed_crc, 4, b"zstd", len(compressed))
        chunk_start = self._position
        self._write(head)
        self._write(compressed)
        record_length = len(head) + len(compressed)
        index_start = self._position
        self._write(packed.message_indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=packed.start_time, message_end_time=packed.end_time,
            chunk_start_offset=chunk_start, chunk_length=record_length,
            message_index_offsets={channel: index_start + offset for channel, offset
                                   in packed.message_index_offsets.items()},
            message_index_length=len(packed.message_indexes),
            compression="zstd", compressed_size=len(packed.compressed),
            uncompressed_size=packed.uncompressed_size))
        self._start_time = (packed.start_time if self._start_time is None
                            else min(self._start_time, packed.start_time))
        self._end_time = max(self._end_time, packed.end_time)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._position, length=len(record),
                                                    name=name))
        self._write(record)

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        # Times are zero: an attachment belongs to the run, not to an instant of it.
        record = _record(Attachment(create_time=0, log_time=0, name=name,
                                    media_type=media_type, data=data))
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._position, length=len(record), log_time=0, create_time=0,
            data_size=len(data), name=name, media_type=media_type))
        self._write(record)

    def finish(self) -> None:
        self._write(_record(DataEnd(data_section_crc=self._data_crc)))
        summary_start = self._position
        groups: list[tuple[int, list]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [_record(Statistics(
                message_count=int(self._sequences.sum()),
                schema_count=len(self._schemas), channel_count=len(self._channels),
                attachment_count=len(self._attachment_indexes),
                metadata_count=len(self._metadata_indexes),
                chunk_count=len(self._chunk_indexes),
                message_start_time=self._start_time or 0, message_end_time=self._end_time,
                channel_message_counts={channel: int(count) for channel, count
                                        in enumerate(self._sequences.tolist()) if channel}))]),
            (Opcode.CHUNK_INDEX, list(map(_record, self._chunk_indexes))),
            (Opcode.ATTACHMENT_INDEX, list(map(_record, self._attachment_indexes))),
            (Opcode.METADATA_INDEX, list(map(_record, self._metadata_indexes))),
        ]
        summary = bytearray()
        offsets = []
        for opcode, records in groups:
            group = b"".join(records)
            if group:
                offsets.append(SummaryOffset(group_opcode=opcode,
                                             group_start=summary_start + len(summary),
                                             group_length=len(group)))
                summary += group
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(offset)
        # The summary CRC covers the summary and the footer up to its CRC field.
        footer_head = struct.pack("<BQQQ", int(Opcode.FOOTER), 20, summary_start,
                                  summary_offset_start)
        summary_crc = zlib.crc32(footer_head, zlib.crc32(summary))
        self._stream.write(bytes(summary))
        self._stream.write(_record(Footer(summary_start=summary_start,
                                          summary_offset_start=summary_offset_start,
                                          summary_crc=summary_crc)))
        self._stream.write(_MAGIC)


# ---------------------------------------------------------------------------
# Message text
# ---------------------------------------------------------------------------

def _number_array(values: np.ndarray) -> np.ndarray:
    """orjson's JSON list of every number of ``values`` (row-major), as uint8.

    orjson writes a float64 array in one C call, straight from its buffer, with
    the shortest digits that parse back to the same double (a non-finite value
    becomes ``null``; the writer leaves those out). Its texts sometimes differ
    from ``repr`` (``1e+22`` for ``1e22``) but always read back bit for bit.
    """
    text = orjson.dumps(np.ascontiguousarray(values, dtype=np.float64).ravel(),
                        option=orjson.OPT_SERIALIZE_NUMPY)
    return np.frombuffer(text, dtype=np.uint8)


@functools.cache
def _key_table(fields: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return mcap_records.key_table(fields)


def _f(value: float) -> str:
    # The same formatter as the messages' numbers, so that equal values read the same.
    return orjson.dumps(float(value)).decode()


def _vec(x: float, y: float, z: float) -> str:
    return f'{{"x":{_f(x)},"y":{_f(y)},"z":{_f(z)}}}'


def _quat_z(angle: float) -> str:
    return f'{{"x":0.0,"y":0.0,"z":{_f(math.sin(angle / 2))},"w":{_f(math.cos(angle / 2))}}}'


def _color(r: float, g: float, b: float, a: float) -> str:
    return f'{{"r":{_f(r)},"g":{_f(g)},"b":{_f(b)},"a":{_f(a)}}}'


_IDENTITY = '{"x":0.0,"y":0.0,"z":0.0,"w":1.0}'
_JOINT_STATES_TEXT = (b'{"timestamp":%b,"joints":['
                      b'{"name":"joint1","position":%b,"velocity":%b,"effort":%b},'
                      b'{"name":"joint2","position":%b,"velocity":%b,"effort":%b}]}')
_LINK_COLORS = (_color(0.20, 0.45, 0.80, 1.0), _color(0.35, 0.70, 0.95, 1.0))
_ACTIVE_JOINT_COLOR = _color(0.15, 0.70, 0.30, 1.0)   # motor: green
_PASSIVE_JOINT_COLOR = _color(0.95, 0.55, 0.10, 1.0)  # free joint: orange
_UNKNOWN_JOINT_COLOR = _color(0.60, 0.60, 0.60, 1.0)
_TIP_COLOR = _color(0.85, 0.15, 0.15, 1.0)
_TARGET_COLOR = _color(0.70, 0.70, 0.70, 0.35)


def _cube(center: tuple[float, float], angle: float, length: float, width: float,
          color: str) -> str:
    return (f'{{"pose":{{"position":{_vec(center[0], center[1], 0.0)},'
            f'"orientation":{_quat_z(angle)}}},"size":{_vec(length, width, width)},'
            f'"color":{color}}}')


def _cylinder(x: float, diameter: float, height: float, color: str) -> str:
    return (f'{{"pose":{{"position":{_vec(x, 0.0, 0.0)},"orientation":{_IDENTITY}}},'
            f'"size":{_vec(diameter, diameter, height)},"bottom_scale":1.0,"top_scale":1.0,'
            f'"color":{color}}}')


def _sphere(x: float, diameter: float, color: str) -> str:
    return (f'{{"pose":{{"position":{_vec(x, 0.0, 0.0)},"orientation":{_IDENTITY}}},'
            f'"size":{_vec(diameter, diameter, diameter)},"color":{color}}}')


def _entity(frame: str, entity_id: str, locked: bool, cubes: Iterable[str] = (),
            spheres: Iterable[str] = (), cylinders: Iterable[str] = ()) -> str:
    # "%b" is left for the timestamp, put in per message.
    return (f'{{"timestamp":%b,"frame_id":"{frame}","id":"{entity_id}",'
            f'"lifetime":{{"sec":0,"nsec":0}},"frame_locked":{"true" if locked else "false"},'
            f'"metadata":[],"arrows":[],"cubes":[{",".join(cubes)}],'
            f'"spheres":[{",".join(spheres)}],"cylinders":[{",".join(cylinders)}],'
            f'"lines":[],"triangles":[],"texts":[],"models":[]}}')


def _arm_template(params: PlantParams, system: System | None,
                  target: tuple[float, float] | None) -> tuple[bytes, int]:
    """SceneUpdate text with ``%b`` for each entity's timestamp, and the number of them.

    The links are drawn in their own frames (frame_locked), so /tf moves them and
    the text is the same at every frame but for the timestamps.
    """
    L1, L2 = params.L1, params.L2
    width = 0.04 * (L1 + L2)
    hub, height = 1.8 * width, 1.3 * width
    joint_colors = [_UNKNOWN_JOINT_COLOR, _UNKNOWN_JOINT_COLOR]
    if system is not None:
        joint_colors[system.active] = _ACTIVE_JOINT_COLOR
        joint_colors[system.passive] = _PASSIVE_JOINT_COLOR
    entities = [
        _entity("link1", "link1", True,
                cubes=[_cube((L1 / 2, 0.0), 0.0, L1, width, _LINK_COLORS[0])],
                cylinders=[_cylinder(0.0, hub, height, joint_colors[0])]),
        _entity("link2", "link2", True,
                cubes=[_cube((L2 / 2, 0.0), 0.0, L2, width, _LINK_COLORS[1])],
                cylinders=[_cylinder(0.0, hub, height, joint_colors[1])],
                spheres=[_sphere(L2, 1.2 * width, _TIP_COLOR)]),
    ]
    if target is not None:
        q1, q2 = target
        elbow = (L1 * math.cos(q1), L1 * math.sin(q1))
        centre2 = (elbow[0] + L2 / 2 * math.cos(q1 + q2), elbow[1] + L2 / 2 * math.sin(q1 + q2))
        entities.append(_entity(
            "world", "target", False,
            cubes=[_cube((L1 / 2 * math.cos(q1), L1 / 2 * math.sin(q1)), q1, L1, width,
                         _TARGET_COLOR),
                   _cube(centre2, q1 + q2, L2, width, _TARGET_COLOR)]))
    return ('{"deletions":[],"entities":[' + ",".join(entities) + "]}").encode(), len(entities)


# Topics of a block's chunk, in the order of mcap_records.step_records' channels.
_CHUNK_TOPICS = (TOPIC_STATE, TOPIC_CONTROL, TOPIC_REFERENCE, TOPIC_JOINT_STATES, TOPIC_TF,
                 TOPIC_ARM)
_STAMP = (mcap_records.HOLE_STAMP, 0)


def _step_number(column: int) -> tuple[int, int]:
    return (mcap_records.HOLE_STEP, column)


def _frame_number(index: int) -> tuple[int, int]:
    return (mcap_records.HOLE_FRAME, index)


@functools.lru_cache(maxsize=64)
def _frame_templates(params: PlantParams, system: System | None,
                     target: tuple[float, float] | None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The /joint_states, /tf and /arm texts, compiled for mcap_records.step_records.

    /joint_states quotes the frame's step (q1, dq1, tau1, q2, dq2, tau2: the
    same doubles as /ptlum/state and /ptlum/control, so the same text); /tf
    takes the frame's own numbers: sin and cos of q1 / 2, then of q2 / 2.
    """
    tf = ('{"transforms":['
          '{"timestamp":%b,"parent_frame_id":"world","child_frame_id":"link1",'
          '"translation":{"x":0.0,"y":0.0,"z":0.0},'
          '"rotation":{"x":0.0,"y":0.0,"z":%b,"w":%b}},'
          '{"timestamp":%b,"parent_frame_id":"link1","child_frame_id":"link2",'
          f'"translation":{_vec(params.L1, 0.0, 0.0)},'
          '"rotation":{"x":0.0,"y":0.0,"z":%b,"w":%b}},'
          '{"timestamp":%b,"parent_frame_id":"link2","child_frame_id":"tip",'
          f'"translation":{_vec(params.L2, 0.0, 0.0)},'
          f'"rotation":{_IDENTITY}}}]}}').encode()
    arm, entities = _arm_template(params, system, target)
    literal, joints_pieces = mcap_records.compile_template(
        _JOINT_STATES_TEXT, [_STAMP, *map(_step_number, (1, 3, 5, 2, 4, 6))])
    literal, tf_pieces = mcap_records.compile_template(
        tf, [_STAMP, _frame_number(0), _frame_number(1), _STAMP, _frame_number(2),
             _frame_number(3), _STAMP], literal.tobytes())
    literal, arm_pieces = mcap_records.compile_template(arm, [_STAMP] * entities,
                                                        literal.tobytes())
    bounds = np.cumsum([0, len(joints_pieces), len(tf_pieces), len(arm_pieces)])
    return (literal, np.concatenate([joints_pieces, tf_pieces, arm_pieces]),
            np.column_stack([bounds[:-1], bounds[1:]]))


# ---------------------------------------------------------------------------
# Writer
# ---------------------------------------------------------------------------

def _as_fields(values, names: Sequence[str], what: str) -> list[float]:
    if isinstance(values, Mapping):
        missing = [n for n in names if n not in values]
        unknown = [k for k in values if k not in names]
        if missing or unknown:
            raise ValueError(f"{what}: missing {missing or 'none'}, unknown {unknown or 'none'}; "
                             f"expected the fields {list(names)}")
        return [values[n] for n in names]
    values = list(values)
    if len(values) != len(names):
        raise ValueError(f"{what}: expected {len(names)} values {list(names)}, got {len(values)}")
    return values


def _fill_columns(out: np.ndarray, values: Mapping[str, Any], names: Sequence[str],
                  what: str) -> None:
    """Copy the arrays ``values[name]`` into the columns of ``out`` (rows, len(names))."""
    arrays = _as_fields(values, names, what)
    for j, (name, array) in enumerate(zip(names, arrays, strict=True)):
        array = np.asarray(array, dtype=float)
        if array.shape != (out.shape[0],):
            raise ValueError(f"{what}[{name!r}] has shape {array.shape}; expected "
                             f"({out.shape[0]},)")
        out[:, j] = array


@functools.cache
def _installed_version(distribution: str) -> str:
    from importlib import metadata
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return "not installed"


def _version_of(distribution: str, module: str) -> str:
    loaded = sys.modules.get(module)
    version = getattr(loaded, "__version__", None)
    if isinstance(version, str):
        return version
    # importlib.metadata scans sys.path (several ms): once per process is enough.
    return _installed_version(distribution)


def _metadata_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


class RunLogWriter:
    """Streaming writer of a run's ``log.mcap``: steps go in as the run makes them.

    Steps are buffered and written a chunk of ``flush_steps`` at a time (text
    formatting in bulk is several times faster than per message). The file is
    written under a temporary name and renamed onto ``path`` by :meth:`close`;
    :meth:`abort`, or an exception inside a ``with`` block, removes it, so an
    interrupted run leaves no ``log.mcap``.

    Parameters
    ----------
    path : path-like
        Destination, normally ``<run folder>/log.mcap``.
    params : PlantParams
        The plant; its lengths draw the arm and go to the metadata.
    target : (float, float), optional
        Target joint angles (rad): metadata ``target`` and a ghost arm in ``/arm``.
    tf : float, optional
        Planned motion time (s): metadata ``tf``.
    system : System or str, optional
        Which joint is passive: metadata ``system``; colours the joints in ``/arm``.
    planner_history : iterable of (iteration, best_h, evaluations), optional
        The planner's progress for the plan the run used: ``/ptlum/planner``.
    metadata : mapping of str to str, optional
        More keys for the ``ptlum`` record (see :data:`METADATA_KEYS`);
        non-string values are stored as JSON.
    attachments : mapping of name to (media_type, bytes), optional
        E.g. ``{"config.toml": ("application/toml", b"...")}``.
    visual_rate_hz : float, default 100
        Rate of ``/joint_states`` and ``/tf``. A frame is written at the first
        step at or after each multiple of ``1 / visual_rate_hz`` and at the last
        step.
    scene_rate_hz : float, default 1
        Rate of ``/arm``, on the visual frames. Its links are locked to the
        frames of ``/tf``, so one message draws the arm at every later time;
        it is repeated so that a seek finds a recent one.
    flush_steps : int, default 2000
        Steps per chunk, at most. :meth:`add_steps` cuts its steps into chunks
        of equal size, as many as a whole number of rounds of the worker
        threads that pack them.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from ptlum.experiments.paper import paper_case
    >>> case = paper_case("sim1_pp")
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "log.mcap"
    >>> with RunLogWriter(path, params=case.params, target=case.qd, tf=3.0,
    ...                   system=case.system) as log:
    ...     for k in range(3):
    ...         log.add_step(k * 1e-3, [2.8, 1.9, 0.0, 0.0], [0.0] * 5, [0.0] * 5)
    >>> read_run_log(path).topics["/ptlum/state"]["t"].tolist()
    [0.0, 0.001, 0.002]
    """

    def __init__(self, path: str | os.PathLike, *, params: PlantParams,
                 target: Sequence[float] | None = None, tf: float | None = None,
                 system: System | str | None = None,
                 planner_history: Iterable[Sequence[float]] | None = None,
                 metadata: Mapping[str, Any] | None = None,
                 attachments: Mapping[str, tuple[str, bytes]] | None = None,
                 visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0,
                 flush_steps: int = 2000):
        for name, rate in (("visual_rate_hz", visual_rate_hz), ("scene_rate_hz", scene_rate_hz)):
            if not (rate > 0 and math.isfinite(rate)):
                raise ValueError(f"{name} must be finite and > 0, got {rate!r}")
        if flush_steps < 1:
            raise ValueError(f"flush_steps must be >= 1, got {flush_steps!r}")
        self.path = Path(path)
        self.params = params
        self.system = System.parse(system) if isinstance(system, str) else system
        self.target = None if target is None else (float(target[0]), float(target[1]))
        self.visual_rate_hz = float(visual_rate_hz)
        self.scene_rate_hz = float(scene_rate_hz)
        self.flush_steps = int(flush_steps)
        self._info = self._run_info(metadata, tf)
        self._attachments: dict[str, LogAttachment] = {}
        for name, (media_type, data) in (attachments or {}).items():
            self.add_attachment(name, media_type, data)
        self._rows: list[list[float]] = []
        self._last_time_ns = -1
        self._last_frame = -1       # visual frame index of the last visual message
        self._last_scene_frame = -1  # scene frame index of the last /arm message
        self._last_row: np.ndarray | None = None  # last step written, and whether it was
        self._last_row_visual = False             # drawn: the log ends on a visual frame
        self._closed = False

        self._stack = contextlib.ExitStack()
        try:
            tmp = self._stack.enter_context(atomic_path(self.path))
            # A small buffer: chunks go to the kernel as they are written, while the
            # workers still pack the next ones, not all at once on close.
            stream = self._stack.enter_context(open(tmp, "wb"))
            self._file = _McapFile(stream, library=f"ptlum {self._info['ptlum_version']} "
                                                   f"(mcap-python {mcap.__version__} records)")
            self._channel: dict[str, int] = {}
            for topic, schema in _SCHEMAS.items():
                schema_id = self._file.add_schema(schema["title"], "jsonschema",
                                                  _SCHEMA_TEXTS[topic])
                self._channel[topic] = self._file.add_channel(topic, "json", schema_id)
            self._pending: collections.deque[Future] = collections.deque()
            # An aborted log drops what its workers have not started.
            self._stack.callback(self._cancel_pending)
            self._frame_templates = _frame_templates(params, self.system, self.target)
            self._channels = np.array([self._channel[topic] for topic in _CHUNK_TOPICS],
                                      dtype=np.uint16)
            if planner_history is not None:
                self._write_planner(planner_history)
        except BaseException:
            # Unwind with the exception so that atomic_path removes the temporary file.
            self._stack.__exit__(*sys.exc_info())
            raise

    def _run_info(self, metadata: Mapping[str, Any] | None, tf: float | None) -> dict[str, str]:
        info = {"log_format": LOG_FORMAT, "params": json.dumps(self.params.as_dict()),
                "visual_rate_hz": repr(self.visual_rate_hz),
                "scene_rate_hz": repr(self.scene_rate_hz)}
        if self.target is not None:
            info["target"] = json.dumps(list(self.target))
        if tf is not None:
            info["tf"] = repr(float(tf))
        if self.system is not None:
            info["system"] = self.system.value
        for key, value in (metadata or {}).items():
            if key in info and _metadata_text(value) != info[key]:
                raise ValueError(f"metadata[{key!r}] = {value!r} contradicts {info[key]!r}")
            info[str(key)] = _metadata_text(value)
        defaults = {
            "python_version": platform.python_version(),
            "numpy_version": np.__version__,
            "mcap_version": mcap.__version__,
        }
        for key, value in defaults.items():
            info.setdefault(key, value)
        for key, (distribution, module) in {"ptlum_version": ("ptlum", "ptlum"),
                                            "fmpy_version": ("fmpy", "fmpy"),
                                            "control_version": ("control", "control")}.items():
            if key not in info:
                info[key] = _version_of(distribution, module)
        return info

    # -- input ---------------------------------------------------------------

    def add_step(self, t: float, state: Sequence[float], control, reference) -> None:
        """Buffer one communication step.

        Parameters
        ----------
        t : float
            Simulation time (s), >= 0 and not before the previous step.
        state : sequence of 4 floats
            [q1, q2, dq1, dq2].
        control : sequence of 5 floats or mapping
            tau1, tau2, S, e, de (:data:`CONTROL_FIELDS` order).
        reference : sequence of 5 floats or mapping
            q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p (:data:`REFERENCE_FIELDS` order).
        """
        if self._closed:
            self._check_open()
        if isinstance(control, Mapping):
            control = _as_fields(control, CONTROL_FIELDS, "control")
        if isinstance(reference, Mapping):
            reference = _as_fields(reference, REFERENCE_FIELDS, "reference")
        row = [t, *state, *control, *reference]
        if len(row) != 15:
            raise ValueError(f"a step is t, 4 state, 5 control and 5 reference values; got "
                             f"{len(state)} state, {len(control)} control, "
                             f"{len(reference)} reference")
        self._rows.append(row)
        if len(self._rows) >= self.flush_steps:
            self._flush(final=False)

    def add_steps(self, time, state, control: Mapping[str, Any],
                  reference: Mapping[str, Any]) -> None:
        """Buffer many steps at once, as arrays.

        Parameters
        ----------
        time : array_like, shape (T,)
        state : array_like, shape (T, 4)
        control : mapping of :data:`CONTROL_FIELDS` to arrays of shape (T,)
        reference : mapping of :data:`REFERENCE_FIELDS` to arrays of shape (T,)
        """
        self._check_open()
        time = np.asarray(time, dtype=float)
        state = np.asarray(state, dtype=float)
        if time.ndim != 1 or state.shape != (time.size, 4):
            raise ValueError(f"time must be (T,) and state (T, 4); got {time.shape} and "
                             f"{state.shape}")
        block = np.empty((time.size, len(_STEP_FIELDS)))
        block[:, 0] = time
        block[:, 1:5] = state
        _fill_columns(block[:, 5:10], control, CONTROL_FIELDS, "control")
        _fill_columns(block[:, 10:15], reference, REFERENCE_FIELDS, "reference")
        self._flush(final=False)
        chunks = -(-time.size // self.flush_steps)
        chunks += -chunks % _PACKING_THREADS  # so that no worker waits for the last one
        self._write_block(block, final=False, chunks=chunks)

    def add_metadata(self, **values: Any) -> None:
        """Add keys to the ``ptlum`` metadata record (written on :meth:`close`)."""
        self._check_open()
        for key, value in values.items():
            self._info[key] = _metadata_text(value)

    def add_attachment(self, name: str, media_type: str, data: bytes | str) -> None:
        """Attach a file to the log (written on :meth:`close`); ``str`` data is UTF-8."""
        if isinstance(data, str):
            data = data.encode()
        self._attachments[str(name)] = LogAttachment(str(media_type), bytes(data))

    # -- output --------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"the log writer of {self.path} is closed")

    def _write_planner(self, history: Iterable[Sequence[float]]) -> None:
        texts = []
        for entry in history:
            iteration, best_h, evaluations = entry
            message = {"iteration": int(iteration), "evaluations": int(evaluations)}
            if math.isfinite(best_h):
                message["best_h"] = float(best_h)
            texts.append(orjson.dumps(message))
        # The planner ran before the simulation: its messages sit at log_time 0.
        if not texts:
            return
        channel = self._channel[TOPIC_PLANNER]
        self._submit_chunk(_PayloadChunk.of(texts, channel, 0,
                                            self._file.reserve_sequences({channel: len(texts)})))

    def _submit_chunk(self, job: _StepChunk | _PayloadChunk) -> None:
        self._pending.append(_packing_pool().submit(_pack_chunk, job))
        self._write_packed(wait=False)

    def _cancel_pending(self) -> None:
        for future in self._pending:
            future.cancel()
        self._pending.clear()

    def _write_packed(self, wait: bool) -> None:
        """Write the packed chunks that are back, in order; all of them if ``wait``."""
        pending = self._pending
        while pending and (wait or pending[0].done()):
            # result() re-raises here a failure of the worker
            self._file.add_chunk(pending.popleft().result())

    def _flush(self, final: bool) -> None:
        rows = self._rows
        if rows:
            self._rows = []
            block = np.asarray(rows, dtype=float)
            if block.ndim != 2 or block.shape[1] != 15:
                raise ValueError("every step needs t, 4 state values, 5 control and 5 reference")
            self._write_block(block, final)
        elif final and self._last_row is not None and not self._last_row_visual:
            self._write_block(self._last_row[None, :], final=True, visual_only=True)

    def _write_block(self, block: np.ndarray, final: bool, visual_only: bool = False,
                     chunks: int = 1) -> None:
        """Write the steps of ``block`` (n, 15) as ``chunks`` chunks of about equal size.

        The frames are chosen for the whole block at once (a numpy call costs
        about the same for 1 step as for 1000), then each chunk, with the frames
        of its steps, goes to a worker.
        """
        if block.shape[0] == 0:
            return
        block = np.ascontiguousarray(block, dtype=np.float64)
        time = block[:, 0]
        if not np.all(np.isfinite(time)) or np.any(time < 0):
            raise ValueError("step times must be finite and >= 0")
        time_ns = np.rint(time * _NS).astype(np.int64)
        if (time_ns[0] < self._last_time_ns and not visual_only) or np.any(np.diff(time_ns) < 0):
            raise ValueError("step times must not decrease")
        self._last_time_ns = int(time_ns[-1])
        visual, scene, rotations = self._frames(block, final)

        n = len(time)
        step_cuts = np.arange(chunks + 1) * n // chunks
        frame_cuts = np.searchsorted(visual, step_cuts)
        scene_cuts = np.concatenate([[0], np.cumsum(scene)])[frame_cuts]
        channel = self._channels
        for k in range(chunks):
            first, last = step_cuts[k], step_cuts[k + 1]
            frames_first, frames_last = frame_cuts[k], frame_cuts[k + 1]
            steps = 0 if visual_only else int(last - first)
            frame_count = int(frames_last - frames_first)
            counts = {int(c): steps for c in channel[:3]}
            counts.update({int(channel[3]): frame_count, int(channel[4]): frame_count,
                           int(channel[5]): int(scene_cuts[k + 1] - scene_cuts[k])})
            if not any(counts.values()):
                continue
            self._submit_chunk(_StepChunk(
                block[first:last], block.shape[1], *_key_table(_STEP_FIELDS),
                len(STATE_FIELDS), not visual_only, time_ns[first:last],
                visual[frames_first:frames_last] - first, scene[frames_first:frames_last],
                rotations[frames_first:frames_last], rotations.shape[1],
                *self._frame_templates, channel, self._file.reserve_sequences(counts)))

    def _frames(self, block: np.ndarray,
                final: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The steps of ``block`` that draw a visual frame, which of those also get
        ``/arm``, and each frame's rotations (sin, cos of q1 / 2, then of q2 / 2)."""
        time = block[:, 0]
        frames = np.floor(time * self.visual_rate_hz + _FRAME_SLACK).astype(np.int64)
        opens = np.empty(len(time), dtype=bool)
        opens[0] = frames[0] != self._last_frame
        opens[1:] = frames[1:] != frames[:-1]
        if final:
            opens[-1] = True
        # No frame can be drawn from an angle that is not finite.
        opens &= np.isfinite(block[:, 1:5]).all(axis=1) & np.isfinite(block[:, 5:7]).all(axis=1)
        visual = np.flatnonzero(opens)
        if visual.size:
            self._last_frame = int(frames[visual[-1]])
        self._last_row = block[-1].copy()
        self._last_row_visual = bool(opens[-1])
        # The links are drawn in their own frames (frame_locked), so /tf alone
        # moves them and every /arm message is the same scene: it is repeated at
        # scene_rate_hz only so that a seek (Foxglove backfills the last message
        # of each topic) always finds it.
        scene_frames = np.floor(time[visual] * self.scene_rate_hz + _FRAME_SLACK).astype(np.int64)
        scene = np.empty(visual.size, dtype=bool)
        if visual.size:
            scene[0] = scene_frames[0] != self._last_scene_frame
            scene[1:] = scene_frames[1:] != scene_frames[:-1]
            if final:
                scene[-1] = True
            self._last_scene_frame = int(scene_frames[-1])
        half = 0.5 * block[visual, 1:3]
        rotations = np.empty((visual.size, 4))
        rotations[:, 0::2] = np.sin(half)
        rotations[:, 1::2] = np.cos(half)
        return visual, scene, rotations

    def close(self) -> Path:
        """Write what is buffered, the metadata, attachments and summary; rename into place.

        Returns
        -------
        Path
            The log's final path.
        """
        if self._closed:
            return self.path
        try:
            self._flush(final=True)
            self._write_packed(wait=True)
            self._file.add_metadata(METADATA_NAME, dict(self._info))
            for name, attachment in self._attachments.items():
                self._file.add_attachment(name, attachment.media_type, attachment.data)
            self._file.finish()
        except BaseException:
            self.abort()
            raise
        self._closed = True
        self._stack.close()
        return self.path

    def abort(self) -> None:
        """Drop the log: remove the temporary file; ``path`` is left as it was."""
        if self._closed:
            return
        self._closed = True
        self._stack.__exit__(RuntimeError, RuntimeError("log aborted"), None)

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_run_log(path: str | os.PathLike, *, time, state, control: Mapping[str, Any],
                  reference: Mapping[str, Any], params: PlantParams,
                  target: Sequence[float] | None = None, tf: float | None = None,
                  system: System | str | None = None,
                  planner_history: Iterable[Sequence[float]] | None = None,
                  metadata: Mapping[str, Any] | None = None,
                  attachments: Mapping[str, tuple[str, bytes]] | None = None,
                  visual_rate_hz: float = 100.0, scene_rate_hz: float = 1.0) -> Path:
    """Write a finished run's arrays to ``path`` (normally ``log.mcap``), atomically.

    Parameters
    ----------
    path : path-like
        Destination; written under a temporary name, then renamed.
    time : array_like, shape (T,)
        Simulation time of each communication step (s), non-decreasing, >= 0.
    state : array_like, shape (T, 4)
        [q1, q2, dq1, dq2] at each step.
    control : mapping of str to array_like (T,)
        Exactly the keys tau1, tau2, S, e, de.
    reference : mapping of str to array_like (T,)
        Exactly the keys q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p.
    params : PlantParams
    target, tf, system, planner_history, metadata, attachments, visual_rate_hz, scene_rate_hz
        As for :class:`RunLogWriter`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        On arrays of the wrong shape or keys, or times that decrease; no file is left.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> from ptlum.experiments.paper import paper_case
    >>> t = np.array([0.0, 0.001])
    >>> path = write_run_log(pathlib.Path(tempfile.mkdtemp()) / "log.mcap", time=t,
    ...                      state=np.zeros((2, 4)),
    ...                      control=dict.fromkeys(CONTROL_FIELDS, np.zeros(2)),
    ...                      reference=dict.fromkeys(REFERENCE_FIELDS, np.zeros(2)),
    ...                      params=paper_case("sim1_pp").params)
    >>> path.name
    'log.mcap'
    """
    with RunLogWriter(path, params=params, target=target, tf=tf, system=system,
                      planner_history=planner_history, metadata=metadata,
                      attachments=attachments, visual_rate_hz=visual_rate_hz,
                      scene_rate_hz=scene_rate_hz) as writer:
        writer.add_steps(time, state, control, reference)
    return Path(path)


# ---------------------------------------------------------------------------
# Reader
# ---------------------------------------------------------------------------

@dataclass
class RunLog:
    """A log read back: arrays per topic and field, metadata and attachments.

    Attributes
    ----------
    path : Path
    topics : dict of str to dict of str to ndarray
        Every JSON topic whose messages are flat objects: field -> array, one
        entry per message, plus ``"log_time"`` (int64 ns). Numbers are float64
        (a field left out of a message is NaN), ``integer`` schema fields
        int64, anything else an object array.
    messages : dict of str to list
        The decoded messages of the other JSON topics (``/tf``, ``/arm``,
        ``/joint_states``, a foreign tool's nested topics).
    log_times : dict of str to ndarray
        log_time (ns) of every message of each decoded topic.
    message_counts : dict of str to int
        Messages per topic, for every topic, including those not decoded
        (not JSON, or JSON that does not parse).
    schemas : dict of str to (name, encoding, data)
        Each topic's schema.
    metadata : dict of str to dict of str to str
        Metadata records by name; the run's is ``metadata["ptlum"]``.
    attachments : dict of str to LogAttachment
        (media_type, data) by attachment name.
    """

    path: Path
    topics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    messages: dict[str, list] = field(default_factory=dict)
    log_times: dict[str, np.ndarray] = field(default_factory=dict)
    message_counts: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, _SchemaInfo] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, LogAttachment] = field(default_factory=dict)

    # -- the run, from the ptlum topics and metadata ---------------------------

    @property
    def info(self) -> dict[str, str]:
        """The ``ptlum`` metadata record (empty for a foreign log)."""
        return self.metadata.get(METADATA_NAME, {})

    def _topic(self, topic: str) -> dict[str, np.ndarray]:
        if topic not in self.topics:
            raise UsageError(f"{self.path.name} has no {topic} topic: not a ptlum run log")
        return self.topics[topic]

    def _info_value(self, key: str) -> str:
        if key not in self.info:
            raise UsageError(f"{self.path.name}: its '{METADATA_NAME}' metadata has no "
                             f"{key!r}; it was not written by a ptlum run")
        return self.info[key]

    @property
    def time(self) -> np.ndarray:
        """Simulation time of each step (s), shape (T,)."""
        return self._topic(TOPIC_STATE)["t"]

    @property
    def state(self) -> np.ndarray:
        """[q1, q2, dq1, dq2] of each step, shape (T, 4)."""
        topic = self._topic(TOPIC_STATE)
        return np.column_stack([topic[name] for name in STATE_FIELDS[1:]])

    @property
    def tau(self) -> np.ndarray:
        """[tau1, tau2] of each step (N m), shape (T, 2)."""
        topic = self._topic(TOPIC_CONTROL)
        return np.column_stack([topic["tau1"], topic["tau2"]])

    @property
    def control(self) -> dict[str, np.ndarray]:
        """tau1, tau2, S, e, de of each step."""
        topic = self._topic(TOPIC_CONTROL)
        return {name: topic[name] for name in CONTROL_FIELDS}

    @property
    def reference(self) -> dict[str, np.ndarray]:
        """q_a_ref, dq_a_ref, ddq_a_ref, q_p, dq_p of each step."""
        topic = self._topic(TOPIC_REFERENCE)
        return {name: topic[name] for name in REFERENCE_FIELDS}

    @property
    def planner_history(self) -> list[tuple[int, float, int]]:
        """(iteration, best_h, evaluations) of the plan's search; empty if none was logged."""
        topic = self.topics.get(TOPIC_PLANNER)
        if not topic:
            return []
        return list(zip(topic["iteration"].tolist(), topic["best_h"].tolist(),
                        topic["evaluations"].tolist(), strict=True))

    @property
    def target(self) -> tuple[float, float]:
        """Target joint angles (q1d, q2d) from the metadata."""
        q1d, q2d = json.loads(self._info_value("target"))
        return float(q1d), float(q2d)

    @property
    def tf(self) -> float:
        """Planned motion time (s) from the metadata."""
        return float(json.loads(self._info_value("tf")))

    @property
    def system(self) -> System:
        """The underactuated structure from the metadata."""
        try:
            return System.parse(self._info_value("system"))
        except ValueError as exc:
            raise UsageError(f"{self.path.name}: {exc}") from None

    @property
    def params(self) -> PlantParams:
        """The plant parameters from the metadata."""
        try:
            return PlantParams.from_dict(json.loads(self._info_value("params")))
        except ValueError as exc:
            raise UsageError(f"{self.path.name}: {exc}") from None


def _corrupt(path: Path, detail: str) -> CorruptLogError:
    return CorruptLogError(f"{path.name} is corrupt or truncated: {detail} ({path})")


def _scan_records(path: Path, data: bytes) -> list:
    """Every record of the file, with chunk, data-section and summary CRCs checked."""
    if not data.startswith(_MAGIC):
        raise CorruptLogError(f"{path.name} is not an MCAP file (no MCAP magic at its start) "
                              f"({path})")
    records = []
    try:
        for record in StreamReader(io.BytesIO(data), validate_crcs=True).records:
            records.append(record)
    except Exception as exc:  # the mcap reader raises many kinds on a damaged stream
        if not data.endswith(_MAGIC):
            raise _corrupt(path, f"the file ends early, with no footer ({len(data)} bytes; "
                                 "was the run interrupted while writing?)") from None
        raise _corrupt(path, f"{type(exc).__name__}: {exc}") from None
    footer = records[-1] if records else None
    if not isinstance(footer, Footer):
        raise _corrupt(path, "no footer record")
    if footer.summary_crc != 0:
        start = footer.summary_start or len(data) - len(_MAGIC) - 29
        computed = zlib.crc32(data[start:len(data) - len(_MAGIC) - 4])
        if computed != footer.summary_crc:
            raise _corrupt(path, f"summary CRC mismatch (stored {footer.summary_crc:#010x}, "
                                 f"computed {computed:#010x})")
    return records


_SCALAR_TYPES = {"number", "integer", "string", "boolean"}


def _tabulate(messages: list, schema: dict | None) -> dict[str, np.ndarray] | None:
    """Field -> array for flat JSON objects; None if the messages are not all flat."""
    declared: dict[str, Any] = {}
    if schema and isinstance(schema.get("properties"), dict):
        declared = {k: v.get("type") if isinstance(v, dict) else None
                    for k, v in schema["properties"].items()}
    if not all(isinstance(m, dict) for m in messages):
        return None
    flat_schema = bool(declared) and schema.get("additionalProperties") is False and all(
        kind in _SCALAR_TYPES for kind in declared.values())
    if not flat_schema and any(isinstance(v, dict | list) for m in messages for v in m.values()):
        return None
    names = list(declared)
    if not flat_schema:
        for message in messages:
            names += [k for k in message if k not in declared and k not in names]
    columns: dict[str, np.ndarray] = {}
    for name in names:
        values = [m.get(name) for m in messages]
        kind = declared.get(name)
        try:
            if kind == "integer" and None not in values:
                columns[name] = np.array(values, dtype=np.int64)
            elif kind == "number" or all(isinstance(v, float | int | None) for v in values):
                # A field left out of a message (not finite when written) is NaN.
                columns[name] = np.array(values, dtype=float)
            else:
                columns[name] = np.array(values, dtype=object)
        except (TypeError, ValueError, OverflowError):
            # The messages do not match their schema: keep them whole instead.
            return None
    return columns


def read_run_log(path: str | os.PathLike) -> RunLog:
    """Read a ``log.mcap`` into numpy arrays, checking every CRC it carries.

    Topics ptlum does not know are read too: JSON topics are decoded (flat
    ones into :attr:`RunLog.topics`, nested ones into :attr:`RunLog.messages`),
    others are only counted in :attr:`RunLog.message_counts`.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    RunLog

    Raises
    ------
    UsageError
        If there is no such file.
    CorruptLogError
        If the file is not MCAP, is truncated, fails a CRC, or a ``/ptlum/*``
        message is not valid JSON; the message says which and names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> bad = pathlib.Path(tempfile.mkdtemp()) / "log.mcap"
    >>> _ = bad.write_bytes(b"not a log")
    >>> try:
    ...     read_run_log(bad)
    ... except CorruptLogError as exc:
    ...     print(str(exc).split(" (")[0])
    log.mcap is not an MCAP file
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise UsageError(f"no such log: {path}") from None
    except IsADirectoryError:
        raise UsageError(f"{path} is a folder; give the log file (log.mcap) inside it") from None
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    records = _scan_records(path, data)

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    raw: dict[int, list[Message]] = {}
    log = RunLog(path=path)
    for record in records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            raw.setdefault(record.channel_id, []).append(record)
        elif isinstance(record, Metadata):
            log.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            log.attachments[record.name] = LogAttachment(record.media_type, bytes(record.data))

    for channel_id, messages in raw.items():
        channel = channels.get(channel_id)
        if channel is None:
            raise _corrupt(path, f"messages on channel {channel_id}, which is never defined")
        topic = channel.topic
        log.message_counts[topic] = log.message_counts.get(topic, 0) + len(messages)
        schema = schemas.get(channel.schema_id)
        if schema is not None:
            log.schemas[topic] = _SchemaInfo(schema.name, schema.encoding, bytes(schema.data))
        if channel.message_encoding != "json":
            continue
        try:
            # One parse for the whole topic is several times faster than one per message.
            decoded = json.loads(b"[" + b",".join(m.data for m in messages) + b"]")
            if len(decoded) != len(messages):
                raise ValueError("a message holds more than one JSON value")
        except ValueError:
            try:
                decoded = [json.loads(m.data) for m in messages]
            except ValueError as exc:
                if topic.startswith("/ptlum/"):
                    raise _corrupt(path, f"a {topic} message is not JSON ({exc})") from None
                continue  # a foreign topic we cannot decode: counted, not read
        json_schema = None
        if schema is not None and schema.encoding == "jsonschema":
            with contextlib.suppress(ValueError):
                json_schema = json.loads(schema.data)
        log.log_times[topic] = np.array([m.log_time for m in messages], dtype=np.int64)
        table = _tabulate(decoded, json_schema if isinstance(json_schema, dict) else None)
        if table is None:
            log.messages[topic] = decoded
        else:
            table["log_time"] = log.log_times[topic]
            log.topics[topic] = table
    for channel in channels.values():
        log.message_counts.setdefault(channel.topic, 0)
    return log
