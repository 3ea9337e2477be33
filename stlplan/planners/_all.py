"""Imports every planner module so that each registers itself (see base.register)."""

import importlib

for _mod in ("cbot", "rrt", "kcbs", "prioritized"):
    try:
        importlib.import_module(f"{__package__}.{_mod}")
    except ModuleNotFoundError as _e:  # a module not written yet, or an optional dependency missing
        if _e.name not in (f"{__package__}.{_mod}", "ompl"):
            raise
