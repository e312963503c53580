"""Navigation in an unknown room with D* Lite on an occupancy grid (the classic baseline).

Loop: scan, update the grid, repair the plan (D* Lite), drive along it for up to `leg` m,
repeat. A leg ends early before a plan cell no scan has observed, so the robot never drives
into space it has not seen (it rescans there instead). Along a leg the plan's cell path is
shortened by string pulling: the robot drives straight to the farthest plan cell whose
segment `OccupancyGrid.clear_line` accepts, otherwise cell by cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from benchmarks.dstar_lite import INF, DStarLite
from benchmarks.occupancy import UNKNOWN, OccupancyGrid
from vrmap.base import Base


@dataclass
class GridResult:
    """status: reached | unreachable | step_limit | fault; legs: drive legs (a rescan and a
    plan repair after each)."""

    status: str
    legs: int


class GridNavigator:
    """Drives `base` to a goal with D* Lite over `grid`; `leg` m between rescans, at most
    `max_legs` legs."""

    def __init__(self, base: Base, grid: OccupancyGrid, leg: float = 0.5,
                 max_legs: int = 2000) -> None:
        self.base = base
        self.grid = grid
        self.leg = leg
        self.max_legs = max_legs
        self.planner: DStarLite | None = None
        self.legs = 0
        """Legs driven in the current or last run."""

    def run(self, goal) -> GridResult:
        """One trial from the base's current position to `goal` (map frame, m)."""
        grid, base = self.grid, self.base
        goal = (float(goal[0]), float(goal[1]))
        pos = base.pose()[:2]
        here, target = grid.index(pos), grid.index(goal)
        self.planner = planner = DStarLite(grid.blocked_bytes, grid.width, here, target)
        self.legs = 0
        while True:
            planner.update(grid.integrate(base.scan(), pos))
            planner.compute()
            if here == target:
                status = "reached" if self._drive([goal]) else "fault"
                break
            if planner.cost_to_goal() == INF:
                status = "unreachable"
                break
            if self.legs >= self.max_legs:
                status = "step_limit"
                break
            cells = self._plan_ahead(here)
            points = [grid.centre(c) for c in cells]
            if cells[-1] == target:
                points[-1] = goal
            if not self._drive(self._pull(pos, points)):
                status = "fault"
                break
            self.legs += 1
            pos = base.pose()[:2]
            here = cells[-1]
            planner.move_start(here)
        return GridResult(status, self.legs)

    def _plan_ahead(self, here: int) -> list[int]:
        """Plan cells after `here`, up to `leg` m or the goal, stopping before an unobserved
        cell (but taking at least one)."""
        planner, state, cell = self.planner, self.grid.state, self.grid.cell
        out, length, s = [], 0.0, here
        while length < self.leg and s != planner.goal:
            nxt = planner.next_cell(s)
            if nxt is None or (out and state[nxt] == UNKNOWN):
                break
            length += cell if abs(nxt - s) in (1, self.grid.width) else cell * math.sqrt(2.0)
            out.append(nxt)
            s = nxt
        return out

    def _pull(self, pos, points: list) -> list:
        """String pulling: from `pos`, the farthest point of `points` reachable in a straight
        clear line, repeatedly; falls back to the next point."""
        out, cur, i = [], pos, 0
        while i < len(points):
            j = len(points) - 1
            while j > i and not self.grid.clear_line(cur, points[j]):
                j -= 1
            cur = points[j]
            out.append(cur)
            i = j + 1
        return out

    def _drive(self, points: list) -> bool:
        """Move through `points` in order; False if a move did not arrive."""
        for x, y in points:
            if self.base.move_to(x, y).status != "arrived":
                self.base.stop()
                return False
        return True
