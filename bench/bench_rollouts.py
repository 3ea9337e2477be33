"""RK4 unicycle rollouts: the compiled kernel against the numpy reference (same results), batch x steps.

Usage: ``python bench/bench_rollouts.py``; prints a markdown table (microseconds per call).
"""

import argparse

import time

import numpy as np

from stlplan.dynamics import rollout_commands
from stlplan.scenario import Unicycle


def bench(B, steps, backend, reps=200):
    lim = Unicycle()
    rng = np.random.default_rng(0)
    S0 = np.array([0.0, 0.0, 0.3, 0.5, 0.1])
    cmd = rng.uniform([0, -0.7], [1, 0.7], (B, 2))
    rollout_commands(S0, cmd, steps, 0.1, lim, backend=backend)  # warm
    t = time.perf_counter()
    for _ in range(reps):
        rollout_commands(S0, cmd, steps, 0.1, lim, backend=backend)
    return (time.perf_counter() - t) / reps * 1e6


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__).parse_args()
    print("| batch x steps | compiled [us] | numpy [us] | ratio |\n|---|---:|---:|---:|")
    for B, steps in ((11, 20), (200, 10), (1000, 20)):
        a, b = bench(B, steps, "compiled"), bench(B, steps, "numpy")
        print(f"| {B} x {steps} | {a:.0f} | {b:.0f} | {b / a:.1f}x |")
