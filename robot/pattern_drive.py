"""Drive a test pattern through the whole wheel pipeline and record every control tick.

`run` drives a pattern on the one control loop (`robot.control_loop.run_control`): at
CONTROL_HZ it takes the pattern's reference pose and feed-forward world twist (start frame
composed with the start pose, so in map), adds pose feedback on the pose the rig feeds
back, turns the world twist into a body twist (base_link), the body twist into wheel
speeds (inverse kinematics), scales them under the URDF's wheel speed limit (`saturate`)
and commands the wheels; between control ticks the rig services the wheels (driver, bus,
controllers). The pose fed back is the robot's own odometry (the controllers' encoder
estimates through `kinematics`, integrated), as on a real base, in simulation too; the
true pose, where there is one, only judges the run (`DriveRecord.measured`).

`drive` builds the base with `robot.assembly.open_base` (any kind with wheels: physics,
hardware, hil) in an empty room, runs a pattern and closes it again.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import can
import numpy as np

from robot.assembly import BaseOptions, open_base
from robot.control_loop import CONTROL_HZ, Rig, run_control
from robot.kinematics import OmniKinematics, body_to_world, saturate, world_to_body
from robot.odometry import Odometry
from robot.patterns import Pattern
from robot.trajectory import feedback_twist
from robot.world import World
from vrmap.errors import SettingError

KP = 3.0
"""Position feedback gain, 1/s."""
K_YAW = 3.0
"""Heading feedback gain, 1/s."""
SETTLE_S = 1.0
"""s of control at the final pose after the pattern ends."""
ROOM_MARGIN = 2.0
"""m of floor between the pattern's farthest point and the walls of the test room."""


def compose(start: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A start-frame pose in map, for a start pose (x, y, yaw) in map."""
    return start + body_to_world(pose, start[2])


def turn_radius(kinematics: OmniKinematics) -> float:
    """Mean distance wheel centre - base_link origin, m."""
    return float(np.mean(np.hypot(*kinematics.geometry.positions.T)))


def speed_limit(kinematics: OmniKinematics) -> float:
    """Highest --speed, m/s, that needs no wheel above the URDF's speed limit: in the worst
    direction of travel, and for a spin whose wheels move at that speed."""
    jac, top = kinematics.jacobian, kinematics.geometry.max_speed
    linear = top / float(np.max(np.hypot(jac[:, 0], jac[:, 1])))
    angular = top / float(np.max(np.abs(jac[:, 2])))
    return min(linear, angular * turn_radius(kinematics))


@dataclass
class DriveRecord:
    """One row per control tick; arrays (k, ...). Poses (x m, y m, yaw rad) in map, yaw
    continuous. Twists in base_link. Wheel speeds rad/s and angles rad in wheel order."""

    pattern: Pattern
    t: np.ndarray
    """s since the pattern began."""
    segment: np.ndarray
    """Index of the pattern segment driven."""
    reference: np.ndarray
    """(k, 3) planned pose."""
    twist: np.ndarray
    """(k, 3) commanded body twist (vx m/s, vy m/s, wz rad/s), after saturation."""
    commanded: np.ndarray
    """(k, n) commanded wheel speeds."""
    velocity: np.ndarray
    """(k, n) wheel speeds from the controllers' encoder estimates."""
    position: np.ndarray
    """(k, n) wheel angles from the encoder estimates."""
    odometry: np.ndarray
    """(k, 3) odometry pose."""
    truth: np.ndarray | None
    """(k, 3) true pose (simulation), else None."""
    saturated: np.ndarray
    """(k,) bool: the wheel speeds were scaled down to the limit."""
    fault: str | None = None
    """Why the run stopped early (a wheel fault), else None."""
    t0: float = 0.0
    """The rig's recording clock when the pattern began, s (simulated time, or wall time
    since the base was built)."""

    @property
    def measured(self) -> np.ndarray:
        """The pose the figures judge the run by: the true pose where known (simulation,
        hardware in the loop), else odometry (the loop is always fed back odometry)."""
        return self.odometry if self.truth is None else self.truth

    @property
    def judged_by(self) -> str:
        """What `measured` is, in words: "true pose" or "odometry"."""
        return "odometry" if self.truth is None else "true pose"

    def tracking_error(self) -> np.ndarray:
        """(k,) distance, m, from the planned to the measured position."""
        return np.hypot(*(self.reference[:, :2] - self.measured[:, :2]).T)

    def heading_error(self) -> np.ndarray:
        """(k,) planned minus measured heading, rad, in [-pi, pi]."""
        return np.remainder(self.reference[:, 2] - self.measured[:, 2] + np.pi, math.tau) - np.pi


@dataclass(frozen=True)
class Summary:
    """Figures of one drive: distances m, speeds rad/s."""

    peak_error: float
    rms_error: float
    final_error: float
    """Last measured position to where the robot was told to be then (the pattern's end
    if it ran to completion)."""
    peak_heading_error: float
    """rad."""
    wheel_speed_rms: np.ndarray
    """(n,) RMS of commanded minus measured wheel speed."""
    saturated_ticks: int
    odometry_deviation: float | None
    """Max distance odometry - true position (simulation), else None."""
    duration: float
    """s driven."""


def summarize(record: DriveRecord) -> Summary:
    """The figures `vrmap drive` prints."""
    error = record.tracking_error()
    deviation = None
    if record.truth is not None:
        deviation = float(np.max(np.hypot(*(record.odometry[:, :2] - record.truth[:, :2]).T)))
    return Summary(
        peak_error=float(np.max(error)),
        rms_error=float(np.sqrt(np.mean(error**2))),
        final_error=float(error[-1]),
        peak_heading_error=float(np.max(np.abs(record.heading_error()))),
        wheel_speed_rms=np.sqrt(np.mean((record.commanded - record.velocity) ** 2, axis=0)),
        saturated_ticks=int(np.count_nonzero(record.saturated)),
        odometry_deviation=deviation,
        duration=float(record.t[-1]),
    )


class Tick(NamedTuple):
    """One control tick of a drive: a row of `DriveRecord`'s arrays (truth None on a real
    base), yaw as measured (not yet unwrapped)."""

    t: float
    segment: int
    reference: np.ndarray
    twist: np.ndarray
    commanded: np.ndarray
    velocity: np.ndarray
    position: np.ndarray
    odometry: np.ndarray
    truth: np.ndarray | None
    saturated: bool


def run(pattern: Pattern, kinematics: OmniKinematics, rig: Rig, *,
        control_hz: float = CONTROL_HZ, kp: float = KP, k_yaw: float = K_YAW,
        settle_s: float = SETTLE_S,
        on_tick: Callable[[float, Tick], object] | None = None) -> DriveRecord:
    """Drive `pattern` on the run's own odometry through `kinematics`, from the pose the
    rig feeds back at the start, and hold its final pose for `settle_s` s. The wheels must
    be up; they are left commanded to zero (halted, if they faulted). `on_tick` gets each
    tick as it is driven, with the rig's recording clock, s (`DriveRecord.t0` + t)."""
    limit = kinematics.geometry.max_speed
    start = np.array(rig.feedback()[0], dtype=float)
    odometry = Odometry(kinematics, start, rig.measured()[0])
    rows: list[tuple] = []
    faults: list[str | None] = [None]

    def control(t: float) -> bool:
        faults[0] = rig.fault()
        if faults[0] is not None or t > pattern.duration + settle_s:
            return False
        angles, velocities = rig.measured()
        odom = odometry.update(angles)
        truth = rig.true_pose()
        ref, feed_forward = pattern.sample(t)
        ref = compose(start, ref)
        world = feedback_twist(ref, body_to_world(feed_forward, start[2]), odom, kp, k_yaw)
        speeds = kinematics.inverse(world_to_body(world, odom[2]))
        command = saturate(speeds, limit)
        rig.command(command)
        tick = Tick(t, pattern.segment_at(t), ref, kinematics.forward(command), command,
                    velocities, angles, odom, truth, bool(np.any(command != speeds)))
        rows.append(tick)
        if on_tick is not None:
            on_tick(t0 + t, tick)
        return True

    t0 = rig.clock()
    run_control(rig, control, 1.0 / control_hz)
    if faults[0] is not None:
        rig.halt()
    else:
        rig.command(np.zeros(len(kinematics.geometry.joints)))
    return _record(pattern, rows, faults[0], t0)


def _record(pattern: Pattern, rows: list[Tick], fault: str | None, t0: float) -> DriveRecord:
    t, seg, ref, twist, cmd, vel, pos, odom, truth, sat = (list(c) for c in zip(*rows,
                                                                                  strict=True))
    true = None
    if truth[0] is not None:
        true = np.array(truth, dtype=float)
        true[:, 2] = np.unwrap(true[:, 2])
    return DriveRecord(pattern, np.array(t), np.array(seg), np.array(ref), np.array(twist),
                       np.array(cmd), np.array(vel), np.array(pos), np.array(odom), true,
                       np.array(sat), fault, t0)


def empty_room(half_width: float) -> World:
    """A walled square room, 2 * half_width m wide, nothing in it, the start at its centre
    (0, 0)."""
    h = float(half_width)
    return World(name="empty room", bounds=(-h, -h, h, h), obstacles=[], start=(0.0, 0.0),
                 source="builtin:empty")


def drive(pattern: Pattern, kinematics: OmniKinematics, options: BaseOptions,
          bus_log: Path | str | None = None,
          bus_tap: Callable[[can.Message], object] | None = None,
          on_tick: Callable[[float, Tick], object] | None = None) -> DriveRecord:
    """Drive `pattern` on the base `options` describe (physics simulation, a real base, or
    hardware in the loop), in an empty room, from its centre, on its odometry (`run`): the
    simulated robot is options.robot (and its mismatch) while
    the controller computes with `kinematics` (to test calibration, they differ). Every
    bus frame goes to `bus_log` and `bus_tap` (robot.assembly.open_base), every control
    tick to `on_tick` (`run`).
    Raises SettingError for a bad option, BusError if the bus cannot be opened, DriveError
    if the wheels do not come up."""
    room = empty_room(pattern.reach() + ROOM_MARGIN)
    with open_base(room, (0.0, 0.0), options, bus_log=bus_log, bus_tap=bus_tap,
                   scans=False) as stack:
        if stack.rig is None:
            raise SettingError(f"{options.mode} mode has no wheels to drive (use physics mode)",
                               setting="mode", value=options.mode)
        return run(pattern, kinematics, stack.rig, on_tick=on_tick)
