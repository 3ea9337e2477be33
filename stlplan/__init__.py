"""stlplan: multi-robot trajectory planning under Signal Temporal Logic.

cBOT (constrained Bayesian-optimization tree search) for one robot, STL-KCBS
(kinodynamic conflict-based search with STL monitors) for teams, baselines,
an independent verifier and the paper's benchmark.
"""

from .errors import ResultError, ScenarioError, SolverError, SpecError, StlplanError
from .result import Result, Status, Trajectory, load_result, save_result
from .scenario import Robot, Scenario, indoor_lab, load_scenario, save_scenario

__version__ = "0.1.0"

__all__ = [
    "Result", "Status", "Trajectory", "load_result", "save_result",
    "Robot", "Scenario", "indoor_lab", "load_scenario", "save_scenario",
    "StlplanError", "ScenarioError", "ResultError", "SpecError", "SolverError",
]
