"""The MCAP run log: exact round trip, schemas, Foxglove topics, damage, foreign logs, inspect."""

from __future__ import annotations

import importlib.metadata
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
from mcap.records import Chunk, Statistics
from mcap.stream_reader import StreamReader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from ptlum.errors import UsageError
from ptlum.experiments import cli, logs
from ptlum.experiments.logs import (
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
LAYOUT = Path(logs.__file__).with_name("foxglove_layout.json")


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
    """(topic, schema, channel, message) of every message in file order, CRCs checked."""
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        return [(channel.topic, schema, channel, message)
                for schema, channel, message in reader.iter_messages(log_time_order=False)]


def _decoded(path, topic):
    """The protobuf messages of a Foxglove topic, decoded by mcap-protobuf-support."""
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [(message.log_time, decoded) for _, _, message, decoded in
                reader.iter_decoded_messages(topics=[topic])]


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
    for topic in (logs.TOPIC_STATE, logs.TOPIC_CONTROL, logs.TOPIC_REFERENCE):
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
    assert info["log_format"] == logs.LOG_FORMAT
    assert info["plant_implementation"] == "native" and info["seed"] == "7"
    assert info["foxglove_sdk_version"] == importlib.metadata.version("foxglove-sdk")
    assert set(info) <= set(logs.METADATA_KEYS)
    assert {name: tuple(a) for name, a in log.attachments.items()} == ATTACHMENTS
    assert log.message_counts[logs.TOPIC_STATE] == STEPS
    assert log.message_counts[logs.TOPIC_TF] == 101  # 100 Hz over 1 s, both ends
    assert log.message_counts[logs.TOPIC_ARM] == 2   # 1 Hz over 1 s, both ends


def test_messages_are_in_time_order_in_the_file(log_path):
    # Foxglove plays a file forward: every topic's messages interleave by time.
    times = [m.log_time for _, _, _, m in _messages(log_path)]
    assert times == sorted(times)


def test_blocks_log_the_same_messages_as_one_call(run, log_path, tmp_path):
    time, state, control, reference = run
    path = tmp_path / "log.mcap"
    with RunLogWriter(path, params=CASE.params, target=CASE.qd, tf=CASE.tf,
                      system=CASE.system, planner_history=PLANNER_HISTORY,
                      attachments=ATTACHMENTS,
                      metadata={"plant_implementation": "native", "case": CASE.name,
                                "seed": 7, "config": "experiments/paper/sim1_pp.toml"}) as log:
        for first, last in ((0, 3), (3, 400), (400, STEPS)):
            log.channels.log_steps(time[first:last], state[first:last],
                                   {k: v[first:last] for k, v in control.items()},
                                   {k: v[first:last] for k, v in reference.items()},
                                   final=last == STEPS)

    def content(p):
        plain = [(t, m.log_time, m.data) for t, _, _, m in _messages(p)
                 if t.startswith("/ptlum/")]
        return plain, {topic: [(t, str(d)) for t, d in _decoded(p, topic)]
                       for topic in (logs.TOPIC_TF, logs.TOPIC_JOINT_STATES, logs.TOPIC_ARM)}

    assert content(path) == content(log_path)


def test_logs_written_at_once_from_two_threads_stay_apart(run, log_path, tmp_path):
    errors = []

    def write(name):
        try:
            _write(tmp_path / name, run)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(f"{k}.mcap",)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    expected = read_run_log(log_path)
    for k in range(2):
        log = read_run_log(tmp_path / f"{k}.mcap")
        assert log.message_counts == expected.message_counts
        assert np.array_equal(log.state, expected.state)


def _write_in_child(path, run):
    _write(path, run)


def test_a_forked_process_writes_its_log(run, log_path, tmp_path):
    _write(tmp_path / "parent.mcap", run)        # the SDK is running in the parent
    context = multiprocessing.get_context("fork")
    child = context.Process(target=_write_in_child, args=(tmp_path / "child.mcap", run))
    child.start()
    child.join(60)
    assert child.exitcode == 0
    assert np.array_equal(read_run_log(tmp_path / "child.mcap").state,
                          read_run_log(log_path).state)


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
    # No Foxglove frame is drawn from a step that is not finite (step 500: dq2 = NaN):
    # its frame is drawn at the next step instead.
    drawn = {t for t, _ in _decoded(tmp_path / "log.mcap", logs.TOPIC_JOINT_STATES)}
    assert round(time[500] * 1e9) not in drawn
    assert {round(time[k] * 1e9) for k in (490, 501, 510)} <= drawn
    assert len(drawn) == 101


def test_number_texts_read_back_bit_for_bit(tmp_path):
    rng = np.random.default_rng(3)
    values = np.concatenate([
        rng.normal(size=2000) * 10.0 ** rng.integers(-300, 300, size=2000),
        [5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 0.1, 1 / 3,
         1e22, 1e-7, -0.0, 0.0, 123456789012345680.0]])
    n = values.size // 4
    state = values[:4 * n].reshape(n, 4)
    time = np.arange(n) * 1e-3
    zeros = np.zeros(n)
    path = write_run_log(tmp_path / "log.mcap", time=time, state=state,
                         control=dict.fromkeys(CONTROL_FIELDS, zeros),
                         reference=dict.fromkeys(REFERENCE_FIELDS, zeros), params=CASE.params)
    back = read_run_log(path).state
    assert back.tobytes() == state.tobytes()     # bit for bit, signs of zero included


def test_every_ptlum_message_validates_against_its_registered_schema(log_path):
    validators, counts = {}, {}
    for topic, schema, channel, message in _messages(log_path):
        counts[topic] = counts.get(topic, 0) + 1
        if not topic.startswith("/ptlum/"):
            continue
        assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
        if schema.id not in validators:
            document = json.loads(schema.data)
            jsonschema.Draft202012Validator.check_schema(document)
            validators[schema.id] = jsonschema.Draft202012Validator(document)
        errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
        assert not errors, (topic, errors[0].message)
    assert counts[logs.TOPIC_STATE] == counts[logs.TOPIC_CONTROL] == STEPS
    assert counts[logs.TOPIC_REFERENCE] == STEPS
    assert counts[logs.TOPIC_PLANNER] == len(PLANNER_HISTORY)


def test_foxglove_topics_are_the_sdk_s_typed_messages(log_path):
    found = {}
    for topic, schema, channel, _ in _messages(log_path):
        found[topic] = (schema.name, schema.encoding, channel.message_encoding)
    assert found[logs.TOPIC_TF] == ("foxglove.FrameTransforms", "protobuf", "protobuf")
    assert found[logs.TOPIC_ARM] == ("foxglove.SceneUpdate", "protobuf", "protobuf")
    assert found[logs.TOPIC_JOINT_STATES] == ("foxglove.JointStates", "protobuf", "protobuf")
    assert found[logs.TOPIC_STATE] == ("ptlum.State", "jsonschema", "json")


def _rotation_z(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    # the full quaternion formula, so a wrong axis would show
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_transforms_reproduce_the_tip_from_the_logged_angles(log_path, log):
    L1, L2 = CASE.params.L1, CASE.params.L2
    state_time = log.topics[logs.TOPIC_STATE]["log_time"]
    transforms = _decoded(log_path, logs.TOPIC_TF)
    assert len(transforms) == 101
    for log_time, message in transforms:
        by_child = {tf.child_frame_id: tf for tf in message.transforms}
        assert [by_child[c].parent_frame_id for c in ("link1", "link2", "tip")] == \
            ["world", "link1", "link2"]
        stamp = by_child["tip"].timestamp
        assert stamp.seconds * 10**9 + stamp.nanos == log_time
        # compose world <- link1 <- link2 <- tip: p_parent = R p_child + t
        rotation, origin = np.eye(3), np.zeros(3)
        for child in ("link1", "link2", "tip"):
            tf = by_child[child]
            origin = origin + rotation @ np.array([tf.translation.x, tf.translation.y,
                                                   tf.translation.z])
            rotation = rotation @ _rotation_z(tf.rotation)
        k = int(np.searchsorted(state_time, log_time))
        q1, q2 = log.state[k, 0], log.state[k, 1]
        tip = np.array([L1 * np.cos(q1) + L2 * np.cos(q1 + q2),
                        L1 * np.sin(q1) + L2 * np.sin(q1 + q2), 0.0])
        assert np.max(np.abs(origin - tip)) <= 1e-9


def test_joint_states_and_arm_follow_the_state(log_path, log):
    log_time, last = _decoded(log_path, logs.TOPIC_JOINT_STATES)[-1]
    k = int(np.searchsorted(log.topics[logs.TOPIC_STATE]["log_time"], log_time))
    joint1, joint2 = last.joints
    assert (joint1.position, joint2.velocity) == (log.state[k, 0], log.state[k, 3])
    assert joint1.effort == log.tau[k, 0] and k == STEPS - 1   # the last step draws a frame
    _, arm = _decoded(log_path, logs.TOPIC_ARM)[0]
    assert [entity.id for entity in arm.entities] == ["link1", "link2", "target"]
    link2 = arm.entities[1]
    assert link2.frame_id == "link2" and link2.frame_locked is True
    assert link2.cubes[0].size.x == CASE.params.L2


# -- file structure, damage, interruption ------------------------------------------------

def test_chunks_indexes_and_statistics(log_path):
    records = list(StreamReader(io.BytesIO(log_path.read_bytes()), emit_chunks=True,
                                validate_crcs=True).records)
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert chunks and all(chunk.compression == "zstd" for chunk in chunks)
    with open(log_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    statistics = summary.statistics
    assert isinstance(statistics, Statistics)
    assert statistics.message_count == len(_messages(log_path))
    assert statistics.chunk_count == len(chunks) == len(summary.chunk_indexes)
    assert statistics.message_end_time == round((STEPS - 1) * STEP * 1e9)
    # Foxglove seeks with the message indexes: every chunk has one per channel it holds.
    assert all(index.message_index_offsets for index in summary.chunk_indexes)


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


def test_a_failure_while_writing_leaves_the_previous_log(run, tmp_path):
    time, state, control, reference = run
    previous = tmp_path / "log.mcap"
    previous.write_bytes(b"the previous run's log")
    for failure in (OSError("disk full (simulated)"), KeyboardInterrupt()):
        with pytest.raises(type(failure)):
            with RunLogWriter(previous, params=CASE.params) as writer:
                writer.channels.log_steps(time[:500], state[:500],
                                          {k: v[:500] for k, v in control.items()},
                                          {k: v[:500] for k, v in reference.items()},
                                          final=False)
                raise failure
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
    with pytest.raises(ValueError, match="visual_rate_hz"):
        write_run_log(tmp_path / "log.mcap", time=time, state=state, control=control,
                      reference=reference, params=CASE.params, visual_rate_hz=0.0)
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
