"""Reading a run log back: numpy arrays per topic and field, metadata, attachments.

The reader is the ``mcap`` package's stream reader with every CRC the file carries
checked (chunks, data section, summary), so a damaged file is refused with one clear
message instead of read wrong. JSON topics are decoded (flat ones into arrays, nested
ones as messages); other encodings, such as the protobuf of the Foxglove topics, are
counted, not decoded. Numbers read back to the very doubles that were written.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ptlum.errors import UsageError
from ptlum.plant import PlantParams, System

from .topics import (
    CONTROL_FIELDS,
    METADATA_NAME,
    REFERENCE_FIELDS,
    REPLAN_FIELDS,
    STATE_FIELDS,
    TOPIC_CONTROL,
    TOPIC_PLANNER,
    TOPIC_REFERENCE,
    TOPIC_REPLAN,
    TOPIC_STATE,
)

__all__ = ["RunLog", "read_run_log", "CorruptLogError", "LogAttachment"]

_MAGIC = b"\x89MCAP0\r\n"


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
        The decoded messages of the other JSON topics (a foreign tool's nested ones).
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
    def replans(self) -> list[dict]:
        """The re-plans of a ``replan`` run, each a dict of :data:`REPLAN_FIELDS` (absent
        fields: refused re-plans have no plan); empty for an open-loop run."""
        if TOPIC_REPLAN in self.messages:
            return [dict(message) for message in self.messages[TOPIC_REPLAN]]
        topic = self.topics.get(TOPIC_REPLAN)
        if not topic:
            return []
        names = [name for name in REPLAN_FIELDS if name in topic]
        rows = []
        for i in range(len(topic["t"])):
            row = {}
            for name in names:
                value = topic[name][i]
                value = value.item() if hasattr(value, "item") else value
                if name in ("accepted", "identified", "windowed"):
                    value = bool(value)        # tabulated as numbers
                if not (isinstance(value, float) and value != value):   # NaN: absent
                    row[name] = value
            rows.append(row)
        return rows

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
