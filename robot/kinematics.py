"""Three-wheel omni kinematics, with the wheel geometry read from the robot's URDF.

Frames: body twists are (vx, vy, wz) in `base_link` (m/s, m/s, rad/s); world twists
are the same in `map`. Wheel speeds are joint angular velocities, rad/s, positive by
the right-hand rule about the joint axis, in the URDF's wheel order.
"""

from __future__ import annotations

import importlib.resources
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

URDF_PATH = Path(str(importlib.resources.files("urdf") / "omni3.urdf"))
"""The robot model shipped as package data."""


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (rad) as a rotation matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


@dataclass(frozen=True)
class WheelGeometry:
    """The omni wheels of a URDF, in wheel order.

    joints: wheel joint names. radius: wheel radius, m (its sphere collision shape).
    positions: (n, 2) wheel centres (x, y) in base_link, m.
    drives: (n, 2) unit vectors in base_link: the ground velocity of a wheel's centre
    per unit of positive wheel rotation, i.e. the direction the wheel pushes.
    max_torque: joint effort limit, N m. max_speed: joint velocity limit, rad/s.
    """

    joints: tuple[str, ...]
    radius: float
    positions: np.ndarray
    drives: np.ndarray
    max_torque: float
    max_speed: float

    @classmethod
    def from_urdf(cls, path: Path | str = URDF_PATH) -> WheelGeometry:
        """Every continuous joint of the root link whose child has a sphere collision is a wheel."""
        root = ET.parse(path).getroot()
        spheres = {
            link.get("name"): float(sphere.get("radius"))
            for link in root.iter("link")
            if (sphere := link.find("collision/geometry/sphere")) is not None
        }
        joints, radii, positions, drives, torques, speeds = [], [], [], [], [], []
        for joint in root.iter("joint"):
            child = joint.find("child").get("link")
            if joint.get("type") != "continuous" or child not in spheres:
                continue
            origin = joint.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, "0 0 0")
            rpy = _floats(origin.get("rpy") if origin is not None else None, "0 0 0")
            axis = _rpy_matrix(rpy) @ _floats(joint.find("axis").get("xyz"), "1 0 0")
            # Rolling without slip: v_centre = w * axis x (contact -> centre) = w * r * (axis x z).
            push = np.cross(axis, [0.0, 0.0, 1.0])[:2]
            limit = joint.find("limit")
            joints.append(joint.get("name"))
            radii.append(spheres[child])
            positions.append(xyz[:2])
            drives.append(push / np.linalg.norm(push))
            torques.append(float(limit.get("effort")))
            speeds.append(float(limit.get("velocity")))
        if len(joints) < 3 or len(set(radii)) != 1:
            raise ValueError(f"{path}: need >= 3 wheel joints of one radius, got {radii}")
        return cls(
            joints=tuple(joints),
            radius=radii[0],
            positions=np.array(positions),
            drives=np.array(drives),
            max_torque=min(torques),
            max_speed=min(speeds),
        )


class OmniKinematics:
    """Body twist <-> wheel speeds for omni wheels: wheel_speeds = J @ (vx, vy, wz)."""

    def __init__(self, geometry: WheelGeometry) -> None:
        self.geometry = geometry
        d, p = geometry.drives, geometry.positions
        # Ground velocity at wheel i: (vx - wz*py, vy + wz*px); its component along d_i / r.
        self.jacobian = np.column_stack((d[:, 0], d[:, 1], p[:, 0] * d[:, 1] - p[:, 1] * d[:, 0]))
        self.jacobian /= geometry.radius
        self._pinv = np.linalg.pinv(self.jacobian)

    @classmethod
    def from_urdf(cls, path: Path | str = URDF_PATH) -> OmniKinematics:
        return cls(WheelGeometry.from_urdf(path))

    def inverse(self, twist: np.ndarray) -> np.ndarray:
        """Wheel speeds (n,), rad/s, for a body twist (vx m/s, vy m/s, wz rad/s) in base_link."""
        return self.jacobian @ np.asarray(twist, dtype=float)

    def forward(self, wheel_speeds: np.ndarray) -> np.ndarray:
        """Body twist (vx, vy, wz) in base_link from wheel speeds, rad/s (least squares)."""
        return self._pinv @ np.asarray(wheel_speeds, dtype=float)


def saturate(wheel_speeds: np.ndarray, limit: float) -> np.ndarray:
    """Scale all wheel speeds by one factor so none exceeds `limit` (rad/s); keeps the direction."""
    speeds = np.asarray(wheel_speeds, dtype=float)
    peak = float(np.max(np.abs(speeds))) if speeds.size else 0.0
    return speeds * (limit / peak) if peak > limit else speeds.copy()


def world_to_body(twist: np.ndarray, yaw: float) -> np.ndarray:
    """A planar twist (vx, vy, wz) in map, seen in base_link of a robot heading yaw (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy, wz = twist
    return np.array([c * vx + s * vy, -s * vx + c * vy, wz])


def body_to_world(twist: np.ndarray, yaw: float) -> np.ndarray:
    """A planar twist (vx, vy, wz) in base_link, expressed in map for a heading yaw (rad)."""
    return world_to_body(twist, -yaw)
