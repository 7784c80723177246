"""The live view: a plain WebSocket client sees the run's channels and decodes its messages."""

from __future__ import annotations

import asyncio
import json
import os
import socket
import struct
import subprocess
import sys
import time

import pytest
import websockets

from ptlum.experiments import cli
from ptlum.experiments.logs import read_run_log
from ptlum.experiments.paper import paper_config

# The subprotocol foxglove-sdk 0.30 speaks (older servers spoke foxglove.websocket.v1).
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01          # server -> client binary opcode of the Foxglove protocol
STATUS_ERROR = 2             # the level of a status message that reports an error
SPEED = 2.0


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


async def _watch(port: int, topics: tuple[str, ...], deadline: float):
    """Connect (retrying while the run starts up), subscribe to ``topics``, and collect
    (wall time, channel topic, log time, payload) until the server closes; also the
    error statuses the server sent."""
    while True:
        try:
            # No keepalive pings and no handshake deadline: with a cold kernel cache the
            # run compiles for tens of seconds on a loaded CI machine before it streams,
            # and a client that gives up meanwhile would see no messages at all.
            connection = await websockets.connect(f"ws://127.0.0.1:{port}",
                                                  subprotocols=[SUBPROTOCOL], max_size=None,
                                                  ping_interval=None, open_timeout=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)
    channels, received, subscribed, errors = {}, [], {}, []
    async with connection:
        try:
            async for frame in connection:
                if isinstance(frame, str):
                    message = json.loads(frame)
                    if message["op"] == "status" and message.get("level") == STATUS_ERROR:
                        errors.append(message["message"])
                    if message["op"] == "advertise":
                        for channel in message["channels"]:
                            channels[channel["id"]] = channel
                        wanted = [c for c in channels.values()
                                  if c["topic"] in topics and c["id"] not in subscribed.values()]
                        for channel in wanted:
                            subscribed[len(subscribed) + 1] = channel["id"]
                        if wanted:
                            await connection.send(json.dumps({
                                "op": "subscribe", "subscriptions": [
                                    {"id": sid, "channelId": cid} for sid, cid in
                                    subscribed.items() if cid in {c["id"] for c in wanted}]}))
                elif frame[0] == MESSAGE_DATA:
                    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
                    topic = channels[subscribed[subscription]]["topic"]
                    received.append((time.monotonic(), topic, log_time, frame[13:]))
                if time.monotonic() > deadline:
                    break
        except websockets.ConnectionClosed:
            pass
    return channels, received, errors


def test_live_view_serves_the_channels_and_streams_paced_messages(tmp_path):
    port = _free_port()
    out = tmp_path / "run"
    run = subprocess.Popen(
        [sys.executable, "-m", "ptlum", "run", str(paper_config("sim3_pa")), "--live",
         "--port", str(port), "--speed", str(SPEED), "--out", str(out), "--plant", "native",
         "--no-continuous", "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        channels, received, errors = asyncio.run(_watch(port, ("/ptlum/state", "/tf"),
                                                time.monotonic() + 120))
        stdout, stderr = run.communicate(timeout=120)
    finally:
        run.kill()
    assert run.returncode == 0, stderr
    assert f"ws://127.0.0.1:{port}" in stderr
    # Every subscription was taken: the server listens only once the channels exist,
    # so none is refused as an unknown channel (foxglove-sdk's race, see logs/live.py).
    assert errors == []
    # Every channel of the log is advertised, with its encoding and schema.
    by_topic = {c["topic"]: c for c in channels.values()}
    assert {"/ptlum/state", "/ptlum/control", "/ptlum/reference", "/ptlum/planner",
            "/joint_states", "/tf", "/arm"} <= set(by_topic)
    assert (by_topic["/ptlum/state"]["encoding"], by_topic["/ptlum/state"]["schemaName"]) == \
        ("json", "ptlum.State")
    assert (by_topic["/tf"]["encoding"], by_topic["/tf"]["schemaName"]) == \
        ("protobuf", "foxglove.FrameTransforms")
    # The state messages decode to the logged fields, at their simulation time.
    states = [(wall, log_time, json.loads(payload)) for wall, topic, log_time, payload
              in received if topic == "/ptlum/state"]
    assert len(states) > 100, (stderr, len(received), time.monotonic())
    for _, log_time, message in states:
        assert set(message) == {"t", "q1", "q2", "dq1", "dq2"}
        assert log_time == round(message["t"] * 1e9)
    assert [m["t"] for _, _, m in states] == sorted(m["t"] for _, _, m in states)
    assert any(topic == "/tf" for _, topic, _, _ in received)
    # Paced: the simulated time never runs ahead of SPEED x the wall time since the first
    # message by more than 0.5 s (frames arrive in bursts, and the first may come late);
    # a stream sent at once would be ahead by seconds.
    first_wall, first_t = states[0][0], states[0][2]["t"]
    for wall, _, message in states:
        assert message["t"] - first_t <= SPEED * (wall - first_wall) + 0.5
    assert states[-1][2]["t"] - first_t > 1.0
    # ... and the log holds the whole run.
    log = read_run_log(out / "log.mcap")
    assert log.time.size == 5001 and log.time[-1] == pytest.approx(5.0)


def test_a_taken_port_is_one_line_and_exit_2(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = tmp_path / "run"
        assert cli.main(["run", str(paper_config("sim3_pa")), "--live", "--port", str(port),
                         "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--port {port}" in err and "in use" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_port_and_speed_need_live(tmp_path, capsys):
    assert cli.main(["run", str(paper_config("sim3_pa")), "--speed", "2", "--out",
                     str(tmp_path / "run")]) == 2
    assert "add --live" in capsys.readouterr().err
