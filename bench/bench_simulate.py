"""Execution under disturbance (issue 23): does a plan made with margin epsilon survive tracking errors?

Stages (each resumable; results appended as JSON lines, finished items skipped):

``plan``
    For each environment (``stlplan.envs.make_env``), team size, seed, planned epsilon and base
    planner (``stlcbot``, ``ppcbot``), the scenario with that epsilon (``Scenario.with_epsilon``, as
    ``stlplan solve --epsilon``) is solved (``--time-limit``, default 60 s) and the plan cached under
    ``DATA/plans/``; the ``+smooth`` variant is :func:`stlplan.smooth.smooth` of that cached plan
    (what ``NAME+smooth`` does after the same solve), cached too. A rerun does not replan.
``sim``
    Every verified plan is executed ``--runs`` times (:func:`stlplan.simulate.simulate`, seed 0,
    default options) and the largest disturbance bound with >= 99 %
    collision-free runs is bisected (:func:`stlplan.simulate.find_max_disturbance`, bracket
    [0, 0.4] m, tolerance 0.01 m, 7 probes a round: two rounds, ``--runs`` runs per probe; the first
    round's probes, 0 to 0.4 m in steps of 0.05 m, are the curve); one line per plan in
    ``DATA/sim.jsonl``.
``report``
    The figure (success and collision-free probability against the bound, per planner and planned
    epsilon, pooled over maps, sizes and seeds) and the markdown table (largest tolerated bound per
    plan against planned epsilon and measured robustness).
``timing``
    The target: ``simulate`` of 200 runs of a 12-robot plan over 60 s, in at most 10 s.

Usage::

    nice python bench/bench_simulate.py plan --sizes 4 --seeds 0-2
    nice python bench/bench_simulate.py sim --sizes 4 --seeds 0-2
    python bench/bench_simulate.py report
    nice python bench/bench_simulate.py timing
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "bench" / "data" / "simulate"
ENVS = ["empty", "cross-hall", "forest", "bugtrap"]
BASE = ["stlcbot", "ppcbot"]
EPS = [0.0, 0.05, 0.1]


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def _key(env, n, seed, planner, eps) -> str:
    return f"{env}-n{n}-s{seed}-{planner}-e{eps:g}"


def _scenario(env, n, seed, eps):
    from stlplan.envs import make_env

    return make_env(env, n, seed).with_epsilon(eps)


def _items(args):
    for seed in args.seeds:  # seed-major: a partial sweep covers every configuration
        for n in args.sizes:
            for env in args.envs:
                for eps in args.eps:
                    for base in args.planners:
                        yield env, n, seed, base, eps


def stage_plan(args) -> None:
    from stlplan.planners import make_planner
    from stlplan.result import Status, load_result, save_result
    from stlplan.smooth import smooth

    (DATA / "plans").mkdir(parents=True, exist_ok=True)
    for env, n, seed, base, eps in _items(args):
        sc = _scenario(env, n, seed, eps)
        p = DATA / "plans" / f"{_key(env, n, seed, base, eps)}.json"
        if p.exists():
            res = load_result(p)
        else:
            t0 = time.perf_counter()
            res = make_planner(base).solve(sc, seed=seed, time_limit=args.time_limit)
            save_result(res, p)
            print(f"{p.name}: {res.status.value} in {time.perf_counter() - t0:.1f} s", flush=True)
        ps = DATA / "plans" / f"{_key(env, n, seed, base + '+smooth', eps)}.json"
        if not ps.exists() and res.status == Status.SOLVED:
            t0 = time.perf_counter()
            sm = smooth(sc, res)
            sm.planner = base + "+smooth"
            save_result(sm, ps)
            print(f"{ps.name}: {sm.status.value} in {time.perf_counter() - t0:.1f} s "
                  f"({'input kept' if sm.stats.get('smooth', {}).get('kept_input', True) else 'smoothed'})",
                  flush=True)


def _done(path: Path) -> set[str]:
    if not path.exists():
        return set()
    return {json.loads(ln)["key"] for ln in path.read_text().splitlines() if ln.strip()}


def stage_sim(args) -> None:
    from stlplan.result import Status, load_result
    from stlplan.simulate import Disturbance, SimOptions, find_max_disturbance, simulate_many
    from stlplan.verify import verify

    out = DATA / "sim.jsonl"
    done = _done(out)
    opt = SimOptions(runs=args.runs, seed=0, keep_trajectories=0)
    for env, n, seed, base, eps in _items(args):
        for planner in (base, base + "+smooth"):
            key = _key(env, n, seed, planner, eps)
            p = DATA / "plans" / f"{key}.json"
            if key in done or not p.exists():
                continue
            sc = _scenario(env, n, seed, eps)
            res = load_result(p)
            rec = {"key": key, "env": env, "n": n, "seed": seed, "planner": planner, "epsilon": eps,
                   "status": res.status.value}
            if res.status == Status.SOLVED:
                rep = verify(sc, res)
                mc = rep.min_clearance
                rec.update(verified=bool(rep.success), robustness=res.metrics.get("robustness"),
                           clear_robots=mc.get("robots"), clear_obstacles=mc.get("obstacles"),
                           kept_input=res.stats.get("smooth", {}).get("kept_input") if "+smooth" in planner else None)
                if rep.success:
                    t0 = time.perf_counter()
                    # the first round's 9 probes (0, 0.05, ..., 0.4 m) are the curve; the second refines
                    fm = find_max_disturbance(sc, res, opt, bracket=(0.0, 0.4), tol=0.01, per_round=7)
                    curve = fm["levels"][:9]
                    rec.update(curve=curve, max_disturbance=fm["max_disturbance"], at_least=fm["at_least"],
                               fails_at_lo=fm["fails_at_lo"], probes=fm["probes"], sim_s=time.perf_counter() - t0)
            with out.open("a") as f:
                f.write(json.dumps(rec) + "\n")
            print(f"{key}: {rec.get('max_disturbance', '-')} ({rec.get('sim_s', 0):.0f} s)", flush=True)


def _load_sim():
    """The records of ``sim.jsonl``, the first of each key (two workers may both have run one)."""
    p = DATA / "sim.jsonl"
    out, seen = [], set()
    for ln in (p.read_text().splitlines() if p.exists() else []):
        if ln.strip():
            r = json.loads(ln)
            if r["key"] not in seen:
                seen.add(r["key"])
                out.append(r)
    return out


def stage_report(args) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = [r for r in _load_sim() if r.get("curve")]
    allrecs = _load_sim()
    planners = [p for p in ("stlcbot", "stlcbot+smooth", "ppcbot", "ppcbot+smooth") if any(r["planner"] == p for r in recs)]
    fig, axes = plt.subplots(1, len(planners), figsize=(3.2 * len(planners), 3.3), sharey=True, squeeze=False)
    colors = {0.0: "tab:red", 0.05: "tab:orange", 0.1: "tab:green"}
    for ax, pl in zip(axes[0], planners):
        for eps in EPS:
            rs = [r for r in recs if r["planner"] == pl and r["epsilon"] == eps]
            if not rs:
                continue
            d = [c["d"] for c in rs[0]["curve"]]
            cf = np.mean([[c["collision_free"] for c in r["curve"]] for r in rs], axis=0)
            su = np.mean([[c["success"] for c in r["curve"]] for r in rs], axis=0)
            ax.plot(d, cf, "-o", ms=3, color=colors[eps], label=f"eps {eps:g} (n={len(rs)})")
            ax.plot(d, su, ":", color=colors[eps])
            ax.axvline(eps, color=colors[eps], lw=0.6, alpha=0.5)
        ax.set_title(pl, fontsize=9)
        ax.set_xlabel("disturbance bound D [m]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("P(no collision) solid, P(success) dotted")
    envs = sorted({r["env"] for r in recs})
    sizes = sorted({r["n"] for r in recs})
    seeds = sorted({r["seed"] for r in recs})
    fig.suptitle(f"{', '.join(envs)}; {', '.join(map(str, sizes))} robots; seeds {', '.join(map(str, seeds))}; "
                 f"200 runs a point; vertical lines: planned epsilon", fontsize=8)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(ROOT / "bench" / "simulate.png", dpi=110)
    # table: per planner and epsilon, the largest tolerated bound (median, range) and the plan's margins
    lines = ["| planner | planned eps [m] | plans (verified / made) | max tolerated D [m]: median (min-max) | "
             "plan robustness [m]: median | plan clearance to robots / 2, obstacles [m]: median | "
             "P(collision-free) at D = eps: mean | plans tolerating the whole bracket (D >= 0.4) |",
             "|---|---|---|---|---|---|---|---|"]
    for pl in ("stlcbot", "stlcbot+smooth", "ppcbot", "ppcbot+smooth"):
        for eps in EPS:
            made = [r for r in allrecs if r["planner"] == pl and r["epsilon"] == eps]
            rs = [r for r in recs if r["planner"] == pl and r["epsilon"] == eps]
            if not made:
                continue
            if not rs:
                lines.append(f"| {pl} | {eps:g} | 0 / {len(made)} | - | - | - | - | - |")
                continue
            dm = np.array([r["max_disturbance"] for r in rs])
            rob = np.array([r["robustness"] for r in rs], float)
            marg = np.array([min((r["clear_robots"] if r["clear_robots"] is not None else np.inf) / 2,
                                 r["clear_obstacles"] if r["clear_obstacles"] is not None else np.inf) for r in rs])
            at_eps = np.mean([next((c["collision_free"] for c in r["curve"] if abs(c["d"] - eps) < 1e-12), np.nan)
                              for r in rs])
            top = sum(bool(r["at_least"]) for r in rs)
            cr = np.median([r["clear_robots"] / 2 for r in rs if r["clear_robots"] is not None])
            co = np.median([r["clear_obstacles"] for r in rs if r["clear_obstacles"] is not None])
            lines.append(f"| {pl} | {eps:g} | {len(rs)} / {len(made)} | {np.median(dm):.3f} ({dm.min():.3f}-{dm.max():.3f}) | "
                         f"{np.nanmedian(rob):.3f} | {cr:.3f} / {co:.3f} | {at_eps:.3f} | {top} |")
    per = ["| plan | planned eps | robustness | clearance robots/2, obstacles | max tolerated D | p95 tracking error at D=0.05 |",
           "|---|---|---|---|---|---|"]
    for r in recs:
        e05 = next((c["err_p95"] for c in r["curve"] if abs(c["d"] - 0.05) < 1e-12), None)
        per.append(f"| {r['key']} | {r['epsilon']:g} | {r['robustness']:.3f} | "
                   f"{(r['clear_robots'] or 0) / 2:.3f}, {r['clear_obstacles'] or 0:.3f} | "
                   f"{'>=' if r['at_least'] else ''}{r['max_disturbance']:.3f} | {e05:.3f} |")
    # pooled over every simulated plan: rank correlation of the largest tolerated bound with the planned
    # epsilon, the plan's mission robustness and its clearance margin min(robots / 2, obstacles)
    if len(recs) >= 4:
        dm = np.array([r["max_disturbance"] for r in recs])
        eps = np.array([r["epsilon"] for r in recs])
        rob = np.array([r["robustness"] for r in recs], float)
        marg = np.array([min((r["clear_robots"] if r["clear_robots"] is not None else np.inf) / 2,
                             r["clear_obstacles"] if r["clear_obstacles"] is not None else np.inf) for r in recs])
        lines.append("")
        lines.append(f"Spearman rank correlation of the largest tolerated D with, over {len(recs)} plans: planned epsilon "
                     f"{_spearman(dm, eps):.2f}, plan robustness {_spearman(dm, rob):.2f}, plan clearance margin "
                     f"min(robots / 2, obstacles) {_spearman(dm, marg):.2f}.")
        within = [(lv["within_eps"], lv["within_eps_collided"]) for r in recs if r["epsilon"] > 0
                  for lv in r["curve"] if "within_eps" in lv]
        if within:
            n_in = sum(a for a, _ in within)
            n_col = sum(b for _, b in within)
            lines.append(f"Runs (plans with epsilon > 0, every probe of the curve) whose robots all stayed within "
                         f"epsilon of the plan: {n_in}; of them collided: {n_col}.")
    (DATA / "table.md").write_text("\n".join(lines) + "\n")
    (DATA / "per_plan.md").write_text("\n".join(per) + "\n")
    print("\n".join(lines))
    print(f"{len(recs)} plans simulated; per-plan table in {DATA / 'per_plan.md'}")


def _ranks(a) -> np.ndarray:
    """Ranks with ties averaged (many plans share an epsilon or tolerate the whole bracket)."""
    a = np.asarray(a, float)
    r = np.empty(len(a))
    r[np.argsort(a, kind="stable")] = np.arange(len(a))
    for v in np.unique(a):
        m = a == v
        r[m] = r[m].mean()
    return r


def _spearman(a, b) -> float:
    ra, rb = _ranks(a), _ranks(b)
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def stage_timing(args) -> None:
    from stlplan.envs import make_env
    from stlplan.planners import make_planner
    from stlplan.result import load_result, save_result
    from stlplan.simulate import Disturbance, SimOptions, simulate

    (DATA / "plans").mkdir(parents=True, exist_ok=True)
    for env in args.envs:
        sc = make_env(env, 12, 0)
        p = DATA / "plans" / f"timing-{env}-n12-s0-ppcbot.json"
        if p.exists():
            res = load_result(p)
        else:
            res = make_planner("ppcbot").solve(sc, seed=0, time_limit=60)
            save_result(res, p)
        if not res:
            print(f"{env}: {res.status.value}")
            continue
        for sub in args.substeps:
            for rob in (True,):
                t0, c0 = time.perf_counter(), time.process_time()
                r = simulate(sc, res, Disturbance.scaled(0.05), SimOptions(runs=200, substeps=sub), robustness=rob)
                el, cpu = time.perf_counter() - t0, time.process_time() - c0
                rec = {"env": env, "substeps": sub, "robustness": rob, "runs": 200, "robots": 12,
                       "simulated_s": r.summary["simulated_s"], "wall_s": el, "cpu_s": cpu,
                       "wall_s_per_60s": el * 60.0 / r.summary["simulated_s"],
                       "cpu_s_per_60s": cpu * 60.0 / r.summary["simulated_s"], "load1": os.getloadavg()[0]}
                print(json.dumps(rec), flush=True)
                with (DATA / "timing.jsonl").open("a") as f:
                    f.write(json.dumps(rec) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=("plan", "sim", "report", "timing"))
    ap.add_argument("--envs", default=",".join(ENVS))
    ap.add_argument("--sizes", default="4")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--planners", default=",".join(BASE))
    ap.add_argument("--eps", default=",".join(map(str, EPS)))
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--substeps", default="5")
    args = ap.parse_args(argv)
    args.envs = args.envs.split(",")
    args.sizes = [int(x) for x in args.sizes.split(",")]
    args.seeds = _seeds(args.seeds)
    args.planners = args.planners.split(",")
    args.eps = [float(x) for x in args.eps.split(",")]
    args.substeps = [int(x) for x in args.substeps.split(",")]
    {"plan": stage_plan, "sim": stage_sim, "report": stage_report, "timing": stage_timing}[args.stage](args)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
