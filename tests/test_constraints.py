"""Time-indexed constraints: the stacked grid query equals the per-constraint one."""

import numpy as np
import pytest

from stlplan.constraints import ConstraintSet, MovingFootprint


@pytest.mark.parametrize("shape", ["box", "disc"])
@pytest.mark.parametrize("start", [0, 37, 590])
def test_grid_query_matches_per_constraint_query(shape, start):
    rng = np.random.default_rng(start)
    items = []
    for k in range(12):
        t = np.arange(0, 30 + k, 0.1)
        xy = np.cumsum(rng.normal(0, 0.05, (len(t), 2)), 0) + rng.uniform(0, 5, 2)
        ts = rng.uniform(0, 10)
        te = ts + rng.uniform(0, 10) if k % 3 else np.inf
        items.append(MovingFootprint(f"o{k}", t, xy, "box" if k % 2 else "disc", 0.15 + 0.01 * k, ts, te,
                                     0.1 * (k % 2)))
    cs = ConstraintSet(items)
    P = rng.uniform(0, 5, (7, 25, 2))
    t = 0.1 * (start + np.arange(25))  # past every constraint's last sample when start = 590
    a = cs.clearance_grid(P, t, shape, 0.2)
    b = cs.clearance_grid(P, t, shape, 0.2, dt=0.1)
    assert np.array_equal(np.isinf(a), np.isinf(b))
    assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], atol=1e-12)
    c = cs.clearance(P.reshape(-1, 2), np.broadcast_to(t, (7, 25)).reshape(-1), shape, 0.2).reshape(7, 25)
    assert np.allclose(np.where(np.isinf(a), 1e9, a), np.where(np.isinf(c), 1e9, c), atol=1e-12)


def test_off_grid_times_fall_back():
    c = MovingFootprint("o", np.array([0.0, 1.0]), np.array([[0.0, 0.0], [1.0, 0.0]]), "box", 0.2)
    cs = ConstraintSet([c])
    P = np.zeros((1, 3, 2))
    t = np.array([0.05, 0.55, 1.05])  # not multiples of dt
    assert np.allclose(cs.clearance_grid(P, t, "box", 0.2, dt=0.1), cs.clearance_grid(P, t, "box", 0.2))


def test_constraint_as_stl_formula_round_trips():
    from stlplan.stl import parse

    c = MovingFootprint("b", np.array([0.0, 1.0]), np.zeros((2, 2)), "box", 0.2, 1.5, 4.0, 0.1)
    f = c.to_stl("a")
    assert parse(str(f)) == f
    assert "G[1.5, 4]" in str(f) and "clear(a, b)" in str(f)


def test_nan_positions_are_never_clear():
    """A NaN position must fail every clearance test (numpy's form gives NaN, the compiled one -inf)."""
    from stlplan.geometry import World
    from stlplan.scenario import scenario_from_dict

    c = MovingFootprint("o", np.array([0.0, 10.0]), np.array([[0.0, 0.0], [1.0, 0.0]]), "box", 0.2)
    P = np.array([[[np.nan, 1.0], [5.0, 5.0]]])
    for dt in (None, 0.1):
        cl = ConstraintSet([c]).clearance_grid(P, np.array([0.0, 0.1]), "box", 0.2, dt=dt)
        assert not cl[0, 0] > 0 and cl[0, 1] > 0
    sc = scenario_from_dict({"format": "stlplan.scenario/1", "name": "t", "bounds": [0, 0, 10, 10],
                             "obstacles": [{"type": "box", "center": [2, 2], "size": [0.4, 0.4]}],
                             "robots": [{"name": "a", "start": [0.5, 0.5, 0], "goal": [9, 9]}]})
    cl = World(sc).clearance(P[0], "box", 0.2, cap=5.0)
    assert not cl[0] > 0 and cl[1] > 0
