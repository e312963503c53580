"""An occupancy grid built from the simulator's scans, and its C-space (obstacles grown by rho).

The grid covers the world's bounds (the room's extent is known; its contents are not) with
square cells of `cell` m, plus a border of `pad` cells that counts as blocked. Cells are
addressed by one flat index `r * width + c` (row r along y, column c along x, padding
included), so the planner indexes a bytearray without bounds checks.

Each scan marks the cells its beams pass through FREE (sampled at half-cell spacing, up to
half a cell before the hit) and the cells of its hits OCCUPIED. OCCUPIED is sticky: the
worlds are static, and a beam grazing a wall would otherwise erase the wall's cells.
Unknown cells are assumed free by the planner. `blocked` is the C-space grid: a cell is
blocked when its centre lies within rho of an occupied cell's square, or in the border.
Blocking only ever grows, so edge costs only ever rise.
"""

from __future__ import annotations

import math

import numpy as np

from vrmap.scan import Scan

UNKNOWN, FREE, OCCUPIED = 0, 1, 2


def disk_offsets(radius: float, cell: float, to_square: bool) -> np.ndarray:
    """(k, 2) integer (dr, dc) offsets of cells within `radius` m of the centre cell.

    to_square: measure from a cell's centre to the centre cell's square (obstacle growth);
    otherwise centre to centre.
    """
    n = int(math.ceil(radius / cell)) + 1
    d = np.arange(-n, n + 1)
    dr, dc = np.meshgrid(d, d, indexing="ij")
    shrink = 0.5 if to_square else 0.0
    gap = np.hypot(np.maximum(np.abs(dr) - shrink, 0), np.maximum(np.abs(dc) - shrink, 0))
    keep = gap * cell <= radius + 1e-12
    return np.column_stack((dr[keep], dc[keep]))


class OccupancyGrid:
    """Occupancy (`state`: UNKNOWN/FREE/OCCUPIED) and C-space (`blocked`) over world bounds.

    bounds (xmin, ymin, xmax, ymax) m; cell m; rho: C-space growth, m; footprint: radius
    around the robot's position marked FREE at each scan (the robot stands there), m.
    """

    def __init__(self, bounds, cell: float, rho: float, footprint: float) -> None:
        self.xmin, self.ymin, xmax, ymax = map(float, bounds)
        self.cell = float(cell)
        kernel = disk_offsets(rho, cell, to_square=True)
        self.pad = int(np.abs(kernel).max()) + 2
        self.cols = int(math.ceil((xmax - self.xmin) / cell - 1e-9))
        self.rows = int(math.ceil((ymax - self.ymin) / cell - 1e-9))
        self.width = self.cols + 2 * self.pad
        self.height = self.rows + 2 * self.pad
        self.state = np.zeros(self.width * self.height, np.int8)
        self.blocked_bytes = bytearray(self.width * self.height)
        """The C-space grid as a bytearray (fast scalar access for the planner)."""
        self.blocked = np.frombuffer(self.blocked_bytes, np.uint8)
        """A writable numpy view of `blocked_bytes`."""
        border = np.ones((self.height, self.width), bool)
        border[self.pad:-self.pad, self.pad:-self.pad] = False
        self.blocked[border.ravel()] = 1
        self._kernel = kernel[:, 0] * self.width + kernel[:, 1]
        feet = disk_offsets(footprint, cell, to_square=False)
        self._footprint = feet[:, 0] * self.width + feet[:, 1]

    @property
    def cells(self) -> int:
        """Cells covering the bounds (padding excluded)."""
        return self.rows * self.cols

    def index(self, xy) -> int:
        """Flat index of the cell containing point `xy` (m), clamped into the bounds."""
        c = min(max(int((xy[0] - self.xmin) // self.cell), 0), self.cols - 1) + self.pad
        r = min(max(int((xy[1] - self.ymin) // self.cell), 0), self.rows - 1) + self.pad
        return r * self.width + c

    def indices(self, pts: np.ndarray) -> np.ndarray:
        """Flat indices of the cells containing points (n, 2) m, clamped to the array."""
        c = np.floor((pts[:, 0] - self.xmin) / self.cell).astype(np.int64) + self.pad
        r = np.floor((pts[:, 1] - self.ymin) / self.cell).astype(np.int64) + self.pad
        np.clip(c, self.pad - 1, self.width - self.pad, out=c)
        np.clip(r, self.pad - 1, self.height - self.pad, out=r)
        return r * self.width + c

    def centre(self, idx: int) -> tuple[float, float]:
        """Map-frame centre of cell `idx`, m."""
        r, c = divmod(idx, self.width)
        return (self.xmin + (c - self.pad + 0.5) * self.cell,
                self.ymin + (r - self.pad + 0.5) * self.cell)

    def integrate(self, scan: Scan, robot_xy) -> np.ndarray:
        """Add one scan taken with the robot at `robot_xy`; the newly blocked cells' indices."""
        ok = scan.valid() & ~(scan.hits & ~np.isfinite(scan.ranges))
        hits = scan.hits[ok]
        reach = np.where(hits, scan.ranges[ok], scan.max_range).astype(np.float32) / self.cell
        angles = scan.angles[ok]
        ux, uy = np.cos(angles).astype(np.float32), np.sin(angles).astype(np.float32)
        ox = ((scan.origins[ok, 0] - self.xmin) / self.cell + self.pad).astype(np.float32)
        oy = ((scan.origins[ok, 1] - self.ymin) / self.cell + self.pad).astype(np.float32)
        # free: samples every half cell, up to half a cell before a hit (ragged, no mask)
        counts = np.floor(2.0 * np.maximum(reach - 0.5 * hits, 0.0)).astype(np.int64) + 1
        t = 0.5 * (np.arange(counts.sum(), dtype=np.float32)
                   - np.repeat((np.cumsum(counts) - counts).astype(np.float32), counts))
        passed = self._flat(np.repeat(ox, counts) + t * np.repeat(ux, counts),
                            np.repeat(oy, counts) + t * np.repeat(uy, counts))
        passed = np.concatenate((passed, self.index(robot_xy) + self._footprint))
        self.state[passed[self.state[passed] == UNKNOWN]] = FREE
        r = reach[hits]
        occ = self._flat(ox[hits] + r * ux[hits], oy[hits] + r * uy[hits])
        occ = np.unique(occ[self.state[occ] != OCCUPIED])
        self.state[occ] = OCCUPIED
        return self._grow(occ)

    def _flat(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat indices of points in padded cell coordinates (x, y), clamped to the array."""
        c = np.clip(x.astype(np.int64), self.pad - 1, self.width - self.pad)
        r = np.clip(y.astype(np.int64), self.pad - 1, self.height - self.pad)
        return r * self.width + c

    def _grow(self, occ: np.ndarray) -> np.ndarray:
        """Block the cells within rho of newly occupied cells; return those newly blocked."""
        if occ.size == 0:
            return occ
        grown = (occ[:, None] + self._kernel[None, :]).ravel()
        grown = np.unique(grown[self.blocked[grown] == 0])
        self.blocked[grown] = 1
        return grown

    def clear_line(self, a, b) -> bool:
        """True if the straight move a -> b (m) keeps every sampled point inside the square of
        four unblocked cell centres and inside observed (non-UNKNOWN) cells."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(int(math.ceil(np.hypot(*(b - a)) / (0.5 * self.cell))), 1)
        pts = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        if (self.state[self.indices(pts)] == UNKNOWN).any():
            return False
        fc = (pts[:, 0] - self.xmin) / self.cell - 0.5
        fr = (pts[:, 1] - self.ymin) / self.cell - 0.5
        c0 = np.floor(fc).astype(np.int64) + self.pad
        r0 = np.floor(fr).astype(np.int64) + self.pad
        base = r0 * self.width + c0
        quad = base[:, None] + np.array([0, 1, self.width, self.width + 1])[None, :]
        return not self.blocked[quad].any()
