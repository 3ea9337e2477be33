"""A run in its own process: ``python -m stlplan.benchmark.worker`` (what the sweep starts per run).

Reads one JSON document on standard input, ``{"run": {...}, "memory_mb": M, "trajectories": B}``,
caps its own address space at ``M`` MiB (``RLIMIT_AS``), asks Linux to kill it when its parent dies
(so a killed sweep leaves no run behind) and writes the run's record
(:func:`stlplan.benchmark.runs.execute_run`, plus ``peak_rss_mb``: the process's peak resident memory
[MiB]) as the last line of standard output. Whatever the
planners print goes to standard error, never into the record.
"""

from __future__ import annotations

import json
import os
import signal
import sys


def _die_with_parent() -> None:
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: an orphaned run ends at its own wall-clock limit
        pass


def _cap_memory(mb: int) -> None:
    try:
        import resource

        cap = int(mb) * 1024 * 1024
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            cap = min(cap, hard)
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    except (ImportError, ValueError, OSError):  # no resource module (Windows): no cap
        pass


def _peak_rss_mb() -> float | None:
    """This process's peak resident memory [MiB] (start-up, imports, solve and verification), None where unknown."""
    try:
        import resource

        kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    except (ImportError, OSError):
        return None
    return kb / (1024.0 * 1024.0) if sys.platform == "darwin" else kb / 1024.0  # bytes on macOS


def main() -> int:
    job = json.loads(sys.stdin.read())
    _die_with_parent()
    _cap_memory(job["memory_mb"])
    out = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # prints of planners and solvers go to stderr
    from .config import Run
    from .runs import execute_run, failure_record

    run = Run.from_dict(job["run"])
    try:
        rec = execute_run(run, trajectories=bool(job.get("trajectories")))
    except MemoryError:
        rec = failure_record(run, "error", f"out of memory (the run's cap is {job['memory_mb']} MiB)")
    except Exception as e:  # building the scenario or verifying failed: recorded, never a crash of the sweep
        text = str(e).splitlines()[0] if str(e) else "(no message)"
        rec = failure_record(run, "error", f"{type(e).__name__}: {text} (in the run's process, capped at "
                                           f"{job['memory_mb']} MiB)")
    rec["peak_rss_mb"] = _peak_rss_mb()
    from ..planners.plans import CLOCK

    rec["clock"] = CLOCK  # "process": the run's times are CPU seconds (STLPLAN_CLOCK)
    out.write(json.dumps(rec) + "\n")
    out.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
