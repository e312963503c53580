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
no return observed free space to max range, and, as in the paper ("D := Rmax when nothing is
detected within range"), it does not bound D below rmax. A beam with a NaN, inf or negative
range observed nothing: a run of such beams is blocked from the sensor out (never free),
except that a run no wider than `bridge` beams takes the shorter of its neighbours' ranges
(one missing beam hides no more than the gap between any two valid beams does, and treating
it as a wall at the sensor would block a quarter of all directions).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from vrmap.scan import Scan

OPEN = 1.0e3
"""Radius standing for "no bound" (no return within range), m."""
DENSE_WINDOW = 24
"""Bin offsets evaluated densely in `erode`; beyond it only near bins are paired."""


def free_distance(
    scan: Scan, center: np.ndarray, rho: float, m: int, rmax: float, bridge: int = 2
) -> np.ndarray:
    """(m,) free distance D_k in C-space from `center` (map frame, m) for theta_k = k*2*pi/m."""
    profile = visible_profile(scan, np.asarray(center, float), m, bridge)
    return erode(np.maximum(profile, rho), rho, rmax)


def effective_ranges(scan: Scan, bridge: int = 2) -> np.ndarray:
    """(n,) range bounding the observed-free region along each beam, m.

    Hits give their range, no-returns give OPEN, invalid beams 0 (blocked) unless they form
    a run of at most `bridge` beams between valid ones, which takes the shorter neighbour.
    """
    r = np.where(scan.hits, scan.ranges, OPEN).astype(float)
    valid = scan.valid()
    r[~valid] = 0.0
    if bridge <= 0 or valid.all():
        return r
    for s in np.unique(scan.sensor):
        idx = np.flatnonzero(scan.sensor == s)
        ok = valid[idx]
        # runs of invalid beams: starts and ends (inclusive) in this sensor's beam order
        edges = np.diff(np.concatenate(([1], ok.astype(np.int8), [1])))
        starts, stops = np.flatnonzero(edges == -1), np.flatnonzero(edges == 1)
        for a, b in zip(starts, stops, strict=True):
            if b - a <= bridge and a > 0 and b < len(idx):
                r[idx[a:b]] = min(r[idx[a - 1]], r[idx[b]])
    return r


def visible_profile(scan: Scan, center: np.ndarray, m: int, bridge: int = 2) -> np.ndarray:
    """(m,) sector profile r_k of the observed-free region about `center`, m (see module doc)."""
    dtheta = 2 * np.pi / m
    rng = effective_ranges(scan, bridge)
    ux, uy = np.cos(scan.angles), np.sin(scan.angles)
    ex = scan.origins[:, 0] + rng * ux - center[0]
    ey = scan.origins[:, 1] + rng * uy - center[1]
    dist = np.hypot(ex, ey)
    phi = np.where(rng > 0, np.arctan2(ey, ex), scan.angles)
    dist = np.where(rng > 0, dist, 0.0)
    edges = (np.arange(m + 1) - 0.5) * dtheta
    profile = np.zeros(m)
    for s in np.unique(scan.sensor):
        sel = scan.sensor == s
        heading = _circular_mean(scan.angles[sel])
        rel = _wrap(phi[sel] - heading)
        order = np.argsort(rel)
        rel, d = rel[order], dist[sel][order]
        # between two beams the free region reaches only as far as the nearer of them: a
        # silhouette corner between beams must not be claimed free (no interpolation)
        i = np.searchsorted(rel, _wrap(edges - heading))
        inside = (i > 0) & (i < len(rel))
        i = np.clip(i, 1, len(rel) - 1)
        at_edges = np.where(inside, np.minimum(d[i - 1], d[i]), 0.0)
        sensor_r = np.minimum(at_edges[:-1], at_edges[1:])
        bins = np.rint(np.mod(phi[sel][order], 2 * np.pi) / dtheta).astype(int) % m
        np.minimum.at(sensor_r, bins, d)
        np.maximum(profile, sensor_r, out=profile)
    return profile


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
    k = np.abs(np.arange(-wd, wd + 1))
    window = sliding_window_view(np.concatenate((r[m - wd:], r, r[:wd])), 2 * wd + 1)
    with np.errstate(invalid="ignore"):
        perp = window * sin_d[k]
        out = np.fmin.reduce(window * cos_d[k] - np.sqrt(rho2 - perp * perp), axis=1)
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
            np.fmin.at(out, (src + off) % m, t)
            np.fmin.at(out, (src - off) % m, t)
    return np.clip(np.nan_to_num(out, nan=rmax), 0.0, rmax).astype(float)


@functools.cache
def _edge_angle_tables(m: int) -> tuple[np.ndarray, np.ndarray]:
    """sin and cos of the angle from a direction to the nearest edge of the bin |offset| away."""
    delta = np.maximum(np.arange(m // 4 + 1) - 0.5, 0.0) * (2 * np.pi / m)
    return np.sin(delta).astype(np.float32), np.cos(delta).astype(np.float32)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _circular_mean(a: np.ndarray) -> float:
    return float(np.arctan2(np.sin(a).mean(), np.cos(a).mean()))
