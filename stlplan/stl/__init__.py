"""Signal Temporal Logic: formulas, parser, robustness and monitoring.

>>> from stlplan.stl import parse, robustness
>>> f = parse("G[0,30](dist_inf(r0, r1) > 0.5) & F[0,60](reach(r2, 0.3))")

See ``docs/STL.md`` for the grammar and the semantics.
"""

from stlplan.stl.formula import (
    Always,
    And,
    Eventually,
    FalseF,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    Signal,
    TrueF,
    Until,
    robots,
    signals,
    subformulas,
)
from stlplan.stl.monitor import Monitor, violation_intervals
from stlplan.stl.parser import parse
from stlplan.stl.robustness import horizon_steps, interval_steps, robustness, robustness_at_zero

__all__ = [
    "Formula",
    "Signal",
    "Predicate",
    "TrueF",
    "FalseF",
    "Not",
    "And",
    "Or",
    "Implies",
    "Always",
    "Eventually",
    "Until",
    "parse",
    "robustness",
    "robustness_at_zero",
    "interval_steps",
    "horizon_steps",
    "Monitor",
    "violation_intervals",
    "signals",
    "robots",
    "subformulas",
]
