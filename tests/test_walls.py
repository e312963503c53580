"""Seen walls: built from scans, stored once, and the shortest way around them."""

import heapq
import math

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.layouts import OMNI3
from vrmap.params import Params
from vrmap.planar import PlanarBase
from vrmap.walls import (
    EXTEND_SHARE,
    JOIN_SHARE,
    SIMPLIFY,
    Walls,
    _near_any,
    crossings,
    point_segment_distance,
)

RHO = Params().rho
EXT = EXTEND_SHARE * RHO


def walls_of(*segs) -> Walls:
    w = Walls(RHO)
    w.restore(np.array(segs, float))
    return w


coordinate = st.floats(-6, 6, allow_nan=False)


@given(st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=30),
       st.lists(st.tuples(coordinate, coordinate, coordinate, coordinate), min_size=1,
                max_size=12), st.floats(0.01, 2.0))
def test_near_any_is_the_brute_force_nearness(points, segs, reach):
    pts, segs = np.array(points), np.array(segs)
    expect = point_segment_distance(pts, segs).min(axis=1) <= reach
    assert (_near_any(pts, segs, reach) == expect).all()


def test_point_segment_distance_to_the_inside_beyond_an_end_and_to_a_point():
    segs = np.array([[0.0, 0.0, 2.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    d, t = point_segment_distance(np.array([[1.0, 1.0], [3.0, 0.0], [-1.0, 1.0]]), segs,
                                  with_t=True)
    assert d[:, 0] == pytest.approx([1.0, 1.0, math.sqrt(2)])
    assert t[:, 0] == pytest.approx([0.5, 1.0, 0.0])
    assert d[:, 1] == pytest.approx([0.0, math.sqrt(5), 2.0])  # a zero-length segment
    pts = np.array([[1.0, 1.0], [3.0, 0.0]])
    d, t = point_segment_distance(pts, segs, with_t=True, paired=True)  # row with row
    assert (d == [1.0, math.sqrt(5)]).all() and (t == [0.5, 0.0]).all()


grid = st.integers(0, 6)
"""Small integer coordinates: collinear, touching and crossing cases abound, and the
orientation products are exact."""
leg = st.tuples(grid, grid, grid, grid).filter(lambda s: s[:2] != s[2:])


@settings(max_examples=200, deadline=None)
@given(st.lists(leg, min_size=1, max_size=6), st.lists(leg, min_size=1, max_size=6),
       st.tuples(st.floats(-5, 5), st.floats(-5, 5)))
def test_crossings_and_distances_agree_with_shapely(legs, segs, point):
    a, b = np.array(legs, float)[:, :2], np.array(legs, float)[:, 2:]
    walls = np.array(segs, float)
    lines = shapely.linestrings(walls.reshape(-1, 2, 2))
    expect = shapely.crosses(shapely.linestrings(np.stack((a, b), axis=1))[:, None],
                             lines[None, :])
    assert (crossings(a, b, walls) == expect).all()
    d = point_segment_distance(np.array([point]), walls)[0]
    assert d == pytest.approx(shapely.distance(shapely.Point(point), lines), abs=1e-9)


def test_no_wall_gives_the_straight_line():
    length, path = Walls(RHO).distance((0, 0), (3, 4))
    assert length == pytest.approx(5.0)
    assert path.tolist() == [[0, 0], [3, 4]]


def test_around_one_wall_the_path_bends_at_its_lengthened_end():
    w = walls_of((2, -1, 2, 1))
    length, path = w.distance((0, 0), (4, 0))
    tip = 1 + EXT  # the wall is lengthened by EXTEND_SHARE * rho at both ends
    assert length == pytest.approx(2 * math.hypot(2, tip))
    assert path[1] == pytest.approx([2, tip]) or path[1] == pytest.approx([2, -tip])


def test_a_corner_made_of_two_walls_is_closed_at_the_joint():
    # an L opening away from p: the way round is past one of its two free ends
    w = walls_of((2, -1, 2, 1), (2, 1, 0.5, 1))
    length, path = w.distance((1, 0), (3, 0))
    below = math.hypot(1, 1 + EXT) + math.hypot(1, 1 + EXT)
    assert length == pytest.approx(below)


def test_a_joint_stays_closed_when_walls_are_added_nearby_later():
    # two pieces of one straight wall, joined at x = 1; a later wall near the first piece
    # only (the second is outside the neighbourhood the update looks at) must not open the
    # joint: the way from below to above goes round an end of the whole wall
    walls = Walls(RHO)
    walls.add_segments(np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 2.0, 0.0]]))
    walls.add_segments(np.array([[0.0, 0.5, 0.2, 0.5]]))
    length, _ = walls.distance((1.0, -1.0), (1.0, 1.0))
    assert length == pytest.approx(2 * math.hypot(1.0 + EXT, 1.0), rel=1e-6)


def test_no_way_slips_between_two_walls_that_overlap_side_by_side():
    # one wall seen twice, the pieces 2 cm apart where they overlap: far narrower than the
    # robot, so the way from below to above goes round an outer end
    walls = walls_of((0.0, 0.0, 1.0, 0.0), (0.8, 0.02, 2.0, 0.02))
    assert walls.slit > 0.02
    length, _ = walls.distance((1.0, -1.0), (1.0, 1.0))
    assert length == pytest.approx(2 * math.hypot(1.0 + EXT, 1.0), rel=1e-3)  # west end


def test_a_way_bends_round_a_wall_end_that_sticks_out_a_little_past_another():
    # a short tilted piece crosses a long wall, its lengthened end 5 cm out on the west:
    # the slit next to it is closed, yet a way down the west side bends round that end
    walls = walls_of((0.0, 0.0, 0.0, 2.0), (0.03, 1.0, -0.01, 1.3))
    length, path = walls.distance((-0.03, 2.5), (-0.03, 0.5))
    assert length == pytest.approx(2.0, abs=0.01)
    assert len(path) == 3 and path[1, 0] < -0.04


def test_a_closed_box_of_walls_makes_the_goal_unreachable():
    box = [(0, 0, 2, 0), (2, 0, 2, 2), (2, 2, 0, 2), (0, 2, 0, 0)]
    length, path = walls_of(*box).distance((5, 5), (1, 1))
    assert length == math.inf and len(path) == 0


def brute_force(walls: Walls, p, q) -> float:
    """Dijkstra over the full visibility graph of p, q and every free lengthened end (its
    tip, or just outside the bridge of a bridged end), no leg crossing a lengthened wall
    or a bridge."""
    ids = np.arange(walls.count)
    blocks = walls._blocks(ids)[0]
    tips = walls._corners(ids).reshape(-1, 2)[walls._free[: walls.count].reshape(-1)]
    pts = np.concatenate(([p], [q], tips))
    n = len(pts)
    dist, heap = [math.inf] * n, [(0.0, 0)]
    dist[0] = 0.0
    while heap:
        d, v = heapq.heappop(heap)
        if v == 1:
            return d
        if d > dist[v]:
            continue
        seen = ~crossings(np.repeat(pts[v][None], n, 0), pts, blocks).any(axis=1)
        for u in np.flatnonzero(seen).tolist():
            nd = d + float(np.hypot(*(pts[u] - pts[v])))
            if nd < dist[u]:
                dist[u] = nd
                heapq.heappush(heap, (nd, u))
    return math.inf


segment = st.tuples(*[st.floats(0, 10, allow_nan=False)] * 4).filter(
    lambda s: math.hypot(s[2] - s[0], s[3] - s[1]) > 0.3)


@settings(max_examples=40, deadline=None)
@given(st.lists(segment, min_size=1, max_size=10),
       st.tuples(st.floats(0, 10), st.floats(0, 10)), st.tuples(st.floats(0, 10), st.floats(0, 10)))
def test_taking_walls_in_as_they_are_crossed_gives_the_full_visibility_graph_answer(segs, p, q):
    w = walls_of(*segs)
    # as a node and a goal are: clear of every wall (they are in C-free space)
    ends = np.array([p, q], float)
    assume(point_segment_distance(ends, w.extended).min() > 0.05)
    length, path = w.distance(p, q)
    assert length == pytest.approx(brute_force(w, np.array(p), np.array(q)), abs=1e-9)
    assert length >= math.dist(p, q) - 1e-9
    if math.isfinite(length):
        assert not crossings(path[:-1], path[1:], w.extended).any()
        assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(length)


def room_scan():
    pillar = shapely.box(2.0, 1.0, 2.6, 1.6)
    return [pillar], PlanarBase([pillar], (0, 0, 5, 3), (1.0, 1.5), noise=0.01, seed=3,
                                layout=OMNI3)


def test_walls_of_a_scan_lie_within_the_c_obstacle_of_what_was_hit():
    obstacles, base = room_scan()
    w = Walls(RHO)
    assert w.add_scan(base.scan()) > 0
    surfaces = shapely.union_all([shapely.box(0, 0, 5, 3).exterior, *obstacles])
    pts = np.concatenate([w.extended[:, :2] + t * (w.extended[:, 2:] - w.extended[:, :2])
                          for t in np.linspace(0, 1, 21)])
    # every point of a (lengthened) wall is closer than rho to a true surface, so a
    # robot disk of C-space radius rho could never be there
    gap = shapely.distance(shapely.points(pts), surfaces)
    assert gap.max() < RHO
    assert gap.max() <= max(JOIN_SHARE, EXTEND_SHARE) * RHO + SIMPLIFY + 0.05


def test_a_wall_seen_again_is_not_stored_again():
    _, base = room_scan()
    w = Walls(RHO)
    scan = base.scan()
    first = w.add_scan(scan)
    assert w.add_scan(scan) == 0 and w.count == first
    # a room of 5 x 3 m and a pillar: a few dozen segments, not a grid's thousands
    assert first < 60


def test_a_wall_between_the_robot_and_the_goal_is_seen_and_walked_around():
    obstacles, base = room_scan()
    w = Walls(RHO)
    w.add_scan(base.scan())
    length, _ = w.distance((1.0, 1.3), (3.5, 1.3))
    assert length > 2.5 + 0.1  # not through the pillar
