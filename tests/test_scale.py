"""Issue 22, scale: the CPU-second clock of benchmarks on a shared machine, and K-CBS's per-node bookkeeping."""

import json
import os
import subprocess
import sys

from stlplan.envs import make_env
from stlplan.planners import make_planner
from stlplan.verify import verify

_PROBE = """
import json, time
from stlplan.planners.plans import CLOCK, Deadline
d = Deadline(0.2)
time.sleep(0.3)                      # sleeping uses no CPU: only the wall clock moves
wall_expired = d.expired()
t0 = time.process_time()
while time.process_time() - t0 < 0.3:  # busy: both clocks move
    pass
print(json.dumps({"clock": CLOCK, "after_sleep": wall_expired, "after_work": d.expired()}))
"""


def _probe(clock):
    env = {k: v for k, v in os.environ.items() if k != "STLPLAN_CLOCK"}
    if clock is not None:
        env["STLPLAN_CLOCK"] = clock
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_deadlines_count_cpu_seconds_with_stlplan_clock_process():
    assert _probe(None) == {"clock": "wall", "after_sleep": True, "after_work": True}
    assert _probe("process") == {"clock": "process", "after_sleep": False, "after_work": True}


def test_kcbs_node_lengths_match_the_plans():
    # the nodes keep their parent's per-robot lengths: the solution's total length must be what its plans say
    import stlplan.planners.kcbs as kcbs

    seen = []
    orig = kcbs._Search._finish_node

    def hook(self, node, *a, **k):
        out = orig(self, node, *a, **k)
        seen.append((out.length, [p.path_length() for p in out.plans]))
        return out

    sc = make_env("empty", 8, 3)
    kcbs._Search._finish_node = hook
    try:
        res = make_planner("stlcbot").solve(sc, seed=3, time_limit=30)
    finally:
        kcbs._Search._finish_node = orig
    assert verify(sc, res).success
    assert len(seen) > 1  # a tree beyond the root
    for length, lens in seen:
        assert length == float(sum(lens))
