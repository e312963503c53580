"""PyBullet simulation of a world and the omni robot: static scene, robot body, simulated clock.

Frames: `map` is PyBullet's world frame (z up, floor at z = 0). Poses are (x, y, yaw)
of the URDF's `base_link` frame in map, m and rad. Time is simulated: one `step()` is
one physics tick of `DT` s; the wall clock is only read to measure (`engine_s`, `rays_s`)
and to pace a run against it (`WallPacer`), never to decide what the simulation does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import shapely

from robot.bullet import p
from robot.description import RobotDescription, load_robot, matrix_rpy
from robot.grid_maps import grid_rectangles
from robot.kinematics import WheelGeometry
from robot.mismatch import Mismatch

DT = 1.0 / 240.0
"""Physics tick, s."""
MAX_LAG = 0.25
"""s behind the wall clock after which a simulator paced to it (`vrmap serve`, hardware
in the loop) re-bases its clock instead of fast-forwarding the physics."""
GRAVITY = -9.81
"""m/s^2 along map z."""
WALL_HEIGHT = 1.0
"""Height of walls and extruded obstacles, m."""
WALL_THICKNESS = 0.1
"""Thickness of the walls built just outside world.bounds, m."""
WHEEL_FRICTION = 1.0
"""Coulomb friction of the wheel spheres and the floor."""


def _box_mesh(boxes: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle meshes of boxes (k, 4) = (xmin, ymin, xmax, ymax) m, z in [0, height]."""
    x0, y0, x1, y1 = boxes.T
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    verts = np.stack(
        [
            np.column_stack((cx, cy, np.full_like(cx, z)))
            for z in (0.0, height)
            for cx, cy in corners
        ],
        axis=1,
    )  # (k, 8, 3): bottom 0-3 counter-clockwise, top 4-7
    faces = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [1, 2, 6],
            [1, 6, 5],
            [2, 3, 7],
            [2, 7, 6],
            [3, 0, 4],
            [3, 4, 7],
        ]
    )
    tris = faces[None, :, :] + 8 * np.arange(len(boxes))[:, None, None]
    return verts.reshape(-1, 3), tris.reshape(-1, 3)


def _layers(xy: np.ndarray, height: float) -> np.ndarray:
    """Points (n, 2) at z = 0 followed by the same points at z = height: (2n, 3)."""
    n = len(xy)
    return np.vstack(
        (np.column_stack((xy, np.zeros(n))), np.column_stack((xy, np.full(n, height))))
    )


def _prism_mesh(polygon: shapely.Polygon, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a polygon (holes allowed) extruded from z = 0 to z = height."""
    verts, tris, base = [], [], 0
    for ring in (polygon.exterior, *polygon.interiors):
        xy = np.asarray(ring.coords)[:-1]
        n = len(xy)
        i = np.arange(n)
        j = (i + 1) % n
        verts.append(_layers(xy, height))
        tris.append(
            base + np.vstack((np.column_stack((i, j, n + j)), np.column_stack((i, n + j, n + i))))
        )
        base += 2 * n
    for tri in shapely.get_parts(shapely.constrained_delaunay_triangles(polygon)):
        verts.append(_layers(np.asarray(tri.exterior.coords)[:3], height))
        tris.append(base + np.array([[0, 2, 1], [3, 4, 5]]))  # bottom and top caps
        base += 6
    return np.vstack(verts), np.vstack(tris)


def scene_mesh(world) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh (vertices (n, 3) m, triangles (k, 3)) of the walls and obstacles.

    Walls are boxes just outside world.bounds. Grid worlds contribute their occupied cells
    as merged rectangles; other worlds their obstacle polygons, extruded WALL_HEIGHT high.
    """
    xmin, ymin, xmax, ymax = world.bounds
    w = WALL_THICKNESS
    boxes = [
        (xmin - w, ymin - w, xmax + w, ymin),
        (xmin - w, ymax, xmax + w, ymax + w),
        (xmin - w, ymin, xmin, ymax),
        (xmax, ymin, xmax + w, ymax),
    ]
    if world.grid is not None:
        res, (x0, y0) = world.grid.resolution, world.grid.origin
        cells = grid_rectangles(np.asarray(world.grid.occupied, dtype=bool))
        boxes.extend(
            zip(
                x0 + res * cells[:, 1],
                y0 + res * cells[:, 0],
                x0 + res * cells[:, 3],
                y0 + res * cells[:, 2],
                strict=True,
            )
        )
        polygons = []
    else:
        polygons = list(world.obstacles)
    parts = [_box_mesh(np.array(boxes, dtype=float), WALL_HEIGHT)]
    for polygon in polygons:
        parts.extend(_prism_mesh(part, WALL_HEIGHT) for part in shapely.get_parts(polygon))
    verts, tris, offset = [], [], 0
    for v, t in parts:
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return np.vstack(verts), np.vstack(tris)


def sim_urdf(robot: RobotDescription) -> str:
    """The simulator's own model of `robot`, as URDF text: one rigid body (the mass and
    inertia of every link but the wheels, the body link's collision shapes) and a sphere
    of the wheel radius per wheel, on a continuous joint at the wheel centre whose z axis
    is the spin axis. The simulator sets anisotropic friction [1, 1, 0] on each sphere,
    which acts in the link's inertial frame, so the inertial frame is the joint frame
    (identity origin) and friction along z (the rollers' direction) is zero. A wheel's
    inertia is a uniform disk's of its mass and radius.
    """
    b = robot.body
    i = b.inertia
    parts = [f'<robot name="{robot.name}-sim"><link name="body"><inertial>'
             f'<origin xyz="{_xyz(b.com)}"/><mass value="{b.mass:.9g}"/>'
             f'<inertia ixx="{i[0, 0]:.9g}" ixy="{i[0, 1]:.9g}" ixz="{i[0, 2]:.9g}" '
             f'iyy="{i[1, 1]:.9g}" iyz="{i[1, 2]:.9g}" izz="{i[2, 2]:.9g}"/></inertial>']
    parts += [f"<{kind}>{shape}</{kind}>" for shape in b.collisions
              for kind in ("collision", "visual")]
    parts.append("</link>")
    for k, w in enumerate(robot.wheels):
        z = np.array(w.axis)
        x = np.cross(z, (0.0, 0.0, 1.0))
        x /= np.linalg.norm(x)
        frame = np.column_stack((x, np.cross(z, x), z))
        spin, side = w.mass * w.radius**2 / 2, w.mass * w.radius**2 / 4
        if 2 * float(f"{side:.9g}") < float(f"{spin:.9g}"):
            side *= 1 + 1e-8  # rounded, a disk's ixx + iyy = izz must not fall below izz
        sphere = f'<geometry><sphere radius="{w.radius:.9g}"/></geometry>'
        parts.append(f'<link name="wheel{k}"><inertial><mass value="{w.mass:.9g}"/>'
                     f'<inertia ixx="{side:.9g}" ixy="0" ixz="0" iyy="{side:.9g}" iyz="0" '
                     f'izz="{spin:.9g}"/></inertial><collision>{sphere}</collision>'
                     f'<visual>{sphere}</visual></link>'
                     f'<joint name="{w.joint}" type="continuous"><parent link="body"/>'
                     f'<child link="wheel{k}"/><origin xyz="{_xyz(w.position)}" '
                     f'rpy="{_xyz(matrix_rpy(frame))}"/><axis xyz="0 0 1"/>'
                     f'<limit effort="{w.max_torque:.9g}" velocity="{w.max_speed:.9g}"/>'
                     "</joint>")
    parts.append("</robot>")
    return "".join(parts)


def _xyz(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def gui_problem() -> str | None:
    """Why PyBullet could not open its window here, or None if it can.

    On Linux the window is an X11 client, and PyBullet ends the whole process when it finds
    no X server, so this connects to the server DISPLAY names first (and disconnects).
    """
    if not sys.platform.startswith("linux"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return "no display: DISPLAY is not set (the PyBullet window needs an X server)"
    try:
        x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    except OSError:
        return "libX11 is not installed (the PyBullet window needs it)"
    x11.XOpenDisplay.argtypes, x11.XOpenDisplay.restype = [ctypes.c_char_p], ctypes.c_void_p
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return f"cannot connect to the X server at DISPLAY={display}"
    x11.XCloseDisplay(handle)
    return None


class WallPacer:
    """Keeps a simulator in step with the wall clock (`vrmap serve`, hardware in the loop):
    the tick at simulated time t is due at wall time `t0` + t (time.monotonic(), s). A tick
    more than MAX_LAG s late re-bases `t0` instead of fast-forwarding the physics;
    `resyncs` counts it."""

    def __init__(self) -> None:
        self.t0: float | None = None
        self.resyncs = 0

    def start(self, sim_time: float, now: float) -> None:
        """Simulated time `sim_time` is wall time `now` from here on."""
        self.t0 = now - sim_time

    def due(self, sim_time: float) -> float:
        """Wall time at which simulated time `sim_time` is due."""
        return self.t0 + sim_time

    def lag(self, sim_time: float, now: float) -> float:
        """s by which simulated time `sim_time` is behind wall time `now` (started there
        if not started yet); more than MAX_LAG re-bases the clock."""
        if self.t0 is None:
            self.start(sim_time, now)
        behind = now - self.due(sim_time)
        if behind > MAX_LAG:
            self.t0 += behind
            self.resyncs += 1
        return behind


BENCH_LIFT = 0.05
"""m the base is raised on a bench: its wheels clear the floor."""


class Simulator:
    """A world and the omni robot in one PyBullet client (DIRECT unless gui=True).

    Several simulators coexist: every call names this one's physicsClientId. Range sensors
    cast rays in `ray_client`, a second DIRECT client that holds only the static scene: the
    robot cannot see itself, and rays are cheaper there (measured on `lab`, 1334 rays: 0.8 ms
    vs 2.2 ms with the robot in the client and excluded by collisionFilterMask, because
    rays starting inside the robot's bounding box still pay for its narrow phase).
    The robot (`robot`, default the built-in one; modelled by `sim_urdf`) stands at `start`
    (default world.start) with yaw 0; with `bench` it is held there BENCH_LIFT m above
    the floor, its wheels spinning free (wheel controllers tested on a bench). `rng` is the
    seeded numpy Generator that sensor models draw their noise from.

    `mismatch` (a `robot.mismatch.Mismatch` drawn for `robot`) makes the simulated robot
    differ from its description: `body` is the description the bodies and scanners are
    built from (`mismatch.robot`; without one, `description` itself), while `description`
    and `geometry` stay the robot as described, what the kinematics and the driver use.
    """

    def __init__(
        self,
        world,
        gui: bool = False,
        seed: int = 0,
        robot: RobotDescription | None = None,
        start: tuple[float, float] | None = None,
        bench: bool = False,
        mismatch: Mismatch | None = None,
    ) -> None:
        self.world = world
        self.bench = bench
        self.description = robot if robot is not None else load_robot()
        self.mismatch = mismatch
        self.body = mismatch.robot if mismatch is not None else self.description
        """The robot as simulated: the description, or the mismatch's version of it."""
        self.start = start if start is not None else world.start
        """Where the robot is placed, (x, y) in map, m: `start`, else world.start."""
        if self.start is None:
            raise ValueError(f"world {world.name!r} has no start; pass start=(x, y)")
        self.gui = gui
        self.rng = np.random.default_rng(seed)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        self.ray_client = p.connect(p.DIRECT)
        self._ticks = 0
        self._wheel_states: dict[int, tuple[float, float]] | None = None
        self.engine_s = 0.0
        """Wall time spent inside PyBullet's physics step (`step`), s."""
        self.rays_s = 0.0
        """Wall time spent casting rays in `ray_client` (robot.sim_lidar), s."""
        self._debug_items: list[int] = []
        cid = self.client
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=cid)
        p.setGravity(0, 0, GRAVITY, physicsClientId=cid)
        # Cone friction (PyBullet's default) combined with anisotropic friction lets a wheel whose
        # drive direction lies along a world axis slip while it pushes (measured: 0.1 rad of yaw
        # in a 0.5 m/s^2 sideways start); the two-direction pyramid model does not.
        p.setPhysicsEngineParameter(fixedTimeStep=DT, enableConeFriction=0, physicsClientId=cid)
        self._build_scene()
        self.geometry = WheelGeometry.from_robot(self.description)
        self.robot = self._load_robot()
        if gui:
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=cid)
        p.stepSimulation(physicsClientId=self.ray_client)  # bodies are invisible to rays until then
        self.step()

    @property
    def time(self) -> float:
        """Simulated seconds since the simulator was built (after its first tick)."""
        return self._ticks * DT

    def _build_scene(self) -> None:
        """Floor and walls in the physics client, walls alone in the ray client."""
        cid = self.client
        floor = p.createMultiBody(
            0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid
        )
        p.changeDynamics(floor, -1, lateralFriction=WHEEL_FRICTION, physicsClientId=cid)
        verts, tris = scene_mesh(self.world)
        vertices, indices = verts.tolist(), tris.ravel().tolist()
        for client in (cid, self.ray_client):
            shape = p.createCollisionShape(
                p.GEOM_MESH,
                vertices=vertices,
                indices=indices,
                flags=p.GEOM_FORCE_CONCAVE_TRIMESH,
                physicsClientId=client,
            )
            visual = -1
            if self.gui and client == cid:
                visual = p.createVisualShape(
                    p.GEOM_MESH,
                    vertices=vertices,
                    indices=indices,
                    rgbaColor=[0.55, 0.5, 0.45, 1],
                    physicsClientId=cid,
                )
            p.createMultiBody(0, shape, visual, physicsClientId=client)

    def _load_robot(self) -> int:
        cid = self.client
        x, y = self.start
        with tempfile.TemporaryDirectory(prefix="vrmap-robot-") as tmp:
            model = Path(tmp) / "robot.urdf"
            model.write_text(sim_urdf(self.body))
            z = self.description.floor_height + (BENCH_LIFT if self.bench else 0.0)
            body = p.loadURDF(str(model), [x, y, z], useFixedBase=self.bench,
                              flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        joints = {
            p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
            for j in range(p.getNumJoints(body, physicsClientId=cid))
        }
        self.wheel_joints = tuple(joints[name] for name in self.geometry.joints)
        """PyBullet joint indices of the wheels, in the description's wheel order."""
        for link in (-1, *self.wheel_joints):
            p.changeDynamics(body, link, linearDamping=0, angularDamping=0, physicsClientId=cid)
        for joint in self.wheel_joints:
            # Rollers: no friction along the wheel axis, which is the inertial frame's z (URDF).
            p.changeDynamics(
                body,
                joint,
                lateralFriction=WHEEL_FRICTION,
                anisotropicFriction=[1, 1, 0],
                physicsClientId=cid,
            )
            p.setJointMotorControl2(
                body,
                joint,
                p.VELOCITY_CONTROL,
                targetVelocity=0,
                force=self.geometry.max_torque,
                physicsClientId=cid,
            )
        inertial = p.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
        self._inertial = inertial
        self._inertial_inv = p.invertTransform(*inertial)
        return body

    def step(self) -> None:
        """Advance the physics by one tick of DT s."""
        t0 = time.perf_counter()
        p.stepSimulation(physicsClientId=self.client)
        self.engine_s += time.perf_counter() - t0
        self._ticks += 1
        self._wheel_states = None

    def wheel_state(self, joint: int) -> tuple[float, float]:
        """(angle rad, unwrapped; angular velocity rad/s) of wheel joint `joint` as the last
        tick left it: all wheels read in one call per tick, however often they are asked."""
        if self._wheel_states is None:
            states = p.getJointStates(self.robot, self.wheel_joints, physicsClientId=self.client)
            self._wheel_states = {j: (s[0], s[1]) for j, s in zip(self.wheel_joints, states,
                                                                  strict=True)}
        return self._wheel_states[joint]

    def link_pose(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """base_link's position (m) and orientation (quaternion) in map."""
        com = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        return p.multiplyTransforms(*com, *self._inertial_inv)

    def pose(self) -> tuple[float, float, float]:
        """(x m, y m, yaw rad) of base_link in map."""
        (x, y, _), (qx, qy, qz, qw) = self.link_pose()
        return x, y, math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))

    def twist(self) -> np.ndarray:
        """(vx m/s, vy m/s, wz rad/s) of base_link's origin in map."""
        com = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)[0]
        v, w = p.getBaseVelocity(self.robot, physicsClientId=self.client)
        lever = np.subtract(self.link_pose()[0], com)
        vx, vy, _ = np.add(v, np.cross(w, lever))
        return np.array([vx, vy, w[2]])

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Teleport base_link to (x, y, yaw), standing on its wheels, at rest.

        Only for a kinematic base and for resets between trials: it bypasses the physics.
        """
        cid = self.client
        link = ([x, y, self.description.floor_height], p.getQuaternionFromEuler([0, 0, yaw]))
        com = p.multiplyTransforms(*link, *self._inertial)
        p.resetBasePositionAndOrientation(self.robot, *com, physicsClientId=cid)
        p.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for joint in self.wheel_joints:
            angle = p.getJointState(self.robot, joint, physicsClientId=cid)[0]
            p.resetJointState(self.robot, joint, angle, 0.0, physicsClientId=cid)
        self._wheel_states = None

    def draw_graph(
        self,
        nodes: Mapping[int, Sequence[float]] | Sequence[Sequence[float]],
        links: Iterable[tuple[int, int]],
        z: float = 0.05,
    ) -> None:
        """Show a graph map in the GUI: node (x, y) by key or index, links as pairs of keys.

        Replaces the previous drawing. Does nothing without a GUI.
        """
        if not self.gui:
            return
        cid = self.client
        for item in self._debug_items:
            p.removeUserDebugItem(item, physicsClientId=cid)
        self._debug_items = []
        keyed = nodes if isinstance(nodes, Mapping) else dict(enumerate(nodes))
        for a, b in links:
            (xa, ya), (xb, yb) = keyed[a][:2], keyed[b][:2]
            self._debug_items.append(
                p.addUserDebugLine(
                    [xa, ya, z], [xb, yb, z], [0.1, 0.3, 0.9], 2, physicsClientId=cid
                )
            )
        for x, y in (node[:2] for node in keyed.values()):
            self._debug_items.append(
                p.addUserDebugLine(
                    [x, y, z], [x, y, z + 0.3], [0.9, 0.2, 0.1], 3, physicsClientId=cid
                )
            )

    def close(self) -> None:
        """Disconnect this simulator's PyBullet clients."""
        for client in (self.client, self.ray_client):
            if p.isConnected(client):
                p.disconnect(physicsClientId=client)

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
