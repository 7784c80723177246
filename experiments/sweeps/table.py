"""A sweep's results table: ``results.csv``, streamed row by row and read back.

Columns: ``sample``, the drawn values (``plant.m2``, ``task.q0.q1``, ...: the true
plant's value), then :data:`RESULT_COLUMNS`. Floats are written with ``repr`` so a
resumed table is bit-identical to one written in a single go; a sweep killed while
writing leaves at most one torn last line, which :func:`read_results` skips.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from ptlum.atomic import write_text_atomic
from ptlum.errors import UsageError

from .config import SweepConfig

__all__ = ["RESULT_COLUMNS", "table_header", "read_results", "write_table", "StreamingTable"]

#: Columns after ``sample`` and the drawn values.
RESULT_COLUMNS = ("completed", "success", "terminal_error", "peak_abs_tau_a",
                  "settling_time", "failure")
_BOOL_COLUMNS = ("completed", "success")


def table_header(sweep: SweepConfig) -> list[str]:
    """The table's columns for ``sweep``."""
    return ["sample", *sweep.columns, *RESULT_COLUMNS]


def _format(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)      # round-trips exactly: resumed tables are bit-identical
    return str(value)


def _csv_line(header: Sequence[str], row: dict) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_format(row[key]) for key in header])
    return buffer.getvalue()


def _parse(record: dict, header: Sequence[str]) -> dict:
    row = {}
    for key in header:
        text = record[key]
        if key == "sample":
            row[key] = int(text)
        elif key in _BOOL_COLUMNS:
            if text not in ("True", "False"):
                raise ValueError(f"{key} = {text!r}")
            row[key] = text == "True"
        elif key == "failure":
            row[key] = text
        else:
            row[key] = float(text) if text != "" else None
    return row


def read_results(path: str | os.PathLike, header: Sequence[str] | None = None
                 ) -> tuple[list[dict], bool]:
    """Rows of a results table, skipping a torn last line or an unreadable row.

    Parameters
    ----------
    path : path-like
    header : sequence of str, optional
        The expected columns; a table with others raises UsageError.

    Returns
    -------
    rows : list of dict
        In file order, the first row of each sample index.
    clean : bool
        False when something was skipped (the file should be rewritten).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "results.csv"
    >>> _ = path.write_text("sample,completed,success,terminal_error,peak_abs_tau_a,"
    ...                     "settling_time,failure\\n0,True,True,0.001,2.5,,\\n1,Tr")
    >>> rows, clean = read_results(path)
    >>> [r["sample"] for r in rows], clean
    ([0], False)
    """
    text = Path(path).read_text()
    clean = text.endswith("\n") or text == ""
    # A sweep killed while writing leaves at most one torn line, the last one.
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
    reader = csv.DictReader(lines)
    if reader.fieldnames is None:
        return [], clean
    if header is not None and list(reader.fieldnames) != list(header):
        raise UsageError(f"{path} has columns {', '.join(reader.fieldnames)}; this sweep "
                         f"writes {', '.join(header)}")
    rows, seen = [], set()
    for record in reader:
        try:
            row = _parse(record, reader.fieldnames)
        except (TypeError, ValueError):
            clean = False
            continue
        if row["sample"] in seen:
            clean = False
            continue
        seen.add(row["sample"])
        rows.append(row)
    return rows, clean


def write_table(path: Path, header: Sequence[str], rows: Iterable[dict]) -> None:
    text = _csv_line(header, dict(zip(header, header, strict=True)))
    text += "".join(_csv_line(header, row) for row in rows)
    write_text_atomic(path, text)


class StreamingTable:
    """Appends one row per call and flushes it: a killed sweep keeps every finished row."""

    def __init__(self, path: Path, header: Sequence[str]):
        self.header = list(header)
        self._file = path.open("a", newline="")

    def append(self, row: dict) -> None:
        # One write of the whole line, then flush: at most the last line can be torn.
        self._file.write(_csv_line(self.header, row))
        self._file.flush()

    def close(self) -> None:
        self._file.close()
