"""BLAS threads: :func:`single_threaded_blas`, for the GP's tiny matrices."""

from __future__ import annotations

import contextlib

__all__ = ["single_threaded_blas"]

_BLAS_CONTROLLER = None  # threadpoolctl.ThreadpoolController, created on first use


@contextlib.contextmanager
def single_threaded_blas(*, rescan=False):
    """Limit BLAS to one thread (threadpoolctl) inside a ``with`` block or decorated function.

    With ``n ~ 20`` the GP works on matrices of a few hundred entries, where
    BLAS threading can only add synchronization cost.  Wrap the whole plan
    (or the planning loop), not individual GP calls::

        with single_threaded_blas():
            plan = planner.solve(problem)

        @single_threaded_blas()
        def run_plan(problem): ...

    Cost of entering and leaving: threadpoolctl finds the BLAS libraries by
    scanning every shared library loaded in the process, which costs as much
    as several GP fit+predicts -- that is what a plain
    ``threadpool_limits(1)`` pays on *every* entry.  This function scans once
    (on first use, or when ``rescan=True``) and keeps the
    ``ThreadpoolController``; later entries only get/set the thread counts,
    which is far cheaper (both costs: docs/decisions/002-gaussian-processes.md).
    Libraries loaded after the scan (e.g. a BLAS pulled in by a later import)
    are not limited unless you pass ``rescan=True``; numpy's and scipy's BLAS,
    the ones the GP uses, are already loaded when :mod:`stlplan.gp` is
    imported.

    Parameters
    ----------
    rescan : bool, default False
        Rescan the loaded libraries (the scan's cost again) before limiting.
    """
    limiter = blas_controller(rescan=rescan).limit(limits=1, user_api="blas")
    try:
        yield
    finally:
        limiter.restore_original_limits()


def blas_controller(*, rescan: bool = False):
    """The process's threadpoolctl controller (its scan of the loaded libraries made on first use, or again
    with ``rescan``); a planner's start-up makes it before the clock starts."""
    global _BLAS_CONTROLLER
    if _BLAS_CONTROLLER is None or rescan:
        from threadpoolctl import ThreadpoolController

        _BLAS_CONTROLLER = ThreadpoolController()
    return _BLAS_CONTROLLER
