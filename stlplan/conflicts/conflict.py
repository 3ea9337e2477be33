"""What a conflict is (:class:`Conflict`), the detectors' modes and the conflict a planner resolves
first (:func:`select_conflict`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from .rules import PairRule

__all__ = ["Conflict", "MODES", "select_conflict"]

MODES = ("stl", "intersect")


@dataclass(frozen=True)
class Conflict:
    """Robots ``i < j`` conflict during ``[t_s, t_e]`` (seconds).

    ``robustness`` is the minimum of ``mu`` over the interval (samples and,
    with the between-samples check, the exact minimum inside its steps):
    negative for an STL conflict, ``<= 0`` for an intersection conflict.
    """

    i: int
    j: int
    t_s: float
    t_e: float
    robustness: float
    rule: "PairRule | None" = None  # set for a spec's pairwise rule (None: the safety requirement)

    @property
    def pair(self) -> tuple[int, int]:
        return (self.i, self.j)


def select_conflict(conflicts: Sequence[Conflict], mode: str = "stl", window: float = 2.0) -> Conflict | None:
    """The conflict a conflict-based planner resolves first.

    ``"stl"``: the most negative robustness (ties: earliest start, then the
    lowest pair); pairs whose robustness stays >= 0 were never reported, so
    they are pruned. ``"stl-window"``: among the conflicts that start within
    ``window`` seconds of the earliest one, the most negative robustness
    (early conflicts first, as in K-CBS, and robustness orders those that are
    about simultaneous). ``"intersect"``: the earliest start (ties: lowest pair).
    """
    if not conflicts:
        return None
    if mode == "stl-window":
        t0 = min(c.t_s for c in conflicts)
        return min((c for c in conflicts if c.t_s <= t0 + window + 1e-9),
                   key=lambda c: (c.robustness, c.t_s, c.i, c.j))
    if mode == "stl":
        return min(conflicts, key=lambda c: (c.robustness, c.t_s, c.i, c.j))
    return min(conflicts, key=lambda c: (c.t_s, c.i, c.j))
