"""Gaussian-process kernels of :func:`stlplan.gp.fit_many`: fit and predict, likelihood, BFGS.

cBOT fits one GP per model (objective and each constraint) on ~10 points
and predicts them on ~130 candidates, thousands of times per plan; nine in
ten of those fits keep the previous window's hyperparameters, the tenth
takes a few quasi-Newton steps on the marginal likelihood first. At these
sizes the numpy/LAPACK version (:class:`stlplan.gp.GaussianProcess`'s
``_core``, checked against scikit-learn) and scipy's L-BFGS-B spend most
of their time in call overhead; here a fit and its predictions are one
loop (squared-exponential ARD covariance, Cholesky, posterior mean and
latent standard deviation) and so is the likelihood with its gradient and
the optimizer around it. The tests compare them with the numpy formulas,
scikit-learn and scipy's L-BFGS-B.
"""

import math

import numpy as np

from stlplan.kernels._define import helper, kernel


@helper
def _covariance(X, inv, s, K):  # pragma: no cover - compiled
    """``K[i, l] = s exp(-0.5 sum_k inv[k] (X[i, k] - X[l, k])^2)`` on and below the diagonal."""
    n, d = X.shape
    for i in range(n):
        for l_ in range(i + 1):
            r = 0.0
            for k in range(d):
                t = X[i, k] - X[l_, k]
                r += inv[k] * t * t
            K[i, l_] = s * math.exp(-0.5 * r)


@helper
def _cholesky(K):  # pragma: no cover - compiled
    """Lower Cholesky factor of K (its lower triangle) in place; False when K is not positive
    definite (no jitter here: the callers fall back to the reference path, which adds it)."""
    n = K.shape[0]
    for c in range(n):
        v = K[c, c]
        for k in range(c):
            v -= K[c, k] * K[c, k]
        if not v > 0.0:
            return False
        v = math.sqrt(v)
        K[c, c] = v
        for i in range(c + 1, n):
            w = K[i, c]
            for k in range(c):
                w -= K[i, k] * K[c, k]
            K[i, c] = w / v
    return True


@helper
def _forward(L, b):  # pragma: no cover - compiled
    """b <- L^-1 b in place; returns b . b."""
    bb = 0.0
    for i in range(L.shape[0]):
        w = b[i]
        for k in range(i):
            w -= L[i, k] * b[k]
        b[i] = w / L[i, i]
        bb += b[i] * b[i]
    return bb


@helper
def _backward(L, b):  # pragma: no cover - compiled
    """b <- L^-T b in place."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        w = b[i]
        for k in range(i + 1, n):
            w -= L[k, i] * b[k]
        b[i] = w / L[i, i]


@kernel("b1(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1])")
def fit_predict(X, Yn, y_mean, y_std, Xs, thetas, mean, std):  # pragma: no cover - compiled
    """Fit one GP per column of the normalized outputs Yn (n, q) on X (n, d) at
    log-hyperparameters ``thetas`` (q, d + 2) (``[log lengthscales, log signal_var, log
    noise_var]``) and write its posterior mean (de-normalized with ``y_mean``, ``y_std`` (q,))
    and latent standard deviation at Xs (m, d) into ``mean`` and ``std`` (m, q).

    Returns False, leaving the rest unwritten, when a covariance is not positive definite
    without jitter (the caller then takes the reference path, which adds jitter)."""
    n, d = X.shape
    m = Xs.shape[0]
    q = Yn.shape[1]
    K = np.empty((n, n))
    a = np.empty(n)
    ks = np.empty(n)
    inv = np.empty(d)
    for j in range(q):
        mu, sd = y_mean[j], y_std[j]
        for i in range(n):
            a[i] = Yn[i, j]
        for k in range(d):
            inv[k] = math.exp(-2.0 * thetas[j, k])
        s = math.exp(thetas[j, d])
        noise = math.exp(thetas[j, d + 1])
        # covariance and its lower Cholesky factor, in place; alpha = K^-1 y
        _covariance(X, inv, s, K)
        for i in range(n):
            K[i, i] += noise
        if not _cholesky(K):
            return False
        _forward(K, a)
        _backward(K, a)
        for p in range(m):
            f = 0.0
            for i in range(n):
                r = 0.0
                for k in range(d):
                    t = Xs[p, k] - X[i, k]
                    r += inv[k] * t * t
                ks[i] = s * math.exp(-0.5 * r)
                f += ks[i] * a[i]
            mean[p, j] = f * sd + mu
            var = s - _forward(K, ks)  # latent variance s - |L^-1 k|^2
            std[p, j] = math.sqrt(var) * sd if var > 0.0 else 0.0
    return True


@kernel("f8(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1])")
def lml_grad(X, Yn, theta, grad):  # pragma: no cover - compiled
    """Log marginal likelihood of the normalized outputs Yn (n, q) (one covariance for all
    columns) at ``theta`` and its gradient in ``grad`` (d + 2,), as ``GaussianProcess._core``;
    ``-inf`` when the covariance is not positive definite."""
    n, d = X.shape
    q = Yn.shape[1]
    s = math.exp(theta[d])
    noise = math.exp(theta[d + 1])
    inv = np.empty(d)
    for k in range(d):
        inv[k] = math.exp(-2.0 * theta[k])
    Kf = np.empty((n, n))
    _covariance(X, inv, s, Kf)
    L = np.zeros((n, n))
    for i in range(n):
        for l_ in range(i):
            Kf[l_, i] = Kf[i, l_]
            L[i, l_] = Kf[i, l_]
        L[i, i] = Kf[i, i] + noise
    if not _cholesky(L):
        return -math.inf
    A = np.empty((n, q))  # alpha = K^-1 Yn
    col = np.empty(n)
    quad = 0.0
    for j in range(q):
        for i in range(n):
            col[i] = Yn[i, j]
        _forward(L, col)
        _backward(L, col)
        for i in range(n):
            A[i, j] = col[i]
            quad += Yn[i, j] * col[i]
    logdet = 0.0
    for i in range(n):
        logdet += math.log(L[i, i])
    lml = -0.5 * quad - q * logdet - 0.5 * q * n * math.log(2.0 * math.pi)
    # K^-1 = L^-T L^-1 from the inverse of L
    Li = np.zeros((n, n))
    for c in range(n):
        Li[c, c] = 1.0 / L[c, c]
        for i in range(c + 1, n):
            w = 0.0
            for k in range(c, i):
                w -= L[i, k] * Li[k, c]
            Li[i, c] = w / L[i, i]
    for k in range(d + 2):
        grad[k] = 0.0
    for i in range(n):
        for l_ in range(n):
            ki = 0.0
            for k in range(max(i, l_), n):
                ki += Li[k, i] * Li[k, l_]
            W = -q * ki
            for j in range(q):
                W += A[i, j] * A[l_, j]
            wk = W * Kf[i, l_]
            for k in range(d):
                t = X[i, k] - X[l_, k]
                grad[k] += wk * t * t
            grad[d] += wk
            if i == l_:
                grad[d + 1] += W
    for k in range(d):
        grad[k] *= 0.5 * inv[k]
    grad[d] *= 0.5
    grad[d + 1] *= 0.5 * noise
    return lml


@kernel("Tuple((i8, b1))(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1], i8, i8, i8, f8[::1])")
def optimize_theta(X, Yn, theta0, lo, hi, nfree, max_iter, max_fun, out):  # pragma: no cover - compiled
    """At most ``max_iter`` quasi-Newton steps that increase :func:`lml_grad` over the first
    ``nfree`` entries of ``theta`` within [lo, hi] (the rest held at ``theta0``), at most
    ``max_fun`` evaluations; the best ``theta`` seen goes to ``out``. Returns (evaluations,
    start was feasible).

    BFGS on the inverse Hessian (what L-BFGS is while the iterations do not exceed its memory),
    scaled by ``s.y / y.y`` before the first update; steps are projected onto the bounds (a
    coordinate at a bound that the step would push out is held), with a backtracking Armijo line
    search whose first trial on the first iteration has length at most 1 (as L-BFGS-B's)."""
    m = nfree
    x = theta0.copy()
    for k in range(m):
        x[k] = min(max(x[k], lo[k]), hi[k])
    g = np.empty(x.shape[0])
    f = lml_grad(X, Yn, x, g)
    evals = 1
    for k in range(x.shape[0]):
        out[k] = x[k]
    if f == -math.inf:
        return evals, False
    best = f
    H = np.eye(m)
    first_update = True
    p = np.empty(m)
    xn = x.copy()
    gn = np.empty(x.shape[0])
    xt = x.copy()
    gt = np.empty(x.shape[0])
    for it in range(max_iter):
        pg = 0.0  # projected gradient (sup norm), scipy's pgtol test
        for k in range(m):
            pg = max(pg, abs(min(max(x[k] + g[k], lo[k]), hi[k]) - x[k]))
        if pg <= 1e-5:
            break
        slope = 0.0
        for k in range(m):
            v = 0.0
            for l_ in range(m):
                v += H[k, l_] * g[l_]
            p[k] = v
        for k in range(m):
            if (x[k] <= lo[k] and p[k] < 0.0) or (x[k] >= hi[k] and p[k] > 0.0):
                p[k] = 0.0
            slope += p[k] * g[k]
        if not slope > 0.0:  # not an ascent direction: the projected gradient
            slope = 0.0
            for k in range(m):
                p[k] = g[k]
                if (x[k] <= lo[k] and p[k] < 0.0) or (x[k] >= hi[k] and p[k] > 0.0):
                    p[k] = 0.0
                slope += p[k] * g[k]
            if not slope > 0.0:
                break
        step = 1.0
        if it == 0:
            nrm = 0.0
            for k in range(m):
                nrm += p[k] * p[k]
            step = min(1.0, 1.0 / math.sqrt(nrm))
        accepted = False
        fn = -math.inf
        while evals < max_fun:  # backtrack until the Armijo condition holds
            gain = 0.0
            for k in range(m):
                xn[k] = min(max(x[k] + step * p[k], lo[k]), hi[k])
                gain += g[k] * (xn[k] - x[k])
            fn = lml_grad(X, Yn, xn, gn)
            evals += 1
            if fn > -math.inf and fn >= f + 1e-4 * gain:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        # ... then, while the slope along p is still more than 0.9 of the start's (the curvature
        # condition of Wolfe's fails), try doubling the step and keep it when it climbs higher
        while evals < max_fun:
            dn = 0.0
            for k in range(m):
                dn += gn[k] * p[k]
            if not dn > 0.9 * slope:
                break
            step *= 2.0
            moved = False
            for k in range(m):
                xt[k] = min(max(x[k] + step * p[k], lo[k]), hi[k])
                moved = moved or xt[k] != xn[k]
            if not moved:
                break
            ft = lml_grad(X, Yn, xt, gt)
            evals += 1
            if not ft > fn:
                break
            fn = ft
            for k in range(x.shape[0]):
                xn[k] = xt[k]
                gn[k] = gt[k]
        sy = 0.0
        yy = 0.0
        s_ = np.empty(m)
        y_ = np.empty(m)
        for k in range(m):
            s_[k] = xn[k] - x[k]
            y_[k] = g[k] - gn[k]  # the gradient change of -lml
            sy += s_[k] * y_[k]
            yy += y_[k] * y_[k]
        if sy > 1e-10:
            if first_update:
                for k in range(m):
                    for l_ in range(m):
                        H[k, l_] = (sy / yy) if k == l_ else 0.0
                first_update = False
            rho = 1.0 / sy
            Hy = np.empty(m)
            for k in range(m):
                v = 0.0
                for l_ in range(m):
                    v += H[k, l_] * y_[l_]
                Hy[k] = v
            yHy = 0.0
            for k in range(m):
                yHy += y_[k] * Hy[k]
            for k in range(m):
                for l_ in range(m):
                    H[k, l_] += (-rho * (Hy[k] * s_[l_] + s_[k] * Hy[l_])
                                 + (rho * rho * yHy + rho) * s_[k] * s_[l_])
        for k in range(m):
            x[k] = xn[k]
        for k in range(x.shape[0]):
            g[k] = gn[k]
        f = fn
        if f > best:
            best = f
            for k in range(x.shape[0]):
                out[k] = x[k]
        if evals >= max_fun:
            break
    return evals, True
