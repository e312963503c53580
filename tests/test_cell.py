"""Cell radius (paper's iteration) and the star-polygon cell."""

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from tests.conftest import examples
from tests.layouts import OMNI3
from vrmap.cell import Cell, cell_radius, radius_iterates
from vrmap.freespace import free_distance
from vrmap.planar import PlanarBase

M = 1000
free_dist = arrays(np.float64, M, elements=st.floats(0.0, 4.0))


def half_disk(m=M, rmax=4.0):
    d = np.full(m, rmax)
    d[m // 2:] = 0.0
    return d


def test_node_on_a_straight_wall_gives_twice_rth():
    for rth in (0.04, 0.1, 0.25):
        assert cell_radius(half_disk(), 1e-3, 4.0, rth) == pytest.approx(2 * rth, abs=1e-12)


def test_node_on_a_scanned_wall_gives_twice_rth():
    rho = 0.24
    base = PlanarBase([], (0, 0, 40, 40), (20.0, rho), layout=OMNI3)
    d = free_distance(base.scan(), np.array([20.0, rho]), rho, M, 4.0)
    assert cell_radius(d, 1e-3, 4.0, 0.04) == pytest.approx(0.08, abs=0.002)


def test_no_obstacle_in_range_gives_rmax():
    assert cell_radius(np.full(M, 4.0), 0.3, 4.0, 0.04) == 4.0
    # a scan of open space: what was seen ends at 4 m from the scanners, so R is 4 m less
    # rho and the scanners' 0.12 m offset, and the cell is round (all arc)
    base = PlanarBase([], (0, 0, 40, 40), (20.0, 20.0), layout=OMNI3)
    d = free_distance(base.scan(), np.array([20.0, 20.0]), 0.24, M, 4.0)
    cell = Cell.from_free_distance(np.array([20.0, 20.0]), d, 0.3, 4.0, 0.04)
    assert cell.radius == pytest.approx(4.0 - 0.24 - 0.12)
    assert cell.is_arc().all()


def test_rmin_is_a_floor():
    assert cell_radius(half_disk(), 0.3, 4.0, 0.04) == 0.3


@settings(max_examples=examples(200))
@given(free_dist, st.floats(0.0, 0.5), st.floats(0.01, 1.0))
def test_iterates_decrease_monotonically_and_stay_above_nearest(d, rth, rmin):
    r = list(radius_iterates(d, rmin, 4.0, rth))
    assert all(b <= a + 1e-12 for a, b in zip(r, r[1:], strict=False))
    assert all(x >= d.min() - 1e-12 for x in r)
    assert rmin <= cell_radius(d, rmin, 4.0, rth) <= 4.0


@settings(max_examples=examples(300))
@given(free_dist, st.floats(0.0, 0.5), st.floats(0.01, 1.0))
def test_radius_lies_where_the_paper_iteration_stops(d, rth, rmin):
    """The direct solve lands in the iteration's last bracket [R_i, R_(i-1)] when test (6)
    stopped it, and at rmin or below R_i otherwise."""
    r = list(radius_iterates(d, rmin, 4.0, rth))
    got = cell_radius(d, rmin, 4.0, rth)
    if np.mean(np.maximum(r[-1] - d, 0)) <= rth:
        hi = r[-2] if len(r) > 1 else r[-1]
        assert max(rmin, min(r[-1], d.max())) - 1e-9 <= got <= max(rmin, hi) + 1e-9
    else:
        assert got == rmin or got <= r[-1] + 1e-9


@settings(max_examples=examples(200))
@given(arrays(np.float64, M, elements=st.floats(0.01, 4.0)))
def test_rth_zero_converges_to_nearest_obstacle(d):
    assert cell_radius(d, 1e-3, 4.0, 0.0) == pytest.approx(d.min(), abs=1e-8)


@settings(max_examples=examples(200))
@given(free_dist, st.floats(0.0, 0.5))
def test_radius_satisfies_the_depth_condition(d, rth):
    r = cell_radius(d, 1e-3, 4.0, rth)
    if r > 1e-3:
        assert np.mean(np.maximum(r - d, 0)) <= rth + 1e-9


@st.composite
def star_cells(draw):
    m = draw(st.sampled_from([8, 30, 100, 360]))
    f = draw(arrays(np.float64, m, elements=st.floats(0.05, 3.0)))
    cx, cy = draw(st.floats(-5, 5)), draw(st.floats(-5, 5))
    return Cell(np.array([cx, cy]), float(f.max()), f)


@settings(max_examples=examples(150))
@given(star_cells(), arrays(np.float64, (200, 2), elements=st.floats(-1.0, 1.0)))
def test_contains_agrees_with_shapely(cell, unit):
    pts = cell.center + unit * 3.2
    poly = cell.to_shapely()
    assume(poly.is_valid)
    inside = cell.contains(pts)
    ref = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    far = shapely.distance(poly.boundary, shapely.points(pts)) > 1e-9
    assert np.array_equal(inside[far], ref[far])


def test_extent_at_vertices_and_between():
    f = np.array([1.0, 2.0, 1.0, 2.0])
    cell = Cell(np.zeros(2), 2.0, f)
    assert cell.extent(np.array([0.0, np.pi / 2]))  == pytest.approx([1.0, 2.0])
    # chord from (1, 0) to (0, 2) meets the 45-degree ray at x = y = 2/3
    assert cell.extent(np.array([np.pi / 4]))[0] == pytest.approx(np.hypot(2 / 3, 2 / 3))
    assert cell.to_shapely().area == pytest.approx(4 * 0.5 * 1 * 2)


@settings(max_examples=examples(150))
@given(star_cells(), st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
       arrays(np.float64, (40, 2), elements=st.floats(-1.0, 1.0)))
def test_holds_agrees_with_shapely(cell, near_centre, unit):
    a = cell.center + np.array(near_centre)
    ends = cell.center + unit * 3.2
    poly = cell.to_shapely()
    assume(poly.is_valid)
    held = cell.holds(a, ends)
    for end, h in zip(ends, held, strict=True):
        seg = shapely.LineString([a, end])
        if h:
            assert poly.buffer(1e-9).covers(seg)
        else:
            assert not poly.buffer(-1e-6).covers(seg)


def test_holds_a_chord_of_a_square_but_not_one_past_a_notch():
    m = 360
    th = np.arange(m) * (2 * np.pi / m)
    # the square |x|, |y| <= 1 about the origin as a star polygon
    f = 1 / np.maximum(np.abs(np.cos(th)), np.abs(np.sin(th)))
    square = Cell(np.zeros(2), float(f.max()), f)
    a, ends = np.array([-0.9, 0.9]), np.array([[0.9, 0.9], [0.9, -0.9], [0.9, 1.1]])
    assert square.holds(a, ends).tolist() == [True, True, False]
    notched = Cell(np.zeros(2), float(f.max()), np.where(np.abs(th - np.pi / 2) < 0.05, 0.5, f))
    assert notched.holds(a, ends).tolist() == [False, True, False]


def test_bend_turns_round_a_notch_the_straight_way_cuts():
    m = 360
    th = np.arange(m) * (2 * np.pi / m)
    f = 1 / np.maximum(np.abs(np.cos(th)), np.abs(np.sin(th)))
    # the square with a notch reaching in from the top edge, 0.05 rad wide
    notched = Cell(np.zeros(2), float(f.max()), np.where(np.abs(th - np.pi / 2) < 0.05, 0.5, f))
    a, b = np.array([-0.9, 0.9]), np.array([0.9, 0.9])
    assert not notched.holds(a, b[None])[0]
    corner = notched.bend(a, b, 0.0)
    assert notched.holds(a, corner[None])[0] and notched.holds(b, corner[None])[0]
    length = np.hypot(*(corner - a)) + np.hypot(*(corner - b))
    # round the notch's tip at (0, 0.5), on a ray at 0.9 of its radius: 2 * |(0.9, 0.45)|
    # = 2.01, against 2.55 through the centre
    assert length == pytest.approx(2 * np.hypot(0.9, 0.45), abs=0.01)
    assert notched.bend(a, np.array([-0.5, -0.9]), 0.0) is not None  # nothing in the way
    # no way at most `longest` long: the same corner at that bound, none just below it
    assert (notched.bend(a, b, 0.0, longest=length) == corner).all()
    assert notched.bend(a, b, 0.0, longest=length - 1e-9) is None
