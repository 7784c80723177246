"""The MCAP run log: exact round trip, schemas, Foxglove topics, damage, foreign logs, inspect."""

from __future__ import annotations

import io
import json
import math
import multiprocessing
import threading
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer

from ptlum.errors import UsageError
from ptlum.experiments import cli
from ptlum.experiments.logs import mcap_records, mcaplog
from ptlum.experiments.logs.mcaplog import (
    CONTROL_FIELDS,
    REFERENCE_FIELDS,
    CorruptLogError,
    RunLogWriter,
    read_run_log,
    write_run_log,
)
from ptlum.experiments.paper import paper_case
from ptlum.plant import NativePlant

CASE = paper_case("sim1_pp")
STEP = 1e-3
STEPS = 1001          # 1 s at 1 ms: 3003 per-step messages, 101 visual frames
PLANNER_HISTORY = [(i, 1.0 / (i + 1) if i else math.inf, 50 * (i + 1)) for i in range(20)]
ATTACHMENTS = {"config.toml": ("application/toml", b"[case]\nname = 'sim1_pp'\n"),
               "plan.json": ("application/json", b'{"p": [1.428, 0.86]}')}
LAYOUT = Path(mcaplog.__file__).with_name("foxglove_layout.json")


def _synthetic_run():
    """A Pendubot driven by a smooth torque, with reference and controller-like signals."""
    arm = NativePlant(CASE.system, CASE.params)
    arm.reset(CASE.q0)
    time = np.arange(STEPS) * STEP
    tau1 = 0.4 * np.sin(2 * np.pi * time) + 0.05
    state = np.empty((STEPS, 4))
    state[0] = arm.state
    for k in range(STEPS - 1):
        state[k + 1] = arm.step(STEP, [tau1[k], 0.0])
    q_a_ref = CASE.q0[0] + 0.1 * (1 - np.cos(np.pi * time))
    dq_a_ref = 0.1 * np.pi * np.sin(np.pi * time)
    e, de = state[:, 0] - q_a_ref, state[:, 2] - dq_a_ref
    control = {"tau1": tau1, "tau2": np.zeros(STEPS), "S": CASE.gains.mu * e + de, "e": e,
               "de": de}
    reference = {"q_a_ref": q_a_ref, "dq_a_ref": dq_a_ref,
                 "ddq_a_ref": 0.1 * np.pi**2 * np.cos(np.pi * time),
                 "q_p": state[:, 1] + 1e-3 * time, "dq_p": state[:, 3] - 1e-3}
    return time, state, control, reference


@pytest.fixture(scope="module")
def run():
    return _synthetic_run()


def _write(path, run, **overrides):
    time, state, control, reference = run
    arguments = dict(time=time, state=state, control=control, reference=reference,
                     params=CASE.params, target=CASE.qd, tf=CASE.tf, system=CASE.system,
                     planner_history=PLANNER_HISTORY, attachments=ATTACHMENTS,
                     metadata={"plant_implementation": "native", "case": CASE.name,
                               "seed": 7, "config": "experiments/paper/sim1_pp.toml"})
    arguments.update(overrides)
    return write_run_log(path, **arguments)


@pytest.fixture(scope="module")
def log_path(run, tmp_path_factory):
    return _write(tmp_path_factory.mktemp("run") / "log.mcap", run)


@pytest.fixture(scope="module")
def log(log_path):
    return read_run_log(log_path)


def _messages(path):
    """(topic, schema, channel, message) of every message, through mcap's indexed reader."""
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        return [(channel.topic, schema, channel, message)
                for schema, channel, message in reader.iter_messages()]


# -- round trip ---------------------------------------------------------------

def test_round_trip_gives_exactly_the_run_arrays(run, log):
    time, state, control, reference = run
    assert np.array_equal(log.time, time)
    assert np.array_equal(log.state, state)
    assert np.array_equal(log.tau, np.column_stack([control["tau1"], control["tau2"]]))
    for name in CONTROL_FIELDS:
        assert np.array_equal(log.control[name], control[name]), name
    for name in REFERENCE_FIELDS:
        assert np.array_equal(log.reference[name], reference[name]), name
    # log_time is the simulation time in nanoseconds, on every per-step topic
    for topic in (mcaplog.TOPIC_STATE, mcaplog.TOPIC_CONTROL, mcaplog.TOPIC_REFERENCE):
        assert log.topics[topic]["log_time"].tolist() == [round(t * 1e9) for t in time]


def test_planner_metadata_and_attachments_read_back(log):
    history = log.planner_history
    assert [h[0] for h in history] == [h[0] for h in PLANNER_HISTORY]
    assert [h[2] for h in history] == [h[2] for h in PLANNER_HISTORY]
    assert math.isnan(history[0][1])  # an infinite best h is left out of its message
    assert [h[1] for h in history[1:]] == [h[1] for h in PLANNER_HISTORY[1:]]
    assert log.target == CASE.qd and log.tf == CASE.tf and log.system is CASE.system
    assert log.params == CASE.params
    info = log.info
    assert info["log_format"] == mcaplog.LOG_FORMAT
    assert info["plant_implementation"] == "native" and info["seed"] == "7"
    assert set(info) <= set(mcaplog.METADATA_KEYS)
    assert {name: tuple(a) for name, a in log.attachments.items()} == ATTACHMENTS
    assert log.message_counts[mcaplog.TOPIC_STATE] == STEPS
    assert log.message_counts[mcaplog.TOPIC_TF] == 101  # 100 Hz over 1 s, both ends


def test_streaming_writer_writes_the_same_log_as_the_one_shot(run, log_path, tmp_path):
    time, state, control, reference = run
    controls = np.column_stack([control[n] for n in CONTROL_FIELDS]).tolist()
    references = np.column_stack([reference[n] for n in REFERENCE_FIELDS]).tolist()
    path = tmp_path / "log.mcap"
    with RunLogWriter(path, params=CASE.params, target=CASE.qd, tf=CASE.tf, system=CASE.system,
                      planner_history=PLANNER_HISTORY,
                      metadata={"plant_implementation": "native", "case": CASE.name,
                                "seed": 7, "config": "experiments/paper/sim1_pp.toml"}) as writer:
        for name, (media_type, data) in ATTACHMENTS.items():
            writer.add_attachment(name, media_type, data)
        for k in range(STEPS):
            writer.add_step(float(time[k]), state[k].tolist(), controls[k], references[k])
    # The same messages, in the same order; only the cut into chunks may differ
    # (add_steps cuts its steps evenly for the worker threads).
    assert _message_contents(path) == _message_contents(log_path)
    streamed, whole = read_run_log(path), read_run_log(log_path)
    assert streamed.metadata == whole.metadata and streamed.attachments == whole.attachments


def _message_contents(path):
    return [(topic, schema.name, channel.id, message.sequence, message.log_time,
             message.publish_time, message.data) for topic, schema, channel, message
            in _messages(path)]


def test_logs_written_at_once_from_two_threads_share_the_workers_safely(run, log_path,
                                                                         tmp_path):
    # The packing threads are shared by every writer of the process.
    paths = [tmp_path / f"{k}" / "log.mcap" for k in range(2)]
    threads = [threading.Thread(target=_write, args=(path, run)) for path in paths]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for path in paths:
        assert _message_contents(path) == _message_contents(log_path)


def test_a_forked_process_writes_its_log_with_workers_of_its_own(run, log_path, tmp_path):
    # Threads do not survive a fork: a child must not hand chunks to the parent's pool.
    _write(tmp_path / "warm" / "log.mcap", run)  # the parent's pool exists
    context = multiprocessing.get_context("fork")
    child = context.Process(target=_write, args=(tmp_path / "child" / "log.mcap", run))
    child.start()
    child.join(timeout=120)
    if child.is_alive():  # hung on a pool without threads: do not leave it behind
        child.kill()
    assert child.exitcode == 0
    assert _message_contents(tmp_path / "child" / "log.mcap") == _message_contents(log_path)


def test_non_finite_values_are_left_out_and_read_back_as_nan(run, tmp_path):
    time, state, control, reference = run
    state = state.copy()
    state[500, 3] = np.nan
    control = dict(control, S=np.where(np.arange(STEPS) == 7, np.inf, control["S"]))
    log = read_run_log(_write(tmp_path / "log.mcap", run, state=state, control=control))
    assert np.isnan(log.state[500, 3]) and np.isnan(log.control["S"][7])
    finite = np.isfinite(state)
    assert np.array_equal(log.state[finite], state[finite])
    # ... and every message still validates (the field is absent, not null)
    validators = {}
    for topic, schema, _, message in _messages(tmp_path / "log.mcap"):
        if topic.startswith("/ptlum/"):
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))


def test_number_texts_read_back_bit_for_bit():
    special = [0.0, -0.0, 0.1, 1 / 3, -2.5e-300, 1e22, 1e-7, 123456789.123, 2.0**53,
               5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]
    # and doubles of every exponent and sign: random bit patterns
    bits = np.random.default_rng(6).integers(0, 2**64, size=50_000, dtype=np.uint64)
    values = np.concatenate([special, bits.view(np.float64)])
    values = values[np.isfinite(values)].reshape(-1, 1)
    # A number's text holds no comma: the list's inside splits into one text per value.
    texts = mcaplog._number_array(values).tobytes()[1:-1].split(b",")
    assert len(texts) == values.size
    # the compiled assembler sizes its buffer on this bound
    assert max(map(len, texts)) <= mcap_records._NUMBER_TEXT_MAX
    # read back by the standard library's parser, as read_run_log does
    back = np.array([json.loads(text) for text in texts], dtype=float)
    assert np.array_equal(back.view(np.uint64), values.ravel().view(np.uint64))
    # a one-row block of a flat topic, with -0.0 and a subnormal kept exactly
    (message,) = _row_messages(("a", "b", "c"), np.array([[-0.0, 5e-324, 1e22]]), 3)
    decoded = json.loads(message)
    assert list(decoded) == ["a", "b", "c"] and math.copysign(1, decoded["a"]) == -1
    assert (decoded["b"], decoded["c"]) == (5e-324, 1e22)


def _row_messages(names, block, fields) -> list[bytes]:
    """The payloads of the Message records that the writer assembles for ``block``'s rows."""
    rows, width = block.shape
    groups = width // fields
    literal, pieces = mcap_records.compile_template(b"{}", [])
    channels = np.arange(1, groups + 4, dtype=np.uint16)
    records, offsets, record_channels, times = mcap_records.step_records(
        mcaplog._number_array(block), width,
        *mcap_records.key_table(names), fields, True, np.arange(rows) * 10,
        np.empty(0, dtype=np.int64), np.empty(0, dtype=np.bool_),
        mcaplog._number_array(np.empty(0)), 0, literal, pieces, np.zeros((3, 2), dtype=np.int64),
        channels, np.zeros(groups + 4, dtype=np.int64))
    # mcap's own parser reads the records back: lengths, channel, sequence and times
    parsed = breakup_chunk(Chunk(compression="", data=records.tobytes(), message_start_time=0,
                                 message_end_time=0, uncompressed_crc=0,
                                 uncompressed_size=records.size))
    expected = [(g + 1, i, 10 * i, 10 * i) for i in range(rows) for g in range(groups)]
    assert [(r.channel_id, r.sequence, r.log_time, r.publish_time) for r in parsed] == expected
    assert (record_channels.tolist(), times.tolist()) == ([e[0] for e in expected],
                                                          [e[2] for e in expected])
    assert offsets.tolist() == np.cumsum(
        [0] + [mcap_records.MESSAGE_PREFIX_SIZE + len(r.data) for r in parsed[:-1]]).tolist()
    return [record.data for record in parsed]


def test_rows_that_keep_different_fields_are_each_formatted_right():
    block = np.array([[1.0, np.nan, 3.0], [np.inf, np.nan, -np.inf], [4.0, 5.0, 6.0],
                      [7.5, np.nan, 9.0]])
    messages = [json.loads(text) for text in _row_messages(("a", "b", "c"), block, 3)]
    assert messages == [{"a": 1.0, "c": 3.0}, {}, {"a": 4.0, "b": 5.0, "c": 6.0},
                        {"a": 7.5, "c": 9.0}]


def test_a_row_cut_into_several_messages_keeps_each_group_s_fields():
    block = np.array([[0.5, -1.0, np.nan, 2.0], [np.nan, np.nan, 1e-300, -0.0]])
    assert _row_messages(("a", "b", "c", "d"), block, 2) == [
        b'{"a":0.5,"b":-1.0}', b'{"d":2.0}', b'{}', b'{"c":1e-300,"d":-0.0}']


# -- schemas and the Foxglove topics --------------------------------------------

def test_every_ptlum_message_validates_against_its_registered_schema(log_path):
    validators, counts = {}, {}
    for topic, schema, channel, message in _messages(log_path):
        assert channel.message_encoding == "json"
        assert schema.encoding == "jsonschema"
        if schema.id not in validators:
            document = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(document)
            validators[schema.id] = jsonschema.Draft202012Validator(document)
        # the Foxglove topics are checked against their registered subset schemas too
        errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
        assert not errors, (topic, errors[0].message)
        counts[topic] = counts.get(topic, 0) + 1
    assert counts[mcaplog.TOPIC_STATE] == counts[mcaplog.TOPIC_CONTROL] == STEPS
    assert counts[mcaplog.TOPIC_REFERENCE] == STEPS
    assert counts[mcaplog.TOPIC_PLANNER] == len(PLANNER_HISTORY)


def test_foxglove_topics_carry_the_well_known_schema_names(log_path):
    names = {}
    for topic, schema, _, _ in _messages(log_path):
        names[topic] = schema.name
    assert names[mcaplog.TOPIC_TF] == "foxglove.FrameTransforms"
    assert names[mcaplog.TOPIC_ARM] == "foxglove.SceneUpdate"
    assert names[mcaplog.TOPIC_JOINT_STATES] == "foxglove.JointStates"
    assert names[mcaplog.TOPIC_STATE] == "ptlum.State"


def _rotation_z(quaternion):
    x, y, z, w = (quaternion[k] for k in "xyzw")
    # the full quaternion formula, so a wrong axis would show
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_transforms_reproduce_the_tip_from_the_logged_angles(log):
    L1, L2 = CASE.params.L1, CASE.params.L2
    state_time = log.topics[mcaplog.TOPIC_STATE]["log_time"]
    assert len(log.messages[mcaplog.TOPIC_TF]) == 101
    for message, log_time in zip(log.messages[mcaplog.TOPIC_TF], log.log_times[mcaplog.TOPIC_TF],
                                 strict=True):
        by_child = {tf["child_frame_id"]: tf for tf in message["transforms"]}
        assert [by_child[c]["parent_frame_id"] for c in ("link1", "link2", "tip")] == \
            ["world", "link1", "link2"]
        stamp = by_child["tip"]["timestamp"]
        assert stamp["sec"] * 10**9 + stamp["nsec"] == log_time
        # compose world <- link1 <- link2 <- tip: p_parent = R p_child + t
        rotation, origin = np.eye(3), np.zeros(3)
        for child in ("link1", "link2", "tip"):
            tf = by_child[child]
            translation = np.array([tf["translation"][k] for k in "xyz"])
            origin = origin + rotation @ translation
            rotation = rotation @ _rotation_z(tf["rotation"])
        k = int(np.searchsorted(state_time, log_time))
        q1, q2 = log.state[k, 0], log.state[k, 1]
        tip = np.array([L1 * np.cos(q1) + L2 * np.cos(q1 + q2),
                        L1 * np.sin(q1) + L2 * np.sin(q1 + q2), 0.0])
        assert np.max(np.abs(origin - tip)) <= 1e-9


def test_joint_states_and_arm_follow_the_state(log):
    joint_states = log.messages[mcaplog.TOPIC_JOINT_STATES]
    k = int(np.searchsorted(log.topics[mcaplog.TOPIC_STATE]["log_time"],
                            log.log_times[mcaplog.TOPIC_JOINT_STATES][-1]))
    joint1, joint2 = joint_states[-1]["joints"]
    assert (joint1["position"], joint2["velocity"]) == (log.state[k, 0], log.state[k, 3])
    assert joint1["effort"] == log.tau[k, 0]
    arm = log.messages[mcaplog.TOPIC_ARM][0]
    ids = [entity["id"] for entity in arm["entities"]]
    assert ids == ["link1", "link2", "target"]
    link2 = arm["entities"][1]
    assert link2["frame_id"] == "link2" and link2["frame_locked"] is True
    assert link2["cubes"][0]["size"]["x"] == CASE.params.L2


# -- file structure, damage, interruption ------------------------------------------------

def test_message_indexes_and_statistics_point_at_the_messages(log_path):
    data = log_path.read_bytes()
    records = list(StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    indexes = [r for r in records if isinstance(r, MessageIndex)]
    assert chunks and all(chunk.compression == "zstd" for chunk in chunks)
    checked = 0
    position = 0
    for record in records:  # message indexes follow their chunk
        if isinstance(record, Chunk):
            chunk_data = breakup_chunk(record, validate_crc=True)
            uncompressed = mcaplog.zstandard.decompress(record.data, record.uncompressed_size)
            position += 1
        elif isinstance(record, MessageIndex):
            for log_time, offset in record.records:
                assert uncompressed[offset] == 0x05  # a message record starts there
                channel_id, _, stamp = np.frombuffer(uncompressed, dtype="<u2", count=1,
                                                     offset=offset + 9)[0], 0, \
                    np.frombuffer(uncompressed, dtype="<u8", count=1, offset=offset + 15)[0]
                assert channel_id == record.channel_id and stamp == log_time
                checked += 1
    assert checked == sum(len(i.records) for i in indexes) > 0
    del chunk_data
    with open(log_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    statistics = summary.statistics
    assert isinstance(statistics, Statistics)
    assert statistics.message_count == checked == len(_messages(log_path))
    assert statistics.chunk_count == len(chunks) == len(summary.chunk_indexes)
    assert statistics.message_end_time == round((STEPS - 1) * STEP * 1e9)


def test_a_log_cut_at_half_its_size_is_reported_as_corrupt(log_path, tmp_path, capsys):
    cut = tmp_path / "log.mcap"
    data = log_path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptLogError, match=r"log\.mcap is corrupt or truncated: .*ends early"):
        read_run_log(cut)
    assert issubclass(CorruptLogError, UsageError)
    # the CLI turns it into one line and exit status 2, never a traceback
    assert cli.main(["inspect", str(cut)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ptlum inspect: error: log.mcap is corrupt or truncated")
    assert "Traceback" not in err and err.count("\n") == 1


def test_a_flipped_byte_fails_a_crc(log_path, tmp_path):
    data = bytearray(log_path.read_bytes())
    chunk_start = data.index(b"zstd") + 40   # inside the first chunk's compressed data
    data[chunk_start] ^= 0xFF
    damaged = tmp_path / "log.mcap"
    damaged.write_bytes(bytes(data))
    with pytest.raises(CorruptLogError, match="corrupt or truncated"):
        read_run_log(damaged)


def test_not_an_mcap_file_and_missing_file(tmp_path):
    (tmp_path / "log.mcap").write_text("hello")
    with pytest.raises(CorruptLogError, match="is not an MCAP file"):
        read_run_log(tmp_path / "log.mcap")
    with pytest.raises(UsageError, match="no such log"):
        read_run_log(tmp_path / "missing.mcap")


def test_a_failure_while_writing_leaves_no_log(run, tmp_path, monkeypatch):
    calls = []
    original = mcaplog._McapFile.add_chunk

    def failing_add_chunk(self, *args):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("disk full (simulated)")
        return original(self, *args)

    monkeypatch.setattr(mcaplog._McapFile, "add_chunk", failing_add_chunk)
    time, state, control, reference = run
    many = np.arange(5 * STEPS) * STEP   # several chunks, so the failure is mid-way
    with pytest.raises(OSError, match="disk full"):
        write_run_log(tmp_path / "log.mcap", time=many, state=np.resize(state, (many.size, 4)),
                      control={k: np.resize(v, many.size) for k, v in control.items()},
                      reference={k: np.resize(v, many.size) for k, v in reference.items()},
                      params=CASE.params)
    assert len(calls) >= 2
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_streaming_run_leaves_no_log(run, tmp_path):
    time, state, control, reference = run
    previous = tmp_path / "log.mcap"
    previous.write_bytes(b"the previous run's log")
    with pytest.raises(KeyboardInterrupt):
        with RunLogWriter(previous, params=CASE.params, flush_steps=100) as writer:
            for k in range(500):
                writer.add_step(float(time[k]), state[k], [0.0] * 5, [0.0] * 5)
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["log.mcap"]
    assert previous.read_bytes() == b"the previous run's log"


def test_bad_input_is_refused_before_anything_is_written(run, tmp_path):
    time, state, control, reference = run
    with pytest.raises(ValueError, match="missing"):
        write_run_log(tmp_path / "log.mcap", time=time, state=state,
                      control={k: v for k, v in control.items() if k != "S"},
                      reference=reference, params=CASE.params)
    with pytest.raises(ValueError, match="must not decrease"):
        write_run_log(tmp_path / "log.mcap", time=time[::-1], state=state, control=control,
                      reference=reference, params=CASE.params)
    assert list(tmp_path.iterdir()) == []


# -- foreign logs ------------------------------------------------------------------

def test_a_foreign_log_with_unknown_topics_reads_without_error(tmp_path):
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="", library="someone else")
        flat = writer.register_schema("other.Flat", "jsonschema", json.dumps(
            {"type": "object", "properties": {"x": {"type": "number"},
                                              "n": {"type": "integer"}}}).encode())
        flat_channel = writer.register_channel("/other/flat", "json", flat)
        nested_channel = writer.register_channel("/other/nested", "json", 0)
        binary = writer.register_schema("other.Blob", "protobuf", b"\x0a\x00")
        binary_channel = writer.register_channel("/other/blob", "protobuf", binary)
        broken_channel = writer.register_channel("/other/broken", "json", 0)
        for k in range(10):
            writer.add_message(flat_channel, k * 10, json.dumps({"x": k / 3, "n": k}).encode(),
                               k * 10)
            writer.add_message(nested_channel, k * 10, json.dumps({"a": {"b": [k]}}).encode(),
                               k * 10)
            writer.add_message(binary_channel, k * 10, bytes([k, 255]), k * 10)
            writer.add_message(broken_channel, k * 10, b"{not json", k * 10)
        writer.add_metadata("other", {"k": "v"})
        writer.add_attachment(0, 0, "notes.txt", "text/plain", b"hello")
        writer.finish()
    log = read_run_log(path)
    assert log.topics["/other/flat"]["x"].tolist() == [k / 3 for k in range(10)]
    assert log.topics["/other/flat"]["n"].dtype == np.int64
    assert log.messages["/other/nested"][3] == {"a": {"b": [3]}}
    assert log.message_counts == {"/other/flat": 10, "/other/nested": 10, "/other/blob": 10,
                                  "/other/broken": 10}
    assert "/other/blob" not in log.topics and "/other/broken" not in log.topics
    assert log.metadata == {"other": {"k": "v"}} and log.info == {}
    assert log.attachments["notes.txt"] == ("text/plain", b"hello")
    with pytest.raises(UsageError, match="no /ptlum/state topic"):
        _ = log.state
    with pytest.raises(UsageError, match="has no 'target'"):
        _ = log.target


# -- inspect and the layout ----------------------------------------------------------------

def test_inspect_prints_the_summary_recomputed_from_the_log(log_path, log, capsys, monkeypatch):
    from ptlum.experiments.cosim import summarize
    assert cli.main(["inspect", str(log_path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    expected = summarize(log.time, log.state, log.tau, target=log.target, tf=log.tf,
                         system=log.system)
    # ... headed, as summary.json is, by the run's name and plant from the metadata
    identity = {"name": CASE.name, "plant": "native"}
    assert printed == json.loads(json.dumps({**identity, **expected}))
    # the text form names the run and every summary entry
    assert cli.main(["inspect", str(log_path)]) == 0
    text = capsys.readouterr().out
    assert "sim1_pp" in text and "terminal_error" in text


def test_inspect_calls_summarize_with_the_logged_arrays(log_path, log, capsys, monkeypatch):
    seen = {}

    def fake_summarize(time, state, tau, target, tf, system):
        seen.update(time=time, state=state, tau=tau, target=target, tf=tf, system=system)
        return {"ok": 1}

    from ptlum.experiments.reports import inspect

    monkeypatch.setattr(inspect, "summarize", fake_summarize)
    assert cli.main(["inspect", str(log_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"name": CASE.name, "plant": "native", "ok": 1}
    assert np.array_equal(seen["state"], log.state) and np.array_equal(seen["tau"], log.tau)
    assert seen["target"] == CASE.qd and seen["tf"] == CASE.tf and seen["system"] is CASE.system


def test_the_foxglove_layout_plots_fields_that_the_log_has(log):
    layout = json.loads(LAYOUT.read_text())
    panels = set(layout["configById"])

    def leaves(node):
        if isinstance(node, str):
            return [node]
        return leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == panels
    three_d = [p for p in panels if p.startswith("3D!")]
    assert len(three_d) == 1
    assert layout["configById"][three_d[0]]["topics"]["/arm"]["visible"] is True
    plotted = [path["value"] for p in panels if p.startswith("Plot!")
               for path in layout["configById"][p]["paths"]]
    assert {"/ptlum/state.q1", "/ptlum/state.dq2", "/ptlum/control.tau1"} <= set(plotted)
    for value in plotted:
        topic, field = value.rsplit(".", 1)
        assert field in log.topics[topic], value
