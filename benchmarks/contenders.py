"""The contenders of the comparison, each run once on one world and start/goal pair.

All robot contenders drive a KinematicBase (PyBullet rays, robot placed at each target)
through a MeteredBase, so the simulator's ray casting is excluded from their CPU figures.
The robot is a RobotDescription (docs/your-robot.md): its scanners scan, and every
contender plans for the same rho (graph maps: Params.rho; D* Lite: its grid's obstacle
growth; optimum: the C-space). A run succeeds when it reaches the goal and its driven track
keeps the robot's disk (its footprint radius) clear of every obstacle and wall of the true
world.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import shapely

from benchmarks.gridnav import GridNavigator
from benchmarks.memory import deep_sizeof
from benchmarks.metered import BudgetExceeded, MeteredBase
from benchmarks.occupancy import OccupancyGrid
from benchmarks.pairs import Pair
from robot.description import RobotDescription
from robot.sim import Simulator
from robot.sim_bases import KinematicBase
from robot.sim_lidar import SimLidar
from robot.world import World
from vrmap.graphmap import GraphMap
from vrmap.navigator import Navigator
from vrmap.params import Params, RunSettings

MOVE_BUDGET = 1000
"""Moves (vrmap: node moves; D* Lite: legs) a run may use."""
CPU_BUDGET_S = 60.0
"""Planning CPU seconds a run may use."""
GRID_CELL = 0.05
"""D* Lite occupancy cell, m."""
LEG_M = 0.5
"""D* Lite drives this far along its plan between rescans, m."""

CONTENDERS = {
    "vrmap": (Params(), "frontier"),  # rho: replaced by the run's
    "vrmap-rtastar": (Params(), "rtastar"),
    "uniform-0.3": (Params(rmin=0.3, rmax=0.3), "rtastar"),
    "uniform-1.2": (Params(rmin=1.2, rmax=1.2), "rtastar"),
    "dstar-lite": None,
    "optimum": None,
}
"""Contender name -> (vrmap Params, planner) for graph-map contenders, or None. Each run
plans with its own rho in place of these Params' default."""


@dataclass
class Record:
    """One run. status: reached | unreachable | step_limit | budget | fault | collision.
    moves: node moves (graph maps), rescans (D* Lite: one per leg, each followed by a plan
    repair), path legs (optimum). path_m: driven (optimum: its length), m. optimum_m: the
    pair's known-map optimum, m. cpu_s: planning CPU, s. elements: nodes + links + wall
    segments, grid cells, or C-obstacle polygon vertices. memory_b: bytes the method keeps (see
    benchmarks.memory). max_links: most links at one node (graph maps only). clearance_m:
    smallest distance from the track to an obstacle or wall, m. decision_ms: the wall-clock
    time of each node visit's decision (graph maps only; vrmap.navigator.RunResult), ms."""

    world: str
    pair: int
    contender: str
    status: str
    moves: int
    path_m: float
    optimum_m: float
    cpu_s: float
    elements: int
    memory_b: int
    max_links: int | None
    clearance_m: float
    decision_ms: list[float] = dataclasses.field(default_factory=list, repr=False)

    @property
    def success(self) -> bool:
        return self.status == "reached"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


class Setup:
    """A world with the robot's simulator and lidar, reused across runs (pose and noise seed
    reset); every contender plans for C-space radius `rho`, m."""

    def __init__(self, key: str, world: World, start, robot: RobotDescription,
                 rho: float) -> None:
        self.key = key
        self.world = world
        self.robot = robot
        self.rho = rho
        self.sim = Simulator(world, start=start, robot=robot)
        self.lidar = SimLidar(self.sim)
        xmin, ymin, xmax, ymax = world.bounds
        self.walls = shapely.box(xmin, ymin, xmax, ymax).exterior
        shapely.prepare(self.walls)

    def base(self, pair: Pair) -> KinematicBase:
        """A fresh kinematic base at the pair's start, the sensor noise seeded by the pair."""
        self.sim.set_pose(*pair.start, 0.0)
        self.sim.rng = np.random.default_rng(pair.seed)
        return KinematicBase(self.sim, self.lidar)

    def clearance(self, track) -> float:
        """Smallest distance from the polyline `track` to the true obstacles and walls, m."""
        line = shapely.LineString(track) if len(track) > 1 else shapely.Point(track[0])
        union = self.world.obstacle_union()
        d = self.walls.distance(line)
        return d if union.is_empty else min(d, union.distance(line))


def run(setup: Setup, pair: Pair, name: str) -> Record:
    """Run contender `name` on `pair` in `setup`."""
    if name == "optimum":
        return _optimum(setup, pair)
    base = MeteredBase(setup.base(pair), CPU_BUDGET_S)
    spec = CONTENDERS[name]
    if spec is None:
        grid = OccupancyGrid(setup.world.bounds, GRID_CELL, setup.rho,
                             setup.robot.footprint_radius)
        nav = GridNavigator(base, grid, LEG_M, MOVE_BUDGET)

        def size():
            return grid.cells, deep_sizeof(grid, nav.planner), None
    else:
        params, planner = spec
        gmap = GraphMap(dataclasses.replace(params, rho=setup.rho))
        nav = Navigator(base, gmap, RunSettings(max_moves=MOVE_BUDGET, planner=planner))

        def size():
            return (gmap.n + gmap.link_count() + gmap.walls.count, _graph_bytes(gmap),
                    gmap.max_links_per_node())
    decisions: list[float] = []
    try:
        result = nav.run(pair.goal)
        status = result.status
        if spec is not None:
            decisions = [1e3 * t for t in result.decision_s]
    except BudgetExceeded:
        status = "budget"
    cpu = base.planning_s()
    moves = base.moves if spec is not None else nav.legs
    clearance = setup.clearance(base.track)
    if status == "reached" and clearance < setup.robot.footprint_radius:
        status = "collision"
    return Record(setup.key, pair.index, name, status, moves, base.travelled_m,
                  pair.optimum, cpu, *size(), clearance, decisions)


def _graph_bytes(gmap: GraphMap) -> int:
    """deep_sizeof the graph map, less the rows its per-node and per-wall arrays hold in
    reserve (they grow by doubling)."""
    per_node = sum(a[0].nbytes for a in (gmap.xy, gmap.visited, gmap.radius, gmap.f))
    return (deep_sizeof(gmap) - (len(gmap.xy) - gmap.n) * per_node
            - gmap.walls.reserved_bytes())


def _optimum(setup: Setup, pair: Pair) -> Record:
    """World.shortest_path on the known map (its C-space built beforehand); elements: vertices
    of the C-obstacle polygons, memory: 16 bytes per vertex."""
    rho = setup.rho
    world = setup.world
    world.shortest_path(pair.start, pair.start, rho)  # builds and caches C-free space
    t = time.process_time()
    length, waypoints = world.shortest_path(pair.start, pair.goal, rho)
    cpu = time.process_time() - t
    vertices = shapely.get_num_coordinates(world.cspace(rho))
    status = "reached" if math.isfinite(length) else "unreachable"
    return Record(setup.key, pair.index, "optimum", status, max(len(waypoints) - 1, 0), length,
                  pair.optimum, cpu, int(vertices), int(16 * vertices), None,
                  setup.clearance(waypoints) if waypoints else math.nan)
