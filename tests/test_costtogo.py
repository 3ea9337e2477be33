"""Cost-to-go fields (stlplan.costtogo): a geodesic distance to the goal, checked on random maps against the
straight line and the exact visibility-graph lower bound; its descent direction; the cache."""

import math

import numpy as np
import pytest

from conftest import make_scenario

from stlplan.costtogo import CostToGo
from stlplan.geometry import World, shortest_path_length

# goals at 0.5 m from the border: clear of every obstacle of _random_map (they lie in [1, 9]^2)
GOALS = [(9.5, 9.5), (0.5, 9.5), (9.5, 5.0), (5.0, 0.5), (9.5, 0.5)]


def _random_map(seed, shape="box", epsilon=0.0):
    """Seven random boxes (sides 0.3-2 m) and discs (radius 0.2-0.9 m) centred in [2, 8]^2, one robot of
    footprint ``shape`` (half-size 0.2 m) from (0.5, 0.5) to one of GOALS."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for _ in range(7):
        c = rng.uniform(2, 8, 2).tolist()
        if rng.random() < 0.6:
            obstacles.append({"type": "box", "center": c, "size": rng.uniform(0.3, 2.0, 2).tolist()})
        else:
            obstacles.append({"type": "circle", "center": c, "radius": float(rng.uniform(0.2, 0.9))})
    goal = GOALS[seed % len(GOALS)]
    return make_scenario(obstacles=obstacles, epsilon=epsilon,
                         robots=[{"name": "a", "start": [0.5, 0.5, 0.0], "goal": list(goal), "shape": shape,
                                  "size": 0.2}])


MAPS = [(seed, shape) for seed in range(6) for shape in ("box", "disc")]


@pytest.mark.parametrize("seed, shape", MAPS)
def test_field_is_a_geodesic_distance(seed, shape):
    """Everywhere (obstacles included): >= 0 and never below the straight-line distance minus a cell; at the
    goal: 0 within a cell. In free space: between the exact shortest path around the inflated obstacles
    (stlplan.geometry.shortest_path_length, a lower bound) minus a cell and 5 % plus two cells above it."""
    sc = _random_map(seed, shape)
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    assert not f.euclidean and f.h == pytest.approx(0.08)
    rng = np.random.default_rng(seed)
    P = rng.uniform(0, 10, (2000, 2))
    F = f(P)
    straight = np.hypot(*(P - r.goal_xy).T)
    assert np.all(F >= 0) and np.all(F >= straight - f.h)
    assert 0 <= f(r.goal_xy[None])[0] <= f.h
    free = World(sc).clearance(P, r.shape, r.size) > sc.epsilon + 2 * f.h
    Q, FQ = P[free][:50], F[free][:50]
    lb = np.array([shortest_path_length(sc, q, r.goal_xy, r.shape, r.size) for q in Q])
    assert np.all(FQ >= lb - f.h)
    assert np.all(FQ <= 1.05 * lb + 2 * f.h)
    assert np.count_nonzero(lb > np.hypot(*(Q - r.goal_xy).T) + 0.01) >= 3  # obstacles are in the way for some


def test_field_follows_a_bugtrap_around():
    """A U-shaped trap between the robot and the goal: the field is the way around, not the straight line."""
    walls = [{"type": "box", "center": [5, 3.5], "size": [5, 0.4]}, {"type": "box", "center": [5, 6.5], "size": [5, 0.4]},
             {"type": "box", "center": [2.7, 5], "size": [0.4, 3.4]}]
    sc = make_scenario(obstacles=walls, start=(4.0, 5.0, math.pi), goal=(0.8, 5.0), epsilon=0.0)
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    lb = shortest_path_length(sc, r.start_xy, r.goal_xy, r.shape, r.size)
    assert lb > 2 * np.hypot(*(r.start_xy - r.goal_xy))
    assert lb - f.h <= f(r.start_xy[None])[0] <= 1.05 * lb + 2 * f.h


def test_field_is_euclidean_without_obstacles():
    sc = make_scenario()
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    assert f.euclidean
    P = np.random.default_rng(0).uniform(-1, 11, (300, 2))
    D = r.goal_xy - P
    assert np.array_equal(f(P), np.hypot(D[:, 0], D[:, 1]))
    val, hd = f.value_and_heading(P)
    assert np.allclose(val, np.hypot(D[:, 0], D[:, 1])) and np.allclose(hd, np.arctan2(D[:, 1], D[:, 0]))
    for p in P[:20]:
        v, h = f.descent(*p)
        assert v == pytest.approx(math.hypot(*(r.goal_xy - p))) and h == pytest.approx(math.atan2(*(r.goal_xy - p)[::-1]))


def test_grid_field_in_open_space_overestimates_euclid_by_at_most_the_16_neighbour_bound():
    """A small box in a corner forces the grid; in the free space away from it the field is the 16-neighbour
    distance: within 2.8 % (plus a cell for the goal's link and the interpolation) above the straight line,
    never below."""
    sc = make_scenario(obstacles=[{"type": "box", "center": [0.3, 9.7], "size": [0.2, 0.2]}], epsilon=0.0)
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    assert not f.euclidean
    P = np.random.default_rng(1).uniform(0, 10, (3000, 2))
    P = P[np.hypot(P[:, 0] - 0.3, P[:, 1] - 9.7) > 3.0]  # not behind the box as seen from the goal
    P = P[World(sc).clearance(P, r.shape, r.size) > 2 * f.h]  # nor where the footprint leaves the bounds
    E = np.hypot(*(P - r.goal_xy).T)
    F = f(P)
    assert np.all(F >= E - f.h) and np.all(F <= 1.028 * E + f.h)


def _inside_cells(f, P, pad=0.02):
    """Points farther than pad cells from their cell's sides (the bilinear interpolant is smooth there)."""
    u, v = (P[:, 0] - f.x0) / f.h, (P[:, 1] - f.y0) / f.h
    return (np.abs(u - np.round(u)) > pad) & (np.abs(v - np.round(v)) > pad)


@pytest.mark.parametrize("seed, shape", MAPS[:4])
def test_descent_heading_is_the_steepest_descent_of_the_field(seed, shape):
    """value_and_heading: the value is the field's, the heading the negative gradient by central finite
    differences; a small step along it goes downhill, in free space and inside obstacles alike."""
    sc = _random_map(seed, shape)
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    P = np.random.default_rng(seed + 10).uniform(0.05, 9.95, (1500, 2))
    P = P[_inside_cells(f, P) & (np.hypot(*(P - r.goal_xy).T) > 3 * f.h)]
    val, hd = f.value_and_heading(P)
    assert np.array_equal(val, f(P))
    s = 1e-4 * f.h
    gx = (f(P + [s, 0]) - f(P - [s, 0])) / (2 * s)
    gy = (f(P + [0, s]) - f(P - [0, s])) / (2 * s)
    steep = np.hypot(gx, gy) > 0.2
    assert steep.mean() > 0.9
    assert np.allclose(np.cos(hd[steep] - np.arctan2(-gy[steep], -gx[steep])), 1.0, rtol=0, atol=1e-8)
    step = f(P + s * np.column_stack([np.cos(hd), np.sin(hd)]))
    assert np.all(step[steep] < val[steep])


def test_descent_of_one_point_equals_the_vectorized_one():
    sc = make_scenario(obstacles=[{"type": "box", "center": [5, 5], "size": [2, 2]}])
    f = CostToGo.for_robot(sc, sc.robots[0], margin=0.01)
    P = np.random.default_rng(3).uniform(0, 10, (200, 2))
    val, hd = f.value_and_heading(P)
    one = np.array([f.descent(*p) for p in P])
    assert np.allclose(val, one[:, 0]) and np.allclose(np.cos(hd - one[:, 1]), 1.0)


@pytest.mark.parametrize("bounds, h", [([0, 0, 10, 10], 0.08), ([0, 0, 32, 10], 0.2), ([0, 0, 30, 60], 0.25),
                                       ([-5, 0, 11, 4], 0.1)])
def test_default_resolution_is_a_160th_of_the_extent_within_limits(bounds, h):
    sc = make_scenario(bounds=bounds, start=(bounds[0] + 0.5, 0.5, 0.0), goal=(bounds[2] - 0.5, 0.5),
                       obstacles=[{"type": "box", "center": [bounds[0] + 2, 3], "size": [0.5, 0.5]}])
    f = CostToGo.for_robot(sc, sc.robots[0])
    assert f.h == pytest.approx(h)
    assert (f.nx, f.ny) == (math.ceil((bounds[2] - bounds[0]) / h) + 1, math.ceil((bounds[3] - bounds[1]) / h) + 1)
    assert CostToGo.for_robot(sc, sc.robots[0], resolution=0.5).h == 0.5


def test_for_robot_caches_per_scenario_goal_footprint_and_parameters():
    import dataclasses

    sc = _random_map(0)
    r = sc.robots[0]
    f = CostToGo.for_robot(sc, r)
    assert CostToGo.for_robot(sc, r) is f
    assert CostToGo.for_robot(sc, dataclasses.replace(r, name="other", start=(3.0, 0.5, 1.0))) is f  # same goal
    others = [CostToGo.for_robot(sc, r, margin=0.05), CostToGo.for_robot(sc, r, resolution=0.1),
              CostToGo.for_robot(sc, dataclasses.replace(r, size=0.3)),
              CostToGo.for_robot(sc, dataclasses.replace(r, shape="disc")),
              CostToGo.for_robot(sc, dataclasses.replace(r, goal=(9.5, 9.0))),
              CostToGo.for_robot(_random_map(0), r)]  # an equal scenario, another object
    assert all(g is not f for g in others) and len({id(g) for g in others}) == len(others)
    assert CostToGo.for_robot(sc, r, margin=0.05) is others[0]
    # a wider margin keeps the robot farther from the obstacles: never a shorter way from where it is free
    P = np.random.default_rng(0).uniform(0, 10, (500, 2))
    P = P[World(sc).clearance(P, r.shape, r.size) > 0.05 + 2 * f.h]
    assert np.all(others[0](P) >= f(P) - f.h)
