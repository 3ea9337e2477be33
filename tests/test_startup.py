"""One-time start-up stays out of planning time (issue 16, docs/decisions/020 and 021): every planner's
start-up loads all the kernels and imports all the modules its solve uses, and a time limit cannot expire
while the kernels compile, in the command line or in the library."""

import json
import os
import subprocess
import sys

import pytest

from stlplan.planners import planner_info
from stlplan.planners.registry import available

_SOLVE_AFTER_STARTUP = r"""
import json, sys
from stlplan import kernels
from stlplan.envs import make_env
from stlplan.planners import make_planner
sc = make_env("forest", 2, seed=1)
p = make_planner(sys.argv[1])
p.startup(sc)
mods, loaded = set(sys.modules), {n for n in kernels.KERNELS if n in vars(kernels)}
r = p.solve(sc, seed=0, time_limit=3.0)
print(json.dumps({"status": r.status.value if hasattr(r.status, "value") else str(r.status),
                  "modules": sorted(m for m in set(sys.modules) - mods),
                  "kernels": sorted({n for n in kernels.KERNELS if n in vars(kernels)} - loaded)}))
"""


@pytest.mark.parametrize("name", [p.name for p in planner_info()])
def test_startup_covers_what_the_solve_uses(name):
    """After :meth:`Planner.startup`, solving a scenario with obstacles imports no module and loads no
    kernel (each would be start-up paid inside the timed solve)."""
    info = next(p for p in planner_info() if p.name == name)
    if not available(info):
        pytest.skip(f"{name} needs {', '.join(info.requires)}")
    out = subprocess.run([sys.executable, "-c", _SOLVE_AFTER_STARTUP, name], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["status"] in ("solved", "timeout", "failed"), got
    assert got["kernels"] == [], f"{name}: kernels loaded inside the solve"
    assert got["modules"] == [], f"{name}: modules imported inside the solve"


def test_time_limits_exclude_compiling_the_kernels(tmp_path):
    """Just in time from an empty numba cache (no compiled module): a 2-robot solve with a 1 s limit from
    the command line is solved, its start-up (the compiles, many seconds) outside ``runtime_s``; then a
    library ``plan`` (cBOT, from another empty cache) with a 1 s deadline is not cut short by compiling its
    kernels."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "STLPLAN_KERNELS": "jit"}
    env.pop("STLPLAN_REQUIRE_COMPILED", None)
    sc = tmp_path / "s.json"
    res = tmp_path / "r.json"
    make = subprocess.run([sys.executable, "-m", "stlplan", "scenario", "make", "--env", "empty", "--robots", "2",
                           "--seed", "0", "-o", str(sc)], env=env, capture_output=True, text=True, timeout=120)
    assert make.returncode == 0, make.stderr
    solve = subprocess.run([sys.executable, "-m", "stlplan", "solve", str(sc), "--planner", "stlcbot",
                            "--time-limit", "1", "-o", str(res)], env=env, capture_output=True, text=True,
                           timeout=600)
    assert solve.returncode == 0, solve.stderr
    r = json.loads(res.read_text())
    assert r["status"] == "solved", r.get("message")
    assert r["runtime_s"] < 1.0 < r["stats"]["startup_s"]
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba2")  # empty again: cBOT's kernels compile (many seconds)
    code = ("import time\n"
            "from stlplan import kernels\n"
            "assert kernels.backend() == 'jit'\n"
            "from stlplan.envs import make_query\n"
            "from stlplan.planners import Deadline, make_planner\n"
            "sc = make_query('empty', 0, distance=4.0)\n"
            "t = time.perf_counter()\n"
            "plan = make_planner('cbot').plan(sc.robots[0], sc, seed=0, deadline=Deadline(1.0))\n"
            "wall = time.perf_counter() - t\n"
            "assert plan, plan\n"
            "assert wall > 1.0, wall\n")  # compiling took longer than the deadline
    lib = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert lib.returncode == 0, lib.stderr[-2000:]
