"""Tests of stlplan.gp: GP regression (against scikit-learn), LML and its
gradient, hyperparameter fitting, acquisition functions, BLAS-thread limit."""

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from stlplan.errors import ParameterError, SolverError
from stlplan.gp import (
    GaussianProcess,
    SEARDKernel,
    best_feasible,
    constrained_ei,
    default_bounds,
    expected_improvement,
    fit_many,
    normal_pdf,
    probability_of_feasibility,
    single_threaded_blas,
)

TOL = dict(rtol=1e-8, atol=1e-8)


def make_problem(seed, n, d, q=None, m=50):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (n, d))
    w = rng.normal(size=(d, 1 if q is None else q))
    Y = np.sin(2.0 * X @ w) + 0.3 * (X**2).sum(1, keepdims=True) + 0.05 * rng.normal(size=(n, w.shape[1]))
    Y = 3.0 * Y + 1.5  # non-trivial mean and scale, so normalize_y matters
    Xs = rng.uniform(-1.2, 1.2, (m, d))
    return X, (Y[:, 0] if q is None else Y), Xs


def sk_theta(theta, d):
    """Our [log ls, log s, log noise] -> sklearn's [log s, log ls, log noise]."""
    return np.r_[theta[d], theta[:d], theta[d + 1]]


def sk_grad(grad, d):
    """sklearn's gradient order -> ours."""
    return np.r_[grad[1 : d + 1], grad[0], grad[d + 1]]


def sk_gpr(kernel, normalize_y, with_white):
    ls = np.array(kernel.lengthscales)
    base = ConstantKernel(kernel.signal_var) * RBF(ls if ls.size > 1 else float(ls[0]))
    if with_white:
        return GaussianProcessRegressor(
            base + WhiteKernel(kernel.noise_var), optimizer=None, normalize_y=normalize_y, alpha=0.0
        )
    # noise as `alpha` (added to the training diagonal only) = our latent std
    return GaussianProcessRegressor(base, optimizer=None, normalize_y=normalize_y, alpha=kernel.noise_var)


# (seed, n, d, q, lengthscales, signal_var, noise_var, normalize_y)
PROBLEMS = [
    (0, 8, 1, None, [0.3], 1.0, 1e-4, True),
    (1, 15, 1, None, [1.5], 0.5, 1e-2, False),
    (2, 20, 2, None, [0.2, 0.9], 1.3, 1e-3, True),
    (3, 20, 2, None, [0.7, 0.25], 2.0, 1e-6, True),
    (4, 30, 2, 3, [0.4, 0.6], 1.0, 1e-3, True),
    (5, 12, 2, 1, [0.5, 0.5], 0.8, 1e-2, False),
    (6, 25, 3, None, [0.3, 1.0, 3.0], 1.0, 1e-4, True),
    (7, 40, 3, 2, [0.8, 0.4, 0.6], 1.5, 1e-3, False),
]


# --------------------------------------------------------------------------
# kernel
# --------------------------------------------------------------------------
@pytest.mark.parametrize("d, ls, s", [(1, [0.3], 2.0), (2, [0.2, 1.1], 0.7), (3, [0.5, 2.0, 0.1], 1.0)])
def test_kernel_matches_sklearn(d, ls, s):
    rng = np.random.default_rng(d)
    A, B = rng.normal(size=(7, d)), rng.normal(size=(5, d))
    k = SEARDKernel(ls, s, 1e-3)
    ref = ConstantKernel(s) * RBF(np.array(ls))
    np.testing.assert_allclose(k(A, B), ref(A, B), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(k(A), ref(A), rtol=1e-12, atol=1e-14)  # noise is never added
    np.testing.assert_array_equal(k.diag(A), np.full(7, s))


def test_kernel_theta_roundtrip_and_frozen():
    k = SEARDKernel([0.5, 2.0], 1.5, 1e-4)
    k2 = SEARDKernel.from_theta(k.theta)
    np.testing.assert_allclose(k2.lengthscales, k.lengthscales, rtol=1e-14)
    assert k2.n_dims == 2 and abs(k2.noise_var - 1e-4) < 1e-18
    assert SEARDKernel([1.0], 1.0, 0.0).theta[-1] == -np.inf
    assert SEARDKernel.from_theta([0.0, 0.0, -np.inf]).noise_var == 0.0
    assert k == SEARDKernel([0.5, 2.0], 1.5, 1e-4) and hash(k) == hash(SEARDKernel([0.5, 2.0], 1.5, 1e-4))
    with pytest.raises(AttributeError):
        k.signal_var = 2.0
    with pytest.raises(ValueError):
        k.lengthscales[0] = 3.0  # read-only array


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lengthscales=[], signal_var=1.0, noise_var=0.0), "at least one"),
        (dict(lengthscales=[0.0, 1.0], signal_var=1.0, noise_var=0.0), "lengthscales"),
        (dict(lengthscales=[np.nan], signal_var=1.0, noise_var=0.0), "lengthscales"),
        (dict(lengthscales=[1.0], signal_var=0.0, noise_var=0.0), "signal_var"),
        (dict(lengthscales=[1.0], signal_var=1.0, noise_var=-1.0), "noise_var"),
    ],
)
def test_kernel_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SEARDKernel(**kwargs)


def test_kernel_call_validation():
    k = SEARDKernel([1.0, 1.0])
    with pytest.raises(ValueError, match="2 columns"):
        k(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="2-D"):
        k(np.zeros(2))


# --------------------------------------------------------------------------
# predictions and LML against scikit-learn
# --------------------------------------------------------------------------
@pytest.mark.parametrize("seed, n, d, q, ls, s, noise, normalize_y", PROBLEMS)
@pytest.mark.parametrize("include_noise", [True, False])
def test_predict_matches_sklearn(seed, n, d, q, ls, s, noise, normalize_y, include_noise):
    X, Y, Xs = make_problem(seed, n, d, q)
    Xs = np.vstack([Xs, X[:3]])  # include training points (small variance)
    kernel = SEARDKernel(ls, s, noise)
    gp = GaussianProcess(kernel, normalize_y=normalize_y).fit(X, Y)
    mean, std = gp.predict(Xs, include_noise=include_noise)
    assert mean.shape == std.shape == ((len(Xs),) if q is None else (len(Xs), q))
    ref = sk_gpr(kernel, normalize_y, with_white=include_noise).fit(X, Y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # sklearn's "negative variance" warning
        rmean, rstd = ref.predict(Xs, return_std=True)
    np.testing.assert_allclose(mean.reshape(rmean.shape), rmean, **TOL)
    np.testing.assert_allclose(std.reshape(rstd.shape), rstd, **TOL)
    np.testing.assert_allclose(gp.predict(Xs, return_std=False), mean, rtol=0, atol=0)


@pytest.mark.parametrize("seed, n, d, q, ls, s, noise, normalize_y", PROBLEMS)
def test_lml_and_gradient_match_sklearn(seed, n, d, q, ls, s, noise, normalize_y):
    X, Y, _ = make_problem(seed, n, d, q)
    kernel = SEARDKernel(ls, s, noise)
    gp = GaussianProcess(kernel, normalize_y=normalize_y).fit(X, Y)
    ref = sk_gpr(kernel, normalize_y, with_white=True).fit(X, Y)
    rng = np.random.default_rng(seed + 100)
    for theta in [kernel.theta, kernel.theta + rng.normal(scale=0.3, size=d + 2)]:
        lml, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
        rlml, rgrad = ref.log_marginal_likelihood(sk_theta(theta, d), eval_gradient=True)
        np.testing.assert_allclose(lml, rlml, **TOL)
        np.testing.assert_allclose(grad, sk_grad(rgrad, d), rtol=1e-7, atol=1e-7)
        assert gp.log_marginal_likelihood(theta) == lml
    np.testing.assert_allclose(gp.log_marginal_likelihood_value_, gp.log_marginal_likelihood(), rtol=1e-14)


@pytest.mark.parametrize("seed, n, d, q, ls, s, noise, normalize_y", PROBLEMS[::2])
def test_gradient_matches_finite_differences(seed, n, d, q, ls, s, noise, normalize_y):
    X, Y, _ = make_problem(seed, n, d, q)
    gp = GaussianProcess(SEARDKernel(ls, s, noise), normalize_y=normalize_y).fit(X, Y)
    theta = gp.theta_ + 0.1
    _, grad = gp.log_marginal_likelihood(theta, eval_gradient=True)
    h = 1e-5
    fd = np.empty(d + 2)
    for i in range(d + 2):
        e = np.zeros(d + 2)
        e[i] = h
        fd[i] = (gp.log_marginal_likelihood(theta + e) - gp.log_marginal_likelihood(theta - e)) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)


def test_multi_output_shares_one_factorization():
    X, Y, Xs = make_problem(11, 20, 2, q=3)
    k = SEARDKernel([0.4, 0.7], 1.2, 1e-3)
    gp = GaussianProcess(k).fit(X, Y)
    mean, std = gp.predict(Xs)
    lml = 0.0
    for j in range(3):
        gj = GaussianProcess(k).fit(X, Y[:, j])
        mj, sj = gj.predict(Xs)
        np.testing.assert_allclose(mean[:, j], mj, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(std[:, j], sj, rtol=1e-12, atol=1e-12)
        lml += gj.log_marginal_likelihood_value_
    np.testing.assert_allclose(gp.log_marginal_likelihood_value_, lml, rtol=1e-12)


def test_constant_output_is_only_centred():
    X, _, Xs = make_problem(12, 6, 2)
    gp = GaussianProcess(SEARDKernel([0.5, 0.5], 1.0, 1e-4)).fit(X, np.full(6, 2.5))
    mean, std = gp.predict(Xs)
    np.testing.assert_allclose(mean, 2.5, rtol=1e-12)
    assert np.isfinite(std).all() and gp.y_std_[0] == 1.0


def test_single_point_fit():
    gp = GaussianProcess().fit([[0.1, 0.2]], [3.0])
    mean, std = gp.predict([[0.1, 0.2], [5.0, 5.0]])
    np.testing.assert_allclose(mean, 3.0, rtol=1e-9)
    assert std[0] < 1e-2 and std[1] > 0.9


# --------------------------------------------------------------------------
# hyperparameter fitting
# --------------------------------------------------------------------------
@pytest.mark.parametrize("seed, n, d", [(20, 10, 1), (21, 20, 2), (22, 40, 2), (23, 25, 3)])
@pytest.mark.parametrize("optimize, max_iter", [("lbfgs", 1), ("lbfgs", 5), ("grid", 5)])
def test_optimization_increases_lml(seed, n, d, optimize, max_iter):
    X, Y, _ = make_problem(seed, n, d)
    start = SEARDKernel(np.full(d, 2.0), 0.3, 1e-4)  # deliberately poor start
    lml0 = GaussianProcess(start).fit(X, Y).log_marginal_likelihood_value_
    gp = GaussianProcess(start).fit(X, Y, optimize=optimize, max_iter=max_iter)
    assert gp.log_marginal_likelihood_value_ > lml0 + 1e-3
    b = default_bounds(d)
    assert (gp.theta_ >= b[:, 0] - 1e-12).all() and (gp.theta_ <= b[:, 1] + 1e-12).all()
    assert gp.theta_[-1] == pytest.approx(np.log(1e-4))  # noise held fixed
    # the stored value is the LML at the returned theta
    np.testing.assert_allclose(gp.log_marginal_likelihood(gp.theta_), gp.log_marginal_likelihood_value_, rtol=1e-12)


def test_optimize_noise_and_custom_bounds():
    X, Y, _ = make_problem(30, 30, 2)
    Y = Y + np.random.default_rng(0).normal(scale=1.0, size=Y.shape)  # clearly noisy
    gp = GaussianProcess(SEARDKernel([0.5, 0.5], 1.0, 1e-6)).fit(X, Y, optimize="lbfgs", max_iter=30, optimize_noise=True)
    assert gp.kernel_.noise_var > 1e-3
    b = default_bounds(2)
    b[:2] = (np.log(0.3), np.log(0.4))
    gp = GaussianProcess().fit(X, Y, optimize="lbfgs", max_iter=10, bounds=b)
    assert (gp.kernel_.lengthscales >= 0.3 - 1e-9).all() and (gp.kernel_.lengthscales <= 0.4 + 1e-9).all()


def test_warm_start_is_used_as_is():
    X, Y, _ = make_problem(31, 20, 2)
    conv = GaussianProcess().fit(X, Y, optimize="lbfgs", max_iter=200)
    # without optimization the warm start is used as-is and overrides the kernel
    gp = GaussianProcess(SEARDKernel([3.0, 3.0])).fit(X, Y, warm_start=conv.theta_)
    np.testing.assert_array_equal(gp.theta_, conv.theta_)
    # from a converged theta, a short warm-started fit stays at the optimum, cheaply
    warm = GaussianProcess().fit(X, Y, optimize="lbfgs", warm_start=conv.theta_, max_iter=5)
    assert warm.log_marginal_likelihood_value_ >= conv.log_marginal_likelihood_value_ - 1e-9
    assert warm.n_evals_ <= 5


@pytest.mark.parametrize("seed", [31, 32, 33, 34])
def test_warm_start_next_window(seed):
    # window k: 20 samples, converged theta; window k+1: one more sample
    X, Y, _ = make_problem(seed, 21, 2)
    prev = GaussianProcess().fit(X[:20], Y[:20], optimize="lbfgs", max_iter=200).theta_
    start = GaussianProcess().fit(X, Y, warm_start=prev).log_marginal_likelihood_value_
    warm = GaussianProcess().fit(X, Y, optimize="lbfgs", warm_start=prev, max_iter=3)
    full = GaussianProcess().fit(X, Y, optimize="lbfgs", warm_start=prev, max_iter=100)
    lml = warm.log_marginal_likelihood_value_
    assert start <= lml <= full.log_marginal_likelihood_value_ + 1e-9
    # three warm-started iterations close most of the gap to the optimum
    assert full.log_marginal_likelihood_value_ - lml <= 0.5 * (full.log_marginal_likelihood_value_ - start)


def test_grid_shapes():
    X, Y, _ = make_problem(32, 20, 2)
    iso = GaussianProcess().fit(X, Y, optimize="grid", grid=[0.1, 0.3, 1.0])
    assert iso.n_evals_ == 4  # start + 3
    ani = GaussianProcess().fit(X, Y, optimize="grid", grid=[[0.1, 0.3], [0.3, 1.0], [1.0, 0.1]])
    best = max(
        GaussianProcess(SEARDKernel(ls, 1.0, 1e-6)).fit(X, Y).log_marginal_likelihood_value_
        for ls in ([0.5, 0.5], [0.1, 0.3], [0.3, 1.0], [1.0, 0.1])
    )
    np.testing.assert_allclose(ani.log_marginal_likelihood_value_, best, rtol=1e-10)


def test_fit_many():
    X, Y, Xs = make_problem(33, 20, 2, q=3)
    mean, std, thetas = fit_many(X, Y, Xs, max_iter=3)
    assert mean.shape == std.shape == (len(Xs), 3) and thetas.shape == (3, 4)
    for j in range(3):
        gp = GaussianProcess().fit(X, Y[:, j], optimize="lbfgs", max_iter=3)
        np.testing.assert_allclose(thetas[j], gp.theta_, rtol=1e-12)
        m, s = gp.predict(Xs)
        np.testing.assert_allclose(mean[:, j], m, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(std[:, j], s, rtol=1e-12, atol=1e-12)
    # warm start with the returned thetas
    mean2, _, thetas2 = fit_many(X, Y, Xs, thetas, optimize=None)
    np.testing.assert_array_equal(thetas2, thetas)
    np.testing.assert_allclose(mean2, mean, rtol=1e-12, atol=1e-12)
    # shared hyperparameters == one multi-output GP
    ms, ss, ts = fit_many(X, Y, Xs, share_hyperparameters=True, max_iter=3)
    gp = GaussianProcess().fit(X, Y, optimize="lbfgs", max_iter=3)
    np.testing.assert_allclose(ts, np.tile(gp.theta_, (3, 1)), rtol=1e-12)
    np.testing.assert_allclose(ss, gp.predict(Xs)[1], rtol=1e-12)
    with pytest.raises(ValueError, match="thetas"):
        fit_many(X, Y, Xs, np.zeros((2, 4)))


@pytest.mark.parametrize("seed,n,d,q,ls,s,noise,normalize_y", PROBLEMS)
def test_fit_many_fixed_hyperparameters_compiled_equals_reference(seed, n, d, q, ls, s, noise, normalize_y):
    """fit_many at fixed hyperparameters (the compiled fit-and-predict) equals one GaussianProcess
    per column and, through it, scikit-learn; a constant column is only centred."""
    X, Y, Xs = make_problem(seed, n, d, q=q or 2)
    Y = np.column_stack([Y, np.full(n, 2.5)])  # a constant constraint column (all far)
    rng = np.random.default_rng(seed)
    thetas = np.array([np.log(np.r_[np.array(ls) * rng.uniform(0.5, 2.0, d), s * rng.uniform(0.5, 2.0), noise])
                       for _ in range(Y.shape[1])])
    mean, std, out = fit_many(X, Y, Xs, thetas, optimize=None)
    np.testing.assert_array_equal(out, thetas)
    for j in range(Y.shape[1]):
        gp = GaussianProcess().fit(X, Y[:, j], warm_start=thetas[j])
        m, sd = gp.predict(Xs)
        np.testing.assert_allclose(mean[:, j], m, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(std[:, j], sd, rtol=1e-9, atol=1e-10)
    sk = sk_gpr(SEARDKernel.from_theta(thetas[0]), True, False).fit(X, Y[:, 0])
    m, sd = sk.predict(Xs, return_std=True)
    np.testing.assert_allclose(mean[:, 0], m, **TOL)
    np.testing.assert_allclose(std[:, 0], sd, **TOL)
    np.testing.assert_allclose(mean[:, -1], 2.5, atol=1e-12)


def test_fit_many_fixed_hyperparameters_falls_back_to_jitter():
    """Duplicate points without noise: the compiled path declines and the reference adds jitter."""
    X, Y, Xs = make_problem(41, 10, 2, q=2)
    X = np.vstack([X, X[:3]])
    Y = np.vstack([Y, Y[:3]])
    thetas = np.tile(np.log([0.5, 0.5, 1.0, 1e-300]), (2, 1))
    thetas[:, 3] = -np.inf
    mean, std, _ = fit_many(X, Y, Xs, thetas, optimize=None)
    for j in range(2):
        gp = GaussianProcess().fit(X, Y[:, j], warm_start=thetas[j])
        assert gp.jitter_ > 0.0
        m, sd = gp.predict(Xs)
        np.testing.assert_allclose(mean[:, j], m, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(std[:, j], sd, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="thetas"):
        fit_many(X, Y, Xs, np.tile([0.0, np.nan, 0.0, 0.0], (2, 1)), optimize=None)
    with pytest.raises(ValueError, match="infinite"):
        fit_many(X, np.where(Y > 0, np.inf, Y), Xs, thetas, optimize=None)


@pytest.mark.parametrize("seed,n,d,q,ls,s,noise,normalize_y", PROBLEMS)
def test_compiled_lml_and_gradient_equal_reference(seed, n, d, q, ls, s, noise, normalize_y):
    from stlplan import kernels

    X, Y, _ = make_problem(seed, n, d, q=q)
    gp = GaussianProcess(SEARDKernel(ls, s, noise), normalize_y=normalize_y).fit(X, Y)
    for theta in (gp.theta_, gp.theta_ + 0.3, gp.theta_ - 0.2):
        lml, grad, *_ = gp._core(theta, grad=True)
        g = np.empty(d + 2)
        assert kernels.lml_grad(np.ascontiguousarray(X), np.ascontiguousarray(gp._Yn), theta, g) == pytest.approx(
            lml, rel=1e-10, abs=1e-9)
        np.testing.assert_allclose(g, grad, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("seed,n,d,q,ls,s,noise,normalize_y", PROBLEMS)
def test_bfgs_converges_to_the_lbfgsb_optimum(seed, n, d, q, ls, s, noise, normalize_y):
    """Run long, the compiled quasi-Newton steps reach scipy's L-BFGS-B optimum; run short, they
    never lower the LML, stay in the bounds and within the evaluation budget."""
    X, Y, _ = make_problem(seed, n, d, q=q)
    k = SEARDKernel(ls, s, noise)
    a = GaussianProcess(k, normalize_y=normalize_y).fit(X, Y, optimize="bfgs", max_iter=60, optimize_noise=True)
    b = GaussianProcess(k, normalize_y=normalize_y).fit(X, Y, optimize="lbfgs", max_iter=60, optimize_noise=True)
    assert a.log_marginal_likelihood_value_ == pytest.approx(b.log_marginal_likelihood_value_, abs=1e-3)
    start = GaussianProcess(k, normalize_y=normalize_y).fit(X, Y).log_marginal_likelihood_value_
    bounds = default_bounds(d)
    for it in (1, 2, 3):
        c = GaussianProcess(k, normalize_y=normalize_y).fit(X, Y, optimize="bfgs", max_iter=it)
        assert c.log_marginal_likelihood_value_ >= start - 1e-12
        assert c.n_evals_ <= 3 * it + 2
        assert np.all(c.theta_[:d + 1] >= bounds[:d + 1, 0]) and np.all(c.theta_[:d + 1] <= bounds[:d + 1, 1])
        assert c.theta_[d + 1] == pytest.approx(math.log(noise))  # held: optimize_noise=False


def test_bfgs_as_good_as_lbfgsb_on_cbot_windows():
    """cBOT's use: 3 steps from a warm start on windows of 6-11 points, noise held: the LML gained
    is at least L-BFGS-B's on the whole (here 5.97 against 5.68 on average; 5.56 without the line
    search's extrapolation; 7.38 against 7.27 over 300 such windows)."""
    rng = np.random.default_rng(1)
    gains = []
    for trial in range(60):
        n = int(rng.integers(6, 12))
        X = rng.uniform(-1, 1, (n, 2))
        y = [np.sum((X - rng.uniform(-1, 1, 2)) ** 2, 1) + 0.3 * X[:, 0],
             np.maximum(0, 0.5 - np.abs(X[:, 1] - 0.2)) + 0.01 * rng.normal(size=n),
             np.sin(3 * X[:, 0]) * np.cos(2 * X[:, 1])][trial % 3]
        th0 = np.log([0.6, 0.6, 1.0, 1e-4])
        l0 = GaussianProcess().fit(X, y, warm_start=th0).log_marginal_likelihood_value_
        lb, ll = (GaussianProcess().fit(X, y, warm_start=th0, optimize=o, max_iter=3).log_marginal_likelihood_value_
                  for o in ("bfgs", "lbfgs"))
        gains.append((lb - l0, ll - l0))
    g = np.array(gains)
    assert (g[:, 0] >= -1e-12).all()
    assert g[:, 0].mean() >= g[:, 1].mean()


def test_fit_many_bfgs_equals_one_gaussian_process_per_output():
    X, Y, Xs = make_problem(34, 11, 2, q=3)
    th = np.tile(np.log([0.6, 0.6, 1.0, 1e-4]), (3, 1))
    mean, std, out = fit_many(X, Y, Xs, th, optimize="bfgs", max_iter=3)
    assert not np.array_equal(out, th)
    for j in range(3):
        gp = GaussianProcess().fit(X, Y[:, j], warm_start=th[j], optimize="bfgs", max_iter=3)
        np.testing.assert_allclose(out[j], gp.theta_, rtol=1e-12, atol=1e-12)
        m, sd = gp.predict(Xs)
        np.testing.assert_allclose(mean[:, j], m, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(std[:, j], sd, rtol=1e-9, atol=1e-10)


# --------------------------------------------------------------------------
# ill-conditioning
# --------------------------------------------------------------------------
@pytest.mark.parametrize("optimize", [None, "lbfgs", "bfgs", "grid"])
def test_duplicate_points_zero_noise_uses_jitter(optimize):
    X, Y, Xs = make_problem(40, 10, 2)
    X = np.vstack([X, X[:4]])
    Y = np.r_[Y, Y[:4]]
    gp = GaussianProcess(SEARDKernel([0.5, 0.5], 1.0, 0.0)).fit(X, Y, optimize=optimize, max_iter=3)
    assert gp.jitter_ > 0.0
    mean, std = gp.predict(np.vstack([Xs, X[:4]]))
    assert np.isfinite(mean).all() and np.isfinite(std).all() and (std >= 0).all()
    np.testing.assert_allclose(mean[-4:], Y[:4], atol=1e-3 * np.ptp(Y))
    lml, grad = gp.log_marginal_likelihood(eval_gradient=True)
    assert np.isfinite(lml) and np.isfinite(grad).all()


def test_indefinite_matrix_raises_solver_error():
    from stlplan.gp import _cholesky

    with pytest.raises(SolverError, match="Cholesky"):
        _cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]))  # indefinite: jitter cannot help


# --------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "X, Y, kwargs, match",
    [
        (np.zeros(3), np.zeros(3), {}, "2-D"),
        (np.zeros((0, 2)), np.zeros(0), {}, "at least one row"),
        (np.zeros((3, 2)), np.zeros(4), {}, "same number of rows"),
        (np.zeros((3, 2)), np.zeros((3, 1, 1)), {}, r"\(n,\) or \(n, q\)"),
        (np.full((3, 2), np.nan), np.zeros(3), {}, "NaN"),
        (np.zeros((3, 2)), [0.0, np.inf, 1.0], {}, "NaN or infinite"),
        (np.eye(3, 2), np.zeros(3), dict(optimize="newton"), "optimize"),
        (np.eye(3, 2), np.zeros(3), dict(warm_start=[0.0, 0.0]), "warm_start"),
        (np.eye(3, 2), np.zeros(3), dict(warm_start=[0.0, np.nan, 0.0, 0.0]), "finite"),
        (np.eye(3, 2), np.zeros(3), dict(optimize="lbfgs", max_iter=0), "max_iter"),
        (np.eye(3, 2), np.zeros(3), dict(optimize="lbfgs", bounds=np.zeros((3, 2))), "bounds"),
        (np.eye(3, 2), np.zeros(3), dict(optimize="grid", grid=[[1.0, 2.0, 3.0]]), "grid"),
        (np.eye(3, 2), np.zeros(3), dict(optimize="grid", grid=[-1.0]), "grid"),
    ],
)
def test_fit_input_checks(X, Y, kwargs, match):
    with pytest.raises(ValueError, match=match):
        GaussianProcess().fit(X, Y, **kwargs)


def test_other_input_checks():
    with pytest.raises(ValueError, match="kernel"):
        GaussianProcess(kernel="rbf")
    with pytest.raises(ValueError, match="3 lengthscales"):
        GaussianProcess(SEARDKernel([1.0, 1.0, 1.0])).fit(np.eye(3, 2), np.zeros(3))
    with pytest.raises(RuntimeError, match="not fitted"):
        GaussianProcess().predict(np.zeros((1, 2)))
    gp = GaussianProcess().fit(np.eye(3, 2), np.arange(3.0))
    with pytest.raises(ValueError, match="2 columns"):
        gp.predict(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="theta"):
        gp.log_marginal_likelihood(np.zeros(3))
    with pytest.raises(ValueError, match="positive integer"):
        default_bounds(0)
    with pytest.raises(ValueError, match="warm_start"):
        gp.fit(np.eye(3, 2), np.arange(3.0), warm_start=[1.0])
    with pytest.raises(RuntimeError, match="not fitted"):  # failed refit: not stale
        gp.predict(np.zeros((1, 2)))


def _fitted():
    return GaussianProcess().fit(np.eye(3, 2), np.arange(3.0))


_BAD_GP_CALLS = [
    ("X", lambda: GaussianProcess().fit(np.zeros(3), np.zeros(3))),
    ("Y", lambda: GaussianProcess().fit(np.eye(3, 2), np.zeros(4))),
    ("optimize", lambda: GaussianProcess().fit(np.eye(3, 2), np.zeros(3), optimize="newton")),
    ("max_iter", lambda: GaussianProcess().fit(np.eye(3, 2), np.zeros(3), optimize="bfgs", max_iter=0)),
    ("bounds", lambda: GaussianProcess().fit(np.eye(3, 2), np.zeros(3), optimize="lbfgs", bounds=np.zeros((3, 2)))),
    ("warm_start", lambda: GaussianProcess().fit(np.eye(3, 2), np.zeros(3), warm_start=[0.0])),
    ("kernel", lambda: GaussianProcess(kernel="rbf")),
    ("Xs", lambda: _fitted().predict(np.zeros((4, 3)))),
    ("lengthscales", lambda: SEARDKernel([1.0, -1.0])),
    ("signal_var", lambda: SEARDKernel([1.0], signal_var=0.0)),
    ("d", lambda: default_bounds(0)),
    ("Y", lambda: fit_many(np.eye(3, 2), np.zeros(3), np.zeros((4, 2)))),
    ("thetas", lambda: fit_many(np.eye(3, 2), np.zeros((3, 2)), np.zeros((4, 2)), thetas=np.zeros((3, 4)))),
    ("best", lambda: expected_improvement([0.0], [1.0], np.inf)),
    ("sigma_c", lambda: probability_of_feasibility(np.zeros((4, 2)), np.ones((4, 1)))),
    ("c", lambda: best_feasible([1.0, 2.0], [[0.0]])),
]


@pytest.mark.parametrize("name, call", _BAD_GP_CALLS, ids=[n for n, _ in _BAD_GP_CALLS])
def test_bad_arguments_raise_parameter_error_naming_the_parameter(name, call):
    with pytest.raises(ParameterError, match=rf"^{name}: ") as err:
        call()
    assert isinstance(err.value, ValueError) and len(str(err.value).splitlines()) == 1


def test_predict_before_fit_is_a_typed_error():
    with pytest.raises(SolverError, match="not fitted"):
        GaussianProcess().predict(np.zeros((1, 2)))


# --------------------------------------------------------------------------
# acquisition functions
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "mu, sigma, best",
    [(0.0, 1.0, 0.0), (1.0, 0.5, 0.0), (-1.0, 0.3, 0.0), (2.0, 3.0, 1.5), (0.0, 1e-3, 0.01), (3.0, 1.0, 0.0)],
)
def test_ei_matches_monte_carlo(mu, sigma, best):
    rng = np.random.default_rng(0)
    imp = np.maximum(best - (mu + sigma * rng.standard_normal(400_000)), 0.0)
    ei = expected_improvement(np.array([mu]), np.array([sigma]), best)[0]
    se = imp.std() / np.sqrt(imp.size)
    assert abs(ei - imp.mean()) <= 5 * se + 1e-12
    z = (best - mu) / sigma  # and the closed form via scipy.stats
    np.testing.assert_allclose(ei, (best - mu) * norm.cdf(z) + sigma * norm.pdf(z), rtol=1e-12, atol=1e-300)


def test_ei_zero_sigma_limit():
    mu = np.array([1.0, -1.0, 0.5, 2.0])
    sigma = np.array([0.0, 0.0, 1e-14, 1.0])
    ei = expected_improvement(mu, sigma, 0.5)
    np.testing.assert_allclose(ei[:3], [0.0, 1.5, 0.0])
    assert ei[3] > 0.0
    # continuity: tiny sigma gives (almost) the limit
    np.testing.assert_allclose(expected_improvement(-1.0, 1e-9, 0.5), 1.5, rtol=1e-9)
    with pytest.raises(ValueError, match="best"):
        expected_improvement(mu, sigma, np.nan)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-1e6, 1e6),
            st.floats(0.0, 1e6),
            st.floats(-1e6, 1e6),
            st.floats(0.0, 1e6),
        ),
        min_size=1,
        max_size=20,
    ),
    st.floats(-1e6, 1e6),
)
def test_ei_nonnegative_pof_in_unit_interval(rows, best):
    mu, sigma, mc, sc = (np.array(c) for c in zip(*rows))
    ei = expected_improvement(mu, sigma, best)
    assert ei.shape == mu.shape and np.isfinite(ei).all() and (ei >= 0).all()
    # Jensen: max(best - mu, 0) <= EI <= max(best - mu, 0) + sigma * phi(0)
    certain = np.maximum(best - mu, 0.0)
    slack = 1e-9 * (np.abs(best - mu) + sigma)
    assert (ei >= certain - slack).all() and (ei <= certain + sigma * normal_pdf(0.0) + slack).all()
    pof = probability_of_feasibility(np.c_[mc, -mc], np.c_[sc, sc])
    assert pof.shape == mu.shape and ((pof >= 0) & (pof <= 1)).all()
    cei = constrained_ei(mu, sigma, mc, sc, best)
    assert ((cei >= 0) & (cei <= ei + 1e-300)).all()


def test_pof_values():
    mu = np.array([[0.0, -1.0], [1.0, 0.5], [-2.0, 0.0]])
    sd = np.array([[1.0, 2.0], [0.5, 0.0], [0.0, 0.0]])
    pof = probability_of_feasibility(mu, sd)
    expected = [norm.cdf(0.0) * norm.cdf(0.5), 0.0, 1.0]  # sigma 0: indicator mu <= 0
    np.testing.assert_allclose(pof, expected, rtol=1e-12)
    np.testing.assert_allclose(probability_of_feasibility(mu[:, 0], sd[:, 0]), [0.5, norm.cdf(-2.0), 1.0])
    with pytest.raises(ValueError, match="same shape"):
        probability_of_feasibility(mu, sd[:, :1])


def test_constrained_ei_and_fallback():
    rng = np.random.default_rng(3)
    mu, sigma = rng.normal(size=30), rng.uniform(0.1, 1.0, 30)
    mc, sc = rng.normal(size=(30, 2)), rng.uniform(0.1, 1.0, (30, 2))
    cei = constrained_ei(mu, sigma, mc, sc, best=0.2)
    np.testing.assert_allclose(cei, expected_improvement(mu, sigma, 0.2) * probability_of_feasibility(mc, sc))
    # no feasible sample: maximize the probability of feasibility alone
    np.testing.assert_array_equal(constrained_ei(mu, sigma, mc, sc, best=None), probability_of_feasibility(mc, sc))
    with pytest.raises(ValueError, match="shape"):
        constrained_ei(mu[:5], sigma[:5], mc, sc, best=0.0)


def test_best_feasible():
    y = np.array([3.0, 1.0, 2.0, 0.5])
    c = np.array([[-1.0, 0.0], [0.1, -1.0], [-0.5, -0.5], [1.0, 1.0]])
    assert best_feasible(y, c) == 2.0
    assert best_feasible(y, c[:, 0]) == 2.0
    assert best_feasible(y, np.ones(4)) is None
    with pytest.raises(ValueError, match="rows"):
        best_feasible(y, c[:3])


def test_normal_pdf():
    z = np.linspace(-10, 10, 101)
    np.testing.assert_allclose(normal_pdf(z), norm.pdf(z), rtol=1e-13)


# --------------------------------------------------------------------------
# BLAS threads, import
# --------------------------------------------------------------------------
def _blas_threads():
    from threadpoolctl import threadpool_info

    return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]


def test_single_threaded_blas_context_and_decorator():
    before = _blas_threads()
    with single_threaded_blas():
        assert all(t == 1 for t in _blas_threads())
    assert _blas_threads() == before

    @single_threaded_blas()
    def inner():
        return _blas_threads()

    assert all(t == 1 for t in inner()) and _blas_threads() == before
    with pytest.raises(KeyError):
        with single_threaded_blas():
            raise KeyError("boom")
    assert _blas_threads() == before
    with single_threaded_blas(rescan=True):
        with single_threaded_blas():  # nested entries restore in order
            assert all(t == 1 for t in _blas_threads())
        assert all(t == 1 for t in _blas_threads())
    assert _blas_threads() == before


def test_import_prints_nothing():
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", "import stlplan.gp"], cwd=root, capture_output=True, text=True, check=True
    )
    assert out.stdout == "" and out.stderr == ""
