"""The `vrmap` command line as a user meets it: outputs, exit codes, one-line errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def vrmap(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "vrmap", *map(str, args)], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=600, env=env)


def assert_bad_input(proc, *words):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_run_kinematic_reaches_the_lab_goal_and_writes_everything(tmp_path):
    proc = vrmap("run", "--mode", "kinematic", "--out", tmp_path / "out", "--save-map",
                 tmp_path / "saved.json")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    for name in ("result.json", "map.json", "run.png", "bus.log"):
        assert (out / name).exists(), name
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "reached" and result["world"] == "lab"
    assert result["waypoints"][-1] == result["goal"]
    assert result["timing"]["engine_s"] == 0 and result["timing"]["rays_s"] > 0
    assert set(result["params"]) == {"rmin", "rmax", "rth", "rho", "depth", "max_moves", "m"}
    assert "reached" in proc.stdout and "moves" in proc.stdout
    assert (tmp_path / "saved.json").exists()
    assert not list(out.glob(".*partial"))


def test_default_run_is_physics_over_virtual_can_with_a_decodable_bus_log(tmp_path):
    import cantools

    proc = vrmap("run", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["status"] == "reached" and result["sim_time_s"] > 10
    timing = result["timing"]
    assert timing["wall_s"] == result["wall_time_s"]
    assert timing["engine_s"] > 0 and timing["rays_s"] > 0 and timing["planning_s"] > 0
    assert timing["other_s"] == pytest.approx(timing["wall_s"] - timing["engine_s"]
                                              - timing["rays_s"] - timing["planning_s"])
    assert 0 < timing["matching_s"] < timing["other_s"]  # localised on scans: `typical`
    db = cantools.database.load_file(ROOT / "firmware_proto" / "odrive_cansimple.dbc")
    states, setpoints = set(), 0
    for line in (tmp_path / "bus.log").read_text().splitlines():
        frame_id, _, data = line.split()[2].partition("#")
        if data.startswith("R"):
            continue
        decoded = db.decode_message(int(frame_id, 16), bytes.fromhex(data))
        name = db.get_message_by_frame_id(int(frame_id, 16)).name
        if name.endswith("Heartbeat"):
            states.add(str(decoded["axis_state"]))
        if name.endswith("Set_Input_Vel") and abs(decoded["vel"]) > 0.1:
            setpoints += 1
    assert "CLOSED_LOOP_CONTROL" in states and setpoints > 100


def test_same_seed_same_result_apart_from_timing(tmp_path):
    docs = []
    for k in range(2):
        assert vrmap("run", "--mode", "kinematic", "--seed", 7, "--out", tmp_path / str(k)
                     ).returncode == 0
        doc = json.loads((tmp_path / str(k) / "result.json").read_text())
        for timing in ("decision_ms", "wall_time_s", "timing"):
            doc.pop(timing)
        docs.append(doc)
    assert docs[0] == docs[1]


def test_a_saved_map_grows_on_the_next_run_and_is_not_re_expanded(tmp_path):
    first = tmp_path / "a.json"
    assert vrmap("run", "--mode", "kinematic", "--out", tmp_path / "1", "--save-map", first
                 ).returncode == 0
    before = json.loads(first.read_text())
    proc = vrmap("run", "--mode", "kinematic", "--map", first, "--start", "5.5,0.5",
                 "--goal", "0.45,0.45", "--out", tmp_path / "2", "--save-map", first)
    assert proc.returncode == 0, proc.stderr
    after = json.loads(first.read_text())
    assert len(after["nodes"]) >= len(before["nodes"])
    for old, new in zip(before["nodes"], after["nodes"], strict=False):
        if old["visited"]:
            assert new["cell"] == old["cell"]  # a visited node is never rebuilt


def test_animate_writes_a_gif(tmp_path):
    assert vrmap("run", "--mode", "kinematic", "--animate", "--out", tmp_path).returncode == 0
    assert (tmp_path / "run.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "broken.json").write_text('{"format": "vrmap-world/1", "bounds": [0, 0, 6')
    (d / "notes.txt").write_text("hello")
    (d / "badmap.json").write_text('{"format": "vrmap-map/1", "params": {}, "nodes": 3}')
    return d


@pytest.mark.parametrize("args, words", [
    (["--world", "nowhere.json"], ["--world", "nowhere.json"]),
    (["--world", "{d}/broken.json"], ["--world", "broken.json", "line"]),
    (["--world", "{d}/notes.txt"], ["--world", "notes.txt", "format"]),
    (["--start", "7,1"], ["--start", "outside the bounds"]),
    (["--start", "2.5,1.1"], ["--start", "inside an obstacle"]),
    (["--goal", "3.6,1.5"], ["--goal", "inside an obstacle"]),
    (["--start", "north"], ["--start", "X,Y"]),
    (["--start", "-1,1"], ["--start", "(-1, 1) is outside the bounds"]),
    (["--goal", "-0.5,-2"], ["--goal", "(-0.5, -2) is outside the bounds"]),
    (["--rmin", "0"], ["--rmin", "> 0"]),
    (["--rmin", "5"], ["--rmin", "rmax"]),
    (["--rth", "-0.1"], ["--rth", ">= 0"]),
    (["--depth", "-1"], ["--depth", ">= 0"]),
    (["--bus", "carrier-pigeon"], ["--bus", "carrier-pigeon"]),
    (["--bus", "serial", "--channel", "/dev/does-not-exist"], ["--lidar", "/dev/does-not-exist"]),
    (["--map", "{d}/badmap.json"], ["--map", "badmap.json", "nodes"]),
    (["--mode", "teleport"], ["--mode"]),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, bad_files, args, words):
    out = tmp_path / "out"
    proc = vrmap("run", *[a.format(d=bad_files) for a in args], "--out", out)
    assert_bad_input(proc, *words)
    assert not out.exists() or not any(out.iterdir())


def test_a_negative_coordinate_parses_and_is_judged_against_the_bounds(tmp_path):
    world = tmp_path / "centred.json"
    world.write_text(json.dumps({"format": "vrmap-world/1", "name": "centred",
                                 "bounds": [-2, -2, 2, 2], "obstacles": []}))
    proc = vrmap("run", "--world", world, "--mode", "kinematic", "--start", "-1,-1.5",
                 "--goal", "1.2,1", "--out", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["start"] == pytest.approx([-1.0, -1.5], abs=1e-5)
    assert result["status"] == "reached"


@pytest.fixture
def empty_map(tmp_path):
    from vrmap import mapfile
    from vrmap.graphmap import GraphMap
    from vrmap.params import Params

    path = tmp_path / "empty.json"
    mapfile.save(GraphMap(Params()), path)
    return path


@pytest.mark.parametrize("args, words", [
    (["run", "--out", "{file}"], ["--out", "is a file"]),
    (["run", "--out", "/proc/nope"], ["--out", "/proc/nope"]),
    (["run", "--mode", "kinematic", "--save-map", "{tmp}/nowhere/map.json", "--out",
      "{tmp}/out"], ["--save-map", "nowhere", "does not exist"]),
    (["run", "--save-map", "{tmp}", "--out", "{tmp}/out"], ["--save-map", "is a directory"]),
    (["trials", "--out", "{file}"], ["--out", "is a file"]),
    (["sweep", "--out", "{file}"], ["--out", "is a file"]),
    (["drive", "--pattern", "line", "--out", "/proc/nope"], ["--out", "/proc/nope"]),
    (["show", "{map}", "--out", "{tmp}/nowhere/map.png"], ["--out", "nowhere"]),
    (["show", "{map}", "--geojson", "{tmp}/nowhere/map.geojson"], ["--geojson", "nowhere"]),
])
def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path, empty_map,
                                                                      args, words):
    file = tmp_path / "a-file"
    file.write_text("kept")
    before = sorted(tmp_path.iterdir())
    proc = vrmap(*[a.format(file=file, tmp=tmp_path, map=empty_map) for a in args])
    assert_bad_input(proc, *words)
    assert sorted(tmp_path.iterdir()) == before  # no run, no picture, no directory
    assert file.read_text() == "kept"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an X11 window on Linux")
@pytest.mark.parametrize("display, words", [(None, ["DISPLAY is not set"]),
                                            (":4242", ["cannot connect", "DISPLAY=:4242"])])
def test_gui_without_a_display_is_refused_before_pybullet_starts(tmp_path, display, words):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    if display:
        env["DISPLAY"] = display
    for command in ("run", "trials"):
        proc = vrmap(command, "--gui", "--out", tmp_path / "out", env=env)
        assert_bad_input(proc, "--gui", *words)
        assert "pybullet" not in proc.stdout.lower()
    assert not (tmp_path / "out").exists()


def test_show_and_check(tmp_path, bad_files):
    assert vrmap("run", "--mode", "kinematic", "--out", tmp_path).returncode == 0
    proc = vrmap("show", tmp_path / "map.json", "--out", tmp_path / "shown.png", "--geojson",
                 tmp_path / "map.geojson")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "shown.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "map.geojson").read_text())["type"] == "FeatureCollection"
    ok = vrmap("check", tmp_path / "map.json")
    assert ok.returncode == 0 and "ok" in ok.stdout
    assert vrmap("check", "robot/worlds/lab.json").returncode == 0
    assert_bad_input(vrmap("check", bad_files / "badmap.json"), "badmap.json", "nodes")
    assert_bad_input(vrmap("check", bad_files / "broken.json"), "broken.json")


def world_with(path, **points):
    doc = {"format": "vrmap-world/1", "name": "box-room", "bounds": [0, 0, 4, 3],
           "obstacles": [[[1.5, 1], [2.5, 1], [2.5, 2], [1.5, 2]]],
           "start": [0.5, 0.5], "goal": [3.5, 2.5]}
    doc.update(points)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("points, words", [
    ({"goal": [2, 1.5]}, ["goal", "(2, 1.5) is inside an obstacle"]),
    ({"start": [1.4, 1.5]}, ["start", "(1.4, 1.5)", "within rho"]),
    ({"start": [0.1, 0.5]}, ["start", "(0.1, 0.5)"]),
    ({"trials": [{"start": [0.5, 0.5], "goal": [3.5, 0.5]},
                 {"start": [0.5, 2.5], "goal": [2.0, 1.2]}]}, ["trials[1].goal", "(2, 1.2)"]),
])
def test_check_judges_a_worlds_own_start_goal_and_trials(tmp_path, points, words):
    world = world_with(tmp_path / "room.json", **points)
    assert_bad_input(vrmap("check", world), "room.json", *words)


def test_check_passes_a_world_whose_points_are_free(tmp_path):
    proc = vrmap("check", world_with(tmp_path / "room.json"))
    assert proc.returncode == 0, proc.stderr
    assert "ok" in proc.stdout and "2 start/goal points free for rho = 0.32 m" in proc.stdout


def test_trials_take_the_short_way_on_the_third(tmp_path):
    proc = vrmap("trials", "--out", tmp_path)  # the default: physics over virtual CAN
    assert proc.returncode == 0, proc.stderr
    res = [json.loads((tmp_path / f"trial-{i}" / "result.json").read_text()) for i in (1, 2, 3)]
    assert all(r["status"] == "reached" for r in res)
    assert res[2]["params"]["depth"] == 5
    assert res[2]["path_length_m"] < res[0]["path_length_m"]
    sys.path.insert(0, str(ROOT))
    from robot.world_files import load_world

    shortest, _ = load_world("lab").shortest_path(res[0]["start"], res[0]["goal"],
                                                 res[0]["params"]["rho"])
    assert res[2]["path_length_m"] <= 1.15 * shortest
    assert "| 3 |" in (tmp_path / "trials.md").read_text()


def test_sweep_writes_csv_and_markdown(tmp_path):
    proc = vrmap("sweep", "--case", "1-2", "1-5", "--trials", 3, "--workers", 1,
                 "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert rows[0] == "case,trials,successes,failed,success_rate,mean_moves"
    assert [r.split(",")[0] for r in rows[1:]] == ["1-2", "1-5"]
    assert "paper success" in (tmp_path / "sweep.md").read_text()
    assert_bad_input(vrmap("sweep", "--case", "9-9", "--out", tmp_path), "--case", "9-9")


@pytest.mark.parametrize("args, words", [
    (["--workers", "0"], ["--workers", ">= 1", "got 0"]),
    (["--workers", "-2"], ["--workers", "got -2"]),
    (["--trials", "0"], ["--trials", ">= 1"]),
    (["--case", "1-2", "2-9"], ["--case", "'2-9'"]),
])
def test_sweep_bad_input(tmp_path, args, words):
    assert_bad_input(vrmap("sweep", *args, "--out", tmp_path / "out"), *words)
    assert not (tmp_path / "out").exists()
