"""What a Monte-Carlo execution is run with: the disturbance bounds and the simulation options.

The scalar disturbance bound ``D`` (metres) maps to the four bounds with unit coefficients
(:meth:`Disturbance.scaled`): a position-estimate error of at most ``D`` m (2-norm), additive noise
of at most ``D`` m/s on the commanded speed and ``D`` rad/s on the commanded turn rate (a single
integrator: ``D`` m/s on each velocity component), and a start-time jitter of at most ``D`` s
either way. Each bound can be given apart; the others then still follow ``D``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

from ..errors import ParameterError

__all__ = ["Disturbance", "SimOptions"]


def _nonneg(name: str, v, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
            or (positive and v == 0):
        raise ParameterError(f"{name}: must be a number {'> 0' if positive else '>= 0'}, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class Disturbance:
    """Bounds of the disturbances in one execution (all >= 0; 0 switches one off).

    Attributes
    ----------
    position : float
        m; the position the controller sees is the true one plus an error of 2-norm at most this
        (the heading is measured exactly).
    speed : float
        m/s; added to the commanded speed ``v`` (a single integrator: to each velocity component),
        before the robot's bounds are applied.
    turn : float
        rad/s; added to the commanded turn rate ``omega`` (unicycles only).
    jitter : float
        s; each robot starts its plan up to this much early or late (uniform in ``[-jitter,
        jitter]``, rounded to the fine step).
    tau : float
        s; the noises and the estimate error are piecewise linear in time through independent
        knots ``tau`` apart (uniform in the bound's interval, or disc for the position error), so
        they are bounded by construction and correlated over about ``tau``.
    """

    position: float = 0.0
    speed: float = 0.0
    turn: float = 0.0
    jitter: float = 0.0
    tau: float = 0.5

    def __post_init__(self):
        for f in fields(self):
            _nonneg(f.name, getattr(self, f.name), positive=f.name == "tau")

    @classmethod
    def scaled(cls, d: float, *, position: float | None = None, speed: float | None = None,
               turn: float | None = None, jitter: float | None = None, tau: float = 0.5) -> "Disturbance":
        """The bounds for a scalar bound ``d`` (m): ``position = d`` m, ``speed = d`` m/s (1/s times
        ``d``), ``turn = d`` rad/s (1 rad/(m s) times ``d``), ``jitter = d`` s (1 s/m times ``d``);
        a bound given here replaces its scaled value (and stays fixed as ``d`` changes)."""
        d = _nonneg("disturbance", d)
        return cls(d if position is None else position, d if speed is None else speed,
                   d if turn is None else turn, d if jitter is None else jitter, tau)

    def times(self, k: float) -> "Disturbance":
        """Every bound multiplied by ``k`` (``tau`` kept)."""
        return replace(self, position=self.position * k, speed=self.speed * k, turn=self.turn * k,
                       jitter=self.jitter * k)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SimOptions:
    """How the executions are simulated.

    Attributes
    ----------
    runs : int
        Monte-Carlo runs (>= 1).
    seed : int
        Seed of the disturbance draws (``numpy.random.default_rng``); the same seed gives the same
        draws for every disturbance bound (common random numbers: a bound scales them).
    substeps : int
        Fine steps per scenario ``dt`` (default 5: 0.02 s for ``dt = 0.1``); the controller runs and
        the clearances are evaluated at every fine step.
    kx : float
        1/s, Kanayama's along-track gain.
    ky : float
        1/m^2, Kanayama's cross-track gain.
    ktheta : float
        1/m, Kanayama's heading gain (``2 sqrt(ky)``: critically damped cross-track error). The
        defaults (1, 1, 2) track disturbed plans more closely than stiffer gains, which saturate
        the turn-rate bounds (decision 032).
    kp : float
        1/s, the single integrator's proportional gain.
    settle : float
        s simulated after the last plan sample and the largest jitter (robots come to rest).
    keep_trajectories : int
        How many runs (the first ones) carry their executed positions, decimated to ``dt``.
    confidence : float
        Level of the Wilson score intervals (0 < confidence < 1).
    record_states : bool
        Keep every fine-step state of every run (memory: runs x robots x steps x 5 floats; for tests).
    """

    runs: int = 200
    seed: int = 0
    substeps: int = 5
    kx: float = 1.0
    ky: float = 1.0
    ktheta: float = 2.0
    kp: float = 2.0
    settle: float = 3.0
    keep_trajectories: int = 20
    confidence: float = 0.95
    record_states: bool = False

    def __post_init__(self):
        for name in ("runs", "substeps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"{name}: must be an integer >= 1, got {v!r}")
        for name in ("seed", "keep_trajectories"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParameterError(f"{name}: must be an integer >= 0, got {v!r}")
        for name in ("kx", "ky", "ktheta", "kp", "settle"):
            _nonneg(name, getattr(self, name))
        c = self.confidence
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not 0 < c < 1:
            raise ParameterError(f"confidence: must be between 0 and 1 (exclusive), got {c!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("record_states")
        return d
