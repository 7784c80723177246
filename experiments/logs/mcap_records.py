"""Compiled assembly of a chunk's MCAP records from JSON number text (numba).

The run log (:mod:`experiments.mcaplog`) holds three JSON messages per
communication step (15 000 for a 5 s run at 1 ms) and two per visual frame.
Formatting them one by one in Python (a ``bytes`` template per message, then a
31-byte record prefix and a join) took about as long as the closed loop being
logged. Here the numbers of a whole block of steps are written by orjson in one
C call (the shortest text that reads back to the same double), and everything
else is byte copying in compiled loops that release the GIL, so that several
chunks are assembled and compressed at once on the writer's worker threads:

- :func:`key_table` holds the ``"name":`` texts of a step's fields;
- :func:`compile_template` turns a message text with ``%b`` holes into pieces
  that :func:`step_records` fills (a frame's time stamp, a number of the step,
  a number of the frame);
- :func:`step_records` writes a block's Message records in time order: each
  step's messages (``{"key":number,...}`` objects that leave out a field whose
  value is not finite: orjson writes ``null`` there and JSON has no NaN), then
  the frame messages drawn at that step;
- :func:`payload_records` frames ready-made payloads (the planner's progress);
- :func:`message_indexes` writes a chunk's MessageIndex records.

The functions are compiled once and cached on disk (``cache=True``), like the
planner's kernel.

Examples
--------
Two steps of two fields, one message each; a frame at the second step, whose
two messages quote the step's second number and the frame's own number:

>>> import numpy as np, orjson
>>> def text(values):
...     return np.frombuffer(orjson.dumps(np.asarray(values, dtype=float),
...                                       option=orjson.OPT_SERIALIZE_NUMPY), dtype=np.uint8)
>>> literal, first = compile_template(b'{"at":%b,"b":%b}', [(HOLE_STAMP, 0), (HOLE_STEP, 1)])
>>> literal, second = compile_template(b'{"c":%b}', [(HOLE_FRAME, 0)], literal.tobytes())
>>> pieces = np.concatenate([first, second])
>>> records, offsets, channels, times = step_records(
...     text([0.5, float("nan"), -2.0, 3.0]), 2, *key_table(["a", "b"]), 2, True,
...     np.array([0, 2_500_000_000]), np.array([1]), np.array([False]), text([0.25]), 1,
...     literal, pieces, np.array([[0, 3], [3, 5], [5, 5]]),
...     np.array([1, 2, 3, 4], dtype=np.uint16), np.zeros(5, dtype=np.int64))
>>> for offset, end in zip(offsets, [*offsets[1:], records.size]):
...     print(records[offset + MESSAGE_PREFIX_SIZE:end].tobytes().decode())
{"a":0.5}
{"a":-2.0,"b":3.0}
{"at":{"sec":2,"nsec":500000000},"b":3.0}
{"c":0.25}
>>> channels.tolist(), times.tolist()
([1, 1, 2, 3], [0, 2500000000, 2500000000, 2500000000])
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np
from mcap.opcode import Opcode

__all__ = ["key_table", "compile_template", "step_records",
           "payload_records", "message_indexes", "MESSAGE_PREFIX_SIZE", "HOLE_STAMP",
           "HOLE_STEP", "HOLE_FRAME"]

# Indexes are cast to unsigned in the byte loops: numba checks a signed index
# for wraparound (a negative index counts from the end) at every access, which
# made these loops 2.5 times slower.
_u = numba.uint64
_COMMA = ord(",")
_CLOSE = ord("]")
_NULL_FIRST = ord("n")  # "null" is the only text orjson starts with n
_MESSAGE_OPCODE = int(Opcode.MESSAGE)
_MESSAGE_INDEX_OPCODE = int(Opcode.MESSAGE_INDEX)
#: Bytes of a Message record before its payload: opcode (1), record length (8),
#: channel id (2), sequence (4), log time (8), publish time (8).
MESSAGE_PREFIX_SIZE = 31
_NS = 1_000_000_000
# The longest texts a hole can take: orjson's longest double
# ("-2.2250738585072014e-308") and a time stamp {"sec":...,"nsec":...}.
_NUMBER_TEXT_MAX = 24
_STAMP_TEXT_MAX = 48

#: Hole kinds of a template: the frame's time stamp ``{"sec":s,"nsec":n}``;
#: the number in column ``arg`` of the frame's step; number ``arg`` of the
#: frame's own numbers (e.g. its rotations).
HOLE_STAMP, HOLE_STEP, HOLE_FRAME = 1, 2, 3
_STAMP_SEC = np.frombuffer(b'{"sec":', dtype=np.uint8)
_STAMP_NSEC = np.frombuffer(b',"nsec":', dtype=np.uint8)


def key_table(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``"name":`` texts of a row's fields, concatenated, with their offsets.

    Returns
    -------
    keys : ndarray of uint8
    key_starts, key_ends : ndarray of int64
        ``keys[key_starts[j]:key_ends[j]]`` is ``"names[j]":``.
    """
    texts = [f'"{name}":'.encode() for name in names]
    lengths = np.array([len(text) for text in texts], dtype=np.int64)
    ends = np.cumsum(lengths)
    return np.frombuffer(b"".join(texts), dtype=np.uint8), ends - lengths, ends


def compile_template(text: bytes, holes: Sequence[tuple[int, int]],
                     literal: bytes = b"") -> tuple[np.ndarray, np.ndarray]:
    """Pieces of a message text whose ``%b`` holes :func:`step_records` fills.

    Parameters
    ----------
    text : bytes
        The message with a ``%b`` for each hole.
    holes : sequence of (kind, arg)
        What goes in each hole, in order: ``(HOLE_STAMP, 0)``,
        ``(HOLE_STEP, column)`` or ``(HOLE_FRAME, index)``.
    literal : bytes, optional
        Literal text of templates compiled before, to append to (several
        templates share one literal array).

    Returns
    -------
    literal : ndarray of uint8
        ``literal`` followed by this template's text without its holes.
    pieces : ndarray of int64, shape (len(holes) + 1, 4)
        (start, end) of a literal run, then the hole after it (kind 0: none).
    """
    runs = text.split(b"%b")
    if len(runs) != len(holes) + 1:
        raise ValueError(f"the template has {len(runs) - 1} holes, but {len(holes)} are described")
    pieces = np.zeros((len(runs), 4), dtype=np.int64)
    position = len(literal)
    for i, run in enumerate(runs):
        pieces[i, :2] = position, position + len(run)
        position += len(run)
        if i < len(holes):
            pieces[i, 2:] = holes[i]
    return np.frombuffer(literal + b"".join(runs), dtype=np.uint8), pieces


@numba.njit(cache=True, nogil=True)
def _put_uint(out, position, value, size):
    for b in range(size):
        out[_u(position + b)] = (value >> (8 * b)) & 0xFF


@numba.njit(cache=True, nogil=True)
def _put_prefix(out, position, channel, sequence, log_time):
    """A Message record's fixed fields but its length (put by :func:`_put_length`)."""
    out[_u(position)] = _MESSAGE_OPCODE
    _put_uint(out, position + 9, channel, 2)
    _put_uint(out, position + 11, sequence & 0xFFFFFFFF, 4)
    _put_uint(out, position + 15, log_time, 8)
    _put_uint(out, position + 23, log_time, 8)
    return position + MESSAGE_PREFIX_SIZE


@numba.njit(cache=True, nogil=True)
def _put_length(out, position, end):
    # The record length counts what follows the opcode and the length field.
    _put_uint(out, position + 1, end - position - 9, 8)


@numba.njit(cache=True, nogil=True)
def _put_bytes(out, end, source, first, last):
    # A byte loop: the pieces are a few bytes, where a slice copy costs more.
    length = last - first
    to, start = _u(end), _u(first)
    for b in range(_u(length)):
        out[to + b] = source[start + b]
    return end + length


@numba.njit(cache=True, nogil=True)
def _put_decimal(out, end, value):
    digits = 1
    rest = value // 10
    while rest:
        digits += 1
        rest //= 10
    for d in range(digits - 1, -1, -1):
        out[_u(end + d)] = ord("0") + value % 10
        value //= 10
    return end + digits


@numba.njit(cache=True, nogil=True)
def _scan_numbers(text, source, count, starts, ends):
    """Spans of ``count`` numbers of orjson's list text from ``source``; returns the next start."""
    for j in range(count):
        starts[j] = source
        while text[_u(source)] != _COMMA and text[_u(source)] != _CLOSE:
            source += 1
        ends[j] = source
        source += 1
    return source


@numba.njit(cache=True, nogil=True)
def _put_object(out, end, text, source, keys, key_starts, key_ends, first, fields, starts, ends):
    """``{"key":number,...}`` of the next ``fields`` numbers of ``text`` from ``source``,
    copied as they are read, nulls left out.

    Each number's span goes to ``starts[j], ends[j]`` for its column j (a frame
    drawn at this step quotes them). Returns the end and the next number's start.
    """
    out[_u(end)] = ord("{")
    end += 1
    kept = 0
    for j in range(first, first + fields):
        starts[j] = source
        if text[_u(source)] == _NULL_FIRST:
            ends[j] = source + 4
            source += 5  # "null" and its separator
            continue
        if kept:
            out[_u(end)] = _COMMA
            end += 1
        end = _put_bytes(out, end, keys, key_starts[j], key_ends[j])
        byte = text[_u(source)]
        while byte != _COMMA and byte != _CLOSE:
            out[_u(end)] = byte
            end += 1
            source += 1
            byte = text[_u(source)]
        ends[j] = source
        source += 1
        kept += 1
    out[_u(end)] = ord("}")
    return end + 1, source


@numba.njit(cache=True, nogil=True)
def _put_template(out, end, literal, pieces, first_piece, last_piece, stamp, stamp_size, text,
                  starts, ends, frame_text, frame_starts, frame_ends):
    for p in range(first_piece, last_piece):
        end = _put_bytes(out, end, literal, pieces[p, 0], pieces[p, 1])
        kind, arg = pieces[p, 2], pieces[p, 3]
        if kind == HOLE_STAMP:
            end = _put_bytes(out, end, stamp, 0, stamp_size)
        elif kind == HOLE_STEP:
            end = _put_bytes(out, end, text, starts[arg], ends[arg])
        elif kind == HOLE_FRAME:
            end = _put_bytes(out, end, frame_text, frame_starts[arg], frame_ends[arg])
    return end


@numba.njit(cache=True, nogil=True)
def _put_stamp(out, log_time):
    """``{"sec":s,"nsec":n}`` of a log time into ``out``; returns its length."""
    end = _put_bytes(out, 0, _STAMP_SEC, 0, _STAMP_SEC.size)
    end = _put_decimal(out, end, log_time // _NS)
    end = _put_bytes(out, end, _STAMP_NSEC, 0, _STAMP_NSEC.size)
    end = _put_decimal(out, end, log_time % _NS)
    out[_u(end)] = ord("}")
    return end + 1


@numba.njit(cache=True, nogil=True)
def _template_bound(pieces, first_piece, last_piece):
    size = 0
    for p in range(first_piece, last_piece):
        size += pieces[p, 1] - pieces[p, 0]
        if pieces[p, 2] == HOLE_STAMP:
            size += _STAMP_TEXT_MAX
        elif pieces[p, 2] != 0:
            size += _NUMBER_TEXT_MAX
    return size + MESSAGE_PREFIX_SIZE


@numba.njit(cache=True, nogil=True)
def step_records(text: np.ndarray, width: int, keys: np.ndarray, key_starts: np.ndarray,
                 key_ends: np.ndarray, fields: int, with_steps: bool, log_times: np.ndarray,
                 frame_steps: np.ndarray, frame_scene: np.ndarray, frame_text: np.ndarray,
                 frame_width: int, literal: np.ndarray, pieces: np.ndarray,
                 template_pieces: np.ndarray, channels: np.ndarray,
                 sequences: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A block's Message records in time order: each step's messages, then its frame's.

    Parameters
    ----------
    text : ndarray of uint8
        orjson's text of the block, row-major, ``width`` numbers per step.
    width : int
        Numbers per step, a multiple of ``fields``.
    keys, key_starts, key_ends
        :func:`key_table` of the ``width`` field names.
    fields : int
        Numbers per step message: a step gives ``width // fields`` messages, one
        per group of consecutive columns, on ``channels[0], channels[1], ...``.
    with_steps : bool
        False writes only the frames (the block repeats a step already written).
    log_times : ndarray of int64, shape (steps,)
        Each step's log time (ns).
    frame_steps : ndarray of int64
        The steps, increasing, at which a visual frame is drawn: two messages
        (templates 0 and 1) on the next two channels.
    frame_scene : ndarray of bool
        Whether the frame also gets the scene message (template 2, last channel).
    frame_text : ndarray of uint8
        orjson's text of the frames' own numbers (``HOLE_FRAME`` holes) ...
    frame_width : int
        ... ``frame_width`` numbers per frame.
    literal, pieces
        :func:`compile_template` of the three frame templates, one after another.
    template_pieces : ndarray of int64, shape (3, 2)
        The rows of ``pieces`` of each template.
    channels : ndarray of uint16
        The step messages' channels, then the three frame messages'.
    sequences : ndarray of int64, indexed by channel id
        The next sequence number of each channel; advanced in place.

    Returns
    -------
    records : ndarray of uint8
    offsets : ndarray of int64
        Offset of each record in ``records`` (for the message indexes).
    record_channels, record_times : ndarray
        Channel id and log time of each record.
    """
    steps = log_times.size
    per_step = width // fields if with_steps else 0
    frames = frame_steps.size
    scenes = 0
    for f in range(frames):
        scenes += 1 if frame_scene[f] else 0
    count = steps * per_step + 2 * frames + scenes
    keys_total = 0
    for j in range(width):
        keys_total += key_ends[j] - key_starts[j]
    # A step's objects hold at most its numbers, keys, commas and braces: the
    # text's own commas and brackets pay for the objects' commas.
    bound = (text.size + steps * per_step * (2 + MESSAGE_PREFIX_SIZE)
             + (steps * keys_total if per_step else 0)
             + frames * (_template_bound(pieces, template_pieces[0, 0], template_pieces[0, 1])
                         + _template_bound(pieces, template_pieces[1, 0], template_pieces[1, 1]))
             + scenes * _template_bound(pieces, template_pieces[2, 0], template_pieces[2, 1]))
    records = np.empty(bound, np.uint8)
    offsets = np.empty(count, np.int64)
    record_channels = np.empty(count, np.uint16)
    record_times = np.empty(count, np.int64)
    # The spans of the current step's numbers and of the current frame's: both
    # texts are read once, in order, as the records are written.
    step_starts = np.empty(width, np.int64)
    step_ends = np.empty(width, np.int64)
    frame_starts = np.empty(max(frame_width, 1), np.int64)
    frame_ends = np.empty(max(frame_width, 1), np.int64)
    stamp = np.empty(_STAMP_TEXT_MAX, np.uint8)
    stamp_size = 0
    step_source = 1
    frame_source = 1
    position = 0
    m = 0
    f = 0
    for i in range(steps):
        log_time = log_times[i]
        for g in range(per_step):
            channel = channels[g]
            offsets[m], record_channels[m], record_times[m] = position, channel, log_time
            end = _put_prefix(records, position, channel, sequences[channel], log_time)
            sequences[channel] += 1
            end, step_source = _put_object(records, end, text, step_source, keys, key_starts,
                                           key_ends, g * fields, fields, step_starts, step_ends)
            _put_length(records, position, end)
            position = end
            m += 1
        if not per_step:  # frames only: the step is read, not written
            step_source = _scan_numbers(text, step_source, width, step_starts, step_ends)
        if f < frames and frame_steps[f] == i:
            stamp_size = _put_stamp(stamp, log_time)
        while f < frames and frame_steps[f] == i:
            frame_source = _scan_numbers(frame_text, frame_source, frame_width, frame_starts,
                                         frame_ends)
            for template in range(3):
                if template == 2 and not frame_scene[f]:
                    continue
                channel = channels[width // fields + template]
                offsets[m], record_channels[m], record_times[m] = position, channel, log_time
                end = _put_prefix(records, position, channel, sequences[channel], log_time)
                sequences[channel] += 1
                end = _put_template(records, end, literal, pieces, template_pieces[template, 0],
                                    template_pieces[template, 1], stamp, stamp_size, text,
                                    step_starts, step_ends, frame_text, frame_starts, frame_ends)
                _put_length(records, position, end)
                position = end
                m += 1
            f += 1
    return records[:position], offsets, record_channels, record_times


@numba.njit(cache=True, nogil=True)
def payload_records(payload: np.ndarray, payload_starts: np.ndarray, payload_ends: np.ndarray,
                    channels: np.ndarray, log_times: np.ndarray,
                    sequences: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Message records of ready-made payloads, in the order given.

    Parameters
    ----------
    payload : ndarray of uint8
        The payloads, concatenated; record m's is ``payload[payload_starts[m]:payload_ends[m]]``.
    payload_starts, payload_ends : ndarray of int64
    channels : ndarray of uint16
        Channel id of record m.
    log_times : ndarray of int64
        Log time of record m (ns).
    sequences : ndarray of int64, indexed by channel id
        The next sequence number of each channel; advanced in place.

    Returns
    -------
    records : ndarray of uint8
    offsets : ndarray of int64
        Offset of record m in ``records``.
    """
    count = payload_starts.size
    total = 0
    for m in range(count):
        total += MESSAGE_PREFIX_SIZE + payload_ends[m] - payload_starts[m]
    records = np.empty(total, np.uint8)
    offsets = np.empty(count, np.int64)
    position = 0
    for m in range(count):
        offsets[m] = position
        channel = channels[m]
        end = _put_prefix(records, position, channel, sequences[channel], log_times[m])
        sequences[channel] += 1
        end = _put_bytes(records, end, payload, payload_starts[m], payload_ends[m])
        _put_length(records, position, end)
        position = end
    return records, offsets


@numba.njit(cache=True, nogil=True)
def message_indexes(channels: np.ndarray, log_times: np.ndarray, offsets: np.ndarray,
                    channel_count: int) -> tuple[np.ndarray, np.ndarray]:
    """A chunk's MessageIndex records, one per channel present, in channel order.

    Parameters
    ----------
    channels, log_times, offsets : ndarray
        Channel id, log time and offset in the chunk of each record.
    channel_count : int
        The largest channel id.

    Returns
    -------
    indexes : ndarray of uint8
        The records (opcode 0x07, length, channel id, byte length of the
        entries, then a (log time, offset) pair per message, in record order).
    where : ndarray of int64, indexed by channel id
        Offset of each channel's index in ``indexes``; -1 for a channel
        without messages in the chunk.
    """
    counts = np.zeros(channel_count + 1, np.int64)
    for m in range(channels.size):
        counts[channels[m]] += 1
    where = np.full(channel_count + 1, -1, np.int64)
    cursor = np.zeros(channel_count + 1, np.int64)
    total = 0
    for channel in range(channel_count + 1):
        if counts[channel]:
            total += 15 + 16 * counts[channel]
    indexes = np.empty(total, np.uint8)
    position = 0
    for channel in range(channel_count + 1):
        if counts[channel] == 0:
            continue
        where[channel] = position
        entries = 16 * counts[channel]
        indexes[_u(position)] = _MESSAGE_INDEX_OPCODE
        _put_uint(indexes, position + 1, 6 + entries, 8)
        _put_uint(indexes, position + 9, channel, 2)
        _put_uint(indexes, position + 11, entries, 4)
        cursor[channel] = position + 15
        position += 15 + entries
    for m in range(channels.size):
        channel = channels[m]
        _put_uint(indexes, cursor[channel], log_times[m], 8)
        _put_uint(indexes, cursor[channel] + 8, offsets[m], 8)
        cursor[channel] += 16
    return indexes, where
