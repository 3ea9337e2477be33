"""cBOT's parameters: one frozen dataclass per group, :class:`CBOTParams` holding them.

Set one by its dotted name (``make_planner("cbot", **{"lead.weight": 4.0})``,
``--param lead.weight=4``) or a group by a dict (``lead={"weight": 4.0}``);
:mod:`stlplan.planners.params`. Why the defaults are what they are:
docs/decisions/001-cbot-default-parameters.md (window, objective, search),
002 (the GPs), 003 (goal connection and waiting replans), 006 (leads),
010 (crowded calls).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import ParameterError

__all__ = ["CBOTParams", "WindowParams", "GPParams", "ObjectiveParams", "SearchParams", "WarmParams",
           "ConnectParams", "LeadParams", "CROWD"]


def _positive(name: str, value, *, allow_zero: bool = False) -> None:
    if not (value >= 0 if allow_zero else value > 0):
        raise ParameterError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")


@dataclass(frozen=True)
class WindowParams:
    """The planning window (eq. 8) and its samples.

    Attributes
    ----------
    samples : int [-]
        p, controls sampled and rolled out per window (plus ``z = 0``).
    candidates : int [-]
        Size of the dense candidate set on which CEI is maximized.
    extend_time : float [s]
        Seconds of each tree extension (Delta t of eq. 15).
    lookahead_time : float [s]
        Seconds each sample is rolled out to evaluate J and c_k.
    scale : float [-]
        Window radius d in units of the reachable change (a_max T, alpha_max T).
    hold : bool
        Waiting and backing up as first-class moves: every window of a unicycle also samples the
        command towards rest ``(0, 0)`` and, when ``v_min < 0``, towards full reverse ``(v_min, 0)``
        (each where the ray from the current velocity leaves the window), so the GP models, CEI and
        the fall-back to the best feasible sample see them when constraints close the way ahead.
        Off by default: measured slower, and solving nothing new, on the tight-coordination
        families (docs/decisions/033-tight-coordination.md).
    """

    samples: int = 10
    candidates: int = 128
    extend_time: float = 1.5
    lookahead_time: float = 2.0
    scale: float = 1.0
    hold: bool = False

    def __post_init__(self):
        for name in ("samples", "candidates"):
            if getattr(self, name) < 1:
                raise ParameterError(f"{name}: must be >= 1, got {getattr(self, name)!r}")
        for name in ("extend_time", "lookahead_time", "scale"):
            _positive(name, getattr(self, name))


@dataclass(frozen=True)
class GPParams:
    """The Gaussian processes of J and of every c_k (squared-exponential ARD kernel).

    Attributes
    ----------
    lengthscale : float [-]
        Start lengthscale of the kernel (normalized window units).
    noise_var : float [-]
        Start noise variance (normalized window units).
    hyper_every : int [-]
        Hyperparameters by marginal likelihood on the first window and then
        every this many windows (in between the previous ones are reused); 0:
        never.
    hyper_iters : int [-]
        Quasi-Newton steps of each such fit (``fit_many(optimize="bfgs")``),
        warm-started from the previous fit.
    shared_kernel : bool
        The models share one kernel, so one Cholesky serves them all; False
        (the paper): one GP per model, each with its own hyperparameters.
    """

    lengthscale: float = 0.6
    noise_var: float = 1e-4
    hyper_every: int = 10
    hyper_iters: int = 3
    shared_kernel: bool = False

    def __post_init__(self):
        _positive("lengthscale", self.lengthscale)
        _positive("noise_var", self.noise_var)
        _positive("hyper_every", self.hyper_every, allow_zero=True)
        _positive("hyper_iters", self.hyper_iters)


@dataclass(frozen=True)
class ObjectiveParams:
    """J, the cost of a window sample, besides the cost-to-go of its braking point.

    Attributes
    ----------
    smooth_weight : float [m]
        Weight of ``||z||^2`` (penalizes control changes: smoothness).
    heading_weight : float [m]
        Weight (m) of ``1 - cos`` of the angle between the heading and the
        field's descent direction at the rollout's end (a unicycle must face
        where it goes); faded out within 0.5 m of the goal.
    length_weight : float [-]
        Weight of the distance travelled along the rollout (and its braking);
        below 1 it never slows straight progress, above 0 it makes turning on
        the spot cheaper than wide arcs (shorter paths).
    """

    smooth_weight: float = 0.02
    heading_weight: float = 0.5
    length_weight: float = 0.5

    def __post_init__(self):
        for name in ("smooth_weight", "heading_weight", "length_weight"):
            _positive(name, getattr(self, name), allow_zero=True)


@dataclass(frozen=True)
class SearchParams:
    """The tree search.

    Attributes
    ----------
    explore_prob : float [-]
        Share of exploratory choices (a random likely-feasible candidate).
    revisit_explore_prob : float [-]
        Share of exploratory choices at a node that already has children (the
        search came back to it after a dead end).
    margin : float [m]
        Extra clearance (m) demanded beyond ``epsilon`` and the
        between-samples margin.
    max_fails : int [-]
        Failed extensions after which a node is no longer a valid parent.
    max_nodes : int [-]
        Tree size at which the search gives up (``failed``).
    restart_time : float or None [s]
        A plan from the start that has not succeeded after this many seconds
        starts over from a fresh tree (new seed); the last attempt takes what
        is left when that is under two attempts. None: one tree for the whole
        budget (randomized tree searches have heavy-tailed run times).
    field_resolution : float or None [m]
        Cell size of the cost-to-go grid (None: automatic).
    """

    explore_prob: float = 0.05
    revisit_explore_prob: float = 0.5
    margin: float = 0.01
    max_fails: int = 3
    max_nodes: int = 20000
    restart_time: float | None = None
    field_resolution: float | None = None

    def __post_init__(self):
        for name in ("explore_prob", "revisit_explore_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ParameterError(f"{name}: must be in [0, 1], got {getattr(self, name)!r}")
        _positive("margin", self.margin, allow_zero=True)
        _positive("max_fails", self.max_fails)
        _positive("max_nodes", self.max_nodes)
        if self.restart_time is not None:
            _positive("restart_time", self.restart_time)
        if self.field_resolution is not None:
            _positive("field_resolution", self.field_resolution)


@dataclass(frozen=True)
class WarmParams:
    """Replans from a previous plan of the robot (a multi-robot planner's replan after a new constraint).

    Attributes
    ----------
    backoff : float [s]
        Seconds before the warm plan's first constraint violation at which the
        kept prefix ends and the new tree is rooted.
    share : float [-]
        Share of the time budget given to that partial replan before falling
        back to a plan from the start.
    wait : float [s]
        First try the same plan delayed: the robot waits at its start up to
        this many seconds (in steps of ``wait_step``); the shortest delay that
        meets every constraint wins (same path, later arrival). 0 turns it off.
    wait_step : float [s]
        Step of the delays tried (s, rounded to whole time steps).
    """

    backoff: float = 3.0
    share: float = 0.5
    wait: float = 5.0
    wait_step: float = 0.2

    def __post_init__(self):
        _positive("backoff", self.backoff, allow_zero=True)
        if not 0.0 < self.share <= 1.0:
            raise ParameterError(f"share: must be in (0, 1], got {self.share!r}")
        _positive("wait", self.wait, allow_zero=True)
        _positive("wait_step", self.wait_step)


@dataclass(frozen=True)
class ConnectParams:
    """The goal connection: a closed-loop approach tried from new nodes near the goal.

    Attributes
    ----------
    dist : float [m]
        New nodes whose cost-to-go is at most this try the connection (0: never).
        From such a node :func:`stlplan.dynamics.steer_to` (turn toward the
        goal, drive, brake to rest inside the goal region) is rolled out and
        checked like any goal branch; when it holds, the plan ends with it
        (RRT's goal bias, as a steering attempt).
    gain : float [m]
        Such a node tries it only when its cost-to-go is at least this much
        below that of the last node it was tried from.
    constrained : bool
        Also connect under time-indexed constraints (other robots).
    """

    dist: float = 3.0
    gain: float = 0.3
    constrained: bool = False

    def __post_init__(self):
        _positive("dist", self.dist, allow_zero=True)
        _positive("gain", self.gain, allow_zero=True)


@dataclass(frozen=True)
class LeadParams:
    """The space-time lead tracked under time-indexed constraints (:mod:`stlplan.guide`).

    Attributes
    ----------
    enabled : bool
        Under constraints, J gets ``weight * ||p - lead(t)||`` at the
        rollout's end, so the tree waits and yields where the lead does
        instead of finding that out by backtracking. Without constraints, or
        when no lead exists on the grid, J is unchanged.
    weight : float [-]
        Weight of the distance to the lead (> 1: being ahead of it costs more
        than the progress gained).
    cell : float [m]
        Cell size of the lead's grid.
    tau : float [s]
        Layer time of the lead's grid.
    hold : float [-]
        Scale of the time the lead waits at the start for a robot at rest (its
        turn to the field's descent at ``omega_max`` plus half the time to
        reach ``v_max``); 0: the lead leaves at once.
    min_constraints : int [-]
        A lead is used only under at least this many time-indexed constraints.
    after : int [-]
        The lead is built (from the root) once the tree has failed this many
        extensions: easy queries never pay for it.
    lag : float [m]
        The search continues from a node more than this far from its
        subtree's lead (at the node's time): a new lead is built from that
        node for its subtree.
    rebuilds : int [-]
        At most this many leads per plan.
    shape : str
        ``"early"``: the lead advances as early as it can; ``"short"``: the
        lead with the fewest moves, arriving up to ``slack`` after the
        earliest arrival. See :meth:`stlplan.guide.SpaceTimeLead.build`.
    slack : float [s]
        How much later than the earliest arrival a ``"short"`` lead may arrive.
    retreat : float [m]
        A lead move may raise the cost-to-go by at most this many metres (a
        lead that does not back off); inf: any move.
    """

    enabled: bool = True
    weight: float = 2.0
    cell: float = 0.2
    tau: float = 0.25
    hold: float = 1.0
    min_constraints: int = 1
    after: int = 0
    lag: float = 1.0
    rebuilds: int = 30
    shape: str = "early"
    slack: float = 0.0
    retreat: float = math.inf

    def __post_init__(self):
        if self.shape not in ("early", "short"):
            raise ParameterError(f"shape: must be 'early' or 'short', got {self.shape!r}")
        if not self.retreat >= 0.0:
            raise ParameterError(f"retreat: must be >= 0, got {self.retreat!r}")
        for name in ("weight", "hold", "lag", "slack"):
            _positive(name, getattr(self, name), allow_zero=True)
        for name in ("cell", "tau"):
            _positive(name, getattr(self, name))


#: the ``crowd`` overrides (docs/decisions/010-crowded-low-level-calls.md)
CROWD = {"lead.shape": "short", "lead.retreat": 0.05, "lead.weight": 4.0, "window.lookahead_time": 3.0,
         "search.restart_time": 1.5}


@dataclass(frozen=True)
class CBOTParams:
    """Parameters of cBOT, in groups (each group's docstring lists its parameters).

    Attributes
    ----------
    window, gp, objective, search, warm, connect, lead
        :class:`WindowParams`, :class:`GPParams`, :class:`ObjectiveParams`,
        :class:`SearchParams`, :class:`WarmParams`, :class:`ConnectParams`,
        :class:`LeadParams`.
    crowd_min : int [-]
        Calls under at least this many time-indexed constraints (a late robot
        of prioritized planning among dozens of moving footprints) use these
        parameters with the ``crowd`` overrides.
    crowd : dict
        The overrides of those crowded calls (dotted names; default
        :data:`CROWD`: the short, non-retreating lead, lead weight 4, 3 s
        lookahead and restarts every 1.5 s); ``{}`` turns them off. Plans made
        so say ``crowd: True`` in their stats.
    """

    window: WindowParams = field(default_factory=WindowParams)
    gp: GPParams = field(default_factory=GPParams)
    objective: ObjectiveParams = field(default_factory=ObjectiveParams)
    search: SearchParams = field(default_factory=SearchParams)
    warm: WarmParams = field(default_factory=WarmParams)
    connect: ConnectParams = field(default_factory=ConnectParams)
    lead: LeadParams = field(default_factory=LeadParams)
    crowd_min: int = 20
    crowd: dict = field(default_factory=lambda: dict(CROWD))

    def __post_init__(self):
        from .params import apply_overrides

        if not isinstance(self.crowd, dict):
            raise ParameterError(f"crowd: must be a dict of cBOT parameters, got {self.crowd!r}")
        for k in self.crowd:
            if not isinstance(k, str) or k.split(".")[0] in ("crowd", "crowd_min"):
                raise ParameterError(f"crowd: unknown cBOT parameter {k!r}")
        if self.crowd:
            try:  # every override must name a parameter and have its type
                apply_overrides("cbot", CBOTParams(crowd={}), self.crowd)
            except ParameterError as e:
                raise ParameterError(f"crowd: {str(e).removeprefix('cbot: ')}") from None
        _positive("crowd_min", self.crowd_min, allow_zero=True)
