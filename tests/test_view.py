"""Tests of stlplan.view without a browser: the page is self-contained and small, its embedded data gives
back the result files' trajectories, its series equal the STL engine's and the verifier's references,
bad input is refused in one line. (The browser tests are in test_view_browser.py.)

The builders here (``circle_scenario``, ``circle_result``, ``runs_doc``) are shared with the browser tests."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from stlplan.cli import main
from stlplan.colors import robot_colors
from stlplan.errors import ParameterError, ResultError
from stlplan.mission import mission_context, mission_robustness, safety_formula
from stlplan.result import Result, Status, Trajectory, save_result
from stlplan.scenario import save_scenario, scenario_from_dict
from stlplan.stl.parser import parse
from stlplan.stl.robustness import robustness
from stlplan.stl.formula import Signal
from stlplan.view import UNITS, load_runs, plan_series, runs_from_dict, view_html, write_html

SPEC = "G[0,60](!in_box(r0, 13, 13, 15, 15)) & F[5,30](dist_point(\"amr-01\", 7.8, 5) < 1.5)"


def circle_scenario(n: int = 3, *, T: float = 60.0, moving: bool = True, spec: str | None = SPEC, names=None):
    """``n`` robots on circles of radius 2 m in a 30 m x 30 m room (centres on a grid, 5 m apart), box and
    disc footprints alternating, the third robot a single integrator; a moving disc and two obstacles."""
    names = names or [("r0", "amr-01", "ロボット1")[i] if i < 3 else f"r{i}" for i in range(n)]
    side = int(math.ceil(math.sqrt(n)))
    robots = []
    for i in range(n):
        cx, cy = 3.0 + 4.8 * (i % side), 3.0 + 4.8 * (i // side)
        dyn = {"model": "single_integrator", "v_max": 1.0} if i == 2 else {"model": "unicycle"}
        robots.append({"name": names[i], "start": [cx + 2.0, cy, math.pi / 2], "goal": [cx + 2.0, cy],
                       "shape": "box" if i % 2 == 0 else "disc", "size": 0.2, "dynamics": dyn})
    doc = {"format": "stlplan.scenario/1", "name": f"circles{n}", "bounds": [0, 0, 30 if n <= 36 else 40,
                                                                               30 if n <= 36 else 40],
           "obstacles": [{"type": "box", "center": [28.5, 28.5], "size": [1.0, 1.0]},
                         {"type": "polygon", "vertices": [[27, 1], [29, 1], [28, 2.5]]}],
           "robots": robots, "dt": 0.1, "horizon": T, "goal_radius": 0.3, "epsilon": 0.05, "spec": spec}
    if moving:
        doc["dynamic_obstacles"] = [{"type": "circle", "radius": 0.4,
                                     "waypoints": [[0.0, [1.0, 28.0]], [T / 2, [20.0, 28.0]], [T, [1.0, 28.0]]]}]
    return scenario_from_dict(doc, semantic=False)


def circle_result(sc, *, T: float = 60.0, omega: float = 2 * math.pi / 30, phase: float = 0.0,
                  planner: str = "stlcbot") -> Result:
    """Each robot once around its circle (counter-clockwise) in ``T`` s, samples every ``dt``."""
    t = np.round(np.arange(0.0, T + 1e-9, sc.dt), 10)
    trs = []
    for r in sc.robots:
        cx, cy = r.start[0] - 2.0, r.start[1]
        a = omega * t + phase
        x, y = cx + 2.0 * np.cos(a), cy + 2.0 * np.sin(a)
        if r.dynamics.model == "unicycle":
            trs.append(Trajectory(r.name, "unicycle", t, x, y, a + math.pi / 2, np.full_like(t, 2.0 * omega),
                                  np.full_like(t, omega)))
        else:
            trs.append(Trajectory(r.name, "single_integrator", t, x, y))
    return Result(sc.name, planner, Status.SOLVED, trs, seed=0)


def runs_doc(sc, res, n_runs: int = 5, *, result_name: str | None = None, seed: int = 0, step: float = 0.02) -> dict:
    """A ``stlplan.simruns/1`` document: the plan with noise, sampled every ``step`` s; one run without
    trajectories, unknown keys."""
    rng = np.random.default_rng(seed)
    runs = [{"seed": 99, "collided": False}]  # no trajectories: skipped
    for k in range(n_runs):
        trajs = {}
        for tr in res.trajectories:
            t = np.arange(0.0, tr.t[-1] + 1e-9, step)
            trajs[tr.robot] = {"t": t.tolist(), "x": (np.interp(t, tr.t, tr.x) + rng.normal(0, 0.03, len(t))).tolist(),
                               "y": (np.interp(t, tr.t, tr.y) + rng.normal(0, 0.03, len(t))).tolist(),
                               "theta": [0.0] * len(t)}
        runs.append({"seed": k, "trajectories": trajs, "min_clearance": 0.1, "tracking_error": {"max": 0.05}})
    doc = {"format": "stlplan.simruns/1", "scenario": sc.name, "disturbance": 0.05, "runs": runs,
           "summary": {"success": 1.0}}
    if result_name is not None:
        doc["result"] = result_name
    return doc


def page_data(text: str) -> dict:
    m = re.search(r'<script id="stlplan-data" type="application/json">(.*?)</script>', text, re.S)
    assert m, "no embedded data"
    return json.loads(m.group(1))


def undelta(a, unit):
    return np.cumsum(np.asarray(a, dtype=np.int64)) * unit


# --------------------------------------------------------------------------- the page
def test_page_is_self_contained_and_the_data_gives_back_the_trajectories():
    sc = circle_scenario()
    res = circle_result(sc)
    text = view_html(sc, [res])
    assert text.startswith("<!DOCTYPE html>") and "</html>" in text
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)  # nothing fetched from anywhere
    assert "<link" not in text and not re.search(r"<script[^>]+src=", text) and "@import" not in text
    assert "default-src 'none'" in text  # the page's policy forbids every request
    d = page_data(text)
    assert d["format"] == "stlplan.view/1" and len(d["results"]) == 1
    assert [r["name"] for r in d["scenario"]["robots"]] == [r.name for r in sc.robots]
    assert [r["color"] for r in d["scenario"]["robots"]] == ["#1f77b4", "#ff7f0e", "#2ca02c"]
    kinds = sorted(reg["kind"] for reg in d["scenario"]["regions"])
    assert kinds == ["avoid", "visit"]
    for tr, r in zip(res.trajectories, d["results"][0]["robots"]):
        t = undelta(r["t"], UNITS["t"])
        assert np.abs(t - tr.t).max() <= 0.5e-3 + 1e-12
        for key in ("x", "y"):
            assert np.abs(undelta(r[key], UNITS["pos"]) - getattr(tr, key)).max() <= 0.5e-3 + 1e-12
        if tr.model == "unicycle":
            assert np.abs(undelta(r["theta"], UNITS["theta"]) - np.unwrap(tr.theta)).max() <= 0.5e-3 + 1e-12
            assert np.abs(undelta(r["omega"], UNITS["omega"]) - tr.omega).max() <= 0.5e-3 + 1e-12
        else:  # a single integrator: the speed of each straight piece
            from stlplan.geometry import segment_speeds

            v = undelta(r["v_piece"], UNITS["v"])
            assert "theta" not in r and v[-1] == 0.0
            assert np.abs(v[:-1] - segment_speeds(tr.t, tr.xy)).max() <= 0.5e-3 + 1e-12


def test_the_page_assets_are_package_data():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["stlplan.view"]
    assets = sorted(p.name for p in (root / "stlplan" / "view").iterdir() if p.suffix in (".html", ".js", ".css"))
    assert assets == ["page.css", "page.html", "page.js"]
    assert all(any(Path(a).match(pattern) for pattern in data) for a in assets)


def test_names_cannot_break_out_of_the_script():
    sc = circle_scenario(names=["r0", "amr-01", "</script><b>x & y</b><!--"], spec=None)
    text = view_html(sc, [circle_result(sc)])
    assert text.count("</script>") == 2 and "<!--" not in text.split('id="stlplan-data"')[1].split("</script>")[0]
    assert page_data(text)["scenario"]["robots"][2]["name"] == "</script><b>x & y</b><!--"


def test_robot_colours_are_matplotlibs():
    import matplotlib

    for n in (1, 10, 12, 20):
        cmap = matplotlib.colormaps["tab10" if n <= 10 else "tab20"]
        ref = [cmap(i) for i in (range(n) if n <= 10 else (list(range(0, 20, 2)) + list(range(1, 20, 2)))[:n])]
        assert np.allclose(robot_colors(n), ref, atol=1e-12)
    from matplotlib.colors import hsv_to_rgb

    ref = [tuple(hsv_to_rgb(((i * 0.6180339887) % 1.0, *((0.9, 0.9), (0.85, 0.55), (0.6, 0.8))[i % 3]))) + (1.0,)
           for i in range(50)]
    assert np.allclose(robot_colors(50), ref, atol=1e-12)


def test_size_at_12_robots_over_60_s_with_runs(tmp_path):
    sc = circle_scenario(12)
    res = circle_result(sc)
    smooth = circle_result(sc, phase=0.05, planner="stlcbot+smooth")
    r1, r2, runs = tmp_path / "r.json", tmp_path / "r_smooth.json", tmp_path / "runs.json"
    save_result(res, r1)
    save_result(smooth, r2)
    runs.write_text(json.dumps(runs_doc(sc, res, 60, result_name="r.json", step=0.2)))  # 0.2 s: as embedded
    info = write_html(sc, [r1, r2], tmp_path / "v.html", runs=[runs])
    assert info["bytes"] < 3_000_000 and info["runs"] == 50 and info["results"] == 2
    one = write_html(sc, [res], tmp_path / "one.html")
    assert one["bytes"] < 400_000, one  # one 12-robot plan of 60 s: 601 samples x 6 fields x 12 robots


# --------------------------------------------------------------------------- the series
def test_series_equal_the_references():
    sc = circle_scenario(5)
    res = circle_result(sc)
    s = plan_series(sc, res.trajectories)
    ctx = mission_context(sc, res.trajectories)
    assert s.n == ctx.n and s.dt == ctx.dt
    names = [r.name for r in sc.robots]
    for i, a in enumerate(names):  # each robot's clearance to the nearest robot: the clear signal
        ref = np.min([ctx.resolve(Signal("clear", (a, b))) for b in names if b != a], axis=0)
        assert np.array_equal(s.clear_robots[i], ref)
        obs = np.minimum(ctx.resolve(Signal("dist_obs", (a,))), ctx.resolve(Signal("dist_dyn", (a,))))
        assert np.array_equal(s.clear_obstacles[i], obs)
    # mu's minimum over the horizon is phi_safety's robustness (the STL engine on the whole formula)
    rho_safety = robustness(safety_formula(sc), ctx.resolve, ctx.n, ctx.dt)[0]
    assert s.safety.min() == pytest.approx(rho_safety, abs=1e-12)
    assert s.safety[s.safety_min_k] == s.safety.min()
    assert np.allclose(s.spec, robustness(parse(sc.spec), ctx.resolve, ctx.n, ctx.dt))
    assert s.robustness == mission_robustness(sc, res.trajectories)
    one = circle_scenario(1, spec=None)
    s1 = plan_series(one, circle_result(one).trajectories)
    assert np.isinf(s1.min_pair).all() and s1.spec is None


def test_long_series_are_stored_as_block_minima():
    from stlplan.view import page

    sc = circle_scenario(2, spec=None)
    res = circle_result(sc)
    old = page.MAX_SERIES
    try:
        page.MAX_SERIES = 100
        d = page_data(view_html(sc, [res]))["results"][0]["series"]
    finally:
        page.MAX_SERIES = old
    s = plan_series(sc, res.trajectories)
    assert d["block"] == 7 and d["n"] == len(d["min_pair"]) == -(-s.n // 7)
    ref = np.minimum.reduceat(s.min_pair, np.arange(0, s.n, 7))
    assert np.abs(np.array(d["min_pair"]) * UNITS["series"] - ref).max() <= 0.5e-3 + 1e-12


# --------------------------------------------------------------------------- executed runs
def test_runs_are_read_leniently_and_matched_to_their_result(tmp_path):
    sc = circle_scenario()
    res, other = circle_result(sc), circle_result(sc, phase=0.1, planner="ppcbot")
    r1, r2 = tmp_path / "r1.json", tmp_path / "r2.json"
    save_result(res, r1)
    save_result(other, r2)
    sr = runs_from_dict(runs_doc(sc, res, 3, result_name="r2.json"), "x.json")
    assert sr.total == 4 and len(sr.runs) == 3 and sr.result == "r2.json"
    runs = tmp_path / "runs.json"
    runs.write_text(json.dumps(runs_doc(sc, other, 3, result_name=str(r2))))
    assert load_runs(runs).total == 4 and load_runs(runs).source == str(runs)
    d = page_data(view_html(sc, [r1, r2], runs=[runs]))
    assert d["results"][0]["runs"] is None and len(d["results"][1]["runs"]["runs"]) == 3
    assert d["results"][1]["runs"]["total"] == 4
    run0 = d["results"][1]["runs"]["runs"][0]
    t = undelta(run0[0][1], UNITS["t"])
    assert abs(len(t) - 301) <= 2 and np.diff(t).min() > 0.15  # one sample per 0.2 s of the 0.02 s ones
    with pytest.warns(UserWarning, match="names no result given here"):
        runs.write_text(json.dumps(runs_doc(sc, other, 1)))  # no "result": around the first of two
        d = page_data(view_html(sc, [r1, r2], runs=[runs]))
    assert len(d["results"][0]["runs"]["runs"]) == 1


@pytest.mark.parametrize("doc, match", [
    ([], "expected a JSON object"),
    ({"format": "stlplan.result/1", "runs": []}, "format is 'stlplan.result/1'"),
    ({"format": "stlplan.simruns/1"}, "'runs' must be a list"),
    ({"format": "stlplan.simruns/1", "runs": [{"trajectories": {"r0": {"t": [0, 1], "x": [0]}}}]}, "needs lists"),
    ({"format": "stlplan.simruns/1", "runs": [{"trajectories": {"r0": {"t": [1, 0], "x": [0, 1], "y": [0, 1]}}}]},
     "t must increase"),
])
def test_bad_runs_documents(doc, match):
    with pytest.raises(ParameterError, match=match):
        runs_from_dict(doc, "bad.json")


def test_unreadable_runs_files(tmp_path):
    bad = tmp_path / "runs.json"
    bad.write_text("{ not json")
    with pytest.raises(ParameterError, match=rf"^runs: {bad}: not valid JSON"):
        load_runs(bad)
    with pytest.raises(ParameterError, match="cannot read"):
        load_runs(tmp_path / "none.json")


# --------------------------------------------------------------------------- bad input, the command line
def test_unsolved_results_and_other_bad_input():
    sc = circle_scenario()
    res = circle_result(sc)
    for status in (Status.TIMEOUT, Status.FAILED):
        with pytest.raises(ResultError, match=rf"^result 1 \(x\): status {status.value}, no trajectories to view"):
            view_html(sc, [Result(sc.name, "x", status)])
    with pytest.raises(ResultError, match="no trajectory for robot 'ロボット1'"):
        view_html(sc, [Result(sc.name, "x", Status.SOLVED, res.trajectories[:2])])
    with pytest.raises(ResultError, match="is for scenario 'other'"):
        view_html(sc, [Result("other", "x", Status.SOLVED, res.trajectories)])
    with pytest.raises(ParameterError, match="^results: give at least one"):
        view_html(sc, [])
    with pytest.raises(ParameterError, match="^labels: one text per result"):
        view_html(sc, [res], labels=["a", "b"])
    with pytest.raises(ParameterError, match="^scenario: "):
        view_html("s.json", [res])


def test_cli_view(tmp_path, capsys):
    sc = circle_scenario(2, spec=None)
    s, r, bad, out = tmp_path / "s.json", tmp_path / "r.json", tmp_path / "bad.json", tmp_path / "plan.html"
    save_scenario(sc, s)
    save_result(circle_result(sc), r)
    save_result(Result(sc.name, "stlcbot", Status.TIMEOUT, message="ran out"), bad)
    runs = tmp_path / "runs.json"
    runs.write_text(json.dumps(runs_doc(sc, circle_result(sc), 2, result_name="r.json")))
    rc = main(["view", str(s), str(r), str(r), "--label", "a", "--label", "b", "--runs", str(runs), "-o", str(out)])
    o, e = capsys.readouterr()
    assert rc == 0 and e == "" and o.startswith(f"wrote {out}: 2 results, 2 robots, 2 executed runs, ")
    assert [p["label"] for p in page_data(out.read_text())["results"]] == ["a", "b"]
    before = out.read_bytes()
    for argv, msg in (([str(s), str(bad)], f"result {bad}: status timeout, no trajectories to view"),
                      ([str(s), str(r), "--label", "a", "--label", "b"], "--label: give one per RESULT (1), got 2"),
                      ([str(s), str(r), "--runs", str(s)], f"runs: {s}: format is 'stlplan.scenario/1', expected"),
                      ([str(s), str(tmp_path / "nope.json")], "nope.json: cannot read")):
        rc = main(["view", *argv, "-o", str(out)])
        o, e = capsys.readouterr()
        assert rc == 2 and o == "" and e.count("\n") == 1 and e.startswith("stlplan: error: ") and msg in e, e
        assert "Traceback" not in e and out.read_bytes() == before  # nothing written, not even half
    rc = main(["view", str(s), str(r), "-o", str(tmp_path / "plan.png")])
    assert rc == 2 and "unsupported output type '.png'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "plan.html", "r.json", "runs.json", "s.json"]


def test_a_real_plan_with_the_verifiers_verdict(tmp_path, capsys):
    from stlplan.planners import make_planner

    sc = scenario_from_dict({"format": "stlplan.scenario/1", "name": "room", "bounds": [0, 0, 6, 4],
                             "robots": [{"name": "a", "start": [1, 1, 0], "goal": [5, 3]},
                                        {"name": "b", "start": [5, 1, math.pi], "goal": [1, 3], "shape": "disc"}],
                             "horizon": 30, "goal_radius": 0.2, "epsilon": 0.05})
    res = make_planner("stlcbot").solve(sc, seed=0, time_limit=20)
    assert res.status == Status.SOLVED, res.message
    s, r, out = tmp_path / "s.json", tmp_path / "r.json", tmp_path / "v.html"
    save_scenario(sc, s)
    save_result(res, r)
    assert main(["view", str(s), str(r), "--verify", "-o", str(out)]) == 0
    panel = page_data(out.read_text())["results"][0]
    assert panel["verified"] == {"success": True, "problems": []}
    assert panel["robustness"] == pytest.approx(res.metrics["robustness"], abs=1e-6)
    # the page's series and positions are the plan's: its minimum clearance is the verifier's bound
    s_ = plan_series(sc, res.trajectories)
    assert s_.min_pair.min() > 2 * sc.epsilon and panel["series"]["min_pair"][0] == round(s_.min_pair[0] * 1000)
    capsys.readouterr()
