"""Frontier A*: global search on the graph map, optimistic only about space no cell has seen.

At each decision after the map grew, one A* search from the current node over the real
links ends in a sink reached from

- a visited node whose cell holds the goal, at the exact cost of its goal link, or
- an unvisited node (a frontier: its cell is unknown), at a lower bound of the rest of the
  way that respects every wall seen so far (`Walls.distance`).

Costs are any-angle inside visited cells (Theta*); a frontier behind the robot (its way to
the goal runs back past it) is taken only when nothing else is left, and one whose way runs
back through the visited cells gives way to any other sink nearly as cheap. The route is that
search's cheapest; the robot drives it, shortened through the visited cells (`shortcut`),
turning round a corner inside a cell rather than through its centre (`via`), and searches
again once it has visited a new node (docs/method.md, "How it decides"). A wall distance is
computed only when the search reaches it at the top of its queue and the one it holds is
stale: walls are only ever added, so an old distance is still a lower bound, and it is
still exact if no new wall crosses the path it was measured along.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np

from vrmap.graphmap import GOAL, GraphMap
from vrmap.shortcut import in_cells, pull

MAX_MEASURED = 8
"""Wall distances measured afresh per search at most; past that a frontier's lower bound
(straight line, or a distance measured before new walls came) stands as its estimate, so a
decision's cost stays bounded on a large map (the search stays optimistic)."""
MAX_MEASURED_FAR = 10
"""The same bound where the frontier the search would settle on with its old estimate is
more than STALE_REACH of driving away: a wrong guess there costs the way there and back."""
STALE_REACH = 1.5
"""Driving distance to a frontier up to which its old estimate may decide, m."""
BEHIND = math.cos(math.pi / 4)
"""A frontier whose distance to the goal exceeds the current node's by this share of the
straight way between them or more is behind it (`FrontierPlanner._behind`): in the open,
it lies more than 135 degrees off the way to the goal."""
BEND_SAVES = 0.2
"""A turn inside a visited cell replaces the way through its centre when it is at least
this share shorter."""
DEFER_SHARE = 0.02
"""A frontier whose way to the goal runs back through the visited cells
(`FrontierPlanner._dominated`) gives way to any other sink at most this share dearer."""
DOMINATED_REACH = 2.0
"""A frontier's way to the goal is followed this far, m, for a visited cell it runs back
into (`FrontierPlanner._dominated`)."""
LEAVE_STEP = 0.02
"""Sampling step along the way to the goal when finding where it leaves a cell, m."""
AIM_CELLS = 4
"""A new goal that no visited cell holds is aimed at (rule A-1) from this many of the
visited cells nearest it, their centres within rmax of it and no frontier linked to them
(`FrontierPlanner._aim_at_goal`)."""

@dataclass
class _Estimate:
    """A frontier's distance to the goal around the walls `count` walls ago, and its path."""

    value: float
    path: np.ndarray
    count: int


class FrontierPlanner:
    """Plans on `gmap` to its goal. explore=False: only the visited map (no frontier).
    `next` gives the next node to drive to; `reachable` whether any route exists."""

    name = "frontier"

    def __init__(self, gmap: GraphMap, explore: bool = True, settings=None) -> None:
        self.gmap = gmap
        self.explore = explore
        self.route: list[int] = []
        """Nodes still to drive through, the current one first."""
        self._estimates: dict[int, _Estimate] = {}
        self._via: list[tuple[float, float]] = []
        self._held: dict[tuple[int, int], dict[int, bool]] = {}
        if explore and gmap.goal is not None and not gmap.goal_links:
            self._aim_at_goal()

    def _aim_at_goal(self) -> None:
        """Rule A-1 for a goal set after the cells near it were visited (a map kept across
        trials): an unvisited node where the way to the goal around the walls, from the
        nearest of the AIM_CELLS visited cells nearest it that no frontier is linked to yet,
        first leaves the union of the visited cells (`GraphMap.propose` on the cell it
        leaves). A-1 runs only when a node is expanded, so without this a goal in a pocket
        that earlier trials' cells ring, all visited, has no frontier leading into it and
        is called unreachable."""
        g = self.gmap
        near = g.visited_index.within(g.xy, *g.goal.tolist(), g.params.rmax)
        near = near[[all(g.visited[m] for m in g.adj[n]) for n in near.tolist()]]
        for n in near[np.argsort(np.hypot(*(g.xy[near] - g.goal).T))][:AIM_CELLS].tolist():
            path = self._estimate(n).path
            if len(path) < 2:
                continue
            pts, _ = _along(path, LEAVE_STEP, math.inf)
            pts = np.vstack((path[:1], pts, path[-1:]))
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            cells = g.visited_index.within(g.xy, *((lo + hi) / 2).tolist(),
                                           float(np.hypot(*(hi - lo))) / 2 + g.max_radius)
            inside = in_cells(g, cells, pts)
            held = inside.any(axis=0)
            if held.all():
                continue
            out = int(np.argmin(held))  # the first point in no cell
            c = int(cells[np.argmax(inside[:, out - 1])])  # a cell the way leaves there
            dx, dy = pts[out] - g.xy[c]
            if g.propose(c, math.atan2(dy, dx)) is not None:
                return

    def observe(self, current: int, scan) -> None:
        """After `current` was expanded from `scan`: store the walls it saw, add a frontier
        node where the shortest way to the goal around them leaves its cell, replan."""
        g = self.gmap
        g.walls.add_scan(scan)
        self.route = []
        if self.explore and g.goal is not None and not g.goal_in_cell(current):
            path = self._estimate(current).path
            if len(path):
                angle = _leaving_angle(g.cell(current), path)
                if angle is not None:
                    g.propose(current, angle)

    @staticmethod
    def unreachable(explore: bool) -> str:
        return ("no goal link, and no unvisited node with a way to the goal past the walls "
                "seen, is reachable" if explore else "the known map has no route to the goal")

    def reachable(self, current: int) -> bool:
        """Plan from `current` if no route is held; False if no route can exist."""
        if not self.route or self.route[0] != current:
            self.route = self._search(current)
        return bool(self.route)

    def next(self, current: int) -> int:
        """The farthest node of the route the robot reaches in a straight line inside the
        visited cells (or the next one)."""
        if not self.reachable(current):
            raise RuntimeError("no route: ask reachable() first")
        g = self.gmap
        points = np.array([g.position(n) for n in self.route])
        j = pull(g, points, farthest=not self.explore)
        self._via = []
        if self.explore and j == 1 and len(self.route) > 2 and g.visited[self.route[1]]:
            corner = self._bend(current, self.route[1], self.route[2])
            if corner is not None:  # round the corner, not through the centre
                self._via, j = [(float(corner[0]), float(corner[1]))], 2
        self.route = self.route[j:]
        return self.route[0]

    def via(self) -> list[tuple[float, float]]:
        """Points to drive through on the way to the node `next` gave (map frame, m)."""
        return self._via

    def _bend(self, a: int, c: int, b: int) -> np.ndarray | None:
        """Where to turn going from a to b inside the visited cell c, if that way is at
        least BEND_SAVES shorter than through c's centre; None otherwise."""
        g = self.gmap
        cell = g.cell(c)
        pa, pb = g.position(a), g.position(b)
        through = np.hypot(*(cell.center - pa)) + np.hypot(*(cell.center - pb))
        # None unless the cell holds a and b
        return cell.bend(pa, pb, g.params.inset, (1 - BEND_SAVES) * through)

    # ----- the search -------------------------------------------------------------------

    def _search(self, start: int) -> list[int]:
        """Nodes from `start` to the chosen sink, ending in GOAL for a goal link; [] if none."""
        g = self.gmap
        goal = g.goal
        gx, gy = float(goal[0]), float(goal[1])
        xy = g.xy
        visited = g.visited
        explore = self.explore
        tie = itertools.count()
        cost = {start: 0.0}
        parent = {start: start}
        closed = set()
        measured = 0
        behind = None
        """The best frontier whose way to the goal leads back past `start`."""
        deferred = None
        """(cost to beat, route) of the best frontier whose way runs back through the cells."""
        heap = [(math.hypot(xy[start, 0] - gx, xy[start, 1] - gy), next(tie), start, 0.0)]
        while heap:
            if deferred is not None and heap[0][0] > deferred[0]:
                return deferred[1]
            _, _, n, gn = heapq.heappop(heap)
            if n < 0:  # a sink entry: n = -3 - via
                via = -3 - n
                if visited[via]:
                    return self._path(parent, via) + [GOAL]
                old = self._estimates.get(via)
                if old is None or old.count != g.walls.count:
                    if measured >= (MAX_MEASURED if gn <= STALE_REACH else MAX_MEASURED_FAR):
                        return self._path(parent, via)
                    measured += 1
                self._estimate(via)  # brought up to date for _lower
                value = self._lower(via, parent[via])
                if not math.isfinite(value):  # the walls close the goal off from here
                    continue
                if gn + value > _key(heap):
                    heapq.heappush(heap, (gn + value, next(tie), n, gn))
                elif self._behind(start, via, value):
                    behind = behind or self._path(parent, via)
                elif self._dominated(via, gn, cost, closed):
                    if deferred is None:
                        deferred = ((gn + value) * (1 + DEFER_SHARE), self._path(parent, via))
                else:
                    return self._path(parent, via)
                continue
            if n in closed:
                continue
            closed.add(n)
            if explore and not visited[n] and n not in g.goal_links:
                lower = self._lower(n, parent[n])
                if math.isfinite(lower):
                    heapq.heappush(heap, (gn + lower, next(tie), -3 - n, gn))
            ms = [m for m in g.adj[n] if m not in closed and (explore or visited[m])]
            goal_link = g.goal_links.get(n)
            # any angle (Theta*): straight from n's parent where n's cell holds the segment
            pp = parent[n]
            seen = np.zeros(len(ms) + 1, bool)
            if pp != n and visited[n] and (ms or goal_link is not None):
                seen = self._holds(n, pp, ms, goal_link is not None)
            if goal_link is not None:
                via_parent = cost[pp] + math.hypot(xy[pp, 0] - gx, xy[pp, 1] - gy)
                heapq.heappush(heap, (via_parent if seen[-1] else gn + goal_link,
                                      next(tie), -3 - n, gn))
            for m, straight in zip(ms, seen.tolist(), strict=False):
                if straight:
                    gm, pm = cost[pp] + math.hypot(xy[pp, 0] - xy[m, 0], xy[pp, 1] - xy[m, 1]), pp
                else:
                    gm, pm = gn + g.adj[n][m], n
                if gm < cost.get(m, math.inf):
                    cost[m] = gm
                    parent[m] = pm
                    heapq.heappush(heap, (gm + math.hypot(xy[m, 0] - gx, xy[m, 1] - gy),
                                          next(tie), m, gm))
        return deferred[1] if deferred else behind or []

    def _holds(self, n: int, a: int, ms: list[int], goal: bool) -> np.ndarray:
        """(len(ms) + 1,) whether the visited cell n holds the segment from node a to each
        node of ms and, last, to the goal if `goal`. Kept for the nodes: a visited cell and
        the nodes' positions never change."""
        g = self.gmap
        known = self._held.setdefault((n, a), {})
        new = [m for m in ms if m not in known]
        out = np.zeros(len(ms) + 1, bool)
        if new or goal:
            ends = np.concatenate((g.xy[new], g.goal[None])) if goal else g.xy[new]
            held = g.cell(n).holds(g.xy[a], ends)
            known.update(zip(new, held.tolist(), strict=False))
            out[-1] = goal and held[-1]
        out[:-1] = [known[m] for m in ms]
        return out

    def _behind(self, start: int, u: int, value: float) -> bool:
        """True if the frontier u, `value` from the goal around the walls, lies behind
        `start`: its way to the goal runs back (almost) straight past start, so driving to
        u can only show more of a way that start already has."""
        if u == start:
            return False
        here = self._estimate(start)
        away = float(np.hypot(*(self.gmap.xy[u] - self.gmap.xy[start])))
        return value >= here.value + BEHIND * away

    def _dominated(self, u: int, gu: float, cost: dict[int, float], closed: set) -> bool:
        """True if the frontier u, reached at cost gu, is no way to the goal of its own: its
        way to the goal runs back into a visited cell that does not hold u and whose node
        the search has reached, and through that node the point where it does is no
        farther than through u."""
        g = self.gmap
        path = self._estimate(u).path
        if len(path) < 2:
            return False
        pts, s = _along(path, LEAVE_STEP, DOMINATED_REACH)
        if not len(pts):
            return False
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        near = g.visited_index.within(g.xy, *((lo + hi) / 2).tolist(),
                                      float(np.hypot(*(hi - lo))) / 2 + g.max_radius)
        near = np.array([c for c in near.tolist() if c in closed], np.intp)  # reached ones
        if not near.size:
            return False
        inside = in_cells(g, near, np.vstack((g.xy[u], pts)))
        other = ~inside[:, 0]  # the cells that do not hold u
        rows, ks = np.nonzero(inside[other, 1:])
        near = near[other]
        through = (np.array([cost[c] for c in near.tolist()])[rows]
                   + np.hypot(*(pts[ks] - g.xy[near[rows]]).T))
        return bool((through <= gu + s[ks]).any())

    def _lower(self, u: int, via: int) -> float:
        """A lower bound of the frontier u's distance to the goal around the walls: its
        last estimate (or the straight line), and the distance measured from the node `via`
        it was reached from less the straight way between them (which lies in a visited
        cell, and no wall crosses a cell)."""
        g = self.gmap
        est = self._estimates.get(u)
        lower = est.value if est else float(np.hypot(*(g.xy[u] - g.goal)))
        at = self._estimates.get(via) if via != u else None
        if at is not None:
            lower = max(lower, at.value - float(np.hypot(*(g.xy[u] - g.xy[via]))))
        return lower

    def _estimate(self, u: int) -> _Estimate:
        """Node u's wall distance to the goal, brought up to date: kept if no wall added
        since crosses its path, else measured again."""
        g = self.gmap
        walls = g.walls
        est = self._estimates.get(u)
        if est is not None and est.count == walls.count:
            return est
        if est is not None and (not math.isfinite(est.value) or not walls.crossed(
                est.path[:-1], est.path[1:], est.count).any()):
            est.count = walls.count
            return est
        value, path = walls.distance(g.xy[u], g.goal)
        est = _Estimate(value, path, walls.count)
        self._estimates[u] = est
        return est

    @staticmethod
    def _path(parent: dict[int, int], end: int) -> list[int]:
        out = [end]
        while parent[out[-1]] != out[-1]:
            out.append(parent[out[-1]])
        return out[::-1]


def _along(path: np.ndarray, step: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `step` m along the polyline `path` up to `reach` m from its start (or
    its end), and their distances along it, m."""
    legs = np.diff(path, axis=0)
    length = np.hypot(*legs.T)
    total = np.concatenate(([0.0], np.cumsum(length)))
    s = np.arange(step, min(total[-1], reach), step)
    leg = np.minimum(np.searchsorted(total, s, side="right") - 1, len(legs) - 1)
    pts = path[leg] + ((s - total[leg]) / np.maximum(length[leg], 1e-12))[:, None] * legs[leg]
    return pts, s


def _leaving_angle(cell, path: np.ndarray) -> float | None:
    """Direction from the cell's centre (rad) of the first point where the polyline `path`
    (starting at the centre) leaves the cell, sampled every LEAVE_STEP m; None if it
    stays inside."""
    pts, _ = _along(path, LEAVE_STEP, 2 * cell.radius + LEAVE_STEP)
    out = np.flatnonzero(~cell.contains(pts))
    if out.size == 0:
        return None
    dx, dy = pts[out[0]] - cell.center
    return math.atan2(dy, dx)


def _key(heap: list) -> float:
    return heap[0][0] if heap else math.inf
