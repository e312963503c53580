"""Simulated bases for the navigator (vrmap.base.Base): placed (`KinematicBase`), or driven by
wheel commands through the one control loop (`PhysicsBase`, `robot.control_loop`); and the
PyBullet wheel joint as a motor (`JointMotor`, `DirectWheels`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from robot.bullet import p
from robot.control_loop import CONTROL_HZ, SimRig, WheeledBase, hold, look_around
from robot.kinematics import OmniKinematics
from robot.localization import estimator_for
from robot.moves import DEFAULT_RULES, MoveRules
from robot.sim import Simulator
from robot.sim_lidar import SimLidar
from robot.trajectory import Trapezoid
from robot.wheels import Motor, Wheels
from vrmap.base import MoveResult
from vrmap.scan import Scan


class JointMotor:
    """robot.wheels.Motor for one PyBullet wheel joint: in velocity control (PyBullet's
    velocity motor within a force limit: an ideal servo) or in torque (`set_torque`, as the
    emulated firmware's cascaded controller drives it, once per physics tick)."""

    def __init__(self, sim: Simulator, joint: int) -> None:
        self.sim = sim
        self.joint = joint
        self._velocity_motor = True
        """Whether PyBullet's velocity motor is on (the simulator loads it braking)."""

    def set_velocity(self, rad_s: float, max_torque: float) -> None:
        """Drive the joint at rad_s (rad/s) with at most max_torque (N m)."""
        self._velocity_motor = True
        p.setJointMotorControl2(
            self.sim.robot,
            self.joint,
            p.VELOCITY_CONTROL,
            targetVelocity=rad_s,
            force=max_torque,
            physicsClientId=self.sim.client,
        )

    def set_torque(self, nm: float) -> None:
        """Apply `nm` N m to the joint in the next physics step (the velocity motor, if on,
        is switched off first: force 0, as PyBullet's torque control needs)."""
        if self._velocity_motor:
            p.setJointMotorControl2(self.sim.robot, self.joint, p.VELOCITY_CONTROL, force=0,
                                    physicsClientId=self.sim.client)
            self._velocity_motor = False
        p.setJointMotorControl2(self.sim.robot, self.joint, p.TORQUE_CONTROL, force=nm,
                                physicsClientId=self.sim.client)

    def position(self) -> float:
        """Joint angle, rad; PyBullet accumulates continuous joints, so it is already unwrapped."""
        return self.sim.wheel_state(self.joint)[0]

    def velocity(self) -> float:
        """Joint angular velocity, rad/s."""
        return self.sim.wheel_state(self.joint)[1]


class DirectWheels:
    """robot.wheels.Wheels that writes setpoints straight to the motors; it never faults."""

    def __init__(self, motors: Sequence[Motor], max_torque: float) -> None:
        self.motors = list(motors)
        self.max_torque = max_torque

    @classmethod
    def for_sim(cls, sim: Simulator) -> DirectWheels:
        """One JointMotor per wheel joint of `sim`, at the URDF's torque limit."""
        return cls([JointMotor(sim, j) for j in sim.wheel_joints], sim.geometry.max_torque)

    def command(self, speeds: np.ndarray) -> None:
        for motor, speed in zip(self.motors, speeds, strict=True):
            motor.set_velocity(float(speed), self.max_torque)

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.array([m.position() for m in self.motors]),
            np.array([m.velocity() for m in self.motors]),
        )

    def step(self, now: float) -> None:
        """Nothing to service: the joint motors act inside the physics step."""

    def fault(self) -> str | None:
        return None

    def stop(self) -> None:
        """Brake to zero speed (a joint has no separate idle state)."""
        self.command(np.zeros(len(self.motors)))


class KinematicBase:
    """Places the robot at each target (no physics, no wheels); scans with PyBullet rays,
    turning (placed) through the robot's scan headings.

    Its clock advances by the trapezoid duration of each move (v_max m/s, a_max m/s^2) and
    turn (`rules`' w_max rad/s, alpha_max rad/s^2), and by the scan time of each scan.
    """

    def __init__(
        self, sim: Simulator, lidar: SimLidar, v_max: float = 0.5, a_max: float = 0.5,
        rules: MoveRules = DEFAULT_RULES,
    ) -> None:
        self.sim = sim
        self.lidar = lidar
        self.v_max = v_max
        self.a_max = a_max
        self.rules = rules
        self.yaw = sim.pose()[2]
        self._clock = 0.0

    def pose(self) -> tuple[float, float, float]:
        return self.sim.pose()

    def scan(self) -> Scan:
        return look_around(self, self.sim.description.scan_headings(), self._scan_here,
                           self._turn)

    def _scan_here(self) -> Scan:
        self._clock += self.lidar.scan_time
        return self.lidar.scan()

    def _turn(self, yaw: float) -> MoveResult:
        x, y, now = self.sim.pose()
        self.sim.set_pose(x, y, yaw)
        self._clock += Trapezoid(abs(math.remainder(yaw - now, math.tau)), self.rules.w_max,
                                 self.rules.alpha_max).duration
        return MoveResult("arrived", self.sim.pose(), 0.0)

    def move_to(self, x: float, y: float) -> MoveResult:
        x0, y0, _ = self.sim.pose()
        distance = math.hypot(x - x0, y - y0)
        self.sim.set_pose(x, y, self.yaw)
        self._clock += Trapezoid(distance, self.v_max, self.a_max).duration
        return MoveResult("arrived", self.sim.pose(), distance)

    def stop(self) -> None:
        """Nothing moves between calls."""

    def sim_time(self) -> float:
        return self._clock


STREAM_BEAMS = 300
"""The scans a physics base matches while it moves (`robot.control_loop.SimRig`) cast every
k-th beam, k the least that leaves at most this many (every fifth of omni3's two 667-beam
scanners): the matcher needs no more, and on `large` it held the estimate closer than
every third beam did (worst final error of 10 seeds 7.0 against 25.1 cm;
docs/results.md), at a fraction of the ray casting."""


class PhysicsBase(WheeledBase):
    """Drives the simulated robot only through wheel velocity commands (robot.wheels.Wheels)
    on the simulated clock (`robot.control_loop.SimRig`), fed back the belief `localize`
    gives (`robot.localization`: scans, odometry; truth: the simulator's pose), starting
    from the true start pose, computing with `kinematics` (default the URDF's; a
    calibration's); a scan holds still (wheels serviced) for the scan time at
    each of the robot's scan headings. The wheels are serviced every physics tick. See
    `WheeledBase` for the moves, `control_hz`, `rules` and `on_control`.
    """

    def __init__(self, sim: Simulator, lidar: SimLidar, wheels: Wheels,
                 control_hz: float = CONTROL_HZ, rules: MoveRules = DEFAULT_RULES,
                 on_control: Callable[[np.ndarray], object] | None = None,
                 kinematics: OmniKinematics | None = None, localize: str = "truth") -> None:
        kinematics = kinematics or OmniKinematics(sim.geometry)
        estimator = estimator_for(localize, kinematics, sim.pose(), wheels.measured()[0])
        every = max(1, math.ceil(len(lidar) / STREAM_BEAMS))
        stream = (lambda at: lidar.scan(at, every=every)) if localize == "scans" else None
        rig = SimRig(sim, wheels, estimator, stream, lidar.scan_time)
        super().__init__(rig, kinematics, sim.description.scan_headings(), sim.pose()[2],
                         control_hz, rules)
        self.sim = sim
        self.lidar = lidar
        self.wheels = wheels
        self.on_control = on_control
        self._t0 = sim.time

    def sim_time(self) -> float:
        return self.sim.time - self._t0

    def _rest(self) -> None:
        """Hold still (wheels serviced) for one scan time."""
        hold(self.rig, self.lidar.scan_time)

    def _take(self, at: tuple[float, float, float]) -> Scan:
        return self.lidar.scan(at)
