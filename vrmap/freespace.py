"""Scan -> C-space free distance D(theta_k) around a node (SPEC.md "Configuration space").

D_k is the largest t <= rmax such that the disk of radius rho, swept from the centre c
to c + t*u(theta_k), stays inside the region the scan observed free. theta_k = k*2*pi/m,
map frame. Two steps, both vectorised:

1. `visible_profile`: the observed-free region seen from c, as a sector profile r_k: in
   the angular bin [theta_k - dtheta/2, theta_k + dtheta/2] everything nearer than r_k was
   observed free. Each sensor's beam end points are put in polar coordinates about c;
   between two neighbouring beams the region reaches as far as the nearer one (so a corner
   between beams is never claimed free), and a bin keeps the smallest radius it overlaps;
   the union of the sensors is the larger of their radii. The robot's own C-space disk (radius rho,
   established free when the node was placed) is free.
2. `erode`: the first contact of the swept disk with the complement of that profile:
   each bin's complement is the half-line wedge beyond r_k; contacts come from its arc
   (the cap at r_k) and from its radial edges (occlusion edges).

Beam conventions [ours, see SPEC.md]: a hit bounds the free region at its range; a beam with
no return observed free space up to max range and nothing beyond, so it bounds the region at
max range. (The paper sets D := Rmax when nothing is detected; with Rmax equal to the sensor
range that lets a node's disk reach past what was seen, by up to rho, and a wall standing
just beyond the range would be hit. So in open space D = max range - rho here.) A beam with
a NaN, inf or negative range observed nothing: a run of such beams is blocked from the
sensor out (never free), except that a run no wider than `bridge` beams takes the shorter of
its neighbours' ranges (one missing beam hides no more than the gap between any two valid
beams does, and treating it as a wall at the sensor would block a quarter of all directions).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from vrmap.scan import Scan

DENSE_WINDOW = 48
"""Bin offsets evaluated densely in `erode`; beyond it only near bins are paired."""


def free_distance(
    scan: Scan, center: np.ndarray, rho: float, m: int, rmax: float, bridge: int = 2
) -> np.ndarray:
    """(m,) free distance D_k in C-space from `center` (map frame, m) for theta_k = k*2*pi/m.

    D is capped at `seen_limit`: no disk farther out fits inside what any sensor can see in
    every direction, so open space gives a round cell (all arc) instead of corners where the
    max-range arcs of the offset sensors bulge.
    """
    center = np.asarray(center, float)
    limit = seen_limit(scan, center, rho, rmax)
    return erode(visible_profile(scan, center, m, rho, bridge), rho, limit)


def seen_limit(scan: Scan, center: np.ndarray, rho: float, rmax: float) -> float:
    """min(rmax, max range - rho - the farthest sensor's offset from `center`), m."""
    offset = float(np.hypot(*(scan.origins - center).T).max()) if len(scan) else 0.0
    return max(0.0, min(rmax, scan.max_range - rho - offset))


def effective_ranges(scan: Scan, bridge: int = 2) -> np.ndarray:
    """(n,) range bounding the observed-free region along each beam, m.

    Hits give their range, no-returns max range, invalid beams 0 (blocked) unless they form
    a run of at most `bridge` beams between valid ones, which takes the shorter neighbour.
    """
    r = np.where(scan.hits, scan.ranges, scan.max_range).astype(float)
    valid = scan.valid()
    r[~valid] = 0.0
    if bridge <= 0 or valid.all():
        return r
    for lo, hi in _fans(scan.sensor):
        ok = valid[lo:hi]
        # runs of invalid beams: starts and ends (inclusive) in this fan's beam order
        edges = np.diff(np.concatenate(([1], ok.astype(np.int8), [1])))
        starts, stops = np.flatnonzero(edges == -1) + lo, np.flatnonzero(edges == 1) + lo
        for a, b in zip(starts, stops, strict=True):
            if b - a <= bridge and a > lo and b < hi:
                r[a:b] = min(r[a - 1], r[b])
    return r


def _fans(sensor: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of consecutive beams from one sensor: a fan in scan order.

    A sensor whose beams came in several runs gives several fans; each is a valid (smaller)
    field of view on its own, so nothing depends on how a scan orders its sensors.
    """
    cuts = np.flatnonzero(np.diff(sensor)) + 1
    bounds = np.concatenate(([0], cuts, [len(sensor)]))
    return list(zip(bounds[:-1].tolist(), bounds[1:].tolist(), strict=True))


def visible_profile(scan: Scan, center: np.ndarray, m: int, rho: float,
                    bridge: int = 2) -> np.ndarray:
    """(m,) sector profile r_k of the observed-free region about `center`, m (see module doc).

    Along each ray from the centre, a sensor covers what lies inside its field of view and
    nearer than its range there; the profile is the first point that neither the robot's
    own disk (radius rho) nor any sensor covers.
    """
    rng = effective_ranges(scan, bridge)
    ex = scan.origins[:, 0] + rng * np.cos(scan.angles) - center[0]
    ey = scan.origins[:, 1] + rng * np.sin(scan.angles) - center[1]
    phi = np.where(rng > 0, np.arctan2(ey, ex), scan.angles)
    dist = np.where(rng > 0, np.hypot(ex, ey), 0.0)
    ray = _unit_rays(m)
    covered: list[tuple[np.ndarray, np.ndarray]] = []  # (start, stop) per ray and sensor
    for lo, hi in _fans(scan.sensor):
        fan = scan.angles[lo:hi]
        heading = float(fan[(hi - lo) // 2])  # beams sweep the fan in order: the middle one
        half_fov = float(np.abs(_wrap(fan[[0, -1]] - heading)).max())
        reach = _sensor_reach(phi[lo:hi], dist[lo:hi], heading, m)
        t0, t1 = _blind_interval(scan.origins[lo] - center, heading, half_fov, ray)
        before = t0 > 0  # the ray starts in the field of view and may leave it at t0
        if before.any():
            covered.append((np.zeros(m), np.where(before, np.minimum(reach, t0), 0.0)))
        covered.append((t1, np.where(t1 < reach, reach, 0.0)))
    edge = np.full(m, float(rho))
    for _ in range(len(covered)):
        for start, stop in covered:
            np.copyto(edge, np.maximum(edge, stop), where=start <= edge)
    return edge


@functools.cache
def _unit_rays(m: int) -> np.ndarray:
    theta = np.arange(m) * (2 * np.pi / m)
    return np.column_stack((np.cos(theta), np.sin(theta)))


def _sensor_reach(phi: np.ndarray, dist: np.ndarray, heading: float, m: int) -> np.ndarray:
    """(m,) per bin about the centre, the smallest radius of one sensor's beam end points.

    Between two beams the free region reaches only as far as the nearer of them, so a
    silhouette corner between beams is never claimed free; 0 outside the sensor's fan.
    """
    dtheta = 2 * np.pi / m
    rel = _wrap(phi - heading)
    order = np.argsort(rel)
    rel, d = rel[order], dist[order]
    i = np.searchsorted(rel, _wrap((np.arange(m + 1) - 0.5) * dtheta - heading))
    inside = (i > 0) & (i < len(rel))
    i = np.minimum(np.maximum(i, 1), len(rel) - 1)
    at_edges = np.where(inside, np.minimum(d[i - 1], d[i]), 0.0)
    reach = np.minimum(at_edges[:-1], at_edges[1:])
    bins = np.rint(np.mod(phi[order], 2 * np.pi) / dtheta).astype(int) % m
    np.minimum.at(reach, bins, d)
    return reach


def _blind_interval(offset: np.ndarray, heading: float, half_fov: float,
                    ray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each ray from the centre (unit directions `ray`, (m, 2)) runs through the blind
    wedge behind a sensor at `offset` from the centre: (t0, t1), inf where it never does.

    The blind wedge (width 2*pi - 2*half_fov < pi) is the intersection of two half-planes.
    """
    a1, a2 = heading + half_fov, heading - half_fov
    u1, u2 = np.array([np.cos(a1), np.sin(a1)]), np.array([np.cos(a2), np.sin(a2)])
    lo, hi = np.zeros(len(ray)), np.full(len(ray), np.inf)
    # inside iff cross(u1, w) >= 0 and cross(w, u2) >= 0, where w(t) = -offset + t * ray
    w0 = -np.asarray(offset, float)
    for alpha, beta in ((_cross(u1, w0), _cross(u1, ray)), (-_cross(u2, w0), -_cross(u2, ray))):
        with np.errstate(divide="ignore", invalid="ignore"):
            root = -alpha / beta
        lo = np.where(beta > 0, np.maximum(lo, root), lo)
        hi = np.where(beta < 0, np.minimum(hi, root), hi)
        never = (beta == 0) & (alpha < 0)
        lo, hi = np.where(never, np.inf, lo), np.where(never, np.inf, hi)
    empty = lo >= hi
    return np.where(empty, np.inf, lo), np.where(empty, np.inf, hi)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def erode(profile: np.ndarray, rho: float, rmax: float) -> np.ndarray:
    """(m,) first contact distance of a disk of radius rho swept from the centre along theta_k.

    `profile` is a sector profile (see `visible_profile`), all values >= rho. The complement
    of bin j is the wedge beyond r_j; a disk moving along a direction outside the bin first
    touches it at its near corner (the ray diverges from the wedge's radial edge), so each
    (bin, direction) pair contributes t = r*cos(delta) - sqrt(rho^2 - (r*sin(delta))^2) where
    r*sin(delta) <= rho (else NaN: no contact), delta being the angle to the bin's nearest
    edge. Offsets up to DENSE_WINDOW bins are evaluated densely on a sliding window; the few
    near bins that reach farther add sparse pairs. Clipped to [0, rmax].
    """
    m = len(profile)
    dtheta = 2 * np.pi / m
    r = np.where(profile < rmax + rho, profile, np.inf).astype(np.float32)
    sin_d, cos_d = _edge_angle_tables(m)
    rho2 = np.float32(rho * rho)
    wd = min(DENSE_WINDOW, m // 4)
    k = np.abs(np.arange(-wd, wd + 1))[:, None]
    # (2*wd + 1, m) view, no copy: row i holds the bins offset by i - wd from each direction
    padded = np.concatenate((r[m - wd:], r, r[:wd]))
    window = sliding_window_view(padded, m)
    chord, contact = _scratch(2 * wd + 1, m)
    with np.errstate(invalid="ignore"):
        np.multiply(sliding_window_view(padded * padded, m), (sin_d * sin_d)[k], out=chord)
        np.subtract(rho2, chord, out=chord)
        np.sqrt(chord, out=chord)  # sqrt(rho^2 - (r sin)^2), NaN where no contact
        np.multiply(window, cos_d[k], out=contact)
        np.subtract(contact, chord, out=contact)
        out = np.fmin.reduce(contact, axis=0)
        # bins that a disk can touch beyond the dense window: asin(rho / r) > wd*dtheta
        reach = np.arcsin(np.minimum(1.0, rho / r))
        far = np.minimum((reach / dtheta + 0.5).astype(np.int32), m // 4) - wd
        near = np.flatnonzero(far > 0).astype(np.int32)
        if near.size:
            counts = far[near]
            src = np.repeat(near, counts)
            first = np.repeat(np.cumsum(counts) - counts, counts)
            off = np.arange(counts.sum(), dtype=np.int32) - first + (wd + 1)
            rs = r[src]
            perp = rs * sin_d[off]
            t = rs * cos_d[off] - np.sqrt(rho2 - perp * perp)
            np.fmin.at(out, np.concatenate(((src + off) % m, (src - off) % m)),
                       np.concatenate((t, t)))
    # fmin turns no contact (NaN) into rmax
    return np.maximum(np.fmin(out, np.float32(rmax)), 0.0).astype(float)


@functools.cache
def _scratch(rows: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Two float32 (rows, m) work arrays, allocated once: fresh ones cost more in page
    faults than the arithmetic done in them. Single-threaded use only."""
    return np.empty((rows, m), np.float32), np.empty((rows, m), np.float32)


@functools.cache
def _edge_angle_tables(m: int) -> tuple[np.ndarray, np.ndarray]:
    """sin and cos of the angle from a direction to the nearest edge of the bin |offset| away."""
    delta = np.maximum(np.arange(m // 4 + 1) - 0.5, 0.0) * (2 * np.pi / m)
    return np.sin(delta).astype(np.float32), np.cos(delta).astype(np.float32)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
