"""Faults through the whole command line: the robot stops, the program does not crash, the
map built so far is saved (issue 7)."""

import json

import cantools
import pytest

from tests.test_cli import ROOT, vrmap
from vrmap import mapfile

DBC = cantools.database.load_file(ROOT / "firmware_proto" / "odrive_cansimple.dbc")


def frames(log):
    """(t, node, message name, decoded values) of every data frame in a candump log."""
    for line in log.read_text().splitlines():
        stamp, _, frame = line.split()[:3]
        fid, _, data = frame.partition("#")
        if data.startswith("R"):
            continue
        msg = DBC.get_message_by_frame_id(int(fid, 16))
        yield (float(stamp.strip("()")), int(fid, 16) >> 5, msg.name.split("_", 1)[1],
               msg.decode(bytes.fromhex(data), decode_choices=False))


def run_with(fault, out):
    """Run the lab with `fault`: the run ends `fault`, and the console line gives the same
    cause as result.json."""
    proc = vrmap("run", "--fault", fault, "--out", out)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "fault"
    assert proc.stdout.startswith(f"fault: {result['message']}; "), proc.stdout
    gmap = mapfile.load(out / "map.json")  # the map built so far, complete
    assert gmap.visited[: gmap.n].sum() >= 1
    return result, list(frames(out / "bus.log"))


def test_a_silent_controller_stops_every_wheel_within_three_heartbeats(tmp_path):
    result, log = run_with("silent=1@6", tmp_path)
    assert "node 1" in result["message"] and "silent" in result["message"]
    last_heard = max(t for t, node, name, _ in log
                     if node == 1 and name in ("Heartbeat", "Get_Encoder_Estimates"))
    idle = min(t for t, node, name, v in log if name == "Set_Axis_State" and t > last_heard
               and v["requested_state"] == 1)
    # the first zero setpoint comes within three heartbeat periods (+ one tick) of the last
    # frame heard, and from then on every setpoint is zero
    setpoints = [(t, v["vel"]) for t, node, name, v in log
                 if name == "Set_Input_Vel" and t > last_heard]
    first_zero = min(t for t, vel in setpoints if vel == 0.0)
    assert first_zero - last_heard <= 3 * 0.1 + 0.02
    assert all(vel == 0.0 for t, vel in setpoints if t >= first_zero)
    assert {node for t, node, name, v in log if name == "Set_Axis_State" and t >= idle
            and v["requested_state"] == 1} == {0, 1, 2}


@pytest.mark.parametrize("fault, words", [
    ("busoff=6", ["bus off"]),
    ("axis_error=2@6", ["node 2", "MOTOR_OVER_TEMP"]),
    # silent while it boots (0.5 s), then back in IDLE: the silence is what is seen first
    ("reboot=0@6", ["node 0", "silent"]),
])
def test_bus_off_axis_errors_and_reboots_end_the_run_as_fault(tmp_path, fault, words):
    result, _ = run_with(fault, tmp_path)
    for w in words:
        assert w in result["message"], result["message"]


def test_bad_fault_specs_are_bad_input(tmp_path):
    for spec, word in (("lose=0.1", "lose"), ("silent=7@1", "node id 7"),
                       ("loss=2", "loss")):
        proc = vrmap("run", "--fault", spec, "--out", tmp_path)
        assert proc.returncode == 2 and word in proc.stderr and "Traceback" not in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
