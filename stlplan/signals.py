"""The built-in STL signals over a scenario's robots: their names, arguments and the checks of a spec.

The signals are evaluated over a plan's trajectories by
:class:`stlplan.trace.TraceContext` (resampling, interpolation and the norms
of each distance are described there); this module holds what a scenario's
``spec`` is checked against when it loads, without any planning type.

Built-in signals (robot arguments are robot names, the others numbers):

========================================  ===================================================
``x(r)``, ``y(r)``                        position (m)
``theta(r)``                              heading (rad), interpolated along the shortest turn
                                          and wrapped to [-pi, pi)
``speed(r)``                              ``v`` of a unicycle trajectory (interpolated);
                                          otherwise the Euclidean speed of the segment
                                          the sample lies on (0 after the last sample)
``dist_inf(r1, r2)``                      ``||p1 - p2||_inf``
``dist2(r1, r2)``                         ``||p1 - p2||_2``
``clear(r1, r2)``                         footprint clearance,
                                          :func:`stlplan.geometry.pair_clearance`
``dist_goal(r)``                          ``||p - goal||_inf``
``reach(r, radius)``                      ``radius - dist_goal(r)`` (>= 0 iff inside)
``dist_obs(r)``                           footprint clearance to the nearest static obstacle
                                          and to the bounds (:class:`~stlplan.geometry.World`)
``dist_obs(r, k)``                        footprint clearance to static obstacle ``k`` (index
                                          in ``scenario.obstacles``)
``dist_dyn(r)``                           footprint clearance to the nearest moving obstacle
                                          (only in scenarios that have moving obstacles)
``in_box(r, xmin, ymin, xmax, ymax)``     signed inf-norm depth of the position in the box:
                                          ``min(x - xmin, xmax - x, y - ymin, ymax - y)``,
                                          >= 0 iff inside, minus the inf-norm distance outside
``dist_point(r, px, py)``                 ``||p - (px, py)||_inf``
========================================  ===================================================

A robot argument is a robot's name, written bare when it is an identifier
(``x(r0)``) and quoted otherwise (``x("amr-01")``, docs/STL.md).

:func:`check_signal` holds the rules every built-in signal's arguments obey
(name, arity, argument types, robots of the scenario, an obstacle index in
range, ``xmin <= xmax``, moving obstacles for ``dist_dyn``, two different
robots for the pairwise signals); :func:`check_spec` applies them to every
signal of a spec text and names the column of the first bad one.  The
scenario loader (every ``spec`` is checked when it loads) and
:class:`TraceContext` (every signal it resolves) both use them.  A
violation raises :class:`~stlplan.errors.SpecError` naming the signal.
"""

from __future__ import annotations

import difflib

from stlplan.errors import SpecError
from stlplan.stl.formula import Formula, Signal, _fmt_num
from stlplan.stl.parser import parse_with_positions

__all__ = ["BUILTIN_SIGNALS", "BUILTIN_SIGNATURES", "check_signal", "check_spec"]

_R, _F = "r", "f"

#: Built-in signals: every accepted argument list as ``((argument name, kind), ...)``,
#: kind ``'r'`` a robot name, ``'f'`` a number.
BUILTIN_SIGNATURES: dict[str, tuple[tuple[tuple[str, str], ...], ...]] = {
    "x": ((("robot", _R),),),
    "y": ((("robot", _R),),),
    "theta": ((("robot", _R),),),
    "speed": ((("robot", _R),),),
    "dist_inf": ((("robot", _R), ("robot", _R)),),
    "dist2": ((("robot", _R), ("robot", _R)),),
    "clear": ((("robot", _R), ("robot", _R)),),
    "dist_goal": ((("robot", _R),),),
    "reach": ((("robot", _R), ("radius", _F)),),
    "dist_obs": ((("robot", _R),), (("robot", _R), ("obstacle index", _F))),
    "dist_dyn": ((("robot", _R),),),
    "in_box": ((("robot", _R), ("xmin", _F), ("ymin", _F), ("xmax", _F), ("ymax", _F)),),
    "dist_point": ((("robot", _R), ("px", _F), ("py", _F)),),
}

#: Built-in signal names and their argument kinds ('r' robot name, 'f' number); a
#: signal with several accepted argument lists (``dist_obs``) has a tuple of them.
BUILTIN_SIGNALS: dict[str, tuple[str, ...] | tuple[tuple[str, ...], ...]] = {
    name: (tuple(k for _, k in forms[0]) if len(forms) == 1 else tuple(tuple(k for _, k in f) for f in forms))
    for name, forms in BUILTIN_SIGNATURES.items()
}

_PAIRWISE = frozenset({"dist_inf", "dist2", "clear"})
_MAX_LISTED = 8


def _robot_list(names: list[str]) -> str:
    shown = ", ".join(repr(n) for n in names[:_MAX_LISTED])
    return shown + (f", ... ({len(names)} robots)" if len(names) > _MAX_LISTED else "")


def check_signal(sig: Signal, scenario) -> tuple:
    """Check a built-in signal against the scenario; return its arguments.

    The rules (one place for the scenario loader and :class:`stlplan.trace.TraceContext`):
    the name is a built-in (:data:`BUILTIN_SIGNATURES`), the number of
    arguments is one it takes, a robot argument is the name of a robot of
    ``scenario`` and a number argument a number; ``dist_obs(r, k)`` takes an
    integer ``k`` indexing ``scenario.obstacles``, ``in_box`` needs
    ``xmin <= xmax`` and ``ymin <= ymax``, ``dist_dyn`` a scenario with moving
    obstacles, and the pairwise signals two different robots.

    Returns
    -------
    tuple
        The arguments: robot names (``str``) and numbers (``float``).

    Raises
    ------
    SpecError
        Naming the signal, e.g. ``reach(r0) takes 2 arguments (robot, radius), got 1``
        or ``inbox(r1, 4, 2.5, 6, 5.5): unknown signal 'inbox' (did you mean 'in_box'? built-ins: ...)``.
    """
    forms = BUILTIN_SIGNATURES.get(sig.name)
    if forms is None:
        close = difflib.get_close_matches(sig.name, BUILTIN_SIGNATURES, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise SpecError(f"{sig}: unknown signal {sig.name!r} ({hint}built-ins: {', '.join(sorted(BUILTIN_SIGNATURES))})")
    form = next((f for f in forms if len(f) == len(sig.args)), None)
    if form is None:
        counts = " or ".join(str(len(f)) for f in forms)
        noun = "argument" if counts == "1" else "arguments"
        lists = " or ".join("(" + ", ".join(n for n, _ in f) + ")" for f in forms)
        raise SpecError(f"{sig} takes {counts} {noun} {lists}, got {len(sig.args)}")
    robots = [r.name for r in scenario.robots]
    known = set(robots)
    out = []
    for j, ((what, kind), a) in enumerate(zip(form, sig.args), start=1):
        if kind == _R:
            if not isinstance(a, str):
                raise SpecError(f"{sig}: argument {j} ({what}) must be a robot name, got the number {_fmt_num(a)}")
            if a not in known:
                raise SpecError(f"{sig}: unknown robot {a!r} (robots: {_robot_list(robots)})")
            out.append(a)
        else:
            if isinstance(a, str):
                raise SpecError(f"{sig}: argument {j} ({what}) must be a number, got the name {a!r}")
            out.append(float(a))
    if sig.name in _PAIRWISE and out[0] == out[1]:
        raise SpecError(f"{sig}: the two robots must be different")
    if sig.name == "dist_obs" and len(out) == 2:
        k, n = out[1], len(scenario.obstacles)
        if n == 0:
            raise SpecError(f"{sig}: the scenario has no static obstacles (argument 2 is an obstacle index)")
        if not (k.is_integer() and 0 <= k < n):
            raise SpecError(f"{sig}: argument 2 (obstacle index) must be an integer in 0..{n - 1}, got {_fmt_num(k)}")
    if sig.name == "dist_dyn" and not scenario.dynamic_obstacles:
        raise SpecError(f"{sig}: the scenario has no moving obstacles")
    if sig.name == "in_box" and not (out[1] <= out[3] and out[2] <= out[4]):
        raise SpecError(f"{sig}: needs xmin <= xmax and ymin <= ymax")
    return tuple(out)


def check_spec(text: str, scenario) -> Formula:
    """Parse a spec and check every signal in it with :func:`check_signal`.

    Returns
    -------
    Formula
        ``parse(text)``.

    Raises
    ------
    SpecError
        A syntax error, or the first bad signal in the text, e.g.
        ``spec: column 10: inbox(r1, 4, 2.5, 6, 5.5): unknown signal 'inbox' (...)``.
    """
    formula, sites = parse_with_positions(text)
    seen: set[Signal] = set()
    for site in sites:
        if site.signal in seen:
            continue
        seen.add(site.signal)
        try:
            check_signal(site.signal, scenario)
        except SpecError as e:
            raise SpecError(f"spec: {site.where}: {e}") from None
    return formula
