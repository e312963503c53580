"""Straight moves: a trapezoidal speed profile and a pose-feedback tracker that follows it."""

from __future__ import annotations

import math

import numpy as np

from robot.kinematics import world_to_body


def feedback_twist(reference, feed_forward, pose, kp: float, k_yaw: float) -> np.ndarray:
    """World-frame (vx, vy, wz) that follows `reference` (x, y, yaw): the feed-forward twist
    plus kp (1/s) times the position error and k_yaw (1/s) times the heading error of the
    measured `pose` (x, y, yaw; map frame, m and rad)."""
    return np.array([
        feed_forward[0] + kp * (reference[0] - pose[0]),
        feed_forward[1] + kp * (reference[1] - pose[1]),
        feed_forward[2] + k_yaw * math.remainder(reference[2] - pose[2], math.tau)])


class Trapezoid:
    """Speed profile for a rest-to-rest straight move of `distance` m.

    Accelerates at a_max (m/s^2) to v_max (m/s), cruises, decelerates; when the move is
    too short to reach v_max the profile is triangular with a lower peak.
    """

    def __init__(self, distance: float, v_max: float = 0.5, a_max: float = 0.5) -> None:
        if distance < 0 or v_max <= 0 or a_max <= 0:
            raise ValueError(
                f"need distance >= 0, v_max > 0, a_max > 0; got {distance}, {v_max}, {a_max}"
            )
        self.distance = float(distance)
        self.a_max = float(a_max)
        self.peak_speed = min(float(v_max), math.sqrt(self.distance * self.a_max))
        """Highest speed reached, m/s."""
        self._t_ramp = self.peak_speed / self.a_max
        cruise = self.distance - self.peak_speed * self._t_ramp
        self._t_cruise = cruise / self.peak_speed if self.peak_speed > 0 else 0.0
        self.duration = 2 * self._t_ramp + self._t_cruise
        """Time from rest to rest, s."""

    def sample(self, t: float) -> tuple[float, float, float]:
        """(s m, v m/s, a m/s^2) at time t s; clamped to rest at 0 before and at the end after."""
        a, vp, tr = self.a_max, self.peak_speed, self._t_ramp
        if t <= 0:
            return 0.0, 0.0, 0.0
        if t >= self.duration:
            return self.distance, 0.0, 0.0
        if t < tr:
            return 0.5 * a * t * t, a * t, a
        if t < tr + self._t_cruise:
            return vp * (t - 0.5 * tr), vp, 0.0
        left = self.duration - t
        return self.distance - 0.5 * a * left * left, a * left, -a


class Tracker:
    """Follows a straight move from `start` to `goal` (map, m) holding heading `yaw` (rad).

    Command = feed-forward profile velocity + kp * position error (1/s) in map, and
    k_yaw * heading error (1/s) about z.
    """

    def __init__(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        yaw: float,
        v_max: float = 0.5,
        a_max: float = 0.5,
        kp: float = 3.0,
        k_yaw: float = 3.0,
    ) -> None:
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        delta = self.goal - self.start
        length = float(np.hypot(*delta))
        self.direction = delta / length if length > 0 else np.zeros(2)
        self.profile = Trapezoid(length, v_max, a_max)
        self.yaw = yaw
        self.kp = kp
        self.k_yaw = k_yaw

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position (m) and velocity (m/s) in map at time t s after the start."""
        s, v, _ = self.profile.sample(t)
        return self.start + s * self.direction, v * self.direction

    def world_twist(self, t: float, pose: tuple[float, float, float]) -> np.ndarray:
        """Commanded (vx, vy, wz) in map for the measured pose (x, y, yaw) at time t."""
        position, velocity = self.reference(t)
        return feedback_twist((position[0], position[1], self.yaw),
                              (velocity[0], velocity[1], 0.0), pose, self.kp, self.k_yaw)

    def body_twist(self, t: float, pose: tuple[float, float, float]) -> np.ndarray:
        """Commanded (vx, vy, wz) in base_link for the measured pose at time t."""
        return world_to_body(self.world_twist(t, pose), pose[2])
