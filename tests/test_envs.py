"""Tests of stlplan.envs: the paper's four benchmark environments.

Determinism, counts, validity (check_semantics), separation, clearance,
reachability (free-space grid and shortest-path lower bound), trip length,
horizon, the features each map promises, and generation time.
"""

import math
import time

import numpy as np
import pytest
import shapely

from stlplan.envs import ENV_NAMES, EnvOptions, free_grid, make_env, make_query, same_component
from stlplan.errors import ParameterError, ScenarioError
from stlplan.geometry import World, obstacle_polygon, shortest_path_length
from stlplan.scenario import (
    BoxObstacle,
    CircleObstacle,
    Unicycle,
    check_semantics,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

SIZES = [1, 12, 50]
CASES = [(name, n) for name in ENV_NAMES for n in SIZES] + [("empty", 100)]
O = EnvOptions()


@pytest.fixture(scope="module")
def envs():
    """Every (env, n) case at seed 1, generated once, with its generation time."""
    out = {}
    for name, n in CASES:
        t = time.perf_counter()
        sc = make_env(name, n, seed=1)
        out[name, n] = (sc, time.perf_counter() - t)
    return out


def _starts_goals(sc):
    return np.array([r.start_xy for r in sc.robots]), np.array([r.goal_xy for r in sc.robots])


@pytest.mark.parametrize("name,n", CASES)
def test_counts_and_settings(envs, name, n):
    sc, _ = envs[name, n]
    assert sc.n_robots == n and [r.name for r in sc.robots] == [f"r{i}" for i in range(n)]
    assert sc.bounds == (0.0, 0.0, 30.0, 30.0)
    assert (sc.dt, sc.goal_radius, sc.epsilon) == (0.1, 0.3, 0.05)
    for r in sc.robots:
        assert r.shape == "box" and r.size == 0.2 and r.start_time == 0.0
        assert r.dynamics == Unicycle()  # the paper's limits
        assert -math.pi <= r.start[2] <= math.pi
    assert sc.meta["env"] == name and sc.meta["seed"] == 1 and sc.meta["n_robots"] == n
    assert set(sc.meta["lower_bounds"]) == {r.name for r in sc.robots}


@pytest.mark.parametrize("name,n", CASES)
def test_valid_and_round_trips(envs, name, n):
    sc, _ = envs[name, n]
    check_semantics(sc)
    again = scenario_from_dict(scenario_to_dict(sc))
    assert again == sc and again.meta == sc.meta


@pytest.mark.parametrize("name,n", CASES)
def test_clearance_and_separation(envs, name, n):
    sc, _ = envs[name, n]
    w = World(sc)
    S, G = _starts_goals(sc)
    need = sc.epsilon + O.clear_margin
    assert np.all(w.clearance(S, "box", 0.2) > need)
    assert np.all(w.clearance(G, "box", 0.2) > need)
    sep = 2 * 0.2 + 2 * sc.epsilon + O.sep_margin
    for P in (S, G):
        if n > 1:
            D = np.max(np.abs(P[:, None] - P[None]), axis=2) + np.eye(n) * 1e9
            assert D.min() >= sep - 1e-9


@pytest.mark.parametrize("name,n", CASES)
def test_reachable_and_long_enough(envs, name, n):
    sc, _ = envs[name, n]
    free, origin = free_grid(sc, "box", 0.2, 0.1)
    from scipy import ndimage

    lab, _ = ndimage.label(free)
    S, G = _starts_goals(sc)

    def label(p):
        i, j = np.floor((p - origin) / 0.1).astype(int)
        return lab[i, j]

    for r, s, g in zip(sc.robots, S, G):
        assert label(s) > 0 and label(s) == label(g), r.name
        lb = sc.meta["lower_bounds"][r.name]
        straight = float(np.hypot(*(g - s)))
        assert math.isfinite(lb) and lb >= straight - 1e-9
        assert lb == pytest.approx(shortest_path_length(sc, s, g, "box", 0.2))
        assert straight >= O.min_trip - 1e-9  # every map has room for 8 m trips
    # the horizon covers three times the longest lower bound plus 20 s, in whole 10 s
    longest = max(sc.meta["lower_bounds"].values())
    assert sc.horizon % 10 == 0 and 3 * longest + 20 <= sc.horizon < 3 * longest + 30


def test_same_component_helper():
    sc = make_env("bugtrap", 4, 0)
    r = sc.robots[0]
    assert same_component(sc, r.start_xy, r.goal_xy)
    assert not same_component(sc, r.start_xy, (15.0, 7.5))  # inside a wall


# --------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("name", ENV_NAMES)
def test_deterministic(name):
    a, b = make_env(name, 12, 7), make_env(name, 12, 7)
    assert a == b and a.meta == b.meta
    assert scenario_to_dict(a) == scenario_to_dict(b)
    c = make_env(name, 12, 8)
    assert scenario_to_dict(c)["robots"] != scenario_to_dict(a)["robots"]


@pytest.mark.parametrize("name", ["cross-hall", "forest", "bugtrap"])
def test_map_depends_on_seed_only(name):
    assert make_env(name, 1, 3).obstacles == make_env(name, 20, 3).obstacles
    if name == "forest":
        assert make_env(name, 1, 3).obstacles != make_env(name, 1, 4).obstacles


def test_no_global_rng_use():
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    make_env("forest", 5, 2)
    assert np.array_equal(np.random.get_state()[1], before)


def test_saved_and_loaded(tmp_path):
    sc = make_env("cross-hall", 8, 2)
    save_scenario(sc, tmp_path / "x.json")
    back = load_scenario(tmp_path / "x.json")
    assert back == sc and back.meta == sc.meta


# --------------------------------------------------------------------------- each map's features
def test_empty_has_no_obstacles(envs):
    assert envs["empty", 50][0].obstacles == ()
    sc = envs["empty", 1][0]
    r = sc.robots[0]
    assert sc.meta["lower_bounds"]["r0"] == pytest.approx(float(np.hypot(*(r.goal_xy - r.start_xy))))


def test_cross_hall_flows_cross(envs):
    sc, _ = envs["cross-hall", 50]
    assert len(sc.obstacles) == 4 and all(isinstance(o, BoxObstacle) for o in sc.obstacles)
    lo, hi = 15 - O.corridor / 2, 15 + O.corridor / 2
    hall = shapely.box(0, 0, 30, 30).difference(shapely.union_all([obstacle_polygon(o) for o in sc.obstacles]))
    assert hall.area == pytest.approx(2 * 30 * O.corridor - O.corridor**2)  # a plus of two corridors

    def arm(p):
        if lo <= p[1] <= hi and p[0] < lo:
            return "west"
        if lo <= p[1] <= hi and p[0] > hi:
            return "east"
        if lo <= p[0] <= hi and p[1] < lo:
            return "south"
        if lo <= p[0] <= hi and p[1] > hi:
            return "north"
        return "centre"

    opposite = {"west": "east", "east": "west", "south": "north", "north": "south"}
    counts = {}
    for r in sc.robots:
        a, b = arm(r.start_xy), arm(r.goal_xy)
        assert a != "centre" and b == opposite[a]
        counts[a] = counts.get(a, 0) + 1
        # every trip passes the central square, shared by both flows
        assert sc.meta["lower_bounds"][r.name] >= abs(r.goal_xy - r.start_xy).max() - 1e-9
    assert set(counts) == {"west", "east", "south", "north"} and max(counts.values()) - min(counts.values()) <= 1


def test_forest_density_radii_and_gaps(envs):
    sc, _ = envs["forest", 12]
    trees = sc.obstacles
    assert all(isinstance(o, CircleObstacle) for o in trees)
    n = len(trees)
    assert 0.06 * 900 <= n <= 0.1 * 900 + 10
    assert sc.meta["map"]["n_trees"] == n
    C = np.array([o.center for o in trees])
    R = np.array([o.radius for o in trees])
    assert np.all((R >= O.r_min) & (R <= O.r_max))
    gaps = np.hypot(*(C[:, None] - C[None]).transpose(2, 0, 1)) - R[:, None] - R[None] + np.eye(n) * 1e9
    need = 2 * math.sqrt(2) * (0.2 + 0.05)  # the box footprint's diagonal, with epsilon
    assert gaps.min() >= sc.meta["map"]["gap"] - 1e-9 > need
    wall = np.minimum(C - R[:, None], 30 - C - R[:, None]).min()
    assert wall >= sc.meta["map"]["gap"] - 1e-9
    # narrow passages exist: some gaps are less than three robot widths
    assert gaps.min() < 3 * 0.4


@pytest.mark.parametrize("seed", range(5))
def test_forest_free_space_is_one_component(seed):
    sc = make_env("forest", 1, seed)
    free, _ = free_grid(sc, "box", 0.2, 0.1)
    from scipy import ndimage

    lab, k = ndimage.label(free)
    sizes = np.bincount(lab.ravel())[1:]
    assert sizes.max() >= 0.999 * sizes.sum()  # nothing but grid crumbs outside the main component


def test_bugtrap_robots_escape(envs):
    sc, _ = envs["bugtrap", 12]
    inner = sc.meta["map"]["trap_inner"]
    outer = sc.meta["map"]["trap_outer"]
    n_in = sc.meta["map"]["n_inside"]
    assert n_in == max(1, round(12 * O.inside_frac)) == 3
    for i, r in enumerate(sc.robots):
        s, g = r.start_xy, r.goal_xy
        inside = inner[0] <= s[0] <= inner[2] and inner[1] <= s[1] <= inner[3]
        assert inside == (i < n_in)
        g_in_trap = outer[0] <= g[0] <= outer[2] and outer[1] <= g[1] <= outer[3]
        assert not g_in_trap
        if inside:
            assert g[0] < outer[0]  # behind the back wall: the straight line is blocked
            straight = float(np.hypot(*(g - s)))
            assert sc.meta["lower_bounds"][r.name] > straight + 2.0  # must go round through the mouth
    assert make_query("bugtrap", 0).meta["map"]["n_inside"] == 1


# --------------------------------------------------------------------------- queries and options
@pytest.mark.parametrize("name", ENV_NAMES)
def test_make_query(name):
    q = make_query(name, 5)
    assert q.n_robots == 1 and q.name == f"{name}-q5" and q.meta["query"] is True
    check_semantics(q)
    q20 = make_query(name, 5, distance=20.0)
    r = q20.robots[0]
    assert float(np.hypot(*(r.goal_xy - r.start_xy))) == pytest.approx(20.0, abs=1e-9)


def test_hundred_queries_are_distinct():
    """The cBOT benchmark draws 100 queries per map: seeds 0..99 give 100 different ones."""
    qs = [make_query("empty", s, distance=20.0) for s in range(100)]
    assert len({tuple(q.robots[0].start_xy) for q in qs}) == 100
    t = time.perf_counter()
    forest = [make_query("forest", s) for s in range(8)]
    assert (time.perf_counter() - t) / 8 < 1.0
    assert len({q.obstacles for q in forest}) == 8  # a new forest per query


def test_options():
    sc = make_env("empty", 4, 0, heading="goal", size=0.3, epsilon=0.0, min_trip=15.0)
    for r in sc.robots:
        d = r.goal_xy - r.start_xy
        assert r.start[2] == pytest.approx(math.atan2(d[1], d[0]))
        assert r.size == 0.3 and np.hypot(*d) >= 15.0
    assert sc.epsilon == 0.0
    assert all(r.start[2] == 0.0 for r in make_env("empty", 3, 0, heading="zero").robots)
    dense = make_env("forest", 1, 0, density=0.02)
    assert len(dense.obstacles) < 0.04 * 900
    assert len(make_env("cross-hall", 2, 0, corridor=3.0).obstacles) == 4
    with pytest.raises(ParameterError, match="unknown option"):
        make_env("empty", 1, 0, colour="red")
    with pytest.raises(ValueError, match="unknown environment"):
        make_env("maze", 1, 0)
    with pytest.raises(ValueError, match="n_robots"):
        make_env("empty", 0, 0)
    with pytest.raises(ValueError, match="heading"):
        make_env("empty", 1, 0, heading="north")
    with pytest.raises(ValueError, match="opening"):
        make_env("bugtrap", 1, 0, opening=20.0)


_BAD_ENV_CALLS = [
    ("name", lambda: make_env("maze", 1, 0)),
    ("n_robots", lambda: make_env("empty", 0, 0)),
    ("seed", lambda: make_env("empty", 1, -1)),
    ("dt", lambda: make_env("empty", 1, 0, dt=0.0)),
    ("r_min", lambda: make_env("forest", 1, 0, r_min=0.7)),
    ("opening", lambda: make_env("bugtrap", 1, 0, opening=20.0)),
    ("inside_frac", lambda: EnvOptions(inside_frac=1.5)),
    ("distance", lambda: make_query("empty", 0, distance=-1.0)),
]


@pytest.mark.parametrize("name, call", _BAD_ENV_CALLS, ids=[n for n, _ in _BAD_ENV_CALLS])
def test_bad_arguments_raise_parameter_error_naming_the_parameter(name, call):
    with pytest.raises(ParameterError, match=rf"^{name}: ") as err:
        call()
    assert isinstance(err.value, ValueError) and len(str(err.value).splitlines()) == 1


def test_unknown_option_is_a_parameter_error_naming_it():
    with pytest.raises(ParameterError, match="unknown option 'colour'"):
        make_env("empty", 1, 0, colour="red")


def test_too_many_robots_is_a_clear_error():
    with pytest.raises(ScenarioError, match="cannot place"):
        make_env("cross-hall", 400, 0)


# --------------------------------------------------------------------------- time
def test_generation_time(envs):
    from stlplan import geometry

    geometry._VG_CACHE.clear()  # a cold start: a new map, its visibility graph built from scratch
    t = time.perf_counter()
    make_env("forest", 50, seed=11)
    assert time.perf_counter() - t < 2.0  # a 50-robot forest in under 2 s
    for (name, n), (_, t) in envs.items():
        assert t < 3.0, (name, n, t)
