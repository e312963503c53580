"""The frontier planner on hand-made graph maps and end to end on the planar stand-in."""

import math

import numpy as np
import pytest
import shapely

from robot.world_files import load_world
from tests.layouts import OMNI3
from tests.test_navigator import enclosed_goal_run
from vrmap import frontier
from vrmap.cell import Cell
from vrmap.frontier import DEFER_SHARE, STALE_REACH, FrontierPlanner
from vrmap.graphmap import GOAL, GraphMap
from vrmap.navigator import Navigator
from vrmap.params import Params, RunSettings
from vrmap.planar import PlanarBase


def round_cell(gmap: GraphMap, nid: int, radius: float) -> None:
    gmap.set_cell(nid, Cell(gmap.xy[nid], radius, np.full(gmap.params.m, radius)))


def fork(goal=(6.0, 0.0)):
    """Visited S at the origin (round cell of 1 m), two frontier nodes inside it: E toward
    the goal, W away from it."""
    gmap = GraphMap(Params(m=64))
    s = gmap.add_node(0.0, 0.0)
    round_cell(gmap, s, 1.0)
    e, w = gmap.add_node(0.8, 0.0), gmap.add_node(-0.8, 0.0)
    gmap.link(s, e)
    gmap.link(s, w)
    gmap.set_goal(goal)
    return gmap, s, e, w


def test_with_no_walls_it_heads_for_the_frontier_nearest_the_goal():
    gmap, s, e, _ = fork()
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, e]


def test_a_seen_wall_in_front_of_the_near_frontier_sends_it_the_other_way():
    gmap, s, e, w = fork()
    # a wall across the way east, 3 m long each side: past it from E costs more than from W?
    # no: E's way around is 0.8 + ~2 * sqrt(2.6^2 + 3.2^2); W's is longer still without a
    # wall behind it. Close the east completely and W is the only way.
    gmap.walls.restore(np.array([[1.5, -20.0, 1.5, 20.0]]))
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s)
    est_e = gmap.walls.distance(gmap.xy[e], gmap.goal)[0]
    est_w = gmap.walls.distance(gmap.xy[w], gmap.goal)[0]
    expect = e if 0.8 + est_e <= 0.8 + est_w else w
    assert planner.route == [s, expect]
    # the estimates respect the wall: far above the straight 5.2 m
    assert est_e > 20 and est_w > 20


def test_a_frontier_behind_the_robot_is_taken_only_when_nothing_else_is_left():
    # W lies straight behind S (its way to the goal runs back past S): 0.8 + 6.8 = 7.6
    # beats N's 2 + 6.32 = 8.32, yet going to W can only show more of a way S already has
    gmap, s, _, w = fork()
    a = gmap.add_node(0.0, 1.0)
    round_cell(gmap, a, 1.0)
    n = gmap.add_node(0.0, 2.0)
    gmap.link(s, a)
    gmap.link(a, n)
    gmap.adj[s].pop(1)  # E (node 1) gone: W and N are the frontiers
    gmap.adj[1].clear()
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route[-1] == n
    gmap.adj[a].pop(n)  # N out of reach: W it is
    gmap.adj[n].clear()
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, w]


def corridor(head):
    """S, A, B visited up a corridor beside the wall x = -0.5 (lengthened end near y = 2);
    U a frontier beside S whose way round the wall's end runs back through A's cell; N a
    frontier at `head`, in B's cell. Returns the map, the nodes and f = g + h of U and N."""
    gmap = GraphMap(Params(m=64))
    s, a, b = gmap.add_node(0.0, 0.0), gmap.add_node(0.3, 0.8), gmap.add_node(0.0, 1.6)
    for x in (s, a, b):
        round_cell(gmap, x, 0.45)
    u, n = gmap.add_node(0.4, 0.2), gmap.add_node(*head)
    for x, y in ((s, a), (a, b), (b, n), (s, u)):
        gmap.link(x, y)
    gmap.set_goal((-5.0, 3.0))
    gmap.walls.restore(np.array([[-0.5, -5.0, -0.5, 1.7]]))
    h = {x: gmap.walls.distance(gmap.xy[x], gmap.goal)[0] for x in (s, u, n)}
    assert h[u] < h[s]  # U is not behind S
    xy = gmap.xy
    f_u = math.dist(xy[s], xy[u]) + h[u]
    f_n = math.dist(xy[s], xy[a]) + math.dist(xy[a], xy[b]) + math.dist(xy[b], xy[n]) + h[n]
    return gmap, (s, a, b, u, n), f_u, f_n


def test_a_frontier_whose_way_runs_back_through_the_visited_cells_gives_way_to_a_near_tie():
    # U's way runs back through A's cell, which the cells reach no dearer than through U:
    # driving to U first only shows more of a way the corridor's head N leads on
    gmap, (s, a, b, u, n), f_u, f_n = corridor((-0.1, 2.0))
    assert f_u < f_n <= (1 + DEFER_SHARE) * f_u
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, a, b, n]
    gmap.adj[b].pop(n)  # N out of reach: U it is
    gmap.adj[n].clear()
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, u]


def test_a_frontier_whose_way_runs_back_through_the_cells_is_kept_when_the_rest_is_dearer():
    gmap, (s, *_, u, n), f_u, f_n = corridor((0.0, 2.05))
    assert f_n > (1 + DEFER_SHARE) * f_u
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, u]


@pytest.mark.parametrize("far, expect", [(1, "W"), (0, "E")])
def test_past_the_measuring_bound_only_a_near_frontier_is_driven_to_on_an_old_estimate(
        monkeypatch, far, expect):
    # S, A, B visited eastward; E a frontier 2.8 m down them, W one beside S. A wall across
    # the east closes E's straight way, but no distance may be measured at all (bound 0):
    # E, far off, is still measured (if the far bound allows one) and gives way to W, whose
    # old estimate (the straight line) may decide, as W is near
    monkeypatch.setattr(frontier, "MAX_MEASURED", 0)
    monkeypatch.setattr(frontier, "MAX_MEASURED_FAR", far)
    gmap = GraphMap(Params(m=64))
    s, a, b = (gmap.add_node(x, 0.0) for x in (0.0, 1.0, 2.0))
    for x in (s, a, b):
        round_cell(gmap, x, 0.6)
    e, w = gmap.add_node(2.8, 0.0), gmap.add_node(-0.8, 0.0)
    for x, y in ((s, a), (a, b), (b, e), (s, w)):
        gmap.link(x, y)
    gmap.set_goal((6.0, 0.0))
    gmap.walls.restore(np.array([[3.2, -20.0, 3.2, 20.0]]))
    assert 2.8 > STALE_REACH >= 0.8
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s)
    assert planner.route == {"W": [s, w], "E": [s, a, b, e]}[expect]


def test_between_two_nodes_of_a_cell_it_turns_round_a_notch_not_through_the_centre():
    gmap = GraphMap(Params(m=360))
    th = np.arange(360) * (2 * np.pi / 360)
    square = 1.2 / np.maximum(np.abs(np.cos(th)), np.abs(np.sin(th)))
    c = gmap.add_node(0.0, 0.0)  # a square cell with a notch reaching in from the top
    gmap.set_cell(c, Cell(gmap.xy[c], float(square.max()),
                          np.where(np.abs(th - np.pi / 2) < 0.05, 0.5, square)))
    a, b = gmap.add_node(-0.9, 0.9), gmap.add_node(0.9, 0.9)
    round_cell(gmap, a, 0.1)
    gmap.link(c, a)
    gmap.link(c, b)
    gmap.set_goal((0.9, 4.0))
    planner = FrontierPlanner(gmap)
    assert planner.reachable(a) and planner.next(a) == b
    (corner,) = planner.via()
    cell = gmap.cell(c)
    assert cell.holds(gmap.xy[a], np.array([corner]))[0]
    assert cell.holds(gmap.xy[b], np.array([corner]))[0]
    way = math.dist(gmap.xy[a], corner) + math.dist(corner, gmap.xy[b])
    assert way < 0.8 * (math.dist(gmap.xy[a], (0, 0)) + math.dist((0, 0), gmap.xy[b]))


def test_a_goal_walled_in_on_every_side_is_unreachable_at_once():
    gmap, s, _, _ = fork(goal=(5.0, 5.0))
    box = [(4, 4, 6, 4), (6, 4, 6, 6), (6, 6, 4, 6), (4, 6, 4, 4)]
    gmap.walls.restore(np.array(box, float))
    assert not FrontierPlanner(gmap).reachable(s)


def test_a_goal_link_ends_the_route_at_the_goal():
    gmap, s, e, _ = fork(goal=(0.5, 0.5))
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, GOAL]


def test_the_route_is_the_cheapest_over_real_links():
    """S - A - B chain and a direct S - B link: A* over real costs takes the direct one."""
    gmap = GraphMap(Params(m=64))
    s, a, b = gmap.add_node(0, 0), gmap.add_node(1, 1), gmap.add_node(2, 0)
    for n in (s, a, b):
        round_cell(gmap, n, 1.5)
    u = gmap.add_node(3.2, 0)  # the only frontier, beyond B
    gmap.link(s, a)
    gmap.link(a, b)
    gmap.link(s, b)
    gmap.link(b, u)
    gmap.set_goal((8.0, 0.0))
    planner = FrontierPlanner(gmap)
    assert planner.reachable(s) and planner.route == [s, b, u]


def lab_world():
    return load_world("lab")


def planar(world, start):
    return PlanarBase(world.obstacles, world.bounds, start, noise=0.01, seed=1, layout=OMNI3)


def test_lab_trials_reach_the_goal_near_the_optimum_and_trial_three_within_five_percent():
    world = lab_world()
    rho = Params().rho
    gmap = GraphMap(Params())
    results = []
    for i, (start, goal) in enumerate(world.trials[:3]):
        r = Navigator(planar(world, start), gmap).run(goal, explore=i < 2)
        optimum, _ = world.shortest_path(start, goal, rho)
        results.append((r, optimum))
        assert r.status == "reached", r.message
        assert r.waypoints[-1] == pytest.approx(goal)
        assert r.planner == "frontier"
    (first, opt1), _, (third, opt3) = results
    assert first.path_length_m <= 1.15 * opt1
    assert third.path_length_m <= 1.05 * opt3
    # the driven track keeps the robot clear of every obstacle
    track = shapely.LineString(third.waypoints)
    assert shapely.union_all(world.obstacles).distance(track) >= 0.21


def test_an_enclosed_goal_ends_unreachable_before_the_budget():
    result, _ = enclosed_goal_run("frontier")
    assert result.status == "unreachable" and "walls" in result.message
    assert result.moves < 100


def test_planning_only_on_a_kept_map_never_leaves_the_visited_cells():
    world = lab_world()
    gmap = GraphMap(Params())
    for start, goal in world.trials[:2]:
        Navigator(planar(world, start), gmap).run(goal)
    start, goal = world.trials[2]
    r = Navigator(planar(world, start), gmap, RunSettings(depth=5, planner="rtastar")).run(
        goal, explore=False)
    assert r.status == "reached"
    cells = shapely.union_all([gmap.cell(n).to_shapely() for n in range(gmap.n)
                               if gmap.visited[n]]).buffer(1e-6)
    legs = list(zip(r.waypoints[:-1], r.waypoints[1:], strict=True))
    # every leg but the last (into the goal's cell, which holds the goal) inside the union
    assert all(cells.covers(shapely.LineString(leg)) for leg in legs)
    # and the RTA* route, shortened, is no zig-zag: few legs, near the optimum
    optimum, _ = world.shortest_path(start, goal, Params().rho)
    assert r.path_length_m <= 1.10 * optimum
    assert len(legs) <= 8
    assert math.isfinite(r.path_length_m)


def pocket(far_frontier: bool):
    """A ring of visited rmin-sized round cells (0.3 m, linked in turn) about a goal 0.65 m
    from each, in open space no cell holds, as a map kept from earlier trials leaves it
    (issue 13's soak, trials 30 and 44: every node visited); far_frontier: also a frontier
    8 m away down a chain of cells (trial 23: the search had frontiers elsewhere to
    exhaust first). Returns the map, the ring's nodes and the far frontier (or None)."""
    gmap = GraphMap(Params(m=64))
    ring = [gmap.add_node(5 + 0.65 * math.cos(a), 5 + 0.65 * math.sin(a))
            for a in np.arange(16) * (2 * np.pi / 16)]
    for n in ring:
        round_cell(gmap, n, 0.3)
    for a, b in zip(ring, ring[1:] + ring[:1], strict=True):
        gmap.link(a, b)
    far = None
    if far_frontier:
        chain = [gmap.add_node(5.65 + 0.5 * i, 5.0) for i in range(1, 16)]
        for n in chain[:-1]:
            round_cell(gmap, n, 0.3)
        for a, b in zip([ring[0], *chain[:-1]], chain, strict=True):
            gmap.link(a, b)
        far = chain[-1]
    gmap.set_goal((5.0, 5.0))
    assert not gmap.goal_links
    return gmap, ring, far


@pytest.mark.parametrize("start", [0, 8], ids=["beside", "across"])
def test_a_new_goal_in_a_pocket_of_visited_cells_gets_a_frontier_toward_it(start):
    # trials 30 and 44: no unvisited node anywhere, the goal in open space 0.35 m past
    # every cell; from any node of the ring the route ends at a new frontier nearer it
    gmap, ring, _ = pocket(far_frontier=False)
    n0 = gmap.n
    planner = FrontierPlanner(gmap)
    assert gmap.n > n0
    assert planner.reachable(ring[start])
    end = planner.route[-1]
    assert end >= n0 and not gmap.visited[end]
    assert math.dist(gmap.xy[end], gmap.goal) < 0.65


def test_a_pocket_goal_is_headed_for_before_a_frontier_far_off():
    # trial 23: a frontier 8 m off was all the search had, and it drove 299 moves to
    # exhaust the map before calling the goal unreachable
    gmap, ring, far = pocket(far_frontier=True)
    planner = FrontierPlanner(gmap)
    assert planner.reachable(ring[0])
    assert planner.route[-1] != far
    assert math.dist(gmap.xy[planner.route[-1]], gmap.goal) < 0.65


def test_a_pocket_goal_gets_its_frontier_where_the_way_leaves_the_union_of_the_cells():
    # trial 23 also: the four cells nearest the goal (0.3 m, about 0.6 m off) each have
    # the point where the way to the goal leaves them inside a big cell B (1 m, 1.2 m
    # off), so none may propose there (A-3); the way leaves the cells' union through B
    gmap = GraphMap(Params(m=64))
    b = gmap.add_node(0.0, 1.2)
    round_cell(gmap, b, 1.0)
    small = [gmap.add_node(x, y) for x, y in ((0.15, 0.6), (-0.15, 0.6), (0.45, 0.55),
                                              (-0.45, 0.55))]
    for n in small:
        round_cell(gmap, n, 0.3)
        gmap.link(n, b)
    gmap.set_goal((0.0, 0.0))
    near = sorted(range(gmap.n), key=lambda n: math.dist(gmap.xy[n], gmap.goal))
    assert near[:4] == small
    for n in small:
        leave = gmap.xy[n] + 0.3 * (gmap.goal - gmap.xy[n]) / math.dist(gmap.xy[n], gmap.goal)
        assert gmap.cell(b).contains(leave[None])[0]
    planner = FrontierPlanner(gmap)
    assert planner.reachable(small[0])
    end = planner.route[-1]
    assert not gmap.visited[end] and math.dist(gmap.xy[end], gmap.goal) < 0.3
    assert b in gmap.adj[end]


def test_a_goal_is_aimed_at_only_from_cells_within_rmax():
    gmap, _, _ = pocket(far_frontier=False)
    gmap.set_goal((5.0, 5.0 + 0.65 + gmap.params.rmax + 0.31))  # beyond rmax of every ring cell
    n0 = gmap.n
    FrontierPlanner(gmap)
    assert gmap.n == n0
