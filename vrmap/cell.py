"""Cell radius (paper eqs. 2-10) and the cell of a node as a star polygon (eq. 1)."""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator

import numpy as np
import shapely

MAX_ITERATIONS = 200
"""Cap on the paper's STEP2-3 loop [ours] (docs/method.md, "Cell and cell radius")."""
MIN_CHANGE = 1e-9
"""The loop also stops when R_i changes by less than this, m."""
_TINY = np.finfo(float).tiny
BEND_SHARES = np.array([1.0, 0.9, 0.8, 0.7, 0.6, 0.5])
"""Where on a vertex's ray `Cell.bend` tries a corner, as shares of the vertex radius."""
BEND_BATCH = 64
"""Corners `Cell.bend` tests at a time, shortest way first: testing them all (up to six
per vertex the way sweeps, each a `holds` over the vertices it sweeps) made a few
decisions cost 100 ms and more on maze512."""
_RADIAL = 1e-12
"""An end this close to the centre has no direction, m."""


def radius_iterates(d: np.ndarray, rmin: float, rmax: float, rth: float) -> Iterator[float]:
    """The paper's R_0 = rmax, R_1, ... (STEP1-3) until its stopping test (6) or (7) holds.

    `d` is the (m,) free distance. Each step is O(log m) with sorted prefix sums.
    `cell_radius` finds where it ends without iterating.
    """
    curve = _DepthCurve(d)
    r = float(rmax)
    for _ in range(MAX_ITERATIONS):
        yield r
        if curve.depth(r) <= rth or r <= rmin:
            return
        nxt = curve.mean_clipped(r)
        if r - nxt < MIN_CHANGE:
            return
        r = nxt


def cell_radius(d: np.ndarray, rmin: float, rmax: float, rth: float) -> float:
    """R(n) = max(rmin, min(rmax, R_hat)) (eq. 2), R_hat the paper's iteration made exact.

    The iteration (`radius_iterates`) descends from rmax and stops at the first R_i meeting
    test (6), g(R_i) <= rth, where g(r) = mean_k max(r - D_k, 0) is the mean depth. g
    increases with r, so the bracket [R_i, R_{i-1}] always holds the largest r with
    g(r) <= rth, and g is piecewise linear: that r is solved for directly [ours], which
    gives the same radius without iterating. When the iteration ends for another reason
    (test (7), R_i <= rmin; the cap) the root lies below R_i and rmin or the root is the
    answer all the same. With rth = 0 it is min_k D_k, the nearest obstacle; on a half
    disk R_hat = 2*rth exactly (eq. 11). Past max_k D the cell no longer grows (f = D
    everywhere), so R_hat <= max_k D: the farthest directions stay arc, not obstacle.
    """
    ds = np.sort(d)
    m = len(ds)
    prefix = np.cumsum(ds)
    # m * g at each sorted value ds[j] (j values below it), non-decreasing, 0 at ds[0]
    mg_at = _ranks(m) * ds - (prefix - ds)
    j = int(np.searchsorted(mg_at, m * rth, side="right"))
    # on the piece with j values below r, g(r) = (j*r - prefix[j-1]) / m
    r_hat = (m * rth + prefix[j - 1]) / j
    return float(max(rmin, min(rmax, float(ds[-1]), r_hat)))


@functools.cache
def _ranks(m: int) -> np.ndarray:
    return np.arange(m, dtype=float)


class _DepthCurve:
    """g(r) = mean_k max(r - D_k, 0) and mean_k min(D_k, r) from D sorted once, with prefix
    sums: O(log m) per evaluation."""

    def __init__(self, d: np.ndarray) -> None:
        self.ds = np.sort(d)
        self.prefix = np.concatenate(([0.0], np.cumsum(self.ds)))
        self.m = len(self.ds)

    def depth(self, r: float) -> float:
        """mean_k max(r - D_k, 0), m."""
        j = int(np.searchsorted(self.ds, r))  # D_k < r for the first j sorted values
        return (r * j - self.prefix[j]) / self.m

    def mean_clipped(self, r: float) -> float:
        """mean_k min(D_k, r), m."""
        j = int(np.searchsorted(self.ds, r))
        return (self.prefix[j] + r * (self.m - j)) / self.m


class Cell:
    """The cell C(n): star polygon about `center` with vertices center + f_k * u(theta_k).

    center: (2,) node position, map frame, m. radius: R(n), m. f: (m,) min(D_k, R), m.
    Membership and radial extent are exact for that polygon and O(1) per point.
    """

    __slots__ = ("center", "radius", "f")

    def __init__(self, center: np.ndarray, radius: float, f: np.ndarray) -> None:
        self.center = np.asarray(center, float)
        self.radius = float(radius)
        self.f = np.asarray(f, float)

    @classmethod
    def from_free_distance(cls, center: np.ndarray, d: np.ndarray, rmin: float, rmax: float,
                           rth: float) -> Cell:
        radius = cell_radius(d, rmin, rmax, rth)
        return cls(center, radius, np.minimum(d, radius))

    @property
    def m(self) -> int:
        return len(self.f)

    def extent(self, angles: np.ndarray) -> np.ndarray:
        """Distance from the centre to the boundary along each map-frame angle, m."""
        return polygon_extent(self.f[None, :], np.zeros(np.shape(angles), int), angles)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(k,) True where each of the (k, 2) map-frame points is inside or on the cell."""
        d = np.atleast_2d(points) - self.center
        dist = np.hypot(d[:, 0], d[:, 1])
        return dist <= self.extent(np.arctan2(d[:, 1], d[:, 0])) * (1 + 1e-12) + 1e-12

    def holds(self, a, ends: np.ndarray) -> np.ndarray:
        """(k,) True where the segment from the map-frame point `a` to each of the (k, 2)
        `ends` lies inside or on the cell.

        Between two vertex directions the polygon is the triangle (centre, v_k, v_k+1),
        which is convex: a segment inside at both ends and at every vertex direction it
        sweeps through (seen from the centre) is inside throughout.
        """
        a, ends = np.asarray(a, float), np.atleast_2d(np.asarray(ends, float))
        inside = self.contains(np.concatenate((a[None], ends)))
        ok = inside[1:] & inside[0]
        m, dtheta = self.m, 2 * np.pi / self.m
        first, width = swept(self.center, a, ends)
        lo = np.ceil(first / dtheta).astype(np.intp)
        count = np.clip(np.floor((first + width) / dtheta).astype(np.intp) - lo + 1, 0, m)
        count[width == 0] = 0  # a ray from the centre or along one: its ends decide
        rows, k = ragged_ranges(lo, count)
        th = k * dtheta
        d = ends[rows] - a
        den = np.cos(th) * d[:, 1] - np.sin(th) * d[:, 0]
        safe = np.abs(den) > _TINY  # a ray along the segment: the ends decide
        pa = a - self.center
        r = (pa[0] * d[:, 1] - pa[1] * d[:, 0]) / np.where(safe, den, 1.0)
        out = safe & (r > self.f[k % m] * (1 + 1e-12) + 1e-12)
        ok[rows[out]] = False
        return ok

    def bend(self, a, b, margin: float, longest: float = math.inf) -> np.ndarray | None:
        """The corner X of the shortest two-leg way a-X-b inside the cell, X taken on the
        rays of the vertices that the segment a-b sweeps past (seen from the centre), at
        BEND_SHARES of their radius less `margin` m; None if no such way is held or none
        is at most `longest` m. For two points of the cell whose straight segment leaves it
        round an obstacle that reaches in."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        m, dtheta = self.m, 2 * np.pi / self.m
        first, width = (float(v) for v in swept(self.center, a, b))
        k = np.arange(math.ceil(first / dtheta), math.floor((first + width) / dtheta) + 1)
        r = (np.outer(BEND_SHARES, self.f[k % m]) - margin).reshape(-1)
        k = np.tile(k, len(BEND_SHARES))
        k, r = k[r > 0], r[r > 0]
        corners = self.center + r[:, None] * np.column_stack((np.cos(k * dtheta),
                                                              np.sin(k * dtheta)))
        length = np.hypot(*(corners - a).T) + np.hypot(*(corners - b).T)
        order = np.argsort(length, kind="stable")
        corners = corners[order[length[order] <= longest]]
        for lo in range(0, len(corners), BEND_BATCH):  # shortest first: the first held wins
            batch = corners[lo:lo + BEND_BATCH]
            batch = batch[self.holds(a, batch)]
            held = np.flatnonzero(self.holds(b, batch)) if len(batch) else []
            if len(held):
                return batch[held[0]]
        return None

    def is_arc(self) -> np.ndarray:
        """(m,) True where the boundary vertex lies on the arc of radius R (D_k >= R)."""
        return self.f >= self.radius

    def vertices(self) -> np.ndarray:
        """(m, 2) polygon vertices, map frame, counter-clockwise from theta_0 = 0."""
        th = np.arange(self.m) * (2 * np.pi / self.m)
        return self.center + self.f[:, None] * np.column_stack((np.cos(th), np.sin(th)))

    def outline(self, tolerance: float) -> np.ndarray:
        """(k, 2) vertices of the polygon simplified (Douglas-Peucker) to within
        `tolerance` m of it, for drawing; the first vertex is not repeated."""
        vertices = self.vertices()
        ring = shapely.simplify(shapely.LinearRing(vertices), tolerance, preserve_topology=False)
        coords = np.asarray(ring.coords)[:-1]
        return coords if len(coords) >= 3 else vertices

    def to_shapely(self) -> shapely.Polygon:
        return shapely.Polygon(self.vertices())


def swept(centres: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The angle the segment a-b sweeps, seen from each centre: its first direction and its
    width (rad, at most pi). Centres (..., 2), a and b (..., 2), broadcast together. Where an
    end lies at the centre it has no direction: the other end's, width 0."""
    pa, pb = a - centres, b - centres
    ta = np.arctan2(pa[..., 1], pa[..., 0])
    tb = np.arctan2(pb[..., 1], pb[..., 0])
    at_a = np.hypot(pa[..., 0], pa[..., 1]) < _RADIAL
    at_b = np.hypot(pb[..., 0], pb[..., 1]) < _RADIAL
    sweep = np.where(at_a | at_b, 0.0, np.mod(tb - ta + np.pi, 2 * np.pi) - np.pi)
    return np.where(at_a, tb, ta) + np.minimum(sweep, 0.0), np.abs(sweep)


def ragged_ranges(lo: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ranges lo[i], lo[i] + 1, ..., lo[i] + count[i] - 1 one after the other: for each
    value, the i it belongs to and the value."""
    rows = np.repeat(np.arange(len(lo)), count)
    start = np.repeat(np.cumsum(count) - count, count)
    return rows, np.repeat(lo, count) + np.arange(rows.size) - start


def polygon_extent(f_rows: np.ndarray, rows: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Radial extent of star polygons f_rows[rows[i]] along angles[i] (chord between vertices).

    f_rows: (c, m) vertex radii of c star polygons; rows: (k,) which polygon; angles: (k,) rad.
    Where the chord degenerates (both its ends at the centre) the extent is 0.
    """
    m = f_rows.shape[1]
    dtheta = 2 * np.pi / m
    steps = np.asarray(angles) * (1 / dtheta)
    below = np.floor(steps)
    alpha = (steps - below) * dtheta  # angle past vertex k, [0, dtheta)
    k = below.astype(np.intp) % m
    at = np.asarray(rows) * m + k  # vertex k of each row in the flattened rows
    flat = f_rows.reshape(-1)
    f0 = flat.take(at)
    f1 = flat.take(np.where(k == m - 1, at - (m - 1), at + 1))
    denom = np.maximum(f1 * np.sin(dtheta - alpha) + f0 * np.sin(alpha), _TINY)
    return f0 * f1 * math.sin(dtheta) / denom
