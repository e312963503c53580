"""A run as Foxglove shows it: Foxglove's well-known schemas on one `foxglove.Context`,
written to an MCAP file (and to any other sink of that context, e.g. a live server).

Every time is a time of the run's own clock, s (the simulated clock in simulation), and
becomes the log time and header stamp in ns. Frames: `map`; `base_link` (the robot:
its true pose in simulation, its estimate on a real base); `base_link_odom` (odometry
alone); `base_link_est` (the pose the navigator believes, `--localize`: beside the truth
in simulation); one frame per laser link (`laser_front`, `laser_back`).

| topic | schema | what |
|---|---|---|
| `/tf` | foxglove.FrameTransform | map -> base_link, _odom, _est; base_link -> lasers |
| `/robot/pose`, `/odometry`, `/estimate` | foxglove.PoseInFrame | true / odometry / believed |
| `/robot/planned` | foxglove.PoseInFrame | where a `vrmap drive` pattern told it to be |
| `/<laser>/scan` | foxglove.LaserScan | each scanner's beams in its own frame |
| `/map` | foxglove.SceneUpdate | cells, nodes (visited, unvisited), links, path, start, goal |
| `/world` | foxglove.SceneUpdate | walls, obstacles; the robot's footprint on base_link |
| `/wheels` | JSON | commanded and measured wheel speeds, rad/s, in wheel order |
| `/can/node<N>/<message>` | vrmap.can.<message> | every CAN frame, decoded (`can_protobuf`) |

LaserScan ranges follow REP 117: +inf for "no return", NaN for an invalid beam.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from pathlib import Path

import can
import foxglove
import numpy as np
import shapely
from foxglove.channels import (
    FrameTransformChannel,
    LaserScanChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    LaserScan,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

from vrmap.app.can_protobuf import encode_frame
from vrmap.app.can_protobuf import schema as can_schema
from vrmap.graphmap import GraphMap
from vrmap.scan import Scan

MAP, BASE, ODOM, EST = "map", "base_link", "base_link_odom", "base_link_est"
CELL_TOLERANCE = 0.005
"""m: cell outlines are simplified (Douglas-Peucker) to within this of the exact polygon."""

_CELL_FILL = Color(r=0.55, g=0.75, b=0.95, a=0.25)
_CELL_EDGE = Color(r=0.35, g=0.55, b=0.85, a=0.6)
_LINK = Color(r=0.45, g=0.45, b=0.45, a=1.0)
_VISITED = Color(r=0.0, g=0.0, b=0.0, a=1.0)
_UNVISITED = Color(r=1.0, g=1.0, b=1.0, a=1.0)
_PATH = Color(r=0.86, g=0.08, b=0.24, a=1.0)
_START = Color(r=0.0, g=0.5, b=0.0, a=1.0)
_GOAL = Color(r=1.0, g=0.65, b=0.0, a=1.0)
_OBSTACLE = Color(r=0.35, g=0.35, b=0.35, a=1.0)
_ROBOT = Color(r=0.2, g=0.4, b=0.8, a=0.8)

_NUMBERS = {"type": "array", "items": {"type": "number"}}
WHEELS_SCHEMA = {
    "title": "vrmap.Wheels", "type": "object",
    "description": "Wheel speeds, rad/s, in the URDF's wheel order",
    "properties": {"commanded": _NUMBERS, "measured": _NUMBERS},
}


def _ns(t: float) -> int:
    return max(0, round(t * 1e9))


def _stamp(t: float) -> Timestamp:
    ns = _ns(t)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _yaw(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(x: float, y: float, yaw: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=float(x), y=float(y), z=float(z)), orientation=_yaw(yaw))


def _points(xy: np.ndarray, z: float = 0.0) -> list[Point3]:
    return [Point3(x=float(x), y=float(y), z=z) for x, y in xy]


def _outline(ring: np.ndarray, color: Color, thickness: float) -> LinePrimitive:
    return LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=thickness,
                         scale_invariant=False, points=_points(ring), color=color,
                         pose=_pose(0, 0))


def _triangles(polygon, color: Color) -> TriangleListPrimitive:
    """A (possibly non-convex) shapely polygon as a filled triangle list."""
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(polygon))
    corners = np.concatenate([np.asarray(t.exterior.coords)[:3] for t in tris]) if len(tris) \
        else np.zeros((0, 2))
    return TriangleListPrimitive(points=_points(corners), color=color, pose=_pose(0, 0))


def _markers(xy: np.ndarray, color: Color, size: float) -> list[SpherePrimitive]:
    scale = Vector3(x=size, y=size, z=size)
    return [SpherePrimitive(pose=_pose(x, y), size=scale, color=color) for x, y in xy]


class Recorder:
    """Records one run. `path`: the MCAP file to write (None: only the `context`'s own
    sinks, e.g. a `foxglove.start_server(context=...)` for live viewing).
    `laser_links`/`laser_poses`: the scanners' frame names in `Scan.sensor` order and
    their (x m, y m, yaw rad) in base_link; `robot_radius`: the footprint radius drawn, m
    (the robot description's). Thread-safe; `close` finishes the file."""

    def __init__(self, path: str | Path | None, laser_links: Sequence[str],
                 laser_poses: np.ndarray, robot_radius: float,
                 context: foxglove.Context | None = None) -> None:
        self.context = context or foxglove.Context()
        self.robot_radius = robot_radius
        self.laser_links = tuple(laser_links)
        self.laser_poses = np.asarray(laser_poses, dtype=float)
        ctx = self.context
        self._lock = threading.Lock()
        self._mcap = (foxglove.open_mcap(path, allow_overwrite=True, context=ctx)
                      if path is not None else None)
        self._tf = FrameTransformChannel("/tf", context=ctx)
        self._pose = PoseInFrameChannel("/robot/pose", context=ctx)
        self._odometry = PoseInFrameChannel("/robot/odometry", context=ctx)
        self._estimate = PoseInFrameChannel("/robot/estimate", context=ctx)
        self._planned = PoseInFrameChannel("/robot/planned", context=ctx)
        self._scans = [LaserScanChannel(f"/{link}/scan", context=ctx) for link in laser_links]
        self._map = SceneUpdateChannel("/map", context=ctx)
        self._world = SceneUpdateChannel("/world", context=ctx)
        self._wheels = foxglove.Channel("/wheels", schema=WHEELS_SCHEMA, context=ctx)
        self._can: dict[str, foxglove.Channel] = {}
        self._cells: dict[int, tuple[TriangleListPrimitive, LinePrimitive]] = {}
        self._graph_state: tuple[int, int, int] | None = None
        self._graph_parts: tuple[list, list, list, list] = ([], [], [], [])

    # ----- the robot ---------------------------------------------------------------------

    def pose(self, t: float, pose: Sequence[float], odometry: Sequence[float] | None = None,
             estimate: Sequence[float] | None = None) -> None:
        """base_link (x m, y m, yaw rad) in map at `t`; `odometry` and the `estimate` the
        navigator believes beside it if known."""
        stamp = _stamp(t)
        with self._lock:
            for frame, channel, p in ((BASE, self._pose, pose), (ODOM, self._odometry, odometry),
                                      (EST, self._estimate, estimate)):
                if p is None:
                    continue
                self._tf.log(FrameTransform(timestamp=stamp, parent_frame_id=MAP,
                                            child_frame_id=frame,
                                            translation=Vector3(x=float(p[0]), y=float(p[1])),
                                            rotation=_yaw(float(p[2]))), log_time=_ns(t))
                channel.log(PoseInFrame(timestamp=stamp, frame_id=MAP,
                                        pose=_pose(p[0], p[1], p[2])), log_time=_ns(t))

    def planned(self, t: float, pose: Sequence[float]) -> None:
        """The reference pose (x m, y m, yaw rad) in map at `t`."""
        with self._lock:
            self._planned.log(PoseInFrame(timestamp=_stamp(t), frame_id=MAP,
                                          pose=_pose(pose[0], pose[1], pose[2])),
                              log_time=_ns(t))

    def scan(self, t: float, scan: Scan, pose: Sequence[float]) -> None:
        """A merged map-frame scan taken at base_link `pose` (map): one LaserScan per
        scanner in its own frame, and the base_link -> laser transforms."""
        for k in range(len(self.laser_links)):
            beams = scan.sensor == k
            _, _, yaw = self.laser_poses[k]
            local = np.unwrap(np.remainder(scan.angles[beams] - pose[2] - yaw + math.pi,
                                           math.tau) - math.pi)
            ranges = np.where(scan.hits[beams], scan.ranges[beams], math.inf)
            ranges[~scan.valid()[beams]] = math.nan
            self.laser(t, k, local, ranges)

    def laser(self, t: float, k: int, angles: np.ndarray, ranges: np.ndarray) -> None:
        """Scanner `k`'s beams at `angles` (rad in its own frame, increasing) with `ranges`
        (m; +inf no return, NaN invalid), and its base_link -> laser transform."""
        stamp = _stamp(t)
        link = self.laser_links[k]
        x, y, yaw = self.laser_poses[k]
        with self._lock:
            self._tf.log(FrameTransform(timestamp=stamp, parent_frame_id=BASE,
                                        child_frame_id=link,
                                        translation=Vector3(x=float(x), y=float(y)),
                                        rotation=_yaw(float(yaw))), log_time=_ns(t))
            if len(angles):
                self._scans[k].log(LaserScan(timestamp=stamp, frame_id=link, pose=_pose(0, 0),
                                             start_angle=float(angles[0]),
                                             end_angle=float(angles[-1]),
                                             ranges=np.asarray(ranges, float).tolist()),
                                   log_time=_ns(t))

    def wheels(self, t: float, commanded: np.ndarray, measured: np.ndarray) -> None:
        """Commanded and measured (encoder estimate) wheel speeds, rad/s."""
        self._wheels.log({"commanded": [float(v) for v in commanded],
                          "measured": [float(v) for v in measured]}, log_time=_ns(t))

    def can_frame(self, msg: can.Message) -> None:
        """One bus frame (a transport tap), on the channel of its node and message, in
        protobuf (`vrmap.app.can_protobuf`); its timestamp is the run's clock."""
        topic, name, data = encode_frame(msg.arbitration_id, bytes(msg.data),
                                         msg.is_remote_frame, msg.dlc, msg.is_rx)
        channel = self._can.get(topic)
        if channel is None:
            with self._lock:
                channel = self._can.get(topic)
                if channel is None:
                    channel = self._can[topic] = foxglove.Channel(
                        topic, message_encoding="protobuf", context=self.context,
                        schema=foxglove.Schema(name=name, encoding="protobuf",
                                               data=can_schema(name.rpartition(".")[2])))
        channel.log(data, log_time=_ns(msg.timestamp))

    # ----- the map and the world ---------------------------------------------------------

    def world(self, t: float, bounds: Sequence[float], obstacles: Sequence) -> None:
        """The room (bounds [x0, y0, x1, y1], obstacles: shapely polygons, map frame) and
        the robot's footprint (a disk of `robot_radius`, locked to base_link)."""
        x0, y0, x1, y1 = bounds
        walls = SceneEntity(
            timestamp=_stamp(t), frame_id=MAP, id="walls",
            lines=[_outline(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), _OBSTACLE,
                            0.04)],
            triangles=[_triangles(part, _OBSTACLE) for poly in obstacles
                       for part in shapely.get_parts(poly) if isinstance(part, shapely.Polygon)])
        radius = self.robot_radius
        robot = SceneEntity(
            timestamp=_stamp(t), frame_id=BASE, id="robot", frame_locked=True,
            cylinders=[CylinderPrimitive(pose=_pose(0, 0, z=0.05),
                                         size=Vector3(x=2 * radius, y=2 * radius,
                                                      z=0.1),
                                         bottom_scale=1.0, top_scale=1.0, color=_ROBOT)],
            cubes=[CubePrimitive(pose=_pose(radius * 0.6, 0, z=0.11),
                                 size=Vector3(x=radius * 0.8, y=0.03, z=0.02),
                                 color=_VISITED)])
        with self._lock:
            self._world.log(SceneUpdate(entities=[walls, robot]), log_time=_ns(t))

    def graph(self, t: float, gmap: GraphMap, path: np.ndarray, start, goal) -> None:
        """The whole graph map as it stands: one SceneUpdate that replaces the last, so a
        viewer that seeks shows the map of that moment. `path`: (k, 2) positions so far."""
        stamp = _stamp(t)
        state = (gmap.n, int(gmap.visited[: gmap.n].sum()), gmap.link_count())
        if state != self._graph_state:  # the map only changes at a visit
            self._graph_state = state
            self._graph_parts = self._graph(gmap)
        cells, links, visited, unvisited = self._graph_parts
        entities = [
            SceneEntity(timestamp=stamp, frame_id=MAP, id="cells",
                        triangles=[c[0] for c in cells], lines=[c[1] for c in cells]),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="links", lines=links),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="nodes/visited", spheres=visited),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="nodes/unvisited", spheres=unvisited),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="path", lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, thickness=0.03, pose=_pose(0, 0),
                points=_points(np.asarray(path, float).reshape(-1, 2), 0.01),
                color=_PATH)] if len(path) > 1 else []),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="start", cubes=[CubePrimitive(
                pose=_pose(*start), size=Vector3(x=0.15, y=0.15, z=0.15), color=_START)]),
            SceneEntity(timestamp=stamp, frame_id=MAP, id="goal", cylinders=[CylinderPrimitive(
                pose=_pose(*goal), size=Vector3(x=0.2, y=0.2, z=0.3), bottom_scale=1.0,
                top_scale=0.0, color=_GOAL)]),
        ]
        with self._lock:
            self._map.log(SceneUpdate(entities=entities), log_time=_ns(t))

    def _graph(self, gmap: GraphMap) -> tuple[list, list, list, list]:
        """(cells, links, visited, unvisited nodes) as primitives; a cell is built once."""
        n = gmap.n
        xy, seen = gmap.xy[:n], gmap.visited[:n]
        for i in np.flatnonzero(seen):
            if int(i) not in self._cells:
                self._cells[int(i)] = self._cell(gmap, int(i))
        links = [(gmap.xy[a], gmap.xy[b]) for a in range(n) for b in gmap.adj[a] if a < b]
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.01,
                               pose=_pose(0, 0), points=_points(np.reshape(links, (-1, 2))),
                               color=_LINK)] if links else []
        return (list(self._cells.values()), lines, _markers(xy[seen], _VISITED, 0.06),
                _markers(xy[~seen], _UNVISITED, 0.08))

    def _cell(self, gmap: GraphMap, i: int) -> tuple[TriangleListPrimitive, LinePrimitive]:
        """Node i's cell: a fan of triangles about its centre and its outline, simplified."""
        cell = gmap.cell(i)
        ring = cell.outline(CELL_TOLERANCE)
        fan = np.empty((3 * len(ring), 2))
        fan[0::3] = cell.center
        fan[1::3] = ring
        fan[2::3] = np.roll(ring, -1, axis=0)
        return (TriangleListPrimitive(points=_points(fan), color=_CELL_FILL, pose=_pose(0, 0)),
                _outline(ring, _CELL_EDGE, 0.01))

    def close(self) -> None:
        """Finish the MCAP file (idempotent)."""
        if self._mcap is not None:
            self._mcap.close()
            self._mcap = None
