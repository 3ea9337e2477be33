"""The ``stlplan`` command line.

Subcommands: ``solve``, ``planners``, ``verify``, ``smooth``, ``simulate``, ``validate``,
``scenario make|show``, ``plot``, ``animate``, ``view``, ``bench run|report``, ``demo``. Run
``stlplan COMMAND --help``
for each one's options and examples.

Exit codes: 0 success; 1 the plan was not found or not verified; 2 bad input
(unreadable or invalid scenario/result, unknown planner or parameter,
unwritable output), always as ONE line ``stlplan: error: <message>`` on
stderr; 3 an unexpected internal error (one line; ``--debug`` shows the
traceback). Outputs are written atomically: on any error nothing is left
half-written.

Conventions: ``-`` as a scenario or result argument reads standard input,
``-o -`` writes standard output; a closed pipe (``stlplan scenario show
s.json | head -4``) ends quietly. ``--quiet`` and ``--verbose`` work on every
command: on a terminal, a solve that runs longer than a second shows a
progress line on stderr (and a one-time notice when its kernels compile
first); ``--quiet`` prints nothing but the result lines (and errors and
warnings), as does any run whose stderr is not a terminal; ``--verbose``
adds detail lines on stderr (inputs, kernels, start-up, the result's
counters) and the progress as lines once a second where stderr is no
terminal.

Heavy modules (numpy-based planners, matplotlib) are imported inside the
subcommands, so ``stlplan --help`` is quick.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from .cli_io import (
    PROG, EXIT_OK, EXIT_FAIL, EXIT_INPUT, EXIT_INTERNAL, CLIError, _RUN, STDIO, _out, _info,
    _terminal_columns, _warn, _one_line, _width, _pad, _warnings_to_stderr,
    _os_message, parse_param, _check_output, _load_scenario, _load_result, _stdin_suffix,
    _write_result, _scenario_line, _total_length, _progress_for, _compile_notice)

__all__ = ["main", "build_parser", "parse_param", "CLIError"]

# --------------------------------------------------------------------------- subcommands
def _invalid_input_result(args, out: Path, error: Exception) -> None:
    """Write a result with status ``invalid_input`` for a solve refused before planning (its scenario
    name read from the file when it can be, else the file's stem)."""
    from .errors import StlplanError
    from .result import Result, Status
    from .scenario import parse_document

    name = ""
    stdin = str(args.scenario) == STDIO
    try:
        text = (_RUN.get("stdin_text") or "") if stdin else Path(args.scenario).read_text()
        doc = parse_document(text, _stdin_suffix(text) if stdin else Path(args.scenario).suffix)
        name = doc.get("name") if isinstance(doc, dict) and isinstance(doc.get("name"), str) else ""
    except (OSError, UnicodeDecodeError, StlplanError):  # unreadable: fall back to the file name
        pass
    res = Result(name or ("stdin" if stdin else Path(args.scenario).stem), args.planner, Status.INVALID_INPUT,
                 seed=args.seed,
                 message=_one_line(error))
    _write_result(res, out)


def cmd_solve(args) -> int:
    from .errors import StlplanError
    from .planners import make_planner
    from .result import Status

    out = _check_output(args.output, stdout=True)
    _RUN["data_on_stdout"] = str(out) == STDIO
    try:
        sc = _load_scenario(args.scenario)
        if args.epsilon is not None:
            sc = sc.with_epsilon(args.epsilon)  # the one place: planners and --verify see this copy
        params = dict(parse_param(p) for p in (args.param or []))
        if args.time_limit is not None and not args.time_limit > 0:
            raise CLIError("--time-limit must be > 0")
        smooth_it = getattr(args, "smooth", False) and not args.planner.endswith("+smooth")
        planner = make_planner(args.planner + ("+smooth" if smooth_it else ""), **params)
    except (StlplanError, CLIError) as e:
        # the format's invalid_input result, besides the one-line error and exit 2
        _invalid_input_result(args, out, e)
        raise
    if planner.explicit:
        _info(f"planner {planner.name} with " + ", ".join(f"{k}={json.dumps(v, default=str)}"
                                                         for k, v in sorted(params.items())))
    _compile_notice(planner)
    progress = _progress_for(planner.name, args.time_limit)
    if progress is None:
        res = planner.solve(sc, seed=args.seed, time_limit=args.time_limit)
    else:
        with progress:
            res = planner.solve(sc, seed=args.seed, time_limit=args.time_limit, progress=progress)
    _write_result(res, out)
    if _RUN["verbosity"] >= 2:
        from . import kernels

        _info(f"kernels {kernels.backend()}, start-up {res.stats.get('startup_s', 0.0):.3f} s, "
              f"planning {res.runtime_s:.3f} s")
        counters = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(res.stats.items())
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "startup_s"]
        if counters:
            _info("stats " + " ".join(counters))
    line = f"{res.status.value}: {sc.name} by {res.planner} in {res.runtime_s:.3f} s"
    if res.status == Status.SOLVED:
        line += f", total path length {_total_length(res):.3f} m"
    if res.message:
        line += f" ({_one_line(res.message)})"
    _out(f"{line} -> {'(standard output)' if str(out) == STDIO else out}")
    if res.status == Status.INVALID_INPUT:
        print(f"{PROG}: error: {_one_line(res.message)}", file=sys.stderr)
        return EXIT_INPUT
    if res.status != Status.SOLVED:
        return EXIT_FAIL
    if args.verify:
        from .verify import verify

        rep = verify(sc, res)
        for ln in rep.summary_lines():
            _out(ln)
        return EXIT_OK if rep.success else EXIT_FAIL
    return EXIT_OK


def _unavailable(p) -> str:
    missing = p.missing()
    return f" (unavailable: needs {', '.join(missing)}; {p.install()})" if missing else ""


def _param_lines(p, indent: str) -> list[str]:
    """One line per parameter of the registered planner ``p``: ``--param NAME=DEFAULT``, its unit
    (``-``: a pure number) and its one-line description; cut to the terminal's width on a terminal."""
    try:
        docs = p.param_docs()
    except ImportError as e:  # a planner whose class needs its missing dependency to be imported at all
        return [f"{indent}(parameters unknown until {p.install()}: {_one_line(e)})"]
    if not docs:
        return [f"{indent}(no parameters)"]
    args = [f"--param {d.name}={json.dumps(d.default, default=str)}" for d in docs]
    w = max((len(a) for a in args if len(a) <= 40), default=40)  # longer ones (a dict) stick out
    wu = max(len(d.unit) for d in docs)
    cols = _terminal_columns(sys.stdout) if sys.stdout.isatty() else None
    out = []
    for a, d in zip(args, docs):
        ln = f"{indent}{a:<{w}}  {d.unit or '':<{wu}}  {d.description or '(no description)'}".rstrip()
        if cols is not None and len(ln) >= cols:
            ln = ln[:max(cols - 2, 1)] + "…"
        out.append(ln)
    return out


def cmd_planners(args) -> int:
    from .planners.registry import planner_info, preset

    if args.name is not None:
        p = preset(args.name)
        _out(f"{p.name}  {_one_line(p.summary) or '-'}")
        cls = p.cls if isinstance(p.cls, str) else f"{p.cls.__module__}:{p.cls.__qualname__}"
        _out(f"  class       {cls}")
        if p.preset:
            _out("  preset      " + ", ".join(f"{k}={json.dumps(v, default=str)}" for k, v in p.preset.items()))
        if p.requires:
            missing = p.missing()
            _out(f"  needs       {', '.join(p.requires)}: " +
                 (f"not installed (install with: {p.install()})" if missing else "installed"))
        _out("  parameters  (--param NAME=VALUE; units: s seconds, m metres, rad radians, - a pure number)")
        for ln in _param_lines(p, "    "):
            _out(ln)
        return EXIT_OK
    info = planner_info()
    w = max(len("NAME"), *(len(p.name) for p in info))
    _out(f"{'NAME':<{w}}  SUMMARY")
    for p in info:
        _out(f"{p.name:<{w}}  {_one_line(p.summary) or '-'}{_unavailable(p)}")
        if args.params:
            for ln in _param_lines(p, "    "):
                _out(ln)
    return EXIT_OK


def cmd_verify(args) -> int:
    from .result import check_result_matches
    from .verify import verify

    sc = _load_scenario(args.scenario)
    res = _load_result(args.result)
    check_result_matches(sc, res)
    sc = _margin_scenario(sc, res, args.epsilon)
    rep = verify(sc, res)
    if args.json:
        from .jsonio import to_jsonable

        _out(json.dumps(to_jsonable(rep.to_dict()), indent=1))
    else:
        for ln in rep.summary_lines():
            _out(ln)
    return EXIT_OK if rep.success else EXIT_FAIL


def cmd_smooth(args) -> int:
    from .result import Status, check_result_matches
    from .smooth import SmoothOptions, smooth
    from .verify import verify

    out = _check_output(args.output, stdout=True)
    _RUN["data_on_stdout"] = str(out) == STDIO
    sc = _load_scenario(args.scenario)
    res = _load_result(args.result)
    check_result_matches(sc, res)
    sc = _margin_scenario(sc, res, None, by="both")
    opts = dict(parse_param(p) for p in (args.param or []))
    if args.mode is not None:
        opts["mode"] = args.mode
    if args.time_limit is not None:
        if not args.time_limit > 0:
            raise CLIError("--time-limit must be > 0")
        opts["time_limit"] = args.time_limit
    sm = smooth(sc, res, SmoothOptions.from_dict(opts))
    _write_result(sm, out)
    info = sm.stats.get("smooth", {})
    if _RUN["verbosity"] >= 2:
        for g in info.get("groups", []):
            _info(f"group {','.join(g['robots'])}: IPOPT {g.get('ipopt_status', '-')}, "
                  f"{g.get('iterations', '-')} iterations, {g.get('time_s', 0.0):.3f} s, "
                  f"{'accepted' if g.get('accepted') else 'input kept: ' + str(g.get('reason', ''))}")
    rep = verify(sc, sm) if sm.status == Status.SOLVED else None
    kept = info.get("kept_input", True)
    line = f"{'input kept' if kept else 'smoothed'}: {sc.name} by {sm.planner} in {info.get('time_s', 0.0):.3f} s"
    if sm.status == Status.SOLVED:
        line += f", total path length {_total_length(res):.3f} -> {_total_length(sm):.3f} m, " \
                f"{'verified' if rep.success else 'NOT verified'}"
    if sm.message:
        line += f" ({_one_line(sm.message)})"
    _out(f"{line} -> {'(standard output)' if str(out) == STDIO else out}")
    return EXIT_OK if rep is not None and rep.success else EXIT_FAIL


def _margin_scenario(sc, res, override, by: str = "scenario"):
    """The scenario with the margin to judge ``res`` by: ``override`` (``--epsilon``) when given, else
    ``by="scenario"`` the scenario's (the problem the plan must solve: ``verify``), ``"plan"`` the epsilon
    the result was planned with (``metrics["epsilon"]``, from ``solve --epsilon``; ``simulate`` tests
    that plan's promise) or ``"both"`` the larger of the two (``smooth`` keeps the plan's margin, never
    less than the scenario's); a line on stderr (with ``--verbose``) when it differs from the scenario's."""
    from .result import planned_epsilon

    if override is not None:
        eps = override
    elif by == "scenario":
        eps = sc.epsilon
    else:
        eps = planned_epsilon(res, sc.epsilon)
        if by == "both":
            eps = max(eps, sc.epsilon)
    out = sc.with_epsilon(eps)
    if out.epsilon != sc.epsilon:
        _info(f"epsilon {out.epsilon:g} m ({'--epsilon' if override is not None else 'planned, from the result'}; "
              f"the scenario says {sc.epsilon:g} m)")
    return out


def cmd_simulate(args) -> int:
    from .result import Status, check_result_matches
    from .simulate import Disturbance, SimOptions, find_max_disturbance, runs_document, save_runs, simulate

    out = _check_output(args.output, stdout=True)
    _RUN["data_on_stdout"] = str(out) == STDIO
    if args.disturbance is None and not args.find_max:
        raise CLIError("give --disturbance D (metres) or --find-max")
    sc = _load_scenario(args.scenario)
    res = _load_result(args.result)
    check_result_matches(sc, res)
    if res.status != Status.SOLVED:
        raise CLIError(f"result: status is {res.status.value!r}, not 'solved': there is no plan to execute")
    sc = _margin_scenario(sc, res, args.epsilon, by="plan")
    extra = dict(parse_param(p) for p in (args.param or []))
    known = {"kx", "ky", "ktheta", "kp", "settle"}
    for k in extra:
        if k not in known:
            raise CLIError(f"--param {k}: unknown (known: {', '.join(sorted(known))})")
    opt = SimOptions(runs=args.runs, seed=args.seed, substeps=args.substeps, keep_trajectories=args.keep_trajectories,
                     confidence=args.confidence, **extra)
    fixed = {k: v for k, v in (("position", args.position_error), ("speed", args.speed_noise),
                               ("turn", args.turn_noise), ("jitter", args.start_jitter)) if v is not None}
    fm = None
    if args.find_max:
        lo, hi = args.bracket
        fm = find_max_disturbance(sc, res, opt, fixed=fixed, tau=args.tau, target=args.target, bracket=(lo, hi),
                                  tol=args.tol, per_round=args.per_round)
    d = args.disturbance if args.disturbance is not None else fm["max_disturbance"]
    dist = Disturbance.scaled(d, tau=args.tau, **fixed)
    runs = simulate(sc, res, dist, opt)
    runs.find_max = fm
    name = "-" if str(args.result) == STDIO else str(args.result)
    doc = runs_document(runs, sc, res, result_name=name)
    if str(out) == STDIO:
        sys.stdout.write(json.dumps(doc) + "\n")
        sys.stdout.flush()
    else:
        save_runs(doc, out)
    s = runs.summary
    ok, cf = s["success"], s["collision_free"]
    te = s["tracking_error"]
    line = (f"simulated: {sc.name} by {res.planner}, {opt.runs} runs at disturbance {d:g} m: success "
            f"{ok['p']:.3f} [{ok['ci'][0]:.3f}, {ok['ci'][1]:.3f}], collision-free {cf['p']:.3f}, margin "
            f"{sc.epsilon:g} m kept {s['margin_kept']['p']:.3f}, tracking error p95 {te.get('p95', 0.0):.3g} m, "
            f"max {s['max_tracking_error'].get('max', 0.0):.3g} m")
    if fm is not None:
        q = "at least " if fm["at_least"] else ""
        why = " (fails already at the bracket's low end)" if fm["fails_at_lo"] else ""
        _out(f"largest disturbance with >= {100 * fm['target']:g} % collision-free runs: {q}"
             f"{fm['max_disturbance']:.4g} m{why} ({len(fm['probes'])} probes of {opt.runs} runs)")
    _out(f"{line} -> {'(standard output)' if str(out) == STDIO else out}")
    return EXIT_OK


def cmd_validate(args) -> int:
    from .feasibility import scenario_warnings

    sc = _load_scenario(args.scenario)
    _out(f"ok: {_scenario_line(sc)}")
    for w in scenario_warnings(sc):
        _warn(w)
    return EXIT_OK


def cmd_scenario_make(args) -> int:
    from . import envs
    from .scenario import save_scenario, scenario_to_dict

    if args.env not in envs.ALL_ENV_NAMES:
        raise CLIError(f"--env: unknown environment {args.env!r} (known: {', '.join(envs.ALL_ENV_NAMES)})")
    if args.robots is not None and args.robots < 1:
        raise CLIError("--robots must be >= 1")
    out = _check_output(args.output) if args.output and args.output != STDIO else None
    opts = dict(parse_param(p) for p in (args.option or []))
    if args.query:
        sc = envs.make_query(args.env, args.seed, **opts)
    else:
        sc = envs.make_env(args.env, args.robots, args.seed, **opts)
    if args.name:
        from dataclasses import replace

        sc = replace(sc, name=args.name)
    if out is None:
        from .jsonio import to_jsonable

        _out(json.dumps(to_jsonable(scenario_to_dict(sc)), indent=1))
    else:
        save_scenario(sc, out)
        _out(f"wrote {out}: {_scenario_line(sc)}")
    return EXIT_OK


def _no_action(args) -> int:
    raise CLIError("scenario: give an action, make or show (see `stlplan scenario --help`)")


def cmd_scenario_show(args) -> int:
    import numpy as np

    from .errors import ScenarioError
    from .scenario import check_semantics

    sc = _load_scenario(args.scenario, semantic=False)
    x0, y0, x1, y1 = sc.bounds
    _out(f"scenario {sc.name}")
    _out(f"  bounds     [{x0:g}, {y0:g}] x [{x1:g}, {y1:g}]  ({x1 - x0:g} m x {y1 - y0:g} m)")
    _out(f"  dt {sc.dt:g} s, horizon {sc.horizon:g} s, goal_radius {sc.goal_radius:g} m, epsilon {sc.epsilon:g} m")
    kinds = {}
    for o in sc.obstacles:
        kinds[o.type] = kinds.get(o.type, 0) + 1
    ob = ", ".join(f"{v} {k}" for k, v in sorted(kinds.items())) or "none"
    _out(f"  obstacles  {len(sc.obstacles)} ({ob})")
    if sc.dynamic_obstacles:
        for i, d in enumerate(sc.dynamic_obstacles):
            _out(f"  moving[{i}]  {d.shape.type}, {len(d.times)} waypoints, t in [{d.times[0]:g}, {d.times[-1]:g}] s")
    _out(f"  spec       {sc.spec if sc.spec is not None else '(default mission: safety and reachability)'}")
    from .stl.formula import quote_string

    shown = {r.name: r.name if r.name.isprintable() else quote_string(r.name) for r in sc.robots}  # one row each
    w = max(5, *(_width(n) for n in shown.values()))
    _out(f"  {'robot':<{w}}  {'shape':<9} {'start':<22} {'goal':<16} {'dist[m]':>7}  dynamics")
    for r in sc.robots:
        st = f"({r.start[0]:.2f}, {r.start[1]:.2f}, {r.start[2]:.2f})"
        go = f"({r.goal[0]:.2f}, {r.goal[1]:.2f})"
        dist = float(np.linalg.norm(r.goal_xy - r.start_xy))
        dyn = r.dynamics.model + f" v_max={r.dynamics.v_max:g}"
        if r.start_time:
            dyn += f", start_time={r.start_time:g}"
        _out(f"  {_pad(shown[r.name], w)}  {r.shape + ' ' + format(r.size, 'g'):<9} {st:<22} {go:<16} {dist:7.2f}  {dyn}")
    try:
        check_semantics(sc)
        _out("  checks     ok")
    except ScenarioError as e:
        _out(f"  checks     FAILED: {_one_line(e)}")
    return EXIT_OK


def cmd_plot(args) -> int:
    from .plot import save_plan

    sc = _load_scenario(args.scenario, semantic=False)
    res = _load_result(args.result) if args.result else None
    out = _check_output(args.output, (".png", ".pdf", ".svg", ".jpg", ".jpeg"))
    if res is not None:
        from .result import check_result_matches

        check_result_matches(sc, res)
    _warnings_to_stderr(save_plan, sc, res, out, dpi=args.dpi, footprints=not args.no_footprints,
                        footprint_every=args.footprint_every)
    _out(f"wrote {out}")
    return EXIT_OK


def cmd_animate(args) -> int:
    from .animate import ANIMATION_FORMATS, animate_plan

    if not args.fps > 0:
        raise CLIError("--fps must be > 0")
    if not args.speed > 0:
        raise CLIError("--speed must be > 0")
    if args.max_frames < 2:
        raise CLIError("--max-frames must be >= 2")
    for flag, v in (("--dpi", args.dpi), ("--width", args.width)):
        if not v > 0:
            raise CLIError(f"{flag} must be > 0")
    if args.colors is not None and not 2 <= args.colors <= 255:
        raise CLIError("--colors must be from 2 to 255")
    sc = _load_scenario(args.scenario, semantic=False)
    res = _load_result(args.result)
    out = _check_output(args.output, ANIMATION_FORMATS)
    from .result import check_result_matches

    check_result_matches(sc, res)
    info = _warnings_to_stderr(animate_plan, sc, res, out, fps=args.fps, speed=args.speed,
                               max_frames=args.max_frames, dpi=args.dpi, width=args.width, colors=args.colors)
    _out(f"wrote {out}: {info['frames']} frames, {info['frame_ms']} ms each, "
         f"{info['sim_duration_s']:.1f} s of plan, {info['bytes'] / 1000:.0f} kB")
    return EXIT_OK


def cmd_view(args) -> int:
    from .view import write_html

    out = _check_output(args.output, (".html", ".htm"))
    if args.max_runs < 0:
        raise CLIError("--max-runs must be >= 0")
    if args.label is not None and len(args.label) != len(args.result):
        raise CLIError(f"--label: give one per RESULT ({len(args.result)}), got {len(args.label)}")
    if sum(str(r) == STDIO for r in args.result) > 1:
        raise CLIError("result: standard input ('-') can be read once; give files")
    sc = _load_scenario(args.scenario, semantic=False)
    results = []
    for r in args.result:  # files stay names (named in errors, matched with the runs' "result")
        results.append(_load_result(r) if str(r) == STDIO else r)
    info = _warnings_to_stderr(write_html, sc, results, out, runs=args.runs or None, labels=args.label,
                               verify=args.verify, max_runs=args.max_runs)
    runs = f", {info['runs']} executed run{'s' * (info['runs'] != 1)}" if args.runs else ""
    _out(f"wrote {out}: {info['results']} result{'s' * (info['results'] != 1)}, {info['robots']} "
         f"robot{'s' * (info['robots'] != 1)}{runs}, {info['bytes'] / 1000:.0f} kB")
    return EXIT_OK


def cmd_demo(args) -> int:
    from .demo import run_demo

    return run_demo(out=args.out, planner=args.planner, seed=args.seed, time_limit=args.time_limit,
                    gif=not args.no_gif)


# --------------------------------------------------------------------------- parser
class _Fmt(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog):
        super().__init__(prog, max_help_position=30)


def _sub(subs, name, func, help_, description, epilog, parents):
    p = subs.add_parser(name, help=help_, description=description, epilog=epilog, formatter_class=_Fmt,
                        parents=parents)
    p.set_defaults(func=func)
    return p


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the traceback of an unexpected error")
    loud = common.add_mutually_exclusive_group()
    loud.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                      help="print nothing but the result lines (no progress, no notices)")
    loud.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                      help="also print details on stderr (inputs, kernels, start-up, counters)")

    ap = argparse.ArgumentParser(
        prog=PROG, formatter_class=_Fmt,
        description="Multi-robot trajectory planning under Signal Temporal Logic with unicycle kinodynamics.",
        epilog="""examples:
  stlplan demo                                   the paper's indoor lab, solved, verified, plotted
  stlplan planners                               list the registered planners
  stlplan scenario make --env forest --robots 12 --seed 3 -o s.json
  stlplan solve s.json --planner stlcbot --time-limit 30 -o r.json
  stlplan verify s.json r.json
  stlplan plot s.json r.json -o plan.png
  stlplan animate s.json r.json -o run.gif --fps 10 --speed 2
  stlplan view s.json r.json -o plan.html
  stlplan solve s.json -p stlcbot -o - | stlplan verify s.json -

conventions: `-` is standard input as SCENARIO or RESULT and standard output as `-o -`; every command
takes -q/--quiet (result lines only) and -v/--verbose (details on stderr); a solve on a terminal shows
its progress after a second.
exit codes: 0 ok, 1 not solved / not verified, 2 bad input (one line on stderr), 3 internal error""")
    from . import __version__

    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    ap.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    loud = ap.add_mutually_exclusive_group()
    loud.add_argument("-q", "--quiet", action="store_true", help="print nothing but the result lines")
    loud.add_argument("-v", "--verbose", action="store_true", help="also print details on stderr")
    subs = ap.add_subparsers(dest="command", metavar="COMMAND")
    par = [common]

    p = _sub(subs, "solve", cmd_solve, "plan for a scenario and write the result",
             "Load SCENARIO, plan with a registered planner and write the result (stlplan.result/1 JSON).\n"
             "A result is written for every outcome (solved, failed, timeout, error).",
             """examples:
  stlplan solve s.json --planner stlcbot -o r.json
  stlplan solve s.json --planner cbot --seed 3 --time-limit 10 --param window.scale=0.8 -o r.json
  stlplan solve s.json --planner rrt -o r.json --verify
  stlplan solve - --planner cbot -o - < s.json > r.json   (standard input and output; summary on stderr)

--param values are JSON (0.3, 10, true, null, "text"); anything else is taken as a string.
exit codes: 0 solved (and verified with --verify), 1 not solved, 2 bad input""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (.json, .yaml; - for standard input)")
    p.add_argument("--planner", "-p", required=True, metavar="NAME", help="planner name (see `stlplan planners`)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--time-limit", type=float, default=60.0, metavar="S",
                   help="wall-clock limit in seconds (default 60)")
    p.add_argument("--param", action="append", metavar="KEY=VALUE", help="planner parameter (repeatable)")
    p.add_argument("--verify", action="store_true", help="also run the independent verifier on a solved plan")
    p.add_argument("--smooth", action="store_true",
                   help="smooth the plan (planner NAME+smooth; stage options as --param smooth.KEY=VALUE)")
    p.add_argument("--epsilon", type=float, default=None, metavar="E",
                   help="plan with margin E m instead of the scenario's epsilon (recorded in metrics.epsilon)")
    p.add_argument("-o", "--output", required=True, metavar="RESULT",
                   help="result file to write (JSON; - for standard output)")

    p = _sub(subs, "planners", cmd_planners, "list the registered planners",
             "List every registered planner with a one-line summary.",
             """examples:
  stlplan planners
  stlplan planners --params      also list each planner's parameters: default, unit, meaning
  stlplan planners cbot          one planner: class, preset, dependencies, parameters""", par)
    p.add_argument("name", metavar="NAME", nargs="?", help="show this planner only, with its parameters")
    p.add_argument("--params", action="store_true",
                   help="list each planner's parameters with their defaults, units and meanings")

    p = _sub(subs, "verify", cmd_verify, "check a result independently",
             "Check RESULT against SCENARIO from the raw trajectories alone: safety (bounds, obstacles,\n"
             "other robots, between samples too), reaching the goals by the horizon, unicycle\n"
             "kinodynamics, and the scenario's STL spec.",
             """examples:
  stlplan verify s.json r.json
  stlplan verify s.json r.json --json > report.json

exit codes: 0 verified success, 1 a check failed, 2 unreadable input""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")
    p.add_argument("result", metavar="RESULT", help="result file (- for standard input)")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")
    p.add_argument("--epsilon", type=float, default=None, metavar="E",
                   help="judge with margin E m instead of the scenario's epsilon")

    p = _sub(subs, "smooth", cmd_smooth, "smooth a result (CasADi, IPOPT) and write it",
             "Smooth RESULT for SCENARIO: unicycle trajectories under each robot's limits, shorter and\n"
             "smoother (or, with --mode robustness, with a wider clearance margin), verified; when the\n"
             "stage cannot do better, the input is written unchanged and the line says why.",
             """examples:
  stlplan smooth s.json r.json -o r_smooth.json
  stlplan smooth s.json r.json -o r_robust.json --mode robustness --param length_increase=0.03
  stlplan solve s.json --planner stlcbot --smooth -o r.json     (the same, after the solve)

--param sets an option of stlplan.smooth.SmoothOptions (w_length, w_alpha, trust, max_iter, ...).
exit codes: 0 the written result is verified (smoothed, or the input kept), 1 not solved or not verified,
2 bad input""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")
    p.add_argument("result", metavar="RESULT", help="result file (- for standard input)")
    p.add_argument("-o", "--output", required=True, metavar="SMOOTHED",
                   help="result file to write (JSON; - for standard output)")
    p.add_argument("--mode", choices=("length", "robustness"), default=None,
                   help="length (default): shortest and smoothest, no less robust; robustness: widest margin")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="seconds for the stage (default 60)")
    p.add_argument("--param", action="append", metavar="KEY=VALUE", help="stage option (repeatable)")

    p = _sub(subs, "simulate", cmd_simulate, "execute a plan many times under disturbances (Monte Carlo)",
             "Execute RESULT's plan --runs times: every robot tracks its trajectory (unicycles: Kanayama et al.\n"
             "1990; single integrators: proportional) at dt/--substeps within its bounds, under bounded noise\n"
             "on the commanded speed and turn rate, a position-estimate error and a start-time jitter, all set\n"
             "by one bound D (metres: D m, D m/s, D rad/s, D s; each can be set apart). Writes the runs\n"
             "(stlplan.simruns/1, docs/SIMULATE.md): per run the clearances, collision, margin, goals,\n"
             "robustness; over runs the success probability with a Wilson interval and the tracking error.",
             """examples:
  stlplan simulate s.json r.json --runs 200 --disturbance 0.05 --seed 0 -o runs.json
  stlplan simulate s.json r.json --find-max -o runs.json     largest D with >= 99 % collision-free runs
  stlplan simulate s.json r.json --disturbance 0.1 --start-jitter 0 --param kx=3 -o runs.json

The margin judged is the plan's (metrics.epsilon from `solve --epsilon`), else the scenario's; --epsilon
overrides it. exit codes: 0 written, 2 bad input""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")
    p.add_argument("result", metavar="RESULT", help="solved result file (- for standard input)")
    p.add_argument("-o", "--output", required=True, metavar="RUNS", help="runs file to write (JSON; - for standard output)")
    p.add_argument("--runs", type=int, default=200, metavar="N", help="Monte-Carlo runs (default 200)")
    p.add_argument("--disturbance", type=float, default=None, metavar="D",
                   help="disturbance bound in metres; scales the four bounds below (1 m/s, 1 rad/s, 1 s per m)")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance draws (default 0)")
    p.add_argument("--position-error", type=float, default=None, metavar="M", help="position-estimate error bound, m (default D)")
    p.add_argument("--speed-noise", type=float, default=None, metavar="V", help="speed-command noise bound, m/s (default D)")
    p.add_argument("--turn-noise", type=float, default=None, metavar="W", help="turn-rate noise bound, rad/s (default D)")
    p.add_argument("--start-jitter", type=float, default=None, metavar="S", help="start-time jitter bound, s (default D)")
    p.add_argument("--tau", type=float, default=0.5, metavar="S", help="knot spacing of the noises, s (default 0.5)")
    p.add_argument("--substeps", type=int, default=5, metavar="K", help="fine steps per dt (default 5)")
    p.add_argument("--keep-trajectories", type=int, default=20, metavar="K",
                   help="runs that carry their executed positions, at dt (default 20)")
    p.add_argument("--confidence", type=float, default=0.95, help="Wilson interval level (default 0.95)")
    p.add_argument("--epsilon", type=float, default=None, metavar="E", help="margin to judge, m (default: the plan's)")
    p.add_argument("--find-max", action="store_true",
                   help="bisect for the largest D with >= --target collision-free runs (each probe: --runs runs)")
    p.add_argument("--target", type=float, default=0.99, help="collision-free fraction for --find-max (default 0.99)")
    p.add_argument("--bracket", type=float, nargs=2, default=(0.0, 1.0), metavar=("LO", "HI"),
                   help="--find-max search interval, m (default 0 1)")
    p.add_argument("--tol", type=float, default=0.005, metavar="M", help="--find-max tolerance, m (default 0.005)")
    p.add_argument("--per-round", type=int, default=1, metavar="K",
                   help="--find-max probes per round, run in one loop (default 1: bisection; 7: eightfold a round)")
    p.add_argument("--param", action="append", metavar="KEY=VALUE",
                   help="controller option: kx (1/s), ky (1/m^2), ktheta (1/m), kp (1/s), settle (s)")

    p = _sub(subs, "validate", cmd_validate, "check a scenario file",
             "Load SCENARIO with every field and geometric check; print `ok: NAME (N robots, M obstacles)`.",
             """examples:
  stlplan validate s.json

exit codes: 0 valid, 2 invalid (the reason names the field, e.g. robots[2].size: must be > 0)""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")

    p = _sub(subs, "scenario", _no_action, "make or show scenarios",
             "Make benchmark scenarios (stlplan.envs) or summarize a scenario file.",
             """examples:
  stlplan scenario make --env forest --robots 12 --seed 3 -o s.json
  stlplan scenario make --env bugtrap --query --seed 1 -o q.json
  stlplan scenario show s.json""", par)
    ss = p.add_subparsers(dest="scenario_command", metavar="ACTION")
    q = _sub(ss, "make", cmd_scenario_make, "generate a scenario from a named environment",
             "Generate a scenario from one of stlplan.envs' environments (empty, cross-hall, forest,\n"
             "bugtrap, and the tight-coordination families alcove, corridor-swap, dense, crossing)\n"
             "and write it as JSON (to stdout without -o).",
             """examples:
  stlplan scenario make --env forest --robots 12 --seed 3 -o s.json
  stlplan scenario make --env cross-hall --robots 4 -o hall4.json
  stlplan scenario make --env bugtrap --query --seed 1 -o q.json    (single-robot query)
  stlplan scenario make --env forest --robots 4 --option epsilon=0.05 -o f4.json
  stlplan scenario make --env alcove --robots 3 --seed 2 --option pockets=2 -o alcove3.json""", par)
    q.add_argument("--env", required=True, metavar="NAME", help="environment name")
    q.add_argument("--robots", "-n", type=int, default=1, metavar="N", help="number of robots (default 1)")
    q.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    q.add_argument("--query", action="store_true", help="a single-robot query of the environment")
    q.add_argument("--option", action="append", metavar="KEY=VALUE",
                   help="environment option (repeatable; JSON values, e.g. density=0.05)")
    q.add_argument("--name", help="override the scenario name")
    q.add_argument("-o", "--output", metavar="FILE", help="scenario file to write (default or -: print JSON)")
    q = _sub(ss, "show", cmd_scenario_show, "summarize a scenario file",
             "Print a short summary: bounds, settings, obstacles, robots, and the result of the checks.",
             """examples:
  stlplan scenario show s.json
  stlplan scenario make --env forest -n 4 | stlplan scenario show -""", par)
    q.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")

    p = _sub(subs, "plot", cmd_plot, "draw a scenario and (optionally) a plan",
             "Draw bounds, obstacles (moving ones with their dashed paths), the spec's regions (avoid, stay,\n"
             "visit, with robots and time windows in the legend), goals (stars and goal squares), starts\n"
             "(circles) and, given RESULT, each robot's path and footprints in its colour, fainter earlier.",
             """examples:
  stlplan plot s.json -o world.png
  stlplan plot s.json r.json -o plan.png
  stlplan plot s.json r.json -o plan.pdf --footprint-every 2""", par)
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument("result", metavar="RESULT", nargs="?")
    p.add_argument("-o", "--output", required=True, metavar="FIG", help="figure to write (.png, .pdf, .svg, .jpg)")
    p.add_argument("--dpi", type=int, default=120, help="resolution (default 120)")
    p.add_argument("--footprint-every", type=float, metavar="S", help="seconds between footprints (default ~1-2)")
    p.add_argument("--no-footprints", action="store_true", help="do not draw footprints")

    p = _sub(subs, "animate", cmd_animate, "write a GIF (or MP4) of a plan",
             "Write a GIF of the plan, or an MP4 when FILE ends with .mp4 (needs ffmpeg on PATH): the spec's\n"
             "regions (outlined while their windows are open), starts and goals, a legend of the robot names,\n"
             "footprints moving with their trails in each robot's colour (as in plot), moving obstacles, a time\n"
             "stamp. At most --max-frames frames (spaced out in time on long plans); the GIF has one palette\n"
             "of --colors entries and stores each frame as its change from the last (a 4-robot, 34 s plan at\n"
             "the defaults: about 0.3 MB).",
             """examples:
  stlplan animate s.json r.json -o run.gif
  stlplan animate s.json r.json -o run.gif --fps 15 --speed 2
  stlplan animate s.json r.json -o small.gif --fps 5 --dpi 60
  stlplan animate s.json r.json -o run.mp4 --dpi 120""", par)
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument("result", metavar="RESULT")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="animation to write (.gif, or .mp4 with ffmpeg)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    p.add_argument("--speed", type=float, default=1.0, help="plan seconds per second of animation (default 1)")
    p.add_argument("--max-frames", type=int, default=300, metavar="N", help="most frames (default 300)")
    p.add_argument("--dpi", type=float, default=80, help="resolution, dots per inch (default 80: 480 pixels wide)")
    p.add_argument("--width", type=float, default=6.0, metavar="IN", help="width in inches (default 6)")
    p.add_argument("--colors", type=int, metavar="N",
                   help="GIF palette size, 2-255 (default 64, 128 beyond 10 robots)")

    p = _sub(subs, "view", cmd_view, "write an interactive HTML viewer of plans",
             "Write one self-contained HTML file (works offline: no network, script and styles inline) to look\n"
             "at plans of SCENARIO: a time slider with play/pause and speed; per RESULT a map (obstacles, moving\n"
             "obstacles, the spec's regions, footprints, names and trails) and, below it, each robot's speed and\n"
             "turn rate, the pairwise minimum clearance and the mission's safety robustness over time; hover a\n"
             "robot for its state and clearance. Several RESULTs sit side by side on one slider; --runs draws\n"
             "executed runs of `stlplan simulate` as faint trails around the plan.",
             """examples:
  stlplan view s.json r.json -o plan.html
  stlplan view s.json r.json r_smooth.json --label stlcbot --label smoothed -o compare.html
  stlplan view s.json r.json --runs runs.json -o runs.html
  stlplan view s.json r.json --verify -o plan.html      (also show the verifier's verdict)

exit codes: 0 written, 2 bad input (e.g. a result that is not solved: one line naming the file)""", par)
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (- for standard input)")
    p.add_argument("result", metavar="RESULT", nargs="+", help="solved result file(s), one panel each")
    p.add_argument("-o", "--output", required=True, metavar="HTML", help="HTML file to write (.html)")
    p.add_argument("--runs", action="append", metavar="RUNS", help="executed runs (stlplan.simruns/1 JSON; repeatable)")
    p.add_argument("--label", action="append", metavar="TEXT", help="panel title, one per RESULT (repeatable)")
    p.add_argument("--max-runs", type=int, default=50, metavar="N", help="most executed runs drawn per result (default 50)")
    p.add_argument("--verify", action="store_true", help="also run the verifier on each plan and show its verdict")

    from .cli_bench import add_bench_parser

    add_bench_parser(subs, _sub, par, _no_action)

    p = _sub(subs, "demo", cmd_demo, "the paper's indoor lab, end to end",
             "Solve the paper's indoor-lab scenario (3 robots, 6 obstacles), verify the plan, print a table\n"
             "compared with the paper (11.503 m in total, 42 ms), and write scenario.json, result.json,\n"
             "plan.png and run.gif to --out.",
             """examples:
  stlplan demo
  stlplan demo --out /tmp/demo --planner cbot --seed 1""", par)
    p.add_argument("--out", default="demo", metavar="DIR", help="output folder (default ./demo)")
    p.add_argument("--planner", default=None, metavar="NAME",
                   help="planner (default stlcbot, or the best registered one when it is missing)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--time-limit", type=float, default=60.0, metavar="S", help="planning time limit (default 60)")
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    return ap


# --------------------------------------------------------------------------- entry point
def _quiet_stdout() -> None:
    """Point file descriptor 1 at /dev/null, so that the interpreter's last flush of a closed pipe
    stays silent."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError, AttributeError):  # no real stdout (captured in a test): nothing to flush
        pass


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (the console script exits with it).

    A closed standard output (``stlplan scenario show s.json | head -1``) ends the command quietly,
    exit code 0: the reader has what it wanted."""
    _RUN.update(verbosity=1, data_on_stdout=False, stdin=None, stdin_text=None)
    try:
        return _main(argv)
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_OK


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, or a usage error (argparse printed it)
        return int(e.code) if isinstance(e.code, int) else (0 if e.code is None else EXIT_INPUT)
    debug = bool(getattr(args, "debug", False))
    if getattr(args, "quiet", False) and getattr(args, "verbose", False):
        print(f"{PROG}: error: give --quiet or --verbose, not both", file=sys.stderr)
        return EXIT_INPUT
    _RUN["verbosity"] = 0 if getattr(args, "quiet", False) else 2 if getattr(args, "verbose", False) else 1
    func = getattr(args, "func", None)
    if func is None:
        if args.command == "scenario":
            print(f"{PROG} scenario: give an action: make or show (see `stlplan scenario --help`)", file=sys.stderr)
        elif args.command == "bench":
            print(f"{PROG} bench: give an action: run or report (see `stlplan bench --help`)", file=sys.stderr)
        else:
            parser.print_help(sys.stderr)
        return EXIT_INPUT

    from .errors import StlplanError

    try:
        return int(func(args))
    except (CLIError, StlplanError) as e:
        if debug:
            import traceback

            traceback.print_exc()
        print(f"{PROG}: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # the reader of standard output went away: main() ends quietly
        raise
    except OSError as e:
        if debug:
            import traceback

            traceback.print_exc()
        print(f"{PROG}: error: {_one_line(_os_message(e))}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug: one line, the traceback only with --debug
        if debug:
            import traceback

            traceback.print_exc()
        hint = "" if debug else " (run with --debug for the traceback)"
        print(f"{PROG}: internal error: {type(e).__name__}: {_one_line(e)}{hint}", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
