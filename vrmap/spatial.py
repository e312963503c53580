"""A uniform-grid spatial index of points: radius queries without scanning every point."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np


class GridIndex:
    """Buckets of point ids on a square grid of side `cell` (m); points never move.

    A query visits only the buckets overlapping the query disk, so its cost depends on the
    local density, not on how many points the map holds.
    """

    def __init__(self, cell: float) -> None:
        self.cell = float(cell)
        self._buckets: dict[tuple[int, int], list[int]] = defaultdict(list)

    def _key(self, x: float, y: float) -> tuple[int, int]:
        return math.floor(x / self.cell), math.floor(y / self.cell)

    def insert(self, pid: int, x: float, y: float) -> None:
        self._buckets[self._key(x, y)].append(pid)

    def near(self, x: float, y: float, radius: float) -> list[int]:
        """Ids of points whose bucket overlaps the disk (a superset of the points within it)."""
        i0, j0 = self._key(x - radius, y - radius)
        i1, j1 = self._key(x + radius, y + radius)
        out: list[int] = []
        get = self._buckets.get
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                ids = get((i, j))
                if ids:
                    out.extend(ids)
        return out

    def within(self, xy: np.ndarray, x: float, y: float, radius: float) -> np.ndarray:
        """Ids of points within `radius` of (x, y); `xy` holds every point's position by id."""
        ids = np.array(self.near(x, y, radius), dtype=np.int64)
        if ids.size == 0:
            return ids
        p = xy[ids]
        dx, dy = p[:, 0] - x, p[:, 1] - y
        return ids[dx * dx + dy * dy <= radius * radius]
