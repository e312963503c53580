"""Any-angle shortening of a route through visited cells (map frame, m).

A straight segment is inside the union of the visited cells when every piece of it lies in
some cell. The pieces are cut where the segment crosses a boundary chord of a nearby cell:
between two such crossings the segment is inside or outside each cell throughout, so one
exact `contains` test at the middle of each piece decides it. Cells are C-space free, so
a segment inside their union is a move the robot can make.
"""

from __future__ import annotations

import numpy as np

from vrmap.cell import polygon_extent, ragged_ranges, swept
from vrmap.graphmap import GraphMap

_SLACK = 1e-9
"""Relative slack of the containment test, for rounding only."""


def segment_in_cells(gmap: GraphMap, a, b) -> bool:
    """True if the segment a-b lies inside the union of the visited cells of `gmap`."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    length = float(np.hypot(*ab))
    mid = (a + b) / 2
    near = gmap.visited_index.within(gmap.xy, *mid.tolist(), length / 2 + gmap.max_radius)
    if near.size == 0:
        return False
    c = gmap.xy[near]
    # cells whose disk reaches the segment
    t = np.clip(((c - a) @ ab) / max(length * length, 1e-18), 0.0, 1.0)
    gap = np.hypot(*(a + t[:, None] * ab - c).T)
    near = near[gap <= gmap.radius[near]]
    if near.size == 0:
        return False
    cuts = _chord_crossings(gmap, near, a, ab)
    ts = np.unique(np.concatenate(([0.0, 1.0], cuts)))
    probe = np.concatenate((ts[[0, -1]], (ts[:-1] + ts[1:]) / 2))
    return bool(_in_any(gmap, near, a + probe[:, None] * ab).all())


def _chord_crossings(gmap: GraphMap, cells: np.ndarray, a: np.ndarray, ab: np.ndarray
                     ) -> np.ndarray:
    """Parameters t in (0, 1) where a + t*ab crosses a boundary chord of one of `cells`.

    Seen from a cell's centre the segment sweeps an angle of at most pi; only the chords
    within that sweep (one vertex more on each side, for rounding) can meet it."""
    m = gmap.params.m
    dtheta = 2 * np.pi / m
    centre = gmap.xy[cells]
    first, width = swept(centre, a, a + ab)
    rows, k = ragged_ranges(np.floor(first / dtheta).astype(np.intp) - 1,
                            np.floor(width / dtheta).astype(np.intp) + 3)
    k %= m
    flat, base = gmap.f.reshape(-1), cells[rows] * m
    f0, f1 = flat[base + k], flat[base + (k + 1) % m]
    v = centre[rows] + f0[:, None] * np.column_stack((np.cos(k * dtheta), np.sin(k * dtheta)))
    e = centre[rows] + f1[:, None] * np.column_stack((np.cos((k + 1) * dtheta),
                                                      np.sin((k + 1) * dtheta))) - v
    w = v - a
    den = ab[0] * e[:, 1] - ab[1] * e[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
        s = (w[:, 0] * ab[1] - w[:, 1] * ab[0]) / den
    ok = (den != 0) & (t > 0) & (t < 1) & (s >= 0) & (s <= 1)
    return t[ok]


def _in_any(gmap: GraphMap, cells: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(k,) True where each point lies inside or on one of `cells`."""
    return in_cells(gmap, cells, pts).any(axis=0)


def in_cells(gmap: GraphMap, cells: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(len(cells), k) True where point k lies inside or on the visited cell cells[i]."""
    rows = np.repeat(cells, len(pts))
    p = np.tile(pts, (len(cells), 1))
    d = p - gmap.xy[rows]
    dist = np.hypot(d[:, 0], d[:, 1])
    ext = polygon_extent(gmap.f, rows, np.arctan2(d[:, 1], d[:, 0]))
    inside = dist <= ext * (1 + _SLACK) + _SLACK
    return inside.reshape(len(cells), len(pts))


def pull(gmap: GraphMap, points: np.ndarray, start: int = 0, farthest: bool = False) -> int:
    """The index j > start of the route point to drive to straight from points[start]
    (string pulling): the last of the run of points i = start + 2, ... whose segments from
    points[start] are inside the visited cells, or with `farthest` the last point of the
    whole route whose segment is (one test per point from the end: for a route decided on a
    map that no longer changes). At least start + 1: consecutive route points are linked
    inside a cell."""
    if farthest:
        for j in range(len(points) - 1, start + 1, -1):
            if segment_in_cells(gmap, points[start], points[j]):
                return j
        return start + 1
    j = start + 1
    while j + 1 < len(points) and segment_in_cells(gmap, points[start], points[j + 1]):
        j += 1
    return j
