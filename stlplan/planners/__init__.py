"""Planners: registry and the single- and multi-robot planners.

``make_planner(name, **params)`` builds one; ``planner_names()`` lists them.
"""

from .base import (Deadline, LowLevelPlan, LowLevelPlanner, Planner, make_planner, planner_info,
                   planner_names, register, warm_up)

__all__ = ["Deadline", "LowLevelPlan", "LowLevelPlanner", "Planner", "make_planner", "planner_info",
           "planner_names", "register", "warm_up"]
