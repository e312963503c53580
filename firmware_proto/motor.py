"""An ideal motor for exercising controllers without a physics engine (tests, benchmarks)."""

from __future__ import annotations


class IdealMotor:
    """A rigid rotor of `inertia`, kg m^2, whose velocity loop is perfect within the torque
    limit: each `advance(dt)` accelerates toward the commanded velocity at up to
    max_torque / inertia and integrates the angle. Satisfies `robot.wheels.Motor`."""

    def __init__(self, inertia: float = 1e-3) -> None:
        self.inertia = inertia
        self.command = 0.0
        """Last commanded velocity, rad/s."""
        self.max_torque = 0.0
        """Last torque limit, N m."""
        self._pos = 0.0
        self._vel = 0.0

    def set_velocity(self, rad_s: float, max_torque: float) -> None:
        """Command angular velocity, rad/s, with torque limit, N m."""
        self.command, self.max_torque = rad_s, max_torque

    def position(self) -> float:
        """Angle, rad (unwrapped)."""
        return self._pos

    def velocity(self) -> float:
        """Angular velocity, rad/s."""
        return self._vel

    def advance(self, dt: float) -> None:
        """Let `dt` s of time pass."""
        max_dv = self.max_torque / self.inertia * dt
        dv = min(max(self.command - self._vel, -max_dv), max_dv)
        self._pos += (self._vel + 0.5 * dv) * dt
        self._vel += dv
