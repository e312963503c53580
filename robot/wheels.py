"""The seam between PhysicsBase and whatever turns the wheels (joints directly, or a bus)."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Motor(Protocol):
    """One wheel's motor as a controller sees it. In the simulator: a PyBullet wheel joint."""

    def set_velocity(self, rad_s: float, max_torque: float) -> None:
        """Command the wheel's angular velocity, rad/s, with a torque limit, N m."""
        ...

    def position(self) -> float:
        """Wheel angle, rad (unwrapped)."""
        ...

    def velocity(self) -> float:
        """Wheel angular velocity, rad/s."""
        ...


class Wheels(Protocol):
    """All wheels of the base, as PhysicsBase drives them. Wheel order is the URDF's."""

    def command(self, speeds: np.ndarray) -> None:
        """Wheel angular velocity setpoints, rad/s, one per wheel."""
        ...

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """(angles rad, angular velocities rad/s) per wheel, as last reported."""
        ...

    def step(self, now: float) -> None:
        """Service the wheels at simulated (or wall) time `now`, s; called every physics tick."""
        ...

    def fault(self) -> str | None:
        """A one-line description of a wheel fault, or None while all is well."""
        ...

    def stop(self) -> None:
        """Command zero speed on every wheel and leave them safe (idle)."""
        ...
