"""Benchmark stlplan.gp against scikit-learn on cBOT-sized problems.

Times one GP fit + predict(200 candidates, with std) for n = 10, 20, 40
samples of 2-D controls, with the default BLAS threading and inside
:func:`stlplan.gp.single_threaded_blas`, plus the cost of a warm-started
5-iteration L-BFGS hyperparameter fit, and prints a markdown table.

Run: ``python bench/bench_gp.py`` (from the repository root or anywhere).
"""

import os
import platform
import timeit
import warnings

import numpy as np

from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from threadpoolctl import threadpool_info, threadpool_limits

from stlplan.gp import GaussianProcess, SEARDKernel, fit_many, single_threaded_blas

D = 2
M = 200
NS = (10, 20, 40)
K_CONSTRAINTS = 3


def timed(fn, budget=0.5, repeat=5):
    """Median over ``repeat`` runs of the mean seconds per call (each run ~``budget``/repeat).

    The median of means, not the best run: occasional long BLAS-thread
    stalls are part of what a planner pays, and a best-of-N would hide them.
    """
    fn()
    t0 = timeit.default_timer()
    fn()
    once = max(timeit.default_timer() - t0, 1e-7)
    number = max(1, int(budget / repeat / once))
    return float(np.median(timeit.repeat(fn, number=number, repeat=repeat))) / number


def problem(n, seed=0, q=None):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.0, 1.0, (n, D))
    w = rng.normal(size=(D, 1 if q is None else q))
    Y = np.sin(3.0 * X @ w) + (X**2).sum(1, keepdims=True) + 0.01 * rng.normal(size=(n, w.shape[1]))
    Xs = rng.uniform(-1.0, 1.0, (M, D))
    return X, (Y[:, 0] if q is None else Y), Xs


def cases(n):
    X, y, Xs = problem(n)
    k = SEARDKernel([0.4, 0.6], 1.0, 1e-6)
    # warm start: theta fitted on the previous window (first n-1 samples)
    theta_prev = GaussianProcess(k).fit(X[:-1], y[:-1], optimize="lbfgs", max_iter=50).theta_
    Y = problem(n, q=1 + K_CONSTRAINTS)[1]
    thetas_prev = fit_many(X[:-1], Y[:-1], Xs, optimize="lbfgs", max_iter=50)[2]
    sk_kernel = ConstantKernel(1.0) * RBF([0.4, 0.6]) + WhiteKernel(1e-6)

    def ours():
        GaussianProcess(k).fit(X, y).predict(Xs)

    def ours_lbfgs():
        GaussianProcess().fit(X, y, optimize="lbfgs", warm_start=theta_prev, max_iter=5).predict(Xs)

    def ours_grid():
        GaussianProcess(k).fit(X, y, optimize="grid").predict(Xs)

    def ours_many():
        fit_many(X, Y, Xs, thetas_prev, optimize="lbfgs", max_iter=5)

    def sk_none():
        GaussianProcessRegressor(sk_kernel, optimizer=None, normalize_y=True, alpha=0.0).fit(X, y).predict(
            Xs, return_std=True
        )

    def sk_opt():
        GaussianProcessRegressor(sk_kernel, normalize_y=True, alpha=0.0).fit(X, y).predict(Xs, return_std=True)

    return [
        ("stlplan.gp fit+predict, fixed theta", ours),
        ("stlplan.gp fit(L-BFGS 5 it, warm)+predict", ours_lbfgs),
        ("stlplan.gp fit(grid 10 ls)+predict", ours_grid),
        (f"stlplan.gp fit_many J+{K_CONSTRAINTS} constraints (L-BFGS 5 it, warm)+predict", ours_many),
        ("sklearn fit+predict, optimizer=None", sk_none),
        ("sklearn fit+predict, default optimizer", sk_opt),
    ]


def main():
    warnings.simplefilter("ignore", ConvergenceWarning)
    blas = [(i["internal_api"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]
    print(f"# stlplan.gp benchmark (d={D}, m={M} candidates, std included)\n")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
          f"python {platform.python_version()}; numpy {np.__version__}; BLAS {blas}\n")
    rows = {}
    for n in NS:
        for label, fn in cases(n):
            t_def = timed(fn)
            with single_threaded_blas():
                t_one = timed(fn)
            rows.setdefault(label, {})[n] = (t_def, t_one)

    def fmt(t):
        return f"{t * 1e3:.3f}" if t < 0.01 else f"{t * 1e3:.2f}"

    head = " | ".join(f"n={n} default | n={n} 1-thread" for n in NS)
    print(f"| time per call [ms] | {head} |")
    print("|---|" + "---:|" * (2 * len(NS)))
    # (default = BLAS threads as the process starts; 1-thread = inside single_threaded_blas())
    for label, per_n in rows.items():
        cells = " | ".join(f"{fmt(per_n[n][0])} | {fmt(per_n[n][1])}" for n in NS)
        print(f"| {label} | {cells} |")

    # cost of entering + leaving the BLAS limit itself
    def enter_exit():
        with single_threaded_blas():
            pass

    def raw_threadpoolctl():
        threadpool_limits(limits=1, user_api="blas").restore_original_limits()

    print()
    print("| overhead | ms |")
    print("|---|---:|")
    def enter_exit_rescan():
        with single_threaded_blas(rescan=True):
            pass

    print(f"| `with single_threaded_blas(): pass` (enter+exit, cached scan) | {fmt(timed(enter_exit))} |")
    print(f"| `with single_threaded_blas(rescan=True): pass` | {fmt(timed(enter_exit_rescan))} |")
    print(f"| `threadpool_limits(1, 'blas')` + restore | {fmt(timed(raw_threadpoolctl))} |")


if __name__ == "__main__":
    main()
