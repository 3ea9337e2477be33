"""Small, fast, dense Gaussian-process regression and acquisition functions.

This module serves the single-robot planner (cBOT), which runs constrained
Bayesian optimization over a short window of 2-D controls.  Every planner
iteration fits a GP on ``p ~ 10-40`` samples (one objective and ``K ~ 1-4``
constraint values) and predicts on ``~200-600`` candidates; that happens
thousands of times per plan, so the code in this package is written for low per-call
overhead on tiny matrices rather than for asymptotics:

* LAPACK is called through :mod:`scipy.linalg.lapack` (``dpotrf``, ``dpotrs``,
  ``dtrtri``), which is the routine :func:`scipy.linalg.cholesky` and
  :func:`scipy.linalg.cho_solve` end up in, minus their wrappers' per-call
  overhead.
* ``L^{-1}`` is formed once per fit (an ``n x n`` triangular inverse), so a
  prediction's ``v = L^{-1} k(X, x*)`` is a matrix product instead of a
  triangular solve with ``m`` right-hand sides, the faster form at cBOT's
  sizes.  Only the predictive variance's diagonal is ever formed.
* Squared distances are built one input dimension at a time from scaled,
  contiguous coordinates (fastest layout for ``d = 2``).
* Tiny matrices are much slower with several BLAS threads: wrap the whole
  plan in :func:`single_threaded_blas`.

Why this design (an own dense GP, one BLAS thread, one GP per model), with
the measurements against scikit-learn: docs/decisions/002-gaussian-processes.md;
the compiled forms: docs/decisions/015-compiled-kernels.md and
docs/decisions/016-compiled-bfgs-hyperparameter-steps.md.

Model
-----
The prior is ``f ~ GP(m, k)`` with the squared-exponential ARD kernel
``k(a, b) = signal_var * exp(-0.5 * sum_j ((a_j - b_j) / lengthscales_j)**2)``
and i.i.d. Gaussian observation noise of variance ``noise_var``.  With
``normalize_y=True`` (default, as scikit-learn's ``normalize_y``) each output
column is standardized -- its sample mean is subtracted (a constant prior mean
equal to the mean of the data) and it is divided by its sample standard
deviation -- before fitting, and predictions are mapped back; ``signal_var``
and ``noise_var`` are then in units of the standardized outputs.  With
``normalize_y=False`` the prior mean is zero and nothing is rescaled.

Hyperparameter vectors ``theta`` are always laid out as
``[log lengthscales (d), log signal_var, log noise_var]`` (length ``d + 2``).

Modules
-------
* :mod:`stlplan.gp.kernel`: :class:`SEARDKernel`.
* :mod:`stlplan.gp.process`: :class:`GaussianProcess` (fit, predict, log
  marginal likelihood).
* :mod:`stlplan.gp.batch`: :func:`fit_many`, the objective and constraint
  GPs of one window fitted and predicted together.
* :mod:`stlplan.gp.acquisition`: :func:`expected_improvement`,
  :func:`probability_of_feasibility`, :func:`constrained_ei`,
  :func:`best_feasible`, :func:`normal_pdf`.
* :mod:`stlplan.gp.blas`: :func:`single_threaded_blas`.
* :mod:`stlplan.gp.hyperparameters`: the ``theta`` layout, its defaults and
  bounds (:func:`default_bounds`), the compiled hyperparameter steps.
* :mod:`stlplan.gp.linalg`: input checks, squared distances, output
  normalization, Cholesky with jitter.
"""

from .acquisition import (best_feasible, constrained_ei, expected_improvement, models_cei, models_pof, normal_pdf,
                          probability_of_feasibility)
from .batch import fit_many
from .blas import single_threaded_blas
from .hyperparameters import default_bounds
from .kernel import SEARDKernel
from .linalg import _cholesky  # noqa: F401 - tests reach the jitter escalation through stlplan.gp
from .process import GaussianProcess

__all__ = [
    "SEARDKernel",
    "GaussianProcess",
    "default_bounds",
    "fit_many",
    "expected_improvement",
    "probability_of_feasibility",
    "constrained_ei",
    "best_feasible",
    "normal_pdf",
    "single_threaded_blas",
    "models_cei",
    "models_pof",
]
