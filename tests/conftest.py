"""Shared test builders and the one-time start-up that every test session runs first.

Builders are plain functions (``from conftest import make_scenario``), so that module-level helpers
of a test file can use them as well as tests.
"""

from __future__ import annotations

import pytest

from stlplan.scenario import scenario_from_dict

#: start and goal of the one robot of :func:`make_scenario`: the square's diagonal, or across its middle
DIAGONAL = {"start": (1.0, 1.0, 0.0), "goal": (9.0, 9.0)}
ACROSS = {"start": (1.0, 5.0, 0.0), "goal": (9.0, 5.0)}


def make_scenario(*, start=DIAGONAL["start"], goal=DIAGONAL["goal"], size: float = 0.2, **fields):
    """A 10 m x 10 m scenario, horizon 60 s, goal radius 0.3 m, epsilon 0.05 m, with one robot ``a``
    (box footprint of half-size ``size``) from ``start`` to ``goal``.

    Other keyword arguments replace the document's top-level fields (``obstacles=[...]``,
    ``bounds=[...]``, ``robots=[...]``, which replaces the robot, ``epsilon=0.0``, ...).
    """
    doc = {"format": "stlplan.scenario/1", "name": "t", "bounds": [0, 0, 10, 10],
           "robots": [{"name": "a", "start": list(start), "goal": list(goal), "size": size}],
           "horizon": 60, "goal_radius": 0.3, "epsilon": 0.05}
    doc.update(fields)
    return scenario_from_dict(doc)


@pytest.fixture(scope="session", autouse=True)
def _start_up_once():
    """The package's one-time start-up before any test: the kernels (compiled, or compiled just in time
    by numba when the ahead-of-time module is missing) and the planners' first-call imports. No test's
    outcome, timed ones included, then depends on whether numba's cache is cold."""
    from stlplan import kernels
    from stlplan.planners import warm_up

    kernels.load()
    warm_up()
