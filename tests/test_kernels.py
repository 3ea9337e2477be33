"""Compiled kernels (stlplan.kernels): each one against its numpy or scipy reference, the just-in-time
fallback against the ahead-of-time module, argument checks, and the bit-set format of the lead kernels."""

import numpy as np
import pytest

from conftest import make_scenario

from stlplan import guide_reference as lead_reference
from stlplan import kernels
from stlplan.constraints import ConstraintSet
from stlplan.dynamics import rollout_commands
from stlplan.guide import _shortest_walk
from stlplan.kernels import pack, unpack
from stlplan.scenario import Unicycle


def _kernel_calls():
    """One call of every kernel on fixed inputs: name -> outputs (arrays written in place included)."""
    from stlplan import kernels
    from stlplan.kernels import pack

    rng = np.random.default_rng(7)
    out = {}
    P = rng.uniform(0, 10, (40, 2))
    lo = rng.uniform(0, 9, (6, 2))
    out["static_clearance"] = kernels.static_clearance(P, lo, lo + 1.0, rng.uniform(0, 10, (3, 2)),
                                                       rng.uniform(0.2, 1, 3), True, 0.2, np.array([0, 0, 10, 10.0]), 5.0)
    g = np.full((3, 8), np.inf)
    kernels.grid_clearance(rng.uniform(0, 10, (3, 8, 2)), np.arange(8, dtype=np.int64), rng.uniform(0, 10, (4, 9, 2)),
                           rng.random((4, 9)) > 0.3, np.zeros(4), 2, 0.2, 0.3, g)
    out["grid_clearance"] = g
    X = kernels.rollout(np.array([[1.0, 1.0, 0.3, 0.2, 0.0]]), rng.uniform(-1, 1, (5, 2)), 20, 0.1, 0.0, 1.0, 0.7, 0.5, 2.0)
    out["rollout"] = X
    out["window_objective"] = kernels.window_objective(X, rng.uniform(-1, 1, (5, 2)), rng.uniform(0, 9, (11, 11)), 0.0,
                                                       0.0, 1.0, 11, 11, False, 8.0, 8.0, 0.5, 0.5, 0.5, 0.02, 2.0,
                                                       3.0, 3.0)
    Z = rng.uniform(-1, 1, (9, 2))
    Yn = rng.normal(size=(9, 2))
    mean, std = np.empty((30, 2)), np.empty((30, 2))
    th = np.tile(np.log([0.6, 0.6, 1.0, 1e-4]), (2, 1))
    assert kernels.fit_predict(Z, Yn, np.zeros(2), np.ones(2), rng.uniform(-1, 1, (30, 2)), th, mean, std)
    out["fit_predict"] = (mean, std)
    grad = np.empty(4)
    out["lml_grad"] = (kernels.lml_grad(Z, Yn[:, :1].copy(), th[0].copy(), grad), grad)
    best = np.empty(4)
    ev = kernels.optimize_theta(Z, Yn[:, :1].copy(), th[0].copy(), np.full(4, -5.0), np.full(4, 3.0), 3, 3, 11, best)
    out["optimize_theta"] = (ev, best)
    free = rng.random((30, 25)) > 0.1
    free[:21, :21] |= np.eye(21, dtype=bool)  # a diagonal from (0, 0) to (20, 20)
    out["grid_dijkstra"] = kernels.grid_dijkstra(free, 0.1, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1))
    fp = pack(free)
    layers = np.empty((40, 30, 1), np.uint64)
    none = np.zeros((9, 1, 1), np.uint64)
    z2 = np.zeros((1, 1), np.int64)
    n = kernels.lead_sweep(fp, none, False, none, np.zeros(1, bool), z2, z2, z2, z2, np.zeros((1, 1), bool), False,
                           0, 0, 20, 20, 0, 39, 2, 0.25, 0.0, 0, layers)
    assert n > 20
    out["lead_sweep"] = (n, layers[:n])
    path = np.zeros((n, 2), np.int64)
    kernels.lead_shortest_walk(layers[:n].copy(), n, 25, 0, 0, 20, 20, none, False, path)
    out["lead_shortest_walk"] = path
    back = np.zeros((n, 2), np.int64)
    kernels.lead_walk_back(layers[:n].copy(), n, 20, 20, rng.uniform(0, 5, (30, 25)), 0.1, none, False, back)
    out["lead_walk_back"] = back
    mu, sd = rng.normal(size=(30, 3)), rng.uniform(0, 1, (30, 3))
    sd[::4] = 0.0
    out["constrained_ei"] = (kernels.constrained_ei(mu, sd, True, 0.1, 1e-12),
                             kernels.constrained_ei(mu, sd, False, 0.0, 1e-12))
    out["feasibility"] = kernels.feasibility(mu, sd, 1, 1e-12)
    indptr = np.arange(0, 31, 3, dtype=np.int64)
    out["graph_dijkstra"] = kernels.graph_dijkstra(indptr, rng.integers(0, 10, 30), rng.uniform(0, 2, 30), 0, 9)
    ni, nj, d2 = np.empty((30, 25), np.int64), np.empty((30, 25), np.int64), np.empty((30, 25))
    kernels.nearest_feature(rng.random((30, 25)) > 0.95, ni, nj, d2)
    out["nearest_feature"] = (ni, nj, d2)
    return out


# --------------------------------------------------------------------------- loading and argument checks
def test_every_kernel_is_exercised_by_the_backend_comparison():
    assert set(_kernel_calls()) == set(kernels.KERNELS)


def test_just_in_time_kernels_equal_the_compiled_ones(tmp_path):
    """numba just in time (the fallback, from an empty cache, in a fresh process) computes exactly what the
    installed ahead-of-time module computes, for every kernel; both check their arguments."""
    import os
    import pickle
    import subprocess
    import sys

    if kernels.backend() != "compiled":
        pytest.skip("no compiled kernels in this installation (the just-in-time path is the one in use)")
    code = ("import pickle, sys\n"
            "sys.path.insert(0, %r)\n"
            "from stlplan import kernels\n"
            "assert kernels.backend() == 'jit', kernels.backend()\n"
            "import test_kernels\n"
            "sys.stdout.buffer.write(pickle.dumps(test_kernels._kernel_calls()))\n") % os.path.dirname(__file__)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "STLPLAN_KERNELS": "jit"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=600)
    assert out.returncode == 0, out.stderr.decode()
    jit = pickle.loads(out.stdout)
    aot = _kernel_calls()
    for name in kernels.KERNELS:
        a, b = aot[name], jit[name]
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)


def test_kernels_refuse_wrong_arrays():
    P = np.zeros((4, 2))
    z = np.zeros((0, 2))
    ok = kernels.static_clearance(P, z, z, z, np.zeros(0), True, 0.2, np.array([0, 0, 4, 4.0]), 5.0)
    assert ok.shape == (4,)
    for bad in (P[:, :1], P.astype(np.float32), np.asfortranarray(np.zeros((3, 2))), P.tolist(), P[::2]):
        with pytest.raises(TypeError, match="static_clearance: argument 0"):
            kernels.static_clearance(bad, z, z, z, np.zeros(0), True, 0.2, np.array([0, 0, 4, 4.0]), 5.0)


def test_compiled_kernels_are_in_use_when_required():
    """The CI installs with STLPLAN_REQUIRE_COMPILED=1: there the ahead-of-time module must be the one in use
    (built from the current sources), and importing the kernels imports no numba."""
    import os
    import subprocess
    import sys

    if os.environ.get("STLPLAN_REQUIRE_COMPILED", "") in ("", "0"):
        pytest.skip("STLPLAN_REQUIRE_COMPILED is not set")
    code = ("import sys\nfrom stlplan import kernels\nkernels.load()\n"
            "assert kernels.backend() == 'compiled'\nassert 'numba' not in sys.modules\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={k: v for k, v in os.environ.items() if k != "STLPLAN_KERNELS"})
    assert out.returncode == 0, out.stderr


# --------------------------------------------------------------------------- rollout (stlplan.dynamics)
def test_rollouts_numba_match_numpy():
    rng = np.random.default_rng(0)
    S0 = np.array([0.3, -0.2, 0.4, 0.5, 0.1])
    cmd = rng.uniform([0, -0.7], [1, 0.7], (50, 2))
    a = rollout_commands(S0, cmd, 15, 0.1, Unicycle())
    b = rollout_commands(S0, cmd, 15, 0.1, Unicycle(), backend="numpy")
    assert np.max(np.abs(a - b)) < 1e-12
    # commands beyond the velocity limits (clipped) and one start state per command
    cmd = rng.uniform([-1, -3], [3, 3], (50, 2))
    S = np.column_stack([rng.uniform(-1, 1, (50, 3)), rng.uniform(0, 1, 50), rng.uniform(-0.5, 0.5, 50)])
    a = rollout_commands(S, cmd, 15, 0.1, Unicycle())
    b = rollout_commands(S, cmd, 15, 0.1, Unicycle(), backend="numpy")
    assert np.max(np.abs(a - b)) < 1e-12 and np.ptp(a[:, 0, 0]) > 1.0
    with pytest.raises(ValueError, match="S0"):
        rollout_commands(S[:2], cmd, 3, 0.1, Unicycle())


# --------------------------------------------------------------------------- window objective (cBOT)
@pytest.mark.parametrize("obstacles", [[], [{"type": "box", "center": [5, 5], "size": [2, 3]},
                                            {"type": "circle", "center": [2.5, 7], "radius": 0.8}]])
@pytest.mark.parametrize("with_lead", [False, True])
def test_window_objective_compiled_equals_numpy(obstacles, with_lead):
    """The compiled objective of window samples equals its numpy form (cost-to-go of the braking
    point by the grid field or the straight distance, heading, length, smoothness, lead)."""
    from stlplan.guide import SpaceTimeLead
    from stlplan.planners.cbot_params import CBOTParams
    from stlplan.planners.cbot_search import CBOTQuery

    sc = make_scenario(obstacles=obstacles)
    pb = CBOTQuery(sc.robots[0], sc, ConstraintSet(), CBOTParams())
    assert pb.field.euclidean == (not obstacles)
    rng = np.random.default_rng(len(obstacles) + with_lead)
    if with_lead:
        pb.lead = SpaceTimeLead(np.array([0.0, 5.0, 9.0]), np.array([[1.0, 1.0], [4.0, 2.0], [8.0, 8.5]]), 9.0)
    for _ in range(20):
        S0 = np.r_[rng.uniform(0.5, 9.5, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1), rng.uniform(-0.5, 0.5)]
        X = rollout_commands(S0, rng.uniform([-0.2, -1], [1.2, 1], (12, 2)), 30, sc.dt, sc.robots[0].dynamics)
        Z = rng.uniform(-1, 1, (12, 2))
        t_end = rng.uniform(0, 12)
        a = pb.window_objective(X, Z, t_end)
        b = pb.window_objective_reference(X, Z, t_end)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- grid Dijkstra (cost-to-go fields)
@pytest.mark.parametrize("seed", range(4))
def test_compiled_grid_dijkstra_matches_scipy(seed):
    from stlplan.costtogo import free_mask, grid_distances, grid_distances_scipy
    from stlplan.envs import make_env

    rng = np.random.default_rng(seed)
    free = rng.random((40 + 9 * seed, 35 + 5 * seed)) > 0.3  # random walls, unreachable pockets
    seeds = np.argwhere(free)[rng.choice(int(free.sum()), 3, replace=False)]
    d0 = rng.random(3) * 0.1
    a, b = grid_distances(free, 0.1, seeds, d0), grid_distances_scipy(free, 0.1, seeds, d0)
    assert np.array_equal(np.isinf(a), np.isinf(b)) and np.isinf(a).any()
    assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=1e-12)
    # a real map: the bugtrap's footprint-free grid
    sc = make_env("bugtrap", 1, seed=seed)
    r = sc.robots[0]
    g = 0.2 * np.arange(151)
    free = free_mask(sc, r.shape, r.size, 0.01, 0.2, g, g)
    seeds = np.argwhere(free)[:1]
    a, b = grid_distances(free, 0.2, seeds, np.zeros(1)), grid_distances_scipy(free, 0.2, seeds, np.zeros(1))
    assert np.allclose(np.nan_to_num(a, posinf=-1), np.nan_to_num(b, posinf=-1), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- lead kernels (space-time leads)
@pytest.mark.parametrize("ny", [1, 7, 63, 64, 65, 130])
def test_pack_round_trip(ny):
    m = np.random.default_rng(ny).random((3, 5, ny)) > 0.5
    P = pack(m)
    assert P.dtype == np.uint64 and P.shape == (3, 5, (ny + 63) // 64)
    assert np.array_equal(unpack(P, ny), m)


def _allow_of(F, retreat):
    A = lead_reference.allow_of(F, retreat)
    P = np.ones((9,) + F.shape, bool)
    for (di, dj), M in A.items():
        P[3 * (di + 1) + dj + 1] = M
    return A, pack(P)


@pytest.mark.parametrize("seed", range(12))
def test_lead_kernels_match_the_numpy_reference(seed):
    """The bit-packed sweep, shortest walk and walk back give exactly what plain numpy on boolean grids gives
    (random grids across word boundaries, moving boxes, holds, slack layers, restricted steps)."""
    rng = np.random.default_rng(seed)
    found = 0
    for _ in range(6):
        nx, ny = int(rng.integers(4, 40)), int(rng.choice([5, 31, 64, 65, 90, 140]))
        free = rng.random((nx, ny)) > rng.uniform(0.0, 0.2)
        M, C = int(rng.integers(5, 90)), int(rng.integers(0, 8))
        ilo = rng.integers(0, nx, (C, M + 1))
        ihi = np.minimum(ilo + rng.integers(-1, 4, (C, M + 1)), nx - 1)
        jlo = rng.integers(0, ny, (C, M + 1))
        jhi = np.minimum(jlo + rng.integers(-1, 70, (C, M + 1)), ny - 1)
        act = (rng.random((C, M + 1)) > 0.3) & (ihi >= ilo) & (jhi >= jlo)
        cells = np.argwhere(free)
        start = tuple(int(v) for v in cells[rng.integers(len(cells))])
        goal = tuple(int(v) for v in cells[rng.integers(len(cells))])
        m0 = int(rng.integers(0, 4))
        m_hold = m0 + int(rng.integers(0, 6))
        tau, t_park, extra = 0.25, float(rng.uniform(0, 10)), int(rng.choice([0, 0, 3, 12]))
        F = rng.uniform(0, 30, (nx, ny))
        A_ref, A_pk = _allow_of(F, float(rng.choice([0.0, 0.5, 5.0])))
        for restricted in (False, True):
            allow_ref, allow_pk = (A_ref, A_pk) if restricted else (None, None)
            ref = lead_reference.sweep(
                free, (lambda m: lead_reference.blocked_of(free.shape, ilo, ihi, jlo, jhi, act, m)) if C else
                (lambda m: None), start, goal, m0, M, m_hold, tau, t_park, allow_ref, extra)
            layers = np.empty((M - m0 + 1, nx, (ny + 63) // 64), np.uint64)
            blocked = np.empty((M + 1, nx, (ny + 63) // 64), np.uint64)
            have = np.zeros(M + 1, bool)
            none = np.zeros((9, 1, 1), np.uint64)
            n = kernels.lead_sweep(pack(free), none if allow_pk is None else allow_pk, restricted, blocked, have,
                                   ilo, ihi, jlo, jhi, act, C > 0, start[0], start[1], goal[0], goal[1], m0, M,
                                   m_hold, tau, t_park, extra, layers)
            if ref is None:
                assert n == 0
                continue
            found += 1
            assert n == len(ref)
            assert np.array_equal(unpack(layers[:n], ny), np.array(ref))
            path = _shortest_walk(layers[:n], start, goal, allow_pk, ny=ny)
            assert np.array_equal(path, lead_reference.shortest_walk(ref, start, goal, allow_ref))
            back = np.empty((n, 2), np.int64)
            kernels.lead_walk_back(layers[:n], n, goal[0], goal[1], F, 0.2, none if allow_pk is None else allow_pk,
                                   restricted, back)
            assert np.array_equal(back, lead_reference.walk_back(ref, goal, F, 0.2, allow_ref))
    assert found > 0


# --------------------------------------------------------------------------- acquisition (cBOT's CEI)
@pytest.mark.parametrize("seed", range(4))
def test_compiled_acquisition_matches_the_scipy_reference(seed):
    """CEI and PoF of the compiled kernel equal gp.acquisition's numpy/scipy.special forms (tails of the
    normal distribution, zero standard deviations, no incumbent, a single or no constraint)."""
    from stlplan.gp import acquisition as acq

    rng = np.random.default_rng(seed)
    for K in (0, 1, 3):
        mu = rng.normal(scale=[3.0] + [10.0] * K, size=(200, 1 + K))
        sd = rng.uniform(0, 2, (200, 1 + K)) * (rng.random((200, 1 + K)) > 0.2)
        best = float(rng.normal())
        pof = acq.probability_of_feasibility(mu[:, 1:], sd[:, 1:]) if K else np.ones(200)
        ref = acq.expected_improvement(mu[:, 0], sd[:, 0], best) * pof
        # deep in the lower tail EI = imp Phi(z) + sigma phi(z) cancels: both forms lose digits there alike
        np.testing.assert_allclose(acq.models_cei(mu, sd, best), ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(acq.models_cei(mu, sd, None), pof, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(acq.models_pof(mu, sd), pof, rtol=1e-12, atol=1e-300)
    z = np.linspace(-37, 37, 2001)  # below -37.5 scipy flushes the subnormal tail to 0
    one = np.ones_like(z)
    np.testing.assert_allclose(kernels.feasibility(np.column_stack([-z]), np.column_stack([one]), 0, 1e-12),
                               acq.ndtr(z), rtol=1e-12, atol=1e-300)


# --------------------------------------------------------------------------- visibility-graph Dijkstra
@pytest.mark.parametrize("seed", range(5))
def test_compiled_graph_dijkstra_matches_scipy(seed):
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from stlplan.geometry import csr_graph

    rng = np.random.default_rng(seed)
    n = 60
    m = 150 if seed else 40  # the sparse one has unreachable nodes
    rows, cols = rng.integers(0, n, m), rng.integers(0, n, m)
    keep = rows != cols
    rows, cols, w = rows[keep], cols[keep], rng.uniform(0.1, 3.0, keep.sum())
    indptr, indices, weights = csr_graph(n, rows, cols, w)
    # scipy keeps the lightest of parallel edges; so does a shortest path
    A = np.full((n, n), np.inf)
    for r, c, x in zip(rows, cols, w):
        A[r, c] = A[c, r] = min(A[r, c], x)
    G = csr_matrix(np.where(np.isfinite(A), A, 0.0))
    D = dijkstra(G, directed=False)
    got = np.array([[kernels.graph_dijkstra(indptr, indices, weights, s, t) for t in range(n)] for s in range(n)])
    np.testing.assert_allclose(got, D, rtol=1e-12)
    assert seed or np.isinf(D).any()


# --------------------------------------------------------------------------- nearest-feature transform
@pytest.mark.parametrize("density", [0.002, 0.05, 0.5])
def test_nearest_feature_matches_ndimage(density):
    """Indices (ties included) and distances of the nearest feature cell equal scipy.ndimage's exact
    Euclidean distance transform; a grid without features gives -1 and inf."""
    from scipy import ndimage

    from stlplan.costtogo import nearest_fill

    rng = np.random.default_rng(int(density * 1000))
    feature = rng.random((97, 131)) < density
    feature[40:60, 70] = True  # long straight runs give many equally near features
    ni, nj, d2 = np.empty(feature.shape, np.int64), np.empty(feature.shape, np.int64), np.empty(feature.shape)
    kernels.nearest_feature(feature, ni, nj, d2)
    dist, (ri, rj) = ndimage.distance_transform_edt(~feature, return_indices=True)
    np.testing.assert_array_equal(ni, ri)
    np.testing.assert_array_equal(nj, rj)
    np.testing.assert_allclose(np.sqrt(d2), dist, rtol=1e-15)
    values = rng.uniform(0, 5, feature.shape)
    I, J = np.indices(feature.shape)
    ref = values[ri, rj] + 0.1 * np.hypot(ri - I, rj - J)
    np.testing.assert_allclose(nearest_fill(feature, values, 0.1), ref, rtol=1e-14)
    kernels.nearest_feature(np.zeros((5, 4), bool), ni[:5, :4].copy(), nj[:5, :4].copy(), d2[:5, :4].copy())
    a, b, c = np.empty((5, 4), np.int64), np.empty((5, 4), np.int64), np.empty((5, 4))
    kernels.nearest_feature(np.zeros((5, 4), bool), a, b, c)
    assert (a == -1).all() and (b == -1).all() and np.isinf(c).all()
