"""D* Lite (Koenig & Likhachev 2002, the optimized version of their Fig. 4) on an 8-connected grid.

The search runs backward from the goal; `g` and `rhs` are costs-to-goal in integer units of
1/1000 cell (a straight step costs STRAIGHT, a diagonal DIAGONAL): integer keys tie exactly,
where float sums of 1 and sqrt 2 differ in the last bit and end the search too early. `km`
keeps the keys of queued vertices valid as the start moves. The priority queue is a binary
heap with lazy deletion: `open[u]` is u's live heap entry, and stale entries are dropped
when they surface.

Edge costs come from a shared C-space bytearray `blocked` (1 = blocked; its outer ring must
be blocked, so no neighbour index leaves the array). A move u -> v is allowed when v is
free and, for a diagonal, both cells beside it are free (no corner cutting). A blocked cell
cannot be entered, and none but the robot's own cell may be left: a robot whose cell turns
blocked can still drive out. Blocking only grows between `move_start` calls (see
benchmarks.occupancy), so `update` needs to revisit only vertices with a finite rhs.
"""

from __future__ import annotations

import math
from heapq import heappop, heappush, heapreplace

INF = math.inf
STRAIGHT = 1000
"""Cost of a straight step, 1/1000 cell."""
DIAGONAL = 1414
"""Cost of a diagonal step, 1/1000 cell (sqrt 2 rounded; the octile heuristic uses the same
weights, so it is the exact cost on an empty grid and stays consistent)."""


def directions(width: int) -> list[tuple[int, int, int, int]]:
    """(offset, cost, corner_a, corner_b) of the 8 moves; corners are 0 for straight moves.

    For a move from x to x + offset the cells beside it are x + corner_a and x + corner_b;
    the same offsets, taken from x, give the cells beside the move x + offset -> x.
    """
    out = []
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                diagonal = bool(dr and dc)
                out.append((dr * width + dc, DIAGONAL if diagonal else STRAIGHT,
                            dr * width if diagonal else 0, dc if diagonal else 0))
    return out


class DStarLite:
    """Shortest paths to `goal` on the grid `blocked` (row length `width`) from a moving start."""

    def __init__(self, blocked: bytearray, width: int, start: int, goal: int) -> None:
        self.blocked = blocked
        self.width = width
        self.dirs = directions(width)
        n = len(blocked)
        self.g = [INF] * n
        self.rhs = [INF] * n
        self.km = 0
        self.heap: list[tuple] = []
        self.open: dict[int, tuple] = {}
        self.start = self.last = start
        self._start_rc = divmod(start, width)
        self.goal = goal
        self.rhs[goal] = 0
        self._push(goal)

    def h(self, a: int, b: int) -> int:
        """Octile distance between cells a and b in cost units (consistent with the edges)."""
        ra, ca = divmod(a, self.width)
        rb, cb = divmod(b, self.width)
        dx, dy = abs(ca - cb), abs(ra - rb)
        return STRAIGHT * (dx + dy) + (DIAGONAL - 2 * STRAIGHT) * min(dx, dy)

    def _push(self, s: int) -> None:
        """UpdateVertex(s): (re)queue s with its current key if inconsistent, else dequeue."""
        g, r = self.g[s], self.rhs[s]
        if g == r:
            self.open.pop(s, None)
            return
        m = g if g < r else r
        sr, sc = self._start_rc
        row, col = divmod(s, self.width)
        dx, dy = abs(col - sc), abs(row - sr)
        entry = (m + STRAIGHT * (dx + dy) + (DIAGONAL - 2 * STRAIGHT) * (dx if dx < dy else dy)
                 + self.km, m, s)
        old = self.open.get(s)
        if old is None or old[0] != entry[0] or old[1] != entry[1]:
            self.open[s] = entry
            heappush(self.heap, entry)

    def _best(self, s: int) -> float | int:
        """min over moves s -> v of cost + g(v); INF for a blocked cell other than the start."""
        if self.blocked[s] and s != self.start:
            return INF
        return min((c for c, _ in self._moves(s)), default=INF)

    def move_start(self, start: int) -> None:
        """The robot is now in cell `start`: raise km and re-cost the old and new start cells."""
        old = self.start
        self.km += self.h(self.last, start)
        self.last = self.start = start
        self._start_rc = divmod(start, self.width)
        for s in {old, start}:
            if self.blocked[s] and s != self.goal:
                self.rhs[s] = self._best(s)
                self._push(s)

    def update(self, changed) -> None:
        """Cells in `changed` turned blocked: re-cost every vertex whose moves they touch."""
        rhs, goal, w = self.rhs, self.goal, self.width
        touched = set()
        for x in changed:
            x = int(x)
            touched.update((x - w - 1, x - w, x - w + 1, x - 1, x, x + 1,
                            x + w - 1, x + w, x + w + 1))
        for s in touched:
            if s == goal or rhs[s] == INF:
                continue
            best = self._best(s)
            if best != rhs[s]:
                rhs[s] = best
                self._push(s)

    def compute(self) -> None:
        """ComputeShortestPath: settle vertices until the start's cost is exact."""
        g, rhs, blocked, heap, open_ = self.g, self.rhs, self.blocked, self.heap, self.open
        start, km = self.start, self.km
        w = self.width
        sr, sc = divmod(start, w)
        k = DIAGONAL - 2 * STRAIGHT
        while heap:
            top = heap[0]
            u = top[2]
            if open_.get(u) is not top:
                heappop(heap)
                continue
            gs, rs = g[start], rhs[start]
            ms = gs if gs < rs else rs
            if not ((top[0], top[1]) < (ms + km, ms) or rs > gs):
                break
            gu, ru = g[u], rhs[u]
            m = gu if gu < ru else ru
            r, c = divmod(u, w)
            dx, dy = abs(c - sc), abs(r - sr)
            key = (m + STRAIGHT * (dx + dy) + k * (dx if dx < dy else dy) + km, m, u)
            if top < key:
                open_[u] = key
                heapreplace(heap, key)
                continue
            if gu > ru:
                g[u] = ru
                del open_[u]
                heappop(heap)
                if blocked[u]:
                    continue  # only the start may be blocked, and nothing can enter it
                for s, cost in self._predecessors(u):
                    v = cost + ru
                    if v < rhs[s]:
                        rhs[s] = v
                        self._push(s)
            else:
                g[u] = INF
                self._push(u)
                if blocked[u]:
                    continue
                for s, cost in self._predecessors(u):
                    if rhs[s] == cost + gu:
                        rhs[s] = self._best(s)
                        self._push(s)

    def next_cell(self, s: int) -> int | None:
        """The move s -> v minimising cost + g(v), or None when every move costs INF."""
        best, arg = INF, None
        for c, v in self._moves(s):
            if c < best:
                best, arg = c, v
        return arg

    def _predecessors(self, u: int):
        """(s, cost) for every cell s whose move s -> u is open, the goal excepted."""
        blocked, goal, start = self.blocked, self.goal, self.start
        for d, cost, a, b in self.dirs:
            s = u + d
            if s == goal or (blocked[s] and s != start):
                continue
            if not (a and (blocked[u + a] or blocked[u + b])):
                yield s, cost

    def _moves(self, s: int):
        """(cost + g(v), v) for every open move s -> v (no corner cutting)."""
        blocked, g = self.blocked, self.g
        for d, cost, a, b in self.dirs:
            v = s + d
            if not (blocked[v] or (a and (blocked[s + a] or blocked[s + b]))):
                yield cost + g[v], v

    def cost_to_goal(self) -> float:
        """Cost from the start to the goal, cells (rhs of the start: exact after `compute`,
        even where g is not); INF: no path on the current map."""
        return self.rhs[self.start] / STRAIGHT
