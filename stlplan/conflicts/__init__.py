"""Inter-robot conflict detection for the conflict-based planners (paper section V).

Every robot's trajectory is resampled onto one common time grid (step
``scenario.dt``; see :func:`common_grid`), a robot holding its last sample
after its end: it has arrived and stays at its goal, an obstacle there.

Two detectors share the grid, the interval grouping and the between-samples
check; they differ in what counts as a conflict:

``mode="stl"`` (STL-KCBS, Algorithm 2)
    For each pair (i, j) the safety monitor

        phi_ij = G[0,T]( ||p_i(t) - p_j(t)||_inf > s_i + s_j + 2 epsilon )

    (two box footprints; written as the disjunction of the four linear
    predicates ``x_i - x_j > d``, ``x_j - x_i > d``, ``y_i - y_j > d``,
    ``y_j - y_i > d`` over the monitored state ``[t, p_i(t), p_j(t)]``) or
    ``G[0,T]( clear(i, j) > 2 epsilon )`` with ``clear`` the footprint
    clearance of :func:`stlplan.geometry.pair_clearance` (discs, mixed pairs).
    The pointwise robustness ``mu(t)`` is the predicate level of phi_ij; a
    conflict is a maximal interval where ``mu < 0``. ``mu = 0`` (touching
    exactly, margin zero) satisfies the STL predicate and is *not* a conflict
    (the paper's rule; :mod:`stlplan.verify` counts exact touching as unsafe,
    but the low-level planners keep a positive margin to every constraint, so
    a plan never sits exactly on the boundary).

``mode="intersect"`` (K-CBS, KcBOT / KRRT)
    Plain footprint intersection: the closed footprints, each grown by
    ``epsilon``, overlap (``mu <= 0``; touching exactly *is* a conflict).
    Same grouping, and conflicts are taken in time order, not by robustness.

Between samples
    Positions are linear between samples, so the relative position
    ``d(tau) = p_i - p_j`` of a pair is linear over a step too. With
    ``between=True`` the exact minimum of the clearance over each step's
    relative segment is computed (segment-vs-square for boxes: the minimum of
    ``||d(tau)||_inf`` lies at an end or where ``d_x = 0``, ``d_y = 0`` or
    ``|d_x| = |d_y|``; segment-vs-disc and segment-vs-rounded-square likewise
    from a finite set of candidate ``tau``), and a step whose two end samples
    are clear but whose segment crosses is flagged ``[t_k, t_{k+1}]``. An empty
    result then means the continuous trajectories are safe, which is what
    :mod:`stlplan.verify` checks.

Three implementations give identical conflicts (the tests check it):

* :func:`stl_pair_conflicts` feeds one pair's samples one at a time to a
  :class:`stlplan.stl.Monitor` (the paper's Algorithm 2);
* ``detect_conflicts(..., method="naive")``: a Python loop over all pairs;
* ``detect_conflicts(..., method="hash")`` (the default): broad phase over
  space-time bounding boxes (per time chunk of ``chunk_s`` seconds each
  robot's swept box, grown by its footprint and ``epsilon``, is put in the
  cells of a uniform grid; only pairs sharing a cell whose boxes overlap are
  candidates), then the robustness of all candidate (pair, chunk) blocks in
  one numpy pass, computed with the same arithmetic as the monitor's.

Examples
--------
>>> import numpy as np
>>> from stlplan.scenario import Robot, Scenario
>>> from stlplan.conflicts import detect_conflicts
>>> sc = Scenario("swap", (-5, -5, 5, 5), (Robot("a", (-2, 0, 0), (2, 0)), Robot("b", (2, 0, 0), (-2, 0))))
>>> t = np.arange(41) * 0.1
>>> xa = np.stack([-2 + t, 0 * t], 1); xb = np.stack([2 - t, 0 * t], 1)
>>> [(c.i, c.j) for c in detect_conflicts(sc, [(t, xa), (t, xb)])]
[(0, 1)]

Modules
-------
* :mod:`stlplan.conflicts.conflict`: :class:`Conflict`, :data:`MODES`,
  :func:`select_conflict`.
* :mod:`stlplan.conflicts.grid`: :func:`common_grid`.
* :mod:`stlplan.conflicts.pairs`: the pair specification
  (:func:`pair_safety_formula`, :func:`pair_robustness`) and the exact
  minimum between samples (:func:`segment_min_clearance`).
* :mod:`stlplan.conflicts.grouping`: flagged samples and steps into
  conflict intervals.
* :mod:`stlplan.conflicts.monitor`: :func:`stl_pair_conflicts` (Algorithm 2).
* :mod:`stlplan.conflicts.detect`: :func:`detect_conflicts` over all pairs
  (the ``"hash"`` broad phase, ``"naive"``, ``"monitor"``).
* :mod:`stlplan.conflicts.rules`: a spec's pairwise rules (:class:`PairRule`,
  :func:`rule_conflicts`).
"""

from .conflict import MODES, Conflict, select_conflict
from .detect import detect_conflicts
from .grid import common_grid
from .monitor import stl_pair_conflicts
from .pairs import pair_robustness, pair_safety_formula, segment_min_clearance
from .rules import PairRule, rule_conflicts

__all__ = [
    "PairRule",
    "rule_conflicts",
    "Conflict",
    "common_grid",
    "pair_safety_formula",
    "pair_robustness",
    "segment_min_clearance",
    "stl_pair_conflicts",
    "detect_conflicts",
    "select_conflict",
    "MODES",
]
