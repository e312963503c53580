"""`vrmap drive`: a test pattern through trajectory -> kinematics -> driver -> bus -> wheels.

In physics simulation (virtual bus, or serial over a pty pair) by default; on a real base
for any other bus. Writes drive.csv, drive.png, run.mcap, drive.json (and bus.log in
simulation, calibration.json with --calibrate) and prints the figures of the run. Every
pattern is driven on the robot's odometry and judged by the truth where there is one;
umbmark is reported by `robot.umbmark`.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from robot import patterns, umbmark
from robot.assembly import BaseOptions
from robot.calibration import calibrate
from robot.calibration_file import Calibration
from robot.kinematics import OmniKinematics
from robot.pattern_drive import (
    ROOM_MARGIN,
    DriveRecord,
    Tick,
    drive,
    empty_room,
    speed_limit,
    summarize,
    turn_radius,
)
from robot.world import World
from vrmap.app.commands.common import options_from, output_dir, recording
from vrmap.app.commands.driveplot import save_drive_figure
from vrmap.app.live import Address
from vrmap.app.recording import Recorder
from vrmap.atomic import atomic_path, write_json
from vrmap.errors import DriveError, SettingError


def columns(record: DriveRecord) -> dict[str, np.ndarray | None]:
    """drive.csv's columns, in order (docs/files.md, "drive.csv"); None: empty (no true pose)."""
    table: dict[str, np.ndarray | None] = {"t": record.t, "segment": record.segment}
    table.update(_pose_columns("ref", record.reference))
    table.update(zip(("cmd_vx", "cmd_vy", "cmd_wz"), record.twist.T, strict=True))
    for prefix, wheels in (("cmd", record.commanded), ("vel", record.velocity),
                           ("pos", record.position)):
        table.update({f"{prefix}_w{i}": column for i, column in enumerate(wheels.T)})
    table.update(_pose_columns("odom", record.odometry))
    table.update(_pose_columns("true", record.truth))
    table["saturated"] = record.saturated.astype(int)
    return table


def _pose_columns(prefix: str, poses: np.ndarray | None) -> dict[str, np.ndarray | None]:
    names = (f"{prefix}_x", f"{prefix}_y", f"{prefix}_yaw")
    return dict.fromkeys(names) if poses is None else dict(zip(names, poses.T, strict=True))


def write_csv(path: Path, record: DriveRecord) -> None:
    """drive.csv, complete or not there at all."""
    table = columns(record)
    cells = [[""] * len(record.t) if c is None else [f"{v:.9g}" for v in c]
             for c in table.values()]
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(table)
        writer.writerows(zip(*cells, strict=True))


def _check(args, options: BaseOptions, kinematics: OmniKinematics) -> None:
    """Raise SettingError for bad option values and combinations (the measured return
    errors: `measured_return`)."""
    for name in ("size", "speed", "measured_dx", "measured_dtheta"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise SettingError(f"must be a positive number, got {value:g}", setting=name)
    limit = speed_limit(kinematics)
    if args.speed > limit:
        raise SettingError(f"{args.speed:g} m/s is above the robot's limit {limit:.2f} m/s "
                           f"(wheel speed limit {kinematics.geometry.max_speed:g} rad/s, "
                           f"{options.description.source})", setting="speed")
    measured = [n for n in ("measured_dx", "measured_dtheta") if getattr(args, n) is not None]
    if measured and not args.calibrate:
        raise SettingError("only with calibration", setting=measured[0])
    real_base = options.kind == "hardware"
    if measured and not real_base:
        raise SettingError("the simulator measures the true motion itself; give it only on "
                           "a real base", setting=measured[0])
    if real_base and args.calibrate and len(measured) < 2:
        raise SettingError("on a real base give the measured line length (m) and spin angle "
                           "(rad) too", setting="calibrate")
    if args.measured_return is not None and args.pattern != "umbmark":
        raise SettingError("only with --pattern umbmark", setting="measured_return")
    if args.measured_return is not None and not real_base:
        raise SettingError("the simulator measures the return errors itself; give them only "
                           "on a real base", setting="measured_return")
    if real_base and args.pattern == "umbmark" and args.measured_return is None:
        raise SettingError("on a real base give the measured return errors too "
                           "(--measured-return CW_X,CW_Y,CCW_X,CCW_Y)", setting="pattern")


def measured_return(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """--measured-return CW_X,CW_Y,CCW_X,CCW_Y (m) as ((cw x, y), (ccw x, y)). Raises
    SettingError (setting "measured_return")."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or not all(map(math.isfinite, values)):
        raise SettingError(f"expected CW_X,CW_Y,CCW_X,CCW_Y in m, got {text!r}",
                           setting="measured_return", value=text)
    return (values[0], values[1]), (values[2], values[3])


def _drive(options: BaseOptions, pattern: patterns.Pattern, kinematics: OmniKinematics,
           out: Path, live_at: Address | None = None) -> DriveRecord:
    """Drive the pattern on odometry; the bus into out/bus.log and, with each control
    tick, into out/run.mcap (the simulated room too, where there is one), served at
    `live_at` (`--live`) as it drives."""
    with recording(out, options.description, live_at) as (log, recorder):
        room = empty_room(pattern.reach() + ROOM_MARGIN)
        return drive(pattern, kinematics, options, bus_log=log, bus_tap=recorder.can_frame,
                     on_tick=drive_tap(recorder, room))


def drive_tap(recorder: Recorder, room: World) -> Callable[[float, Tick], None]:
    """A `drive` tap: each control tick's planned, measured and odometry pose and its
    commanded and measured wheel speeds into `recorder`, on the rig's clock t (s); the
    simulated `room` at the first tick, where there is a true pose."""
    first = True

    def tick(t: float, row: Tick) -> None:
        nonlocal first
        if first and row.truth is not None:
            recorder.world(t, room.bounds, room.obstacles)
        first = False
        recorder.planned(t, row.reference)
        if row.truth is not None:
            recorder.pose(t, row.truth, row.odometry)
        else:
            recorder.pose(t, row.odometry)
        recorder.wheels(t, row.commanded, row.velocity)

    return tick


def report(record: DriveRecord, wall: float, limit: float) -> str:
    """The summary lines printed after a run."""
    s = summarize(record)
    source = record.judged_by
    clock = "simulated" if record.truth is not None else "driven"
    wheels = ", ".join(f"w{i} {v:.3f}" for i, v in enumerate(s.wheel_speed_rms))
    saturated = (f"yes, {s.saturated_ticks} control ticks at the {limit:g} rad/s limit"
                 if s.saturated_ticks else "no")
    lines = [f"{record.pattern.name}: {s.duration:.1f} s {clock} in {wall:.1f} s wall"
             + (f"; stopped early: {record.fault}" if record.fault else ""),
             f"tracking error ({source}): peak {1000 * s.peak_error:.1f} mm, "
             f"RMS {1000 * s.rms_error:.1f} mm; final position error "
             f"{1000 * s.final_error:.1f} mm; heading error peak "
             f"{math.degrees(s.peak_heading_error):.2f} deg",
             f"wheel speed error RMS [rad/s]: {wheels}; saturated: {saturated}"]
    if s.odometry_deviation is not None:
        lines.append(f"odometry vs true path: max deviation {1000 * s.odometry_deviation:.1f} mm")
    return "\n".join(lines)


def calibration_report(c: Calibration) -> str:
    """The lines printed after --calibrate: each wheel's fit next to the URDF's."""
    lines = ["calibration (least squares over the calibration pattern's moves, wheel by "
             "wheel):"]
    for w in c.wheels:
        moved = 1000 * math.dist(w.position, w.urdf_position)
        lines.append(f"  {w.joint}: radius {1000 * w.radius:.3f} mm (URDF "
                     f"{1000 * w.urdf_radius:.3f} mm, {100 * (w.radius / w.urdf_radius - 1):+.2f}"
                     f" %), position ({w.position[0]:+.4f}, {w.position[1]:+.4f}) m, "
                     f"{moved:.2f} mm from the URDF's")
    lines.append(f"  base radius {1000 * c.base_radius:.2f} mm (URDF "
                 f"{1000 * c.urdf_base_radius:.2f} mm); residual {1e6 * c.residual:.1f} um "
                 "of wheel travel")
    return "\n".join(lines)


def umbmark_report(u: umbmark.Umbmark) -> str:
    """The lines printed after --pattern umbmark."""
    def run(name: str, d: umbmark.Direction) -> str:
        x, y = d.centre
        return f"{name} ({1000 * x:+.1f}, {1000 * y:+.1f}) mm, r_cg {1000 * d.r_cg:.1f} mm"

    return (f"UMBmark ({u.source}, {u.side:g} m squares on odometry): return errors "
            f"{run('cw', u.cw)}; {run('ccw', u.ccw)}\n"
            f"  E_max,syst {1000 * u.e_max_syst:.1f} mm; alpha {math.degrees(u.alpha):+.3f} "
            f"deg (turn overshoot), beta {math.degrees(u.beta):+.3f} deg (side curvature)")


def drive_doc(record: DriveRecord, size: float, speed: float,
              result: umbmark.Umbmark | None) -> dict:
    """drive.json (docs/files.md): the pattern, what was fed back, the figures printed and,
    for umbmark, its return errors and E_max,syst."""
    figures = asdict(summarize(record))
    figures["wheel_speed_rms"] = [float(v) for v in figures["wheel_speed_rms"]]
    doc = {"pattern": record.pattern.name, "size_m": size, "speed_m_s": speed,
           "judged_by": record.judged_by, "fault": record.fault, "summary": figures}
    if result is not None:
        doc["umbmark"] = result.to_dict()
    return doc


def main(args) -> int:
    options = options_from(args, twin=True, mode="physics")
    kinematics = options.kinematics
    _check(args, options, kinematics)
    returns = None if args.measured_return is None else measured_return(args.measured_return)
    name = "calibration" if args.calibrate else args.pattern
    size = args.size if args.size is not None else (
        patterns.UMBMARK_SIZE if name == "umbmark" else patterns.DEFAULT_SIZE)
    pattern = patterns.build(name, size=size, speed=args.speed,
                             turn_radius=turn_radius(kinematics))
    out = output_dir(args.out)
    if options.drawn is not None:
        print(options.drawn.summary())
    wall = time.perf_counter()
    try:
        record = _drive(options, pattern, kinematics, out, args.live)
    except DriveError as e:  # the command line's one line and exit status 2, as for run
        raise DriveError(f"the wheels did not come up: {e.why}", setting="bus",
                         source=e.source) from None
    wall = time.perf_counter() - wall
    write_csv(out / "drive.csv", record)
    text = report(record, wall, kinematics.geometry.max_speed)
    with atomic_path(out / "drive.png") as tmp:
        save_drive_figure(tmp, record, "\n".join(text.splitlines()[:2]))
    print(text)
    result = None
    if name == "umbmark" and record.fault is None:
        result = (umbmark.from_truth(record, size) if returns is None
                  else umbmark.from_measured([returns[0]], [returns[1]], size))
        print(umbmark_report(result))
    write_json(out / "drive.json", drive_doc(record, size, args.speed, result))
    written = ["drive.csv", "drive.png", "run.mcap", "bus.log", "drive.json"]
    if args.calibrate and record.fault is None:
        fit = calibrate(record, OmniKinematics.from_robot(options.description),
                        options.description.name, args.measured_dx, args.measured_dtheta)
        print(calibration_report(fit))
        write_json(out / "calibration.json", fit.to_dict())
        written.append("calibration.json")
    print(f"wrote {out}/" + ", ".join(written))
    return 1 if record.fault else 0
