"""The navigation loop (docs/method.md, "The navigation loop"; paper Fig. 3) over any `Base`."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from vrmap.base import Base
from vrmap.errors import SensorError
from vrmap.freespace import free_distance
from vrmap.graphmap import GOAL, GraphMap
from vrmap.params import RunSettings
from vrmap.planners import PLANNERS


@dataclass
class RunResult:
    """What one trial did; `to_dict` gives the fields of result.json (docs/architecture.md)."""

    status: str
    message: str
    planner: str
    start: tuple[float, float]
    goal: tuple[float, float]
    moves: int
    path_length_m: float
    waypoints: list[tuple[float, float]]
    nodes: int
    visited_nodes: int
    links: int
    max_links_per_node: int
    decision_s: list[float] = field(repr=False)
    sim_time_s: float
    wall_time_s: float
    timing: dict[str, float] | None = None
    """Where the wall time went (`wall_s`, `engine_s`, `rays_s`, `planning_s`, `other_s`),
    filled in by whoever knows the simulator's share (`vrmap.app.commands.common`)."""

    @property
    def planning_s(self) -> float:
        """Wall time of the visits' map building and deciding, s."""
        return float(sum(self.decision_s))

    @property
    def reached(self) -> bool:
        return self.status == "reached"

    def decision_ms(self) -> dict[str, float]:
        """Median, p99 and max decision time per node visit, ms."""
        if not self.decision_s:
            return {"median": 0.0, "p99": 0.0, "max": 0.0}
        ms = np.asarray(self.decision_s) * 1e3
        return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
                "max": float(ms.max())}

    def to_dict(self) -> dict:
        d = asdict(self)
        del d["decision_s"]
        if d["timing"] is None:
            del d["timing"]
        d["decision_ms"] = self.decision_ms()
        d["start"], d["goal"] = list(self.start), list(self.goal)
        d["waypoints"] = [list(w) for w in self.waypoints]
        return d


Observer = Callable[[GraphMap, int], None]
"""Called after each node visit with the map and the current node id."""


class Navigator:
    """Drives `base` to goals, growing `gmap`; the map carries over between `run` calls.
    `settings` (planner, look-ahead, move budget) apply to every run until changed."""

    def __init__(self, base: Base, gmap: GraphMap, settings: RunSettings | None = None,
                 observer: Observer | None = None) -> None:
        self.base = base
        self.gmap = gmap
        self.settings = settings or RunSettings()
        self.observer = observer

    def run(self, goal, explore: bool = True) -> RunResult:
        """One trial from the base's current position to `goal` (map frame, m).

        explore=False plans on the visited map only and builds nothing (the paper's third
        trial, "path planning only"): it ends `unreachable` if the known map has no route.
        """
        gmap, base, p, run = self.gmap, self.base, self.gmap.params, self.settings
        wall0, sim0 = time.perf_counter(), base.sim_time()
        goal = (float(goal[0]), float(goal[1]))
        gmap.set_goal(goal)
        planner = PLANNERS[run.planner](gmap, explore, run)
        x, y, _ = base.pose()
        current = gmap.start_node(x, y)
        waypoints = [tuple(map(float, gmap.xy[current]))]
        moves, travelled, decisions = 0, 0.0, []
        status, message = "step_limit", f"move budget of {run.max_moves} used up"
        try:
            while True:
                if explore and not gmap.visited[current]:
                    try:
                        scan = base.scan()
                    except SensorError as exc:
                        base.stop()
                        status, message = "fault", f"scan failed: {exc}"
                        break
                    t0 = time.perf_counter()
                    d = free_distance(scan, gmap.xy[current], p.rho, p.m, p.rmax)
                    gmap.expand(current, d)
                    planner.observe(current, scan)
                else:
                    t0 = time.perf_counter()
                via = []
                if gmap.goal_in_cell(current):
                    decisions.append(time.perf_counter() - t0)
                    target, nxt = goal, GOAL
                elif not planner.reachable(current):
                    decisions.append(time.perf_counter() - t0)
                    status, message = "unreachable", planner.unreachable(explore)
                    break
                else:
                    nxt = planner.next(current)
                    via = planner.via()
                    decisions.append(time.perf_counter() - t0)
                    target = tuple(gmap.position(nxt))
                if self.observer:
                    self.observer(gmap, current)
                arrived = True
                for point in [*via, target]:
                    if moves >= run.max_moves:
                        arrived = False
                        break
                    result = base.move_to(*point)
                    moves += 1
                    travelled += result.travelled_m
                    if result.status != "arrived":
                        base.stop()
                        status = "fault"
                        message = result.message or f"move ended: {result.status}"
                        arrived = False
                        break
                    waypoints.append((float(point[0]), float(point[1])))
                if not arrived:
                    break
                if nxt == GOAL:
                    status, message = "reached", "goal reached"
                    break
                current = nxt
        finally:
            gmap.clear_goal()
        return RunResult(
            status=status, message=message, planner=run.planner, start=waypoints[0],
            goal=goal, moves=moves,
            path_length_m=travelled, waypoints=waypoints, nodes=gmap.n,
            visited_nodes=int(gmap.visited[: gmap.n].sum()), links=gmap.link_count(),
            max_links_per_node=gmap.max_links_per_node(), decision_s=decisions,
            sim_time_s=base.sim_time() - sim0, wall_time_s=time.perf_counter() - wall0)
