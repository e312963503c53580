"""The simulated robot differs from its description (issue 25 item 1): --mismatch specs, their
seeded draws and what result.json records of them, the encoder estimates in whole counts,
and a simulated robot that really drives and scans differently from its URDF."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from firmware_proto.controller import encoder_quantised
from robot import patterns
from robot.assembly import BaseOptions
from robot.description import load_robot
from robot.kinematics import OmniKinematics
from robot.mismatch import (
    PRESETS,
    MismatchSpec,
    MismatchSpecError,
    draw,
    mismatch_for,
    parse_mismatch_spec,
)
from robot.pattern_drive import drive, summarize
from robot.sim import Simulator
from robot.sim_lidar import SimLidar
from robot.world_files import load_world
from vrmap.app.cli import main
from vrmap.app.commands.studyfile import load_study
from vrmap.errors import FileFormatError, SettingError

ROBOT = load_robot()


# --- parsing ---------------------------------------------------------------------------

def test_every_key_is_parsed():
    spec = parse_mismatch_spec("radius=0.01, position=0.002,slip=0.003,cpr=16384,lidar_yaw=0.01")
    assert spec == MismatchSpec(radius=0.01, position=0.002, slip=0.003, cpr=16384,
                                lidar_yaw=0.01)
    assert isinstance(spec.cpr, int)
    assert parse_mismatch_spec(spec.text) == spec


def test_presets_and_overrides():
    assert parse_mismatch_spec("none") == parse_mismatch_spec(None) == parse_mismatch_spec("")
    assert not parse_mismatch_spec("none").active
    typical = parse_mismatch_spec("typical")
    assert typical == PRESETS["typical"] and typical.active and typical.cpr == 16384
    assert parse_mismatch_spec("typical,radius=0.03").radius == 0.03
    assert parse_mismatch_spec("typical,radius=0.03").cpr == typical.cpr


@pytest.mark.parametrize("text, words", [
    ("wheel=1", ["unknown key 'wheel'"]),
    ("radius=-0.01", ["radius", ">= 0"]),
    ("position=-1", ["position", ">= 0"]),
    ("radius=abc", ["radius", "'abc' is not a number"]),
    ("cpr=0", ["cpr", ">= 1"]),
    ("cpr=100.5", ["cpr", "whole number"]),
    ("lidar_yaw=nan", ["lidar_yaw", "finite"]),
    ("radius=0.5", ["radius", "below 0.5"]),
    ("radius", ["radius needs a value"]),
    ("cpr=8192,cpr=16384", ["cpr given twice"]),
])
def test_a_bad_spec_raises_one_line_naming_the_key(text, words):
    with pytest.raises(MismatchSpecError) as refused:
        parse_mismatch_spec(text)
    assert refused.value.setting == "mismatch"
    assert "\n" not in str(refused.value) and all(w in str(refused.value) for w in words)


@pytest.mark.parametrize("command", ["run", "trials", "drive", "serve"])
@pytest.mark.parametrize("spec, words", [
    ("foo=1", ["unknown key 'foo'"]),
    ("radius=-0.02", ["radius", ">= 0"]),
    ("cpr=many", ["cpr", "not a number"]),
    ("cpr=0", ["cpr", ">= 1"]),
])
def test_a_bad_mismatch_exits_2_with_one_line_naming_the_option(capsys, tmp_path, command,
                                                                spec, words):
    extra = ["--pattern", "line"] if command == "drive" else []
    assert main([command, *extra, "--mismatch", spec, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"vrmap {command}: --mismatch: "), err
    assert all(w in err[0] for w in words), err


def test_sweep_refuses_a_bad_mismatch_before_any_trial(capsys, tmp_path):
    assert main(["sweep", "--case", "1-2", "--trials", "1", "--mismatch", "cpr=0",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--mismatch" in err[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv", [["run", "--mode", "kinematic"], ["run", "--mode", "planar"],
                                  ["sweep", "--case", "1-2", "--trials", "1"]])
def test_a_mismatch_without_wheels_is_refused_in_one_line(capsys, tmp_path, argv):
    assert main([*argv, "--mismatch", "lidar_yaw=0.01", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--mismatch" in err[0] and "no wheels" in err[0], err


def test_a_real_base_refuses_a_mismatch():
    with pytest.raises(SettingError) as refused:
        BaseOptions(bus="socketcan", channel="vcan0", mismatch="radius=0.01")
    assert refused.value.setting == "mismatch"
    assert BaseOptions(bus="socketcan", channel="vcan0", mismatch="none").drawn is None


def test_a_study_file_takes_a_mismatch(tmp_path):
    body = 'pairs = 1\nworlds = ["lab"]\n'
    (tmp_path / "s.toml").write_text('mode = "physics"\nmismatch = "radius=0.01"\n' + body)
    study = load_study(str(tmp_path / "s.toml"))
    assert study.mismatch == "radius=0.01"
    assert {t.settings["mismatch"] for t in study.trials()} == {"radius=0.01"}
    assert load_study(str(_write(tmp_path, body))).mismatch == "none"
    for text, words in (('mode = "physics"\nmismatch = "cpr=0"\n', ["mismatch", "cpr"]),
                        ('mismatch = "radius=0.01"\n', ["mismatch", "no wheels"])):
        with pytest.raises(FileFormatError) as refused:
            load_study(str(_write(tmp_path, text + body)))
        assert all(w in str(refused.value) for w in words), refused.value


def _write(home: Path, text: str) -> Path:
    (home / "t.toml").write_text(text)
    return home / "t.toml"


# --- the draws -------------------------------------------------------------------------

ALL = parse_mismatch_spec("radius=0.02,position=0.003,slip=0.01,cpr=4096,lidar_yaw=0.05")


def test_the_same_seed_draws_the_same_and_another_seed_another():
    one, again, other = draw(ALL, ROBOT, 7), draw(ALL, ROBOT, 7), draw(ALL, ROBOT, 8)
    assert one.to_dict() == again.to_dict()
    assert one.wheels != other.wheels and one.scanner_yaws != other.scanner_yaws


def test_the_draws_stay_within_their_bounds():
    for seed in range(20):
        m = draw(ALL, ROBOT, seed)
        for w, u in zip(m.wheels, ROBOT.wheels, strict=True):
            assert abs(w.radius / u.radius - 1) <= ALL.radius
            assert 0 <= w.slip <= ALL.slip
            assert math.dist(w.position[:2], u.position[:2]) <= ALL.position
            assert w.position[2] == u.position[2]
        assert np.all(np.abs(m.yaw_errors()) <= ALL.lidar_yaw)
        assert m.cpr == 4096


def test_each_quantity_has_a_stream_of_its_own():
    radii = [w.radius for w in draw(parse_mismatch_spec("radius=0.02"), ROBOT, 3).wheels]
    assert [w.radius for w in draw(ALL, ROBOT, 3).wheels] == radii


def test_none_draws_nothing_and_the_simulated_robot_is_its_description():
    assert mismatch_for("none", ROBOT, 0) is None
    assert BaseOptions(mismatch="none").drawn is None
    only_cpr = mismatch_for("cpr=16384", ROBOT, 0)
    assert only_cpr.robot == ROBOT


def test_the_mismatched_wheels_stand_on_the_urdfs_floor():
    m = draw(parse_mismatch_spec("radius=0.03,slip=0.02"), ROBOT, 1)
    body = m.robot
    assert body.floor_height == pytest.approx(ROBOT.floor_height, abs=1e-12)
    for w, u, d in zip(body.wheels, ROBOT.wheels, m.wheels, strict=True):
        assert w.position[2] - w.radius == pytest.approx(u.position[2] - u.radius, abs=1e-12)
        assert w.radius == pytest.approx(d.radius * (1 - d.slip))


def test_what_was_drawn_is_reported():
    doc = draw(ALL, ROBOT, 5).to_dict()
    assert doc["spec"] == ALL.text and doc["seed"] == 5 and doc["cpr"] == 4096
    assert [w["joint"] for w in doc["wheels"]] == [w.joint for w in ROBOT.wheels]
    assert [s["link"] for s in doc["scanners"]] == [s.link for s in ROBOT.scanners]
    assert json.loads(json.dumps(doc)) == doc
    again = draw(parse_mismatch_spec(doc["spec"]), ROBOT, doc["seed"]).to_dict()
    assert again == doc  # the spec and seed recorded repeat the run's robot


# --- the encoder in whole counts --------------------------------------------------------

def test_encoder_estimates_are_whole_counts():
    assert encoder_quantised(0.3, 4) == 0.25
    assert encoder_quantised(-0.3, 4) == -0.5
    assert encoder_quantised(1.0 + 0.9 / 16384, 16384) == 1.0
    assert encoder_quantised(0.3, 0) == 0.3  # exact
    assert encoder_quantised(0.3, 4, nearest=True) == 0.25
    assert encoder_quantised(0.4, 4, nearest=True) == 0.5
    grid = np.linspace(-3, 3, 1001)
    errors = [x - encoder_quantised(x, 16384) for x in grid]
    assert min(errors) >= 0 and max(errors) < 1 / 16384


def test_a_controller_with_a_cpr_reports_whole_counts():
    from tests.test_controller import Rig

    rig = Rig(encoder_cpr=8)
    rig.motor._pos, rig.motor._vel = 0.3 * math.tau, 0.7 * math.tau  # 2.4 counts, 5.6 counts/s
    assert rig.ctrl.pos_estimate == 0.25
    try:
        rig.run(1 / 240)  # the first cyclic estimates go out before the motor moves
    finally:
        rig.host.close()
        rig.ctrl.transport.close()
    sent = [v for _, name, v in rig.received if name == "Get_Encoder_Estimates"]
    assert sent[0]["pos"] == 0.25 and sent[0]["vel"] == 0.75


# --- the simulated robot is not its URDF --------------------------------------------------

def _line(mismatch: str):
    options = BaseOptions(mode="physics", mismatch=mismatch)
    kinematics = OmniKinematics.from_robot(ROBOT)
    pattern = patterns.build("line", size=1.0, speed=0.3)
    return summarize(drive(pattern, kinematics, options))


def test_a_robot_with_wheels_3_percent_off_strays_from_its_odometry():
    ideal, off = _line("none"), _line("radius=0.03")
    assert ideal.odometry_deviation < 0.01
    assert off.odometry_deviation > 0.02  # 1 m on wheels up to 3 % off: centimetres
    # fed back its odometry, as a real base is, the robot really ends off the line by
    # about what odometry missed
    assert off.final_error > 0.02
    assert off.final_error == pytest.approx(off.odometry_deviation, abs=0.01)


def test_a_turned_scanner_shows_the_world_turned():
    world = load_world("lab")
    m = draw(parse_mismatch_spec("lidar_yaw=0.05"), ROBOT, 2)
    sims = [Simulator(world, robot=ROBOT, mismatch=m),  # the scanners turned on their mounts
            Simulator(world, robot=m.robot)]  # a robot described as mounted turned
    try:
        turned, described = (SimLidar(s, sigma=0.0, dropout=0.0).scan() for s in sims)
    finally:
        for s in sims:
            s.close()
    same = np.isfinite(turned.ranges) & np.isfinite(described.ranges)
    assert np.array_equal(turned.ranges[same], described.ranges[same])
    turn = np.remainder(described.angles - turned.angles + math.pi, math.tau) - math.pi
    assert np.allclose(turn, m.yaw_errors()[turned.sensor])
    assert np.any(m.yaw_errors() != 0)


def test_a_mismatched_physics_run_records_what_was_drawn(tmp_path):
    out = tmp_path / "out"
    main(["run", "--mismatch", "radius=0.01,cpr=16384", "--seed", "3", "--max-moves", "2",
          "--out", str(out)])
    doc = json.loads((out / "result.json").read_text())
    assert doc["mismatch"] == draw(parse_mismatch_spec("radius=0.01,cpr=16384"), ROBOT,
                                   3).to_dict()


def test_mismatch_none_gives_the_ideal_twin_byte_for_byte(tmp_path):
    """`none` and a spec that draws nothing build the URDF's own robot (nothing recorded);
    without --mismatch, `vrmap run` simulates `typical` and says what it drew."""
    docs = []
    for name, extra in (("none", ["--mismatch", "none"]), ("zero", ["--mismatch", "radius=0"]),
                        ("default", [])):
        assert main(["run", "--max-moves", "4", *extra, "--out", str(tmp_path / name)]) in (0, 1)
        doc = json.loads((tmp_path / name / "result.json").read_text())
        for timing in ("wall_time_s", "decision_ms", "timing"):
            doc.pop(timing)
        docs.append(doc)
    assert json.dumps(docs[0]) == json.dumps(docs[1]) and "mismatch" not in docs[0]
    assert docs[2]["mismatch"]["spec"] == parse_mismatch_spec("typical").text


