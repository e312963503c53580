"""run.mcap read back with the `mcap` reader and Foxglove's protobuf schemas (as stored in
the file): what a run recorded, in which frames, on which clock."""

from __future__ import annotations

import contextlib
import io
import json
import math
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

import can
import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from firmware_proto.buses import open_transport
from firmware_proto.messages import BY_CMD, can_id, decode, encode
from robot.world_files import load_world
from vrmap.app.can_protobuf import encode_frame
from vrmap.app.can_protobuf import schema as can_schema
from vrmap.app.recording import Recorder
from vrmap.scan import Scan

ROOT = Path(__file__).resolve().parents[1]
LASERS = ("laser_front", "laser_back")
LASER_POSES = np.array([(0.12, 0.0, 0.0), (-0.12, 0.0, math.pi)])
RADIUS = 0.29


def vrmap(*args):
    return subprocess.run([sys.executable, "-m", "vrmap", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=900)


class JsonDecoder(McapDecoderFactory):
    """The JSON channels (wheels, CAN frames): plain json."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def read_mcap(source) -> dict[str, list]:
    """topic -> [(log time s, schema name, decoded message)], in log-time order; protobuf
    messages decoded with the schemas stored in the file."""
    with contextlib.ExitStack() as stack:
        f = stack.enter_context(open(source, "rb")) if isinstance(source, Path) else source
        reader = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoder()])
        topics: dict[str, list] = defaultdict(list)
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                log_time_order=True):
            if channel.message_encoding != "json":
                assert schema.encoding == "protobuf"
                assert schema.name.startswith("vrmap.can." if channel.topic.startswith("/can/")
                                              else "foxglove.")
            topics[channel.topic].append((message.log_time / 1e9, schema.name, decoded))
        return topics


def yaw_of(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def synthetic_scan(robot_yaw: float, n: int = 9) -> Scan:
    """n beams per scanner over +-2 rad about each scanner's axis, in map."""
    local = np.linspace(-2.0, 2.0, n)
    angles = np.concatenate([robot_yaw + yaw + local for _, _, yaw in LASER_POSES])
    angles = np.remainder(angles + math.pi, math.tau) - math.pi
    ranges = np.full(2 * n, 1.5)
    hits = np.ones(2 * n, bool)
    ranges[1], hits[2] = math.nan, False
    return Scan(origins=np.zeros((2 * n, 2)), angles=angles, ranges=ranges, hits=hits,
                sensor=np.repeat([0, 1], n), max_range=4.0)


def test_scans_land_in_their_scanner_frames_with_rep117_ranges():
    buf = io.BytesIO()
    recorder = Recorder(buf, LASERS, LASER_POSES, RADIUS)
    recorder.pose(1.5, (1.0, 2.0, math.pi / 2))
    recorder.scan(1.5, synthetic_scan(math.pi / 2), (1.0, 2.0, math.pi / 2))
    recorder.close()
    buf.seek(0)
    topics = read_mcap(buf)
    for link in LASERS:
        [(t, name, scan)] = topics[f"/{link}/scan"]
        assert (t, name, scan.frame_id) == (1.5, "foxglove.LaserScan", link)
        assert scan.start_angle == pytest.approx(-2.0) and scan.end_angle == pytest.approx(2.0)
        assert scan.timestamp.seconds == 1 and scan.timestamp.nanos == 500_000_000
    front = np.array(topics["/laser_front/scan"][0][2].ranges)
    assert math.isnan(front[1]) and math.isinf(front[2]) and front[0] == 1.5
    transforms = {tf.child_frame_id: tf for _, _, tf in topics["/tf"]}
    assert transforms["base_link"].parent_frame_id == "map"
    assert (transforms["base_link"].translation.x, transforms["base_link"].translation.y) \
        == (1.0, 2.0)
    assert yaw_of(transforms["base_link"].rotation) == pytest.approx(math.pi / 2)
    assert transforms["laser_back"].parent_frame_id == "base_link"
    assert abs(yaw_of(transforms["laser_back"].rotation)) == pytest.approx(math.pi)
    [(_, _, pose)] = topics["/robot/pose"]
    assert pose.frame_id == "map" and pose.pose.position.y == 2.0


@settings(max_examples=30, deadline=None)
@given(robot_yaw=st.floats(-10, 10), laser_yaw=st.floats(-math.pi, math.pi),
       n=st.integers(2, 50))
def test_every_beam_keeps_its_map_direction(robot_yaw, laser_yaw, n):
    """Beam i of a LaserScan points at start + i * step in the laser frame; through the
    laser's and the robot's yaw that is the beam's map angle again."""
    local = np.linspace(-2.0, 2.0, n)
    angles = np.remainder(robot_yaw + laser_yaw + local + math.pi, math.tau) - math.pi
    scan = Scan(origins=np.zeros((n, 2)), angles=angles, ranges=np.ones(n),
                hits=np.ones(n, bool), sensor=np.zeros(n, int), max_range=4.0)
    buf = io.BytesIO()
    recorder = Recorder(buf, ("laser",), np.array([(0.0, 0.0, laser_yaw)]), RADIUS)
    recorder.scan(0.0, scan, (0.0, 0.0, robot_yaw))
    recorder.close()
    buf.seek(0)
    [(_, _, msg)] = read_mcap(buf)["/laser/scan"]
    back = msg.start_angle + np.arange(n) * (msg.end_angle - msg.start_angle) / (n - 1)
    error = np.remainder(back + laser_yaw + robot_yaw - angles + math.pi, math.tau) - math.pi
    assert np.max(np.abs(error)) < 1e-9


def test_bus_frames_go_to_a_channel_per_node_and_message():
    buf = io.BytesIO()
    recorder = Recorder(buf, LASERS, LASER_POSES, RADIUS)
    clock = iter([0.25, 0.5, 0.75])
    with open_transport("virtual", "rec-test") as host, \
            open_transport("virtual", "rec-test") as node:
        host.tap(recorder.can_frame, clock=lambda: next(clock))
        host.send(*encode("Set_Input_Vel", 1, vel=2.0, torque_ff=0.0))
        host.send(0x02 << 5 | 0x09, rtr=True, dlc=8)  # ask node 2 for encoder estimates
        node.send(*encode("Heartbeat", 2, axis_error=0, axis_state=8))
        assert host.recv(1.0) is not None
    recorder.close()
    buf.seek(0)
    topics = read_mcap(buf)
    [(t, name, vel)] = topics["/can/node1/Set_Input_Vel"]
    assert t == 0.25 and name == "vrmap.can.Set_Input_Vel" and vel.direction == "tx"
    assert vel.signals.vel == 2.0 and vel.id == 0x2D and vel.data == "0000004000000000"
    [(_, _, rtr)] = topics["/can/node2/Get_Encoder_Estimates"]
    assert rtr.rtr and rtr.dlc == 8 and not rtr.HasField("signals") and rtr.data == ""
    [(t, _, beat)] = topics["/can/node2/Heartbeat"]
    assert t == 0.75 and beat.direction == "rx" and beat.signals.axis_state == 8


def _decoded(topic_name: str, data: bytes):
    """A frame encoded by can_protobuf, decoded by mcap_protobuf from the schema alone."""
    from mcap.records import Schema

    name = topic_name.rpartition(".")[2]
    decoder = DecoderFactory().decoder_for("protobuf", Schema(
        id=1, name=topic_name, encoding="protobuf", data=can_schema(name)))
    return decoder(data)


@given(cmd=st.sampled_from(sorted(BY_CMD)), node=st.integers(0, 0x3F), rx=st.booleans(),
       payload=st.binary(min_size=0, max_size=8))
def test_can_frames_decode_from_their_schema_to_what_the_message_table_decodes(
        cmd, node, rx, payload):
    msg = BY_CMD[cmd]
    arbitration_id = can_id(node, cmd)
    topic, name, data = encode_frame(arbitration_id, payload, False, len(payload), rx)
    frame = _decoded(name, data)
    assert topic == f"/can/node{node}/{msg.name}" and name == f"vrmap.can.{msg.name}"
    assert (frame.id, frame.node, frame.message, frame.direction, frame.rtr, frame.dlc,
            frame.data) == (arbitration_id, node, msg.name, "rx" if rx else "tx", False,
                            len(payload), payload.hex())
    if not msg.fields:  # Estop, Enter_DFU_Mode
        assert "signals" not in frame.DESCRIPTOR.fields_by_name
        return
    try:
        want = decode(arbitration_id, payload)[2]
    except ValueError:  # a damaged frame: no signals
        assert not frame.HasField("signals")
        return
    got = {f.name: getattr(frame.signals, f.name) for f in msg.fields}
    assert got.keys() == want.keys()
    for key, value in want.items():
        assert got[key] == value or (math.isnan(got[key]) and math.isnan(value)), key


def test_an_rtr_frame_and_an_unknown_command_have_no_signals():
    topic, name, data = encode_frame(can_id(3, 0x09), b"", True, 8, False)
    frame = _decoded(name, data)
    assert frame.rtr and frame.dlc == 8 and not frame.HasField("signals")
    topic, name, data = encode_frame(can_id(3, 0x08), b"\x01\x02", False, 2, True)
    assert (topic, name) == ("/can/node3/cmd08", "vrmap.can.Frame")
    assert _decoded(name, data).data == "0102"


@pytest.fixture(scope="module")
def physics_lab(tmp_path_factory):
    out = tmp_path_factory.mktemp("lab")
    proc = vrmap("run", "--mismatch", "none", "--out", out)  # the ideal twin: scans on walls
    assert proc.returncode == 0, proc.stderr
    return out, json.loads((out / "result.json").read_text()), read_mcap(out / "run.mcap")


def test_physics_run_records_a_scan_per_visit_on_the_walls(physics_lab):
    out, result, topics = physics_lab
    world = load_world("lab")
    x0, y0, x1, y1 = world.bounds
    surfaces = shapely.union_all([shapely.box(x0, y0, x1, y1).exterior,
                                  *[o.boundary for o in world.obstacles]])
    poses = [(t, p.pose) for t, _, p in topics["/robot/pose"]]
    for k, link in enumerate(LASERS):
        scans = topics[f"/{link}/scan"]
        assert len(scans) == result["visited_nodes"]
        for t, _, scan in scans:
            pose = next(p for tp, p in poses if tp == t)  # the pose the scan was taken at
            yaw = yaw_of(pose.orientation)
            lx, ly, lyaw = LASER_POSES[k]
            origin = np.array([pose.position.x + lx * math.cos(yaw) - ly * math.sin(yaw),
                               pose.position.y + lx * math.sin(yaw) + ly * math.cos(yaw)])
            r = np.array(scan.ranges)
            a = yaw + lyaw + np.linspace(scan.start_angle, scan.end_angle, len(r))
            hit = np.isfinite(r)
            ends = origin + r[hit, None] * np.column_stack((np.cos(a[hit]), np.sin(a[hit])))
            distance = shapely.distance(shapely.points(ends), surfaces)
            assert len(r) == 667 and np.quantile(distance, 0.99) < 0.04, link


def test_physics_run_records_the_map_at_every_visit(physics_lab):
    _, result, topics = physics_lab
    updates = topics["/map"]
    assert len(updates) >= math.ceil(result["visited_nodes"] / 2)
    assert all(name == "foxglove.SceneUpdate" for _, name, _ in updates)
    last = {e.id: e for e in updates[-1][2].entities}
    assert len(last["cells"].triangles) == result["visited_nodes"]
    assert len(last["nodes/visited"].spheres) == result["visited_nodes"]
    assert len(last["nodes/unvisited"].spheres) == result["nodes"] - result["visited_nodes"]
    assert len(last["links"].lines[0].points) == 2 * result["links"]
    goal = last["goal"].cylinders[0].pose.position
    assert (goal.x, goal.y) == pytest.approx(tuple(result["goal"]))
    path = [(p.x, p.y) for p in last["path"].lines[0].points]
    assert len(path) == len(result["waypoints"]) - 1  # the last move reaches the goal after
    np.testing.assert_allclose(path, result["waypoints"][:-1], atol=0.03)


def test_physics_run_records_a_pose_for_every_move_and_the_wheels(physics_lab):
    _, result, topics = physics_lab
    poses = np.array([(p.pose.position.x, p.pose.position.y) for _, _, p in topics["/robot/pose"]])
    for target in result["waypoints"][1:]:
        assert np.min(np.hypot(*(poses - target).T)) < 0.03
    times = [t for t, _, _ in topics["/robot/pose"]]
    assert times == sorted(times) and 0 < times[-1] <= result["sim_time_s"] + 5
    odometry = topics["/robot/odometry"]
    wheels = topics["/wheels"]
    assert len(wheels) == len(odometry) > 1000
    odom = np.array([(p.pose.position.x, p.pose.position.y) for _, _, p in odometry])
    true = {t: (p.pose.position.x, p.pose.position.y) for t, _, p in topics["/robot/pose"]}
    drift = np.hypot(*(odom - np.array([true[t] for t, _, _ in odometry])).T)
    assert 0 < np.max(drift) < 0.1  # odometry is its own estimate, close to the truth
    estimate = np.array([(p.pose.position.x, p.pose.position.y)
                         for _, _, p in topics["/robot/estimate"]])
    assert len(estimate) == len(odometry)  # what the navigator believed, at every tick
    assert np.max(np.hypot(*(estimate - np.array([true[t] for t, _, _ in odometry])).T)) < 0.02
    cmd = np.array([w["commanded"] for _, _, w in wheels])
    meas = np.array([w["measured"] for _, _, w in wheels])
    assert cmd.shape[1] == 3 and np.max(np.abs(cmd)) > 3
    assert np.median(np.abs(cmd - meas)) < 0.5  # rad/s: the wheels follow their commands


def test_physics_run_records_every_can_frame_as_the_bus_log(physics_lab):
    out, _, topics = physics_lab
    recorded = Counter((round(t, 6), frame.id, frame.data, frame.rtr)
                       for topic, rows in topics.items() if topic.startswith("/can/")
                       for t, _, frame in rows)
    logged = Counter((round(m.timestamp, 6), m.arbitration_id, bytes(m.data).hex(),
                      m.is_remote_frame) for m in can.LogReader(str(out / "bus.log")))
    assert sum(logged.values()) > 10_000 and recorded == logged
    assert {"/can/node0/Heartbeat", "/can/node2/Set_Input_Vel",
            "/can/node1/Get_Encoder_Estimates"} <= set(topics)


def test_kinematic_trials_record_each_trial(tmp_path):
    proc = vrmap("trials", "--mode", "kinematic", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    visited_before = 0  # the map carries over: a trial scans only the nodes new to it
    for i in (1, 2, 3):
        result = json.loads((tmp_path / f"trial-{i}" / "result.json").read_text())
        topics = read_mcap(tmp_path / f"trial-{i}" / "run.mcap")
        assert not any(t.startswith("/can/") for t in topics)  # no bus in kinematic mode
        scans = len(topics.get("/laser_front/scan", []))
        assert scans == result["visited_nodes"] - visited_before  # trial 3 plans only: 0
        visited_before = result["visited_nodes"]
        assert len(topics["/robot/pose"]) >= result["moves"] + 1
        assert len(topics["/map"]) >= result["moves"]


def test_drive_records_plan_pose_wheels_and_bus(tmp_path):
    proc = vrmap("drive", "--pattern", "line", "--size", "0.5", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    topics = read_mcap(tmp_path / "run.mcap")
    rows = (tmp_path / "drive.csv").read_text().strip().splitlines()[1:]
    assert len(topics["/robot/planned"]) == len(topics["/wheels"]) == len(rows)
    end = topics["/robot/planned"][-1][2].pose.position
    assert (end.x, end.y) == pytest.approx((0.5, 0.0), abs=1e-4)  # from where it stood
    frames = sum(len(r) for topic, r in topics.items() if topic.startswith("/can/"))
    assert frames == len((tmp_path / "bus.log").read_text().splitlines())
    t_planned = [t for t, _, _ in topics["/robot/planned"]]
    t_can = [t for topic, r in topics.items() if topic.startswith("/can/") for t, _, _ in r]
    assert min(t_can) < t_planned[0] < t_planned[-1] <= max(t_can)  # one clock for both


def test_a_run_that_fails_to_start_leaves_no_recording(tmp_path):
    proc = vrmap("run", "--mode", "kinematic", "--fault", "loss=0.1", "--out", tmp_path)
    assert proc.returncode == 2 and "--fault" in proc.stderr
    assert not list(tmp_path.glob("*.mcap")) and not list(tmp_path.glob(".*"))


def test_recording_changes_nothing_but_the_time(tmp_path):
    """The loop without bus.log and run.mcap (benchmarks.sim's unrecorded case) drives the
    same run, and writes neither."""
    from vrmap.app.cli import build_parser
    from vrmap.app.commands.common import drive_trial
    from vrmap.app.commands.run import trial_from

    results = []
    for record in (True, False):
        trial = trial_from(build_parser().parse_args(["run", "--max-moves", "3"]))
        out = tmp_path / str(record)
        result = drive_trial(trial.world, trial.gmap, trial.start, trial.goal, trial.options,
                             trial.settings, out, record=record)
        assert (out / "run.mcap").exists() == (out / "bus.log").exists() == record
        results.append(result.to_dict())
    for r in results:
        for timing in ("wall_time_s", "decision_ms", "timing"):
            r.pop(timing)
    assert results[0] == results[1] and results[0]["moves"] == 3
