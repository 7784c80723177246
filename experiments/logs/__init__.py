"""Run logs in MCAP, for Foxglove and for ptlum."""

from .mcaplog import (
    CONTROL_FIELDS,
    METADATA_KEYS,
    METADATA_NAME,
    REFERENCE_FIELDS,
    STATE_FIELDS,
    CorruptLogError,
    RunLog,
    read_run_log,
    write_run_log,
)

__all__ = ["CONTROL_FIELDS", "METADATA_KEYS", "METADATA_NAME", "REFERENCE_FIELDS",
           "STATE_FIELDS", "CorruptLogError", "RunLog", "read_run_log", "write_run_log"]
