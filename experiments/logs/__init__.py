"""Run logs in MCAP, for Foxglove and for ptlum.

The layout (:mod:`~.topics`: topics, fields, schemas, metadata keys), the writer on
foxglove-sdk (:mod:`~.writer`), the reader on the ``mcap`` package with every CRC
checked (:mod:`~.reader`), and the live view over Foxglove's WebSocket protocol
(:mod:`~.live`). ``foxglove_layout.json`` here is a Foxglove layout for a run's log.
"""

from .channels import RunChannels
from .reader import CorruptLogError, LogAttachment, RunLog, read_run_log
from .topics import (
    CONTROL_FIELDS,
    FRAMES,
    LOG_FORMAT,
    METADATA_KEYS,
    METADATA_NAME,
    PLANNER_FIELDS,
    REFERENCE_FIELDS,
    STATE_FIELDS,
    TOPIC_ARM,
    TOPIC_CONTROL,
    TOPIC_JOINT_STATES,
    TOPIC_PLANNER,
    TOPIC_REFERENCE,
    TOPIC_STATE,
    TOPIC_TF,
    schema_for_topic,
)
from .writer import RunLogWriter, run_info, write_run_log

__all__ = [
    "CorruptLogError", "LogAttachment", "RunLog", "read_run_log", "RunChannels",
    "RunLogWriter", "run_info", "write_run_log", "schema_for_topic", "LOG_FORMAT",
    "METADATA_NAME", "METADATA_KEYS", "STATE_FIELDS", "CONTROL_FIELDS", "REFERENCE_FIELDS",
    "PLANNER_FIELDS", "FRAMES", "TOPIC_STATE", "TOPIC_CONTROL", "TOPIC_REFERENCE",
    "TOPIC_PLANNER", "TOPIC_JOINT_STATES", "TOPIC_TF", "TOPIC_ARM",
]
