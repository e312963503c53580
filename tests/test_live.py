"""`--live`: a real `vrmap run` serves its topics to a Foxglove WebSocket client while it
drives. The client speaks the Foxglove WebSocket protocol over the `websockets` package
(serverInfo, advertise, subscribe, binary messageData frames) and decodes each message with
the schema the server advertised (protobuf, through mcap_protobuf's decoder); a port in use
is refused in one line."""

from __future__ import annotations

import base64
import json
import math
import re
import signal
import socket
import struct
import subprocess
import sys
import time

import pytest
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from websockets.sync.client import connect

from robot.description import load_robot
from robot.world_files import load_world
from vrmap.app.cli import build_parser, main

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
"""The SDK's own protocol name and the original spec's (the same wire format)."""
MESSAGE_DATA = 0x01
"""Opcode of a server's binary messageData frame: uint32 subscription id, uint64 log time
(ns), payload."""
PATIENCE_S = 120.0
"""s the client waits for the messages: a stalled 2-core VM, not a timing claim."""


def receive(ws, topics: set[str]) -> dict[str, tuple[int, object]]:
    """Subscribe to `topics` as the server advertises them; the first message of each,
    decoded: {topic: (log time ns, message)}."""
    deadline = time.monotonic() + PATIENCE_S
    decoders, got = {}, {}
    while set(got) < topics:
        frame = ws.recv(timeout=max(0.0, deadline - time.monotonic()))
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] != "advertise":
                continue
            wanted = [c for c in message["channels"] if c["topic"] in topics]
            for c in wanted:  # subscription id = channel id
                assert c["encoding"] == c["schemaEncoding"] == "protobuf", c["topic"]
                schema = Schema(id=c["id"], name=c["schemaName"], encoding="protobuf",
                                data=base64.b64decode(c["schema"]))
                decoders[c["id"]] = (c["topic"],
                                     DecoderFactory().decoder_for("protobuf", schema))
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": c["id"], "channelId": c["id"]} for c in wanted]}))
        elif frame[0] == MESSAGE_DATA:
            subscription, log_time = struct.unpack_from("<IQ", frame, 1)
            topic, decode = decoders[subscription]
            got.setdefault(topic, (log_time, decode(frame[13:])))
    return got


@pytest.mark.wallclock  # a client races a run on the wall clock
def test_a_run_serves_its_pose_and_scans_to_a_foxglove_client_while_it_drives(tmp_path):
    # the large world drives for tens of seconds, the client needs milliseconds
    world, robot = load_world("large"), load_robot(None)
    scan_topic = f"/{robot.scanners[0].link}/scan"
    run = subprocess.Popen([sys.executable, "-m", "vrmap", "run", "--world", "large",
                            "--live", "0", "--out", str(tmp_path)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        while not (url := re.search(r"ws://127\.0\.0\.1:[1-9]\d*", "".join(lines))):
            line = run.stderr.readline()
            assert line, f"the run ended without announcing its live view: {lines}"
            lines.append(line)
        with connect(url.group(), subprotocols=SUBPROTOCOLS, compression=None,
                     open_timeout=PATIENCE_S) as ws:
            got = receive(ws, {"/robot/pose", scan_topic})
            driving = run.poll() is None
            run.send_signal(signal.SIGINT)  # at once: closing the socket takes a while
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)
        status = run.wait(timeout=PATIENCE_S)
    assert driving, "the messages came, but only once the run was over"
    # interrupted, the server stopped with it; or it reached the goal in the microseconds
    # between the poll and the signal, and wrote its result
    assert status == 130 or (status == 0 and (tmp_path / "result.json").exists()), status

    _, pose = got["/robot/pose"]
    p, q = pose.pose.position, pose.pose.orientation
    assert pose.frame_id == "map"
    assert world.is_free((p.x, p.y), robot.footprint_radius) and p.z == 0.0
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0) and q.x == q.y == 0.0
    _, scan = got[scan_topic]
    assert scan.frame_id == robot.scanners[0].link
    assert scan.start_angle < scan.end_angle and len(scan.ranges) > 10
    assert any(0.0 < r < math.inf for r in scan.ranges)  # walls seen


@pytest.mark.parametrize("command", [["run"], ["drive", "--pattern", "line"], ["serve"]])
def test_a_live_port_in_use_exits_2_with_one_line_and_records_nothing(tmp_path, capsys,
                                                                       command):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        status = main([*command, "--live", str(port), "--out", str(tmp_path)])
    assert status == 2
    assert capsys.readouterr().err == (f"vrmap {command[0]}: --live: cannot listen on "
                                       f"127.0.0.1:{port}: Address already in use\n")
    assert not list(tmp_path.glob("*.mcap")) and not list(tmp_path.glob("bus.log"))


@pytest.mark.parametrize(("given", "where"), [
    ([], ("127.0.0.1", 8765)), (["0"], ("127.0.0.1", 0)),
    (["0.0.0.0:9000"], ("0.0.0.0", 9000)),
])
def test_live_takes_a_port_or_host_and_port(given, where):
    args = build_parser().parse_args(["run", "--live", *given, "--out", "x"])
    assert args.live == where and args.out == "x"
    assert build_parser().parse_args(["run"]).live is None


@pytest.mark.parametrize("value", ["x", "65536", "-1", "host:"])
def test_a_live_port_that_is_no_port_exits_2(value, capsys):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["run", f"--live={value}"])
    assert stop.value.code == 2
    assert capsys.readouterr().err.startswith("vrmap run: argument --live: expected PORT")
