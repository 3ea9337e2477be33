"""The benchmark command: sweeps in isolated processes, verified, resumable after a kill, on Dask, and
their report (stlplan.benchmark, ``stlplan bench``)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3  # noqa: F401  (the OMPL reader below keeps to what OMPL's own script stores)
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stlplan.benchmark.config import PAPER_PLANNERS
from stlplan.benchmark import config_from_dict, load_config, read_records, run_sweep
from stlplan.benchmark.report import cells, write_ompl_logs, write_report
from stlplan.benchmark.runner import run_in_process
from stlplan.cli import main
from stlplan.errors import ParameterError


def _cfg(**kw) -> dict:
    doc = {"name": "t", "time_limit": 5.0, "seeds": [0], "scenarios": [{"env": "empty", "sizes": [1]}],
           "planners": [{"name": "cbot"}]}
    doc.update(kw)
    return doc


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# --------------------------------------------------------------------------- the smoke preset
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    rc = main(["bench", "run", "smoke", "--out", str(out), "--workers", "2", "--quiet"])
    return rc, out


def test_smoke_runs_are_verified_and_recorded(smoke):
    rc, out = smoke
    assert rc == 0
    recs = read_records(out / "runs.jsonl")
    cfg = load_config("smoke")
    assert sorted(r["key"] for r in recs) == sorted(r.key for r in cfg.runs())
    for rec in recs:
        assert rec["format"] == "stlplan.benchrun/1"
        assert rec["success"] is True and rec["verify"]["success"] is True, rec["result"]["message"]
        assert rec["result"]["format"] == "stlplan.result/1" and rec["result"]["trajectories"] == []
        assert len(rec["scenario"]["hash"]) == 64 and rec["scenario"]["robots"] == 2
        assert rec["env"]["version"] and rec["env"]["python"]
        assert rec["result"]["runtime_s"] < rec["run"]["time_limit"]
        assert "startup_s" in rec["result"]["stats"]  # start-up recorded apart from planning
        assert rec["lower_bound"] and rec["result"]["metrics"]["path_length_total"] >= rec["lower_bound"] - 1e-9
    assert json.loads((out / "config.json").read_text())["name"] == "smoke"


def test_rerun_skips_finished_runs(smoke, capsys):
    _, out = smoke
    before = (out / "runs.jsonl").read_bytes()
    rc, o, _ = run(capsys, "bench", "run", "smoke", "--out", out)
    assert rc == 0 and "0 runs now" in o and "4 done before" in o
    assert (out / "runs.jsonl").read_bytes() == before


def test_report_draws_the_figure_tables_and_ompl_logs(smoke, tmp_path, capsys):
    _, out = smoke
    rc, o, err = run(capsys, "bench", "report", out / "runs.jsonl", "-o", tmp_path / "rep", "--ompl",
                     "--baseline", out / "runs.jsonl")
    assert rc == 0, err
    for name in ("figure.png", "figure.pdf", "cells.md", "cells.csv", "compare.md"):
        assert (tmp_path / "rep" / name).stat().st_size > 100, name
    md = (tmp_path / "rep" / "cells.md").read_text()
    assert "| empty | 2 | stlcbot | 2/2 |" in md and "| empty | 2 | pprrt | 2/2 |" in md
    assert "| empty | 2 | stlcbot | 2/2 | 2/2 |" in (tmp_path / "rep" / "compare.md").read_text()
    logs = list((tmp_path / "rep" / "ompl").glob("*.log"))
    assert len(logs) == 1
    exp = _read_ompl_log(logs[0])
    assert exp["name"] == "empty-n2" and exp["timelimit"] == 10.0
    assert set(exp["planners"]) == {"stlcbot", "pprrt"}
    for runs in exp["planners"].values():
        assert len(runs) == 2 and all(r["solved"] == "1" and float(r["time"]) < 10 for r in runs)
        assert all(float(r["path_length"]) > 0 for r in runs)


def _read_ompl_log(path: Path) -> dict:
    """Read a log the way OMPL's ompl_benchmark_statistics.py does (its grammar, line by line)."""
    lines = iter(path.read_text().splitlines())
    first = next(lines).split()
    assert first[1] == "version"
    name = next(lines).split()[-1]
    assert next(lines).startswith("Running on ") and next(lines).startswith("Starting at ")
    assert next(lines) == "<<<|"
    while next(lines) != "|>>>":
        pass
    assert next(lines).split()[-2:] == ["random", "seed"]
    limit = next(lines).split()
    assert limit[-3:] == ["seconds", "per", "run"]
    assert next(lines).split()[-3:] == ["MB", "per", "run"]
    assert next(lines).split()[-3:] == ["runs", "per", "planner"]
    assert next(lines).split()[-3:] == ["collect", "the", "data"]
    enums = next(lines).split()
    assert enums[-2] == "enum"
    for _ in range(int(enums[0])):
        assert "|" in next(lines)
    n_planners = next(lines).split()
    assert n_planners[-1] == "planners"
    planners = {}
    for _ in range(int(n_planners[0])):
        pname = next(lines)
        for _ in range(int(next(lines).split()[0])):
            next(lines)
        props = ["_".join(next(lines).split()[:-1]) for _ in range(int(next(lines).split()[0]))]
        runs = []
        for _ in range(int(next(lines).split()[0])):
            vals = (next(lines) + "\n").split("; ")[:-1]
            assert len(vals) == len(props)
            runs.append(dict(zip(props, vals)))
        assert next(lines).strip() == "."
        planners[pname] = runs
    return {"name": name, "timelimit": float(limit[0]), "planners": planners}


# --------------------------------------------------------------------------- isolation
def test_a_run_past_its_wall_clock_limit_is_killed_and_recorded(tmp_path):
    cfg = config_from_dict(_cfg(time_limit=0.01, grace=0.05))  # not even the interpreter starts in time
    s = run_sweep(cfg, tmp_path, workers=1)
    (rec,) = read_records(tmp_path / "runs.jsonl")
    assert s.ran == 1 and s.verified == 0
    assert rec["result"]["status"] == "timeout" and "killed after" in rec["error"] and rec["success"] is False


def test_a_run_out_of_memory_is_an_error_and_the_sweep_goes_on(tmp_path):
    # (cBOT plans this query within the smallest cap a configuration allows, 256 MiB of address
    # space; 48 MiB, set directly, is too small for numpy itself)
    (run_,) = config_from_dict(_cfg()).runs()
    rec = run_in_process(run_.to_dict(), 48, False, 60.0)
    assert rec["result"]["status"] == "error" and rec["success"] is False
    assert "capped at 48 MiB" in rec["error"] or "after 2 attempts" in rec["error"], rec["error"]
    s = run_sweep(config_from_dict(_cfg(memory_mb=256, seeds=[0, 1])), tmp_path, workers=2)
    assert s.ran == 2 and s.verified == 2  # the cap holds the run's process only


def test_resume_after_the_sweep_is_killed(tmp_path):
    """SIGKILL of the sweep's process midway (a half-written line left behind): the same command
    finishes the sweep, every run once."""
    conf = tmp_path / "c.json"
    conf.write_text(json.dumps(_cfg(seeds="0-5", planners=[{"name": "cbot"}, {"name": "rrt"}])))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "stlplan", "bench", "run", str(conf), "--out", str(out), "--workers", "1", "-q"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    runs = out / "runs.jsonl"
    t0 = time.time()
    while time.time() - t0 < 120 and (not runs.exists() or runs.read_bytes().count(b"\n") < 3):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = runs.read_bytes().count(b"\n")
    assert 3 <= n_before < 12, n_before
    with open(runs, "ab") as f:
        f.write(b'{"format": "stlplan.benchrun/1", "key": "trunc')  # the line a kill cut in half
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode in (0, 1), again.stderr
    recs = read_records(runs)
    keys = [r["key"] for r in recs]
    lines = [ln for ln in runs.read_text().splitlines() if ln.strip()]
    assert len(lines) == len(keys) == 12 and len(set(keys)) == 12  # nothing lost, nothing doubled
    assert sorted(keys) == sorted(r.key for r in config_from_dict(json.loads(conf.read_text())).runs())


def test_dask_local_cluster_gives_the_same_records(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the Dask path needs `distributed` (test extra)")
    doc = _cfg(seeds=[0, 1])
    local = tmp_path / "local"
    run_sweep(config_from_dict(doc), local, workers=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        s = run_sweep(config_from_dict(doc), tmp_path / "dask", scheduler=client)
    assert s.ran == 2 and s.verified == 2
    a = {r["key"]: r for r in read_records(local / "runs.jsonl")}
    b = {r["key"]: r for r in read_records(tmp_path / "dask" / "runs.jsonl")}
    assert a.keys() == b.keys()
    for k in a:  # the same plans (the planners are deterministic per seed), verified either way
        assert a[k]["scenario"]["hash"] == b[k]["scenario"]["hash"]
        assert a[k]["result"]["metrics"]["path_length_total"] == pytest.approx(
            b[k]["result"]["metrics"]["path_length_total"])
        assert b[k]["success"]


# --------------------------------------------------------------------------- configuration
@pytest.mark.parametrize("change, message", [
    ({"planners": [{"name": "stlcbt"}]}, "planners[0]: planner: unknown 'stlcbt'"),
    ({"planners": [{"name": "cbot", "params": {"window.nope": 1}}]}, "planners[0]"),
    ({"planners": [{"name": "cbot"}, {"name": "cbot"}]}, "planners[1].label: 'cbot' is used twice"),
    ({"scenarios": [{"env": "moon", "sizes": [2]}]}, "scenarios[0].env: unknown environment 'moon'"),
    ({"scenarios": [{"env": "empty"}]}, "scenarios[0].sizes: missing"),
    ({"scenarios": [{"env": "empty", "sizes": [0]}]}, "scenarios[0].sizes"),
    ({"scenarios": [{"env": "empty", "sizes": [2], "colour": 1}]}, "scenarios[0].colour: unknown key"),
    ({"scenarios": [{"files": ["nowhere/*.json"]}]}, "scenarios[0].files: no scenario file matches"),
    ({"seeds": "5-2"}, "seeds: a range must be LOW-HIGH"),
    ({"time_limit": -1}, "time_limit: must be a positive number"),
    ({"memory_mb": 10}, "memory_mb: must be an integer >= 256"),
    ({"trials": 3}, "config.trials: unknown key"),
    ({"scenarios": [{"env": "empty", "sizes": [2], "model": "bicycle"}]}, "scenarios[0].model: must be"),
])
def test_bad_configurations_are_refused_naming_the_field(change, message):
    with pytest.raises(ParameterError) as e:
        config_from_dict(_cfg(**change))
    assert message in str(e.value)


def test_cli_refuses_a_bad_config_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nseeds = [0]\n[[scenarios]]\nenv = "empty"\nsizes = [2]\n[[planners]]\nname = "nope"\n')
    rc, out, err = run(capsys, "bench", "run", bad, "--out", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1 and "planners[0]" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # nothing written
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    rc, _, err = run(capsys, "bench", "run", broken, "--out", tmp_path / "o")
    assert rc == 2 and "broken.toml" in err and "line 1" in err
    rc, _, err = run(capsys, "bench", "run", "nopreset", "--out", tmp_path / "o")
    assert rc == 2 and "presets: paper, stgcs, smoke" in err


def test_paper_preset():
    paper = load_config("paper")
    srcs = {s.name for s in paper.sources}
    assert srcs == {"empty", "cross-hall", "forest", "bugtrap"}
    assert {n for s in paper.sources for n in s.sizes} == {2, 4, 6, 8, 10, 12, 50}
    assert len(paper.seeds) == 10
    assert {p.name for p in paper.planners} >= set(PAPER_PLANNERS) | {"milp-stl", "stlcbot+smooth"}
    assert len(paper.runs()) == 4 * 7 * 10 * len(paper.planners)


def test_scenario_files_as_a_source(tmp_path, capsys):
    rc, _, _ = run(capsys, "scenario", "make", "--env", "empty", "--robots", "1", "-o", tmp_path / "a.json")
    assert rc == 0
    (tmp_path / "c.yaml").write_text("name: files\ntime_limit: 5\nscenarios:\n  - files: ['*.json']\n"
                                     "planners: [cbot]\n")
    rc, out, _ = run(capsys, "bench", "run", tmp_path / "c.yaml", "--out", tmp_path / "o", "--dry-run")
    assert rc == 0 and out.count("\n") == 1 and "a n=0 seed=0 cbot" in out
    rc, out, _ = run(capsys, "bench", "run", tmp_path / "c.yaml", "--out", tmp_path / "o", "-q")
    assert rc == 0
    (rec,) = read_records(tmp_path / "o" / "runs.jsonl")
    assert rec["success"] and rec["scenario"]["robots"] == 1
    assert list(cells([rec])) == [("a", 1, "cbot")]


def test_ompl_log_of_failed_runs_has_empty_values(tmp_path):
    rec = {"key": "k", "run": {"source": "s", "n": 2, "seed": 0, "label": "p", "time_limit": 1.0},
           "result": {"status": "timeout", "runtime_s": 1.0, "metrics": {}}, "success": False, "wall_s": 1.5}
    (p,) = write_ompl_logs([rec], tmp_path)
    exp = _read_ompl_log(p)
    (r,) = exp["planners"]["p"]
    assert r["solved"] == "0" and r["status"] == "2" and r["path_length"] == ""


def test_report_of_nothing_is_refused(tmp_path):
    (tmp_path / "runs.jsonl").write_text("")
    with pytest.raises(ParameterError, match="no records"):
        write_report([tmp_path / "runs.jsonl"], tmp_path / "rep")


def test_single_integrator_source(tmp_path):
    """``model = "single_integrator"``: the same world with the robots as single integrators (the
    baselines' model), its own source label and run keys."""
    doc = _cfg(scenarios=[{"env": "empty", "sizes": [1], "model": "single_integrator"}])
    (run_,) = config_from_dict(doc).runs()
    (plain,) = config_from_dict(_cfg()).runs()
    assert run_.source == "empty-si" and run_.key != plain.key
    s = run_sweep(config_from_dict(doc), tmp_path, workers=1)
    (rec,) = read_records(tmp_path / "runs.jsonl")
    assert s.verified == 1 and rec["success"] and rec["geometric"]
    assert rec["run"]["model"] == "single_integrator"


def test_a_source_with_its_own_seeds():
    doc = _cfg(seeds=[0, 1], scenarios=[{"env": "empty", "sizes": [1]}, {"env": "empty", "sizes": [2], "seeds": [5]}])
    runs = config_from_dict(doc).runs()
    assert [(r.n, r.seed) for r in runs] == [(1, 0), (1, 1), (2, 5)]
    with pytest.raises(ParameterError, match=r"scenarios\[0\].seeds"):
        config_from_dict(_cfg(scenarios=[{"env": "empty", "sizes": [1], "seeds": "3-1"}]))


def _stgcs_data():
    from stlplan.errors import ScenarioError
    from stlplan.importers import stgcs_data_dir

    try:
        return stgcs_data_dir()
    except ScenarioError:
        pytest.skip("the ST-GCS instances (shared/anchors/stgcs) are not beside this checkout")


def test_stgcs_runs_are_reported_beside_the_published_results(tmp_path):
    """ST-GCS runs through the sweep: the report's ``stgcs.md`` puts them beside the published
    results, its sum of costs (arrival - start time) recomputed from the verified plan."""
    import math

    from stlplan.benchmark.stgcs_compare import stgcs_markdown, stgcs_sum_of_costs
    from stlplan.importers import load_stgcs

    data = _stgcs_data()
    doc = _cfg(time_limit=20.0, seeds=[1], scenarios=[{"stgcs": "empty2d", "sizes": [2]}],
               planners=[{"name": "sp-stgcs"}])
    run_sweep(config_from_dict(doc), tmp_path, workers=1)
    (rec,) = read_records(tmp_path / "runs.jsonl")
    assert rec["success"]
    published = json.loads((data / "results.json").read_text())["results"]["empty2d"]["SP+STGCS"]["2"]
    sc = load_stgcs("empty2d", 2, 1)
    idx = sc.meta["stgcs"]["index"]
    soc = stgcs_sum_of_costs(rec)
    arr = rec["result"]["metrics"]["arrival"]
    assert math.isclose(soc, sum(arr[r.name] - r.start_time for r in sc.robots))
    text = stgcs_markdown([rec])
    (row,) = [line for line in text.splitlines() if line.startswith("| empty2d | 2 |")]
    cols = [c.strip() for c in row.strip("|").split("|")]
    assert cols[3] == "1/1" and cols[4] == ("1/1" if published["costs_per_instance"][idx] else "0/1")
    assert float(cols[5]) == pytest.approx(soc, abs=0.005)
    written = write_report([tmp_path / "runs.jsonl"], tmp_path / "rep")
    assert tmp_path / "rep" / "stgcs.md" in written


def test_records_of_the_retired_stgcs_runner_are_read(tmp_path):
    from stlplan.benchmark.report import load_runs
    from stlplan.benchmark.stgcs_compare import stgcs_sum_of_costs

    flat = {"planner": "pbs-stgcs", "map": "simple2d", "n": 3, "seed": 4, "status": "solved", "runtime_s": 1.5,
            "time_limit": 60.0, "verified": True, "sum_of_costs": 7.25, "index": 4}
    (tmp_path / "old.jsonl").write_text(json.dumps(flat) + "\n" + json.dumps({**flat, "seed": 5, "verified": False,
                                                                               "status": "timeout"}) + "\n")
    recs = load_runs([tmp_path / "old.jsonl"])
    assert [r["run"]["kind"] for r in recs] == ["stgcs", "stgcs"]
    assert stgcs_sum_of_costs(recs[0]) == 7.25 and stgcs_sum_of_costs(recs[1]) is None
    assert list(cells(recs)) == [("stgcs:simple2d", 3, "pbs-stgcs")]
