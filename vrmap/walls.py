"""Walls the scanners saw, as short segments, and the shortest way around them (map frame, m).

A wall is a chain of hits of one sensor, neighbouring beams joined where their hit points
are closer than JOIN_SHARE * 2 * rho apart: the robot's C-space disk cannot pass between
two obstacle points that close, so a path can only cross the segment between them by
touching an obstacle. Chains are simplified (Douglas-Peucker, SIMPLIFY m), cut into
pieces of at most MAX_LENGTH m, and a piece already seen (every sample within DUPLICATE m
of a stored wall) is not stored again, so a wall seen from many nodes is kept once.

For planning every segment is lengthened by EXTEND_SHARE * rho at both ends (still inside
the rho-disk of its end hit, so still inside the C-obstacle): chains joined at a vertex
then overlap, and no path slips through a joint. The plane less these segments holds
every C-space path, so the shortest path around them is a lower bound of the true one.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import shapely

from vrmap.cell import ragged_ranges
from vrmap.scan import Scan
from vrmap.spatial import GridIndex

JOIN_SHARE = 0.8
"""Neighbouring hits closer than this share of 2 rho are one wall: every point between them
is then within 0.8 rho of a hit, which leaves room for simplification and range noise."""
SIMPLIFY = 0.04
"""Douglas-Peucker tolerance of a chain, m."""
MAX_LENGTH = 1.0
"""Longest stored segment, m (bounds the spatial query for duplicates)."""
DUPLICATE = 0.06
"""A sample of a new segment this close to a stored one is already known, m."""
SHORTEST = 0.15
"""A new piece shorter than this is not stored, m (its neighbours, lengthened for planning,
cover it)."""
TOUCH = 0.01
"""A segment end this close to the inside of another segment is not a free end: no shortest
path bends there, and a path bent there could slip between two walls that overlap, m (a
free end farther off but within `Walls.slit` is bridged instead)."""
SAMPLE = 0.1
"""Spacing of the samples tested for duplicates, m."""
EXTEND_SHARE = 0.9
"""Each segment is lengthened by this share of rho at both ends for planning."""
BEAM_STEP = 2
"""Every this many beams of a sensor are used (neighbours still closer than the join gap
on any wall not seen at a grazing angle)."""
_INDEX_CELL = 2.0


class Walls:
    """Seen wall segments (x0, y0, x1, y1), appended only; `count` is their number and
    serves as the version of the set (walls are never removed, so a distance computed
    with fewer walls stays a lower bound)."""

    def __init__(self, rho: float) -> None:
        self.rho = float(rho)
        self.slit = max(TOUCH, (2 - EXTEND_SHARE - JOIN_SHARE) * self.rho - SIMPLIFY)
        """Two walls closer than this leave no way between them, m: a lengthened end lies
        within EXTEND_SHARE rho of a hit, a point inside a segment within JOIN_SHARE rho +
        SIMPLIFY of one, and a C-space path keeps rho from both hits."""
        self.count = 0
        self._seg = np.zeros((64, 4))
        self._ext = np.zeros((64, 4))
        self._free = np.zeros((64, 2), bool)
        self._bridge = np.full((64, 2, 4), np.nan)
        """Per extended end: the segment from it to the nearest point of a wall within
        `slit` (NaN: none). It blocks the way between them and is no corner to bend at."""
        self._label = np.zeros(64, int)
        """Touching segments share a label (a wall that continues from one to the next)."""
        self._index = GridIndex(_INDEX_CELL)

    @property
    def segments(self) -> np.ndarray:
        """(count, 4) stored segments as seen, m."""
        return self._seg[: self.count]

    @property
    def extended(self) -> np.ndarray:
        """(count, 4) the segments lengthened for planning, m."""
        return self._ext[: self.count]

    def reserved_bytes(self) -> int:
        """Bytes the arrays hold in reserve for segments not yet stored."""
        rows = (self._seg, self._ext, self._free, self._bridge, self._label)
        return (len(self._seg) - self.count) * sum(a[0].nbytes for a in rows)

    # ----- building ---------------------------------------------------------------------

    def add_scan(self, scan: Scan) -> int:
        """Store the new walls of `scan`; returns how many segments were added.

        One pass over all the sensors' fans (a chain never runs from one fan into the
        next); each fan's segments are checked for duplicates against the stored walls
        and those of the fans before it, as if the fans were stored one by one."""
        ends = scan.endpoints()
        hit = scan.hits & scan.valid()
        cut = np.flatnonzero(scan.sensor[1:] != scan.sensor[:-1]) + 1
        bounds = list(zip([0, *cut.tolist()], [*cut.tolist(), len(scan)], strict=True))
        take = np.concatenate([np.arange(lo, hi, BEAM_STEP) for lo, hi in bounds])
        fan = np.repeat(np.arange(len(bounds)), [len(range(lo, hi, BEAM_STEP))
                                                 for lo, hi in bounds])
        segs, seg_fan = self._chains(ends[take], hit[take], fan)
        fresh = np.zeros((0, 4))
        for f in np.unique(seg_fan).tolist():
            new = self._unknown_parts(_cut(segs[seg_fan == f], MAX_LENGTH), fresh)
            fresh = np.concatenate((fresh, new))
        return self.restore(fresh)

    def _chains(self, points: np.ndarray, hit: np.ndarray, fan: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """(k, 4) simplified segments of the chains of hits `points` (in beam order, each
        beam's fan in `fan`; a chain stays in one fan), and the fan of each; a lone hit is
        no wall."""
        none = np.zeros((0, 4)), np.zeros(0, int)
        if not hit.any():
            return none
        gap = np.hypot(*(points[1:] - points[:-1]).T)
        joined = hit[1:] & hit[:-1] & (gap < JOIN_SHARE * 2 * self.rho) & (fan[1:] == fan[:-1])
        # a chain starts at every hit not joined to the hit before it
        chain = np.cumsum(hit & ~np.concatenate(([False], joined))) - 1
        keep = hit.copy()
        keep[hit] = np.bincount(chain[hit])[chain[hit]] >= 2
        if not keep.any():
            return none
        labels = np.unique(chain[keep], return_inverse=True)[1]
        lines = shapely.linestrings(points[keep], indices=labels)
        simple = shapely.simplify(lines, SIMPLIFY, preserve_topology=False)
        coords, which = shapely.get_coordinates(simple, return_index=True)
        same = which[1:] == which[:-1]
        line_fan = np.zeros(len(lines), int)
        line_fan[labels] = fan[keep]
        return (np.concatenate((coords[:-1][same], coords[1:][same]), axis=1),
                line_fan[which[:-1][same]])

    def add_segments(self, segs: np.ndarray) -> int:
        """Store the parts of the (k, 4) `segs` not already known; returns how many."""
        return self.restore(self._unknown_parts(np.asarray(segs, float).reshape(-1, 4)))

    def restore(self, new: np.ndarray) -> int:
        """Store the (k, 4) segments `new` as they are (a saved map's walls)."""
        k = len(new)
        if k == 0:
            return 0
        while self.count + k > len(self._seg):
            self._seg = np.concatenate((self._seg, np.zeros_like(self._seg)))
            self._ext = np.concatenate((self._ext, np.zeros_like(self._ext)))
            self._free = np.concatenate((self._free, np.zeros_like(self._free)))
            self._bridge = np.concatenate((self._bridge, np.full_like(self._bridge, np.nan)))
            self._label = np.concatenate((self._label, np.zeros_like(self._label)))
        lo = self.count
        self._label[lo:lo + k] = np.arange(lo, lo + k)
        self._seg[lo:lo + k] = new
        self._ext[lo:lo + k] = _extend(new, EXTEND_SHARE * self.rho)
        mid = (new[:, :2] + new[:, 2:]) / 2
        for i, (x, y) in enumerate(mid.tolist(), lo):
            self._index.insert(i, x, y)
        self.count += k
        self._update_free(self._around(new, self.slit + EXTEND_SHARE * self.rho))
        return k

    def _around(self, segs: np.ndarray, margin: float) -> np.ndarray:
        """Ids of stored segments that may come within `margin` of the (k, 4) `segs`."""
        pts = segs.reshape(-1, 2)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, reach = (lo + hi) / 2, float(np.hypot(*(hi - lo))) / 2
        mids = (self._seg[: self.count, :2] + self._seg[: self.count, 2:]) / 2
        return self._index.within(mids, *centre.tolist(),
                                  reach + MAX_LENGTH / 2 + margin + EXTEND_SHARE * self.rho)

    def _update_free(self, ids: np.ndarray) -> None:
        """Recompute, for the extended ends of the segments `ids`, which are free (not
        within TOUCH of the inside of another extended segment, one that continues the
        wall or crosses it) and the bridge of each free end within `slit` of another
        (whether or not it is among `ids`). Segments that touch or are bridged get one
        label."""
        others = np.union1d(ids, self._around(self._seg[ids],
                                              self.slit + EXTEND_SHARE * self.rho))
        ext = self._ext[others]
        tips = self._ext[ids].reshape(-1, 2)
        d, t = point_segment_distance(tips, ext, with_t=True)
        own = np.repeat(ids, 2)
        d[own[:, None] == others[None, :]] = np.inf
        length = np.hypot(ext[:, 2] - ext[:, 0], ext[:, 3] - ext[:, 1])
        inside = (t * length > TOUCH) & ((1 - t) * length > TOUCH)
        free = ~((d <= TOUCH) & inside).any(axis=1)
        self._free[ids] = free.reshape(-1, 2)
        near = np.where(inside, d, np.inf).argmin(axis=1)
        rows = np.arange(len(tips))
        bridged = free & (d[rows, near] <= self.slit) & inside[rows, near]
        foot = ext[near, :2] + t[rows, near][:, None] * (ext[near, 2:] - ext[near, :2])
        self._bridge[ids] = np.where(bridged[:, None], np.concatenate((tips, foot), axis=1),
                                     np.nan).reshape(-1, 2, 4)
        a, b = np.nonzero(d <= self.slit)
        label = self._label
        for x, y in zip(own[a].tolist(), others[b].tolist(), strict=True):
            lx, ly = label[x], label[y]
            if lx != ly:
                label[: self.count][label[: self.count] == ly] = lx

    def _unknown_parts(self, segs: np.ndarray, also: np.ndarray | None = None) -> np.ndarray:
        """The runs of each segment whose samples (every SAMPLE m, ends included) are
        farther than DUPLICATE from every stored segment (and every one of the (j, 4)
        `also`), widened to the next sample."""
        also = np.zeros((0, 4)) if also is None else also
        if len(segs) == 0 or self.count + len(also) == 0:
            return _long(segs)
        d = segs[:, 2:] - segs[:, :2]
        length = np.hypot(d[:, 0], d[:, 1])
        n = np.ceil(length / SAMPLE).astype(int) + 1
        row = np.repeat(np.arange(len(segs)), n)
        first = np.cumsum(n) - n
        t = (np.arange(len(row)) - first[row]) / (n[row] - 1)
        pts = segs[row, :2] + t[:, None] * d[row]
        known = np.concatenate((self._seg[self._around(segs, DUPLICATE)], also))
        if len(known) == 0:
            return _long(segs)
        fresh = ~_near_any(pts, known, DUPLICATE)
        count = np.bincount(row, weights=fresh, minlength=len(segs)).astype(int)
        # the runs of fresh samples of the partly fresh segments, one sample wider each way
        part = fresh & ((count > 0) & (count < n))[row]
        last = first + n - 1
        begins = np.flatnonzero(part & ((np.arange(len(row)) == first[row])
                                        | ~np.concatenate(([False], part[:-1]))))
        ends = np.flatnonzero(part & ((np.arange(len(row)) == last[row])
                                      | ~np.concatenate((part[1:], [False]))))
        i = row[begins]
        t0 = t[np.maximum(begins - 1, first[i])][:, None]
        t1 = t[np.minimum(ends + 1, last[i])][:, None]
        runs = np.concatenate((segs[i, :2] + t0 * d[i], segs[i, :2] + t1 * d[i]), axis=1)
        return _long(np.concatenate((segs[count == n], runs)))

    # ----- planning ---------------------------------------------------------------------

    def crossed(self, a: np.ndarray, b: np.ndarray, first: int = 0) -> np.ndarray:
        """(k,) True where the leg a[i]-b[i] properly crosses an extended wall numbered
        `first` or later, or one of its bridges."""
        blocks, _ = self._blocks(np.arange(first, self.count))
        return crossings(np.atleast_2d(a), np.atleast_2d(b), blocks).any(axis=1)

    def _corners(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids), 2, 2) where a way round each extended end of `ids` bends: its tip, or
        for a bridged end TOUCH past it, outside the bridge (a way from there into the slit
        crosses the bridge)."""
        seg = self._ext[ids]
        out = np.stack((seg[:, :2] - seg[:, 2:], seg[:, 2:] - seg[:, :2]), axis=1)
        out /= np.maximum(np.linalg.norm(out, axis=2, keepdims=True), 1e-12)
        bridged = ~np.isnan(self._bridge[ids, :, :1])
        return seg.reshape(-1, 2, 2) + TOUCH * bridged * out

    def _blocks(self, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The extended segments `ids` and their bridges, (k, 4), and the id each is of."""
        bridges = self._bridge[ids].reshape(-1, 4)
        has = ~np.isnan(bridges[:, 0])
        return (np.concatenate((self._ext[ids], bridges[has])),
                np.concatenate((ids, np.repeat(ids, 2)[has])))

    def distance(self, p, q) -> tuple[float, np.ndarray]:
        """Length of the shortest path from p to q crossing no extended wall and no
        bridge, and its vertices ((j, 2), p first); inf and an empty path if the walls
        close q off.

        Only walls the path would cross are taken into account, added round by round:
        the shortest path around a subset of the walls is never longer than around all of
        them, and the first such path that crosses none of the others is the answer.
        """
        p, q = np.asarray(p, float), np.asarray(q, float)
        free = self._free[: self.count]
        blocks, owner = self._blocks(np.arange(self.count))
        active = np.zeros(0, int)
        length, path = float(np.hypot(*(q - p))), np.stack((p, q))
        while True:
            if not math.isfinite(length):
                return length, path
            hit = np.zeros(self.count, bool)
            hit[owner[crossings(path[:-1], path[1:], blocks).any(axis=0)]] = True
            hit[active] = False
            if not hit.any():
                return length, path
            # the crossed walls with every segment they touch, and those they touch, ...
            label = self._label[: self.count]
            hit |= np.isin(label, label[hit])
            hit[active] = False
            active = np.concatenate((active, np.flatnonzero(hit)))
            length, path = _shortest_around(p, q, self._corners(active), free[active],
                                            self._blocks(active)[0])


def crossings(a: np.ndarray, b: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(k, w) True where leg a[i]-b[i] properly crosses segment segs[j] (touching at an end
    or running along it is not crossing)."""
    ax, ay, bx, by = a[:, :1], a[:, 1:], b[:, :1], b[:, 1:]
    cx, cy, dx, dy = segs[:, 0], segs[:, 1], segs[:, 2], segs[:, 3]
    abx, aby, cdx, cdy = bx - ax, by - ay, dx - cx, dy - cy
    o1 = abx * (cy - ay) - aby * (cx - ax)
    o2 = abx * (dy - ay) - aby * (dx - ax)
    o3 = cdx * (ay - cy) - cdy * (ax - cx)
    o4 = cdx * (by - cy) - cdy * (bx - cx)
    return (o1 * o2 < 0) & (o3 * o4 < 0)


def point_segment_distance(pts: np.ndarray, segs: np.ndarray, with_t: bool = False,
                           paired: bool = False):
    """(n, k) distance from each of the (n, 2) points to each of the (k, 4) segments, m
    (`paired`: (n,), from each point to the segment of its row, k = n); with_t: also the
    parameter in [0, 1] of the nearest point along the segment."""
    ax, ay = segs[:, 0], segs[:, 1]
    abx, aby = segs[:, 2] - ax, segs[:, 3] - ay
    len2 = np.maximum(abx * abx + aby * aby, 1e-18)
    if paired:
        px, py = pts[:, 0] - ax, pts[:, 1] - ay  # (n,) from its segment's start
    else:
        px, py = pts[:, :1] - ax, pts[:, 1:] - ay  # (n, k) from each segment's start
    t = (px * abx + py * aby) / len2
    np.clip(t, 0.0, 1.0, out=t)
    px -= t * abx
    py -= t * aby
    d = np.hypot(px, py, out=px)
    return (d, t) if with_t else d


def _near_any(pts: np.ndarray, segs: np.ndarray, reach: float) -> np.ndarray:
    """(n,) True where each of the (n, 2) points is within `reach` m of one of the (k, 4)
    segments. Only the pairs whose point lies in a grid square (side 4 * reach) that the
    segment's box, grown by reach, overlaps are measured."""
    side = 4 * reach
    lo = np.floor((np.minimum(segs[:, :2], segs[:, 2:]) - reach) / side).astype(np.int64)
    hi = np.floor((np.maximum(segs[:, :2], segs[:, 2:]) + reach) / side).astype(np.int64)
    span = hi - lo + 1
    # every (square, segment) pair: segment j covers span_x * span_y squares
    seg, k = ragged_ranges(np.zeros(len(segs), np.int64), span[:, 0] * span[:, 1])
    sq = lo[seg] + np.stack((k % span[seg, 0], k // span[seg, 0]), axis=1)
    p = np.floor(pts / side).astype(np.int64)
    origin = np.minimum(sq.min(axis=0, initial=0), p.min(axis=0))
    width = int(max(sq[:, 0].max(initial=0), p[:, 0].max()) - origin[0] + 1)
    key = (sq[:, 1] - origin[1]) * width + (sq[:, 0] - origin[0])
    order = np.argsort(key, kind="stable")
    key, seg = key[order], seg[order]
    pkey = (p[:, 1] - origin[1]) * width + (p[:, 0] - origin[0])
    first = np.searchsorted(key, pkey, side="left")
    count = np.searchsorted(key, pkey, side="right") - first
    point, at = ragged_ranges(first, count)
    d = point_segment_distance(pts[point], segs[seg[at]], paired=True)
    near = np.zeros(len(pts), bool)
    near[point[d <= reach]] = True
    return near


def _shortest_around(p: np.ndarray, q: np.ndarray, corners: np.ndarray, free: np.ndarray,
                     blocks: np.ndarray) -> tuple[float, np.ndarray]:
    """A* from p to q over the visibility graph of p, q and the free ends of the walls
    (`corners` (w, 2, 2): where a way bends round each end; `free` (w, 2) marks the free
    ends), legs crossing none of `blocks` ((k, 4): the walls and their bridges);
    Euclidean heuristic. The graph is built lazily: a point's legs are tested when it is
    expanded, and only those to points it would bring nearer."""
    pts = np.concatenate((p[None], q[None], corners.reshape(-1, 2)[free.reshape(-1)]))
    h = np.hypot(*(pts - q).T)
    dist = np.full(len(pts), math.inf)
    dist[0] = 0.0
    parent = np.zeros(len(pts), int)
    closed = np.zeros(len(pts), bool)
    heap = [(float(h[0]), 0)]
    while heap:
        _, v = heapq.heappop(heap)
        if closed[v]:
            continue
        if v == 1:
            path = [1]
            while path[-1] != 0:
                path.append(int(parent[path[-1]]))
            return float(dist[1]), pts[path[::-1]]
        closed[v] = True
        step = np.hypot(*(pts - pts[v]).T)
        u = np.flatnonzero(~closed & (dist[v] + step < dist))
        u = u[~crossings(np.broadcast_to(pts[v], (len(u), 2)), pts[u], blocks).any(axis=1)]
        dist[u] = dist[v] + step[u]
        parent[u] = v
        for x in u.tolist():
            heapq.heappush(heap, (float(dist[x] + h[x]), x))
    return math.inf, np.zeros((0, 2))


def _extend(segs: np.ndarray, by: float) -> np.ndarray:
    """Each segment lengthened by `by` m at both ends (a zero-length one stays a point)."""
    d = segs[:, 2:] - segs[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    u = d / np.maximum(length, 1e-12)[:, None] * (length > 0)[:, None]
    return np.concatenate((segs[:, :2] - by * u, segs[:, 2:] + by * u), axis=1)


def _cut(segs: np.ndarray, longest: float) -> np.ndarray:
    """Segments split into equal pieces no longer than `longest`."""
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    pieces = np.maximum(1, np.ceil(length / longest).astype(int))
    if (pieces == 1).all():
        return segs
    row = np.repeat(np.arange(len(segs)), pieces)
    k = np.arange(len(row)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    t0, t1 = k / pieces[row], (k + 1) / pieces[row]
    a, d = segs[row, :2], segs[row, 2:] - segs[row, :2]
    return np.concatenate((a + t0[:, None] * d, a + t1[:, None] * d), axis=1)


def _long(segs: np.ndarray) -> np.ndarray:
    """The segments at least SHORTEST long."""
    return segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) >= SHORTEST]
