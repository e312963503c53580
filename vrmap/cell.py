"""Cell radius (paper eqs. 2-10) and the cell of a node as a star polygon (eq. 1)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import shapely

MAX_ITERATIONS = 200
"""Cap on the paper's STEP2-3 loop (SPEC.md [ours])."""
MIN_CHANGE = 1e-9
"""The loop also stops when R_i changes by less than this, m."""


def radius_iterates(d: np.ndarray, rmin: float, rmax: float, rth: float) -> Iterator[float]:
    """The paper's R_0 = rmax, R_1, ... (STEP1-3) until its stopping test (6) or (7) holds.

    `d` is the (m,) free distance. Each step is O(log m) with sorted prefix sums.
    """
    return _iterate(_DepthCurve(d), rmin, rmax, rth)


def _iterate(curve: _DepthCurve, rmin: float, rmax: float, rth: float) -> Iterator[float]:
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
    """R(n) = max(rmin, min(rmax, R_hat)) (eq. 2), R_hat by the paper's iteration, made exact.

    The iteration descends from rmax and stops at the first R_i meeting test (6); the mean
    depth g(r) = mean_k max(r - D_k, 0) is piecewise linear in r, so the largest r with
    g(r) <= rth between R_i and R_{i-1} is solved for directly [ours]. When the iteration
    ends for another reason (test (7), the cap, no change), its limit lies below the last
    iterate and the same solve covers [0, R_i]: with rth = 0 that limit is min_k D_k, the
    nearest obstacle. On a half-disk R_hat = 2*rth exactly (eq. 11). R_hat <= max_k D_k.
    """
    curve = _DepthCurve(d)
    iterates = list(_iterate(curve, rmin, rmax, rth))
    last = iterates[-1]
    lo, hi = ((last, iterates[max(len(iterates) - 2, 0)]) if curve.depth(last) <= rth
              else (0.0, last))
    # past max D the cell no longer grows (f = D everywhere): stop there, so the farthest
    # directions stay arc rather than all becoming obstacle
    hi = min(hi, float(curve.ds[-1]))
    return float(max(rmin, min(rmax, curve.largest_within(rth, min(lo, hi), hi))))


class _DepthCurve:
    """g(r) = mean_k max(r - D_k, 0) and its relatives from D sorted once, with prefix sums."""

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

    def largest_within(self, rth: float, lo: float, hi: float) -> float:
        """max r in [lo, hi] with g(r) <= rth; lo if even lo exceeds it."""
        ds, m = self.ds, self.m
        # on the piece where exactly j values lie below r: g(r) = (j*r - prefix[j]) / m
        r = (m * rth + self.prefix[1:]) / np.arange(1, m + 1)
        ok = (r >= ds) & (r <= np.append(ds[1:], np.inf))
        if not ok.any():
            return lo
        return float(np.clip(r[ok].max(), lo, hi))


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

    def is_arc(self) -> np.ndarray:
        """(m,) True where the boundary vertex lies on the arc of radius R (D_k >= R)."""
        return self.f >= self.radius

    def vertices(self) -> np.ndarray:
        """(m, 2) polygon vertices, map frame, counter-clockwise from theta_0 = 0."""
        th = np.arange(self.m) * (2 * np.pi / self.m)
        return self.center + self.f[:, None] * np.column_stack((np.cos(th), np.sin(th)))

    def to_shapely(self) -> shapely.Polygon:
        return shapely.Polygon(self.vertices())


def polygon_extent(f_rows: np.ndarray, rows: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Radial extent of star polygons f_rows[rows[i]] along angles[i] (chord between vertices).

    f_rows: (c, m) vertex radii of c star polygons; rows: (k,) which polygon; angles: (k,) rad.
    """
    m = f_rows.shape[1]
    dtheta = 2 * np.pi / m
    a = np.mod(angles, 2 * np.pi)
    k = np.minimum((a // dtheta).astype(int), m - 1)
    alpha = a - k * dtheta
    f0 = f_rows[rows, k]
    f1 = f_rows[rows, (k + 1) % m]
    denom = f1 * np.sin(dtheta - alpha) + f0 * np.sin(alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(denom > 0, f0 * f1 * np.sin(dtheta) / denom, 0.0)
    return r
