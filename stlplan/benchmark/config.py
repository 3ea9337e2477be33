"""What a sweep runs: scenario sources x team sizes x seeds x planners, from a file or a preset.

A sweep configuration is a small TOML or YAML document (or a preset name,
:data:`PRESETS`)::

    name = "forest-small"
    time_limit = 30.0          # s of planning per run (start-up not counted)
    memory_mb = 4096           # address-space cap of each run's process
    seeds = "0-4"              # or a list [0, 1, 2]
    trajectories = false       # keep each run's trajectories in the runs file

    [[scenarios]]
    env = "forest"             # one of stlplan.envs.ENV_NAMES ...
    sizes = [2, 4, 8]
    options = { density = 0.1 }

    [[scenarios]]
    files = ["my/*.json"]      # ... or scenario files (sizes do not apply) ...

    [[scenarios]]
    stgcs = "simple2d"         # ... or the ST-GCS benchmark (seeds are its instance numbers 0-11)
    sizes = [1, 2, 3]
    seeds = [0, 1]             # a source's own seeds replace the sweep's

    [[scenarios]]
    env = "forest"
    sizes = [2, 4]
    model = "single_integrator"   # the robots as single integrators (their v_max, 2-norm): source "forest-si"

    [[planners]]
    name = "stlcbot"
    [[planners]]
    name = "stlcbot"
    label = "stlcbot-wide"     # the same planner twice needs a label
    params = { "window.scale" = 1.2 }

Every field is checked when the configuration is loaded
(:func:`load_config`): an unknown key, a bad value or an unknown planner is
a :class:`~stlplan.errors.ParameterError` naming the field
(``planners[1].name: unknown planner 'stlcbt' ...``), before any run starts.
"""

from __future__ import annotations

import glob
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError

__all__ = ["Source", "PlannerEntry", "SweepConfig", "Run", "load_config", "config_from_dict", "PRESETS",
           "PAPER_PLANNERS"]

#: the paper's ten planners (Table I and Fig. 4 of Raxit, Newaz et al.), by registered name
PAPER_PLANNERS = ("stlcbot", "kcbot", "ppcbot", "stlrrt", "krrt", "pprrt", "pbs-stgcs", "sp-stgcs", "rp-stgcs",
                  "sp-strrtstar")


@dataclass(frozen=True)
class Source:
    """Where a run's scenario comes from: a generated environment (``env``, with ``sizes`` and
    ``options``), scenario ``files``, or an ST-GCS benchmark map (``stgcs``, with ``sizes``);
    ``seeds``, when given, replace the sweep's seeds for this source."""

    kind: str  # "env" | "files" | "stgcs"
    name: str = ""
    sizes: tuple[int, ...] = ()
    options: dict = field(default_factory=dict)
    files: tuple[str, ...] = ()
    model: str = ""  # "" as the scenario says, or "single_integrator" (the robots' v_max, 2-norm)
    seeds: tuple[int, ...] = ()  # () the sweep's seeds

    def to_dict(self) -> dict:
        d = {"files": list(self.files)} if self.kind == "files" else {self.kind: self.name, "sizes": list(self.sizes)}
        if self.seeds:
            d["seeds"] = list(self.seeds)
        if self.options:
            d["options"] = dict(self.options)
        if self.model:
            d["model"] = self.model
        return d


@dataclass(frozen=True)
class PlannerEntry:
    """A registered planner (``name``, ``NAME+smooth`` included) with parameter overrides; ``label``
    names it in the runs and the report (default: the name)."""

    name: str
    params: dict = field(default_factory=dict)
    label: str = ""

    @property
    def key(self) -> str:
        return self.label or self.name


@dataclass(frozen=True)
class Run:
    """One run of a sweep: a scenario (source, team size ``n``, ``seed``) solved by one planner."""

    source: str        # the source's label: the env name, the file, or "stgcs:<map>"
    kind: str
    scenario_ref: str  # env name, file path or ST-GCS map
    n: int             # team size (0 for a file: taken from the file)
    seed: int
    planner: PlannerEntry
    time_limit: float
    options: dict = field(default_factory=dict)
    model: str = ""

    @property
    def key(self) -> str:
        """A stable id of the run: the same configuration gives the same keys (resuming skips them)."""
        doc = {"source": self.source, "scenario": self.scenario_ref, "n": self.n, "seed": self.seed,
               "options": self.options, "planner": self.planner.name, "label": self.planner.key,
               "params": self.planner.params, "time_limit": self.time_limit}
        if self.model:
            doc["model"] = self.model
        return hashlib.sha1(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        return {"source": self.source, "kind": self.kind, "scenario_ref": self.scenario_ref, "n": self.n,
                "seed": self.seed, "options": self.options, "model": self.model, "planner": self.planner.name,
                "label": self.planner.key, "params": self.planner.params, "time_limit": self.time_limit}

    @staticmethod
    def from_dict(d: dict) -> "Run":
        return Run(d["source"], d["kind"], d["scenario_ref"], int(d["n"]), int(d["seed"]),
                   PlannerEntry(d["planner"], dict(d.get("params") or {}), d.get("label") or ""),
                   float(d["time_limit"]), dict(d.get("options") or {}), d.get("model") or "")


@dataclass(frozen=True)
class SweepConfig:
    """A whole sweep: its ``name``, the scenario ``sources``, ``seeds``, ``planners``, the planning
    ``time_limit`` [s] of each run, the ``memory_mb`` cap of each run's process [MiB], the wall-clock
    ``grace`` [s] a run gets beyond its time limit (start-up, verification) before it is killed, and
    whether the runs file keeps ``trajectories``."""

    name: str
    sources: tuple[Source, ...]
    seeds: tuple[int, ...]
    planners: tuple[PlannerEntry, ...]
    time_limit: float = 60.0
    memory_mb: int = 4096
    grace: float = 60.0
    trajectories: bool = False

    def runs(self) -> list[Run]:
        """Every run, in a fixed order: source, size, seed, planner (so a planner's cells fill together)."""
        out = []
        for s in self.sources:
            if s.kind == "files":
                refs = [(f, 0) for f in s.files]
            else:
                refs = [(s.name, n) for n in s.sizes]
            label = s.name if s.kind == "env" else f"stgcs:{s.name}" if s.kind == "stgcs" else ""
            for ref, n in refs:
                src = (label or Path(ref).stem) + ("-si" if s.model else "")
                for seed in s.seeds or self.seeds:
                    for p in self.planners:
                        out.append(Run(src, s.kind, ref, n, seed, p, self.time_limit, dict(s.options), s.model))
        return out

    def to_dict(self) -> dict:
        return {"name": self.name, "time_limit": self.time_limit, "memory_mb": self.memory_mb,
                "grace": self.grace, "trajectories": self.trajectories, "seeds": list(self.seeds),
                "scenarios": [s.to_dict() for s in self.sources],
                "planners": [{"name": p.name, **({"label": p.label} if p.label else {}),
                              **({"params": p.params} if p.params else {})} for p in self.planners]}


# --------------------------------------------------------------------------- presets
def _paper() -> dict:
    from ..envs import ENV_NAMES

    planners = [{"name": p} for p in PAPER_PLANNERS] + [{"name": "milp-stl"}, {"name": "stlcbot+smooth"},
                                                        {"name": "stlrrt+smooth"}]
    return {"name": "paper", "time_limit": 60.0, "seeds": "0-9",
            "scenarios": [{"env": e, "sizes": [2, 4, 6, 8, 10, 12, 50]} for e in ENV_NAMES], "planners": planners}


def _stgcs() -> dict:
    return {"name": "stgcs", "time_limit": 150.0, "seeds": "0-11",
            "scenarios": [{"stgcs": m, "sizes": list(range(1, 11))} for m in ("empty2d", "simple2d", "complex2d")],
            "planners": [{"name": p} for p in ("pbs-stgcs", "sp-stgcs", "rp-stgcs", "sp-strrtstar")]}


def _smoke() -> dict:
    return {"name": "smoke", "time_limit": 10.0, "seeds": [0, 1], "grace": 60.0,
            "scenarios": [{"env": "empty", "sizes": [2]}],
            "planners": [{"name": "stlcbot"}, {"name": "pprrt"}]}


#: preset sweeps by name: ``paper`` (the paper's comparison: four environments, 2-50 robots, ten
#: trials, its ten planners plus ``milp-stl`` and two ``+smooth`` variants), ``stgcs`` (the 360
#: ST-GCS instances, its 150 s limit, the four ST-GCS-paper planners) and ``smoke`` (four tiny runs
#: in seconds, the test suite's)
PRESETS = {"paper": _paper, "stgcs": _stgcs, "smoke": _smoke}


# --------------------------------------------------------------------------- loading and checking
def _seeds(v, where: str) -> tuple[int, ...]:
    if isinstance(v, str):
        out = []
        for part in v.split(","):
            a, dash, b = part.strip().partition("-")
            try:
                lo, hi = int(a), int(b) if dash else int(a)
            except ValueError:
                raise ParameterError(f"{where}: must be a list of seeds or a range like '0-9', got {v!r}") from None
            if lo < 0 or hi < lo:
                raise ParameterError(f"{where}: a range must be LOW-HIGH with 0 <= LOW <= HIGH, got {part!r}")
            out.extend(range(lo, hi + 1))
        v = out
    if not isinstance(v, list) or not v or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                     for s in v):
        raise ParameterError(f"{where}: must be a non-empty list of non-negative integers or a range like '0-9'")
    if len(set(v)) != len(v):
        raise ParameterError(f"{where}: a seed is listed twice")
    return tuple(v)


def _keys(d: dict, allowed: set, where: str) -> None:
    if not isinstance(d, dict):
        raise ParameterError(f"{where}: must be a table (mapping), got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            raise ParameterError(f"{where}.{k}: unknown key (known: {', '.join(sorted(allowed))})")


def _sizes(v, where: str) -> tuple[int, ...]:
    if not isinstance(v, list) or not v or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                                     for n in v):
        raise ParameterError(f"{where}: must be a non-empty list of team sizes >= 1")
    return tuple(v)


def _source(d, i: int, base: Path | None) -> Source:
    where = f"scenarios[{i}]"
    _keys(d, {"env", "files", "stgcs", "sizes", "options", "model", "seeds"}, where)
    kinds = [k for k in ("env", "files", "stgcs") if k in d]
    if len(kinds) != 1:
        raise ParameterError(f"{where}: give exactly one of env, files, stgcs")
    kind = kinds[0]
    model = d.get("model", "")
    if model not in ("", "single_integrator"):
        raise ParameterError(f"{where}.model: must be 'single_integrator' (the robots' v_max, 2-norm) or left out, "
                             f"got {model!r}")
    seeds = _seeds(d["seeds"], f"{where}.seeds") if "seeds" in d else ()
    if kind == "files":
        if "sizes" in d or "options" in d:
            raise ParameterError(f"{where}: sizes and options do not apply to scenario files")
        pats = d["files"] if isinstance(d["files"], list) else [d["files"]]
        files = []
        for pat in pats:
            if not isinstance(pat, str) or not pat:
                raise ParameterError(f"{where}.files: must be file paths or glob patterns")
            p = pat if base is None or Path(pat).is_absolute() else str(base / pat)
            hits = sorted(glob.glob(p)) if any(c in p for c in "*?[") else ([p] if Path(p).is_file() else [])
            if not hits:
                raise ParameterError(f"{where}.files: no scenario file matches {pat!r}")
            files.extend(hits)
        return Source("files", files=tuple(files), model=model, seeds=seeds)
    name = d[kind]
    if kind == "env":
        from ..envs import ALL_ENV_NAMES

        if name not in ALL_ENV_NAMES:
            raise ParameterError(f"{where}.env: unknown environment {name!r} (known: {', '.join(ALL_ENV_NAMES)})")
        opts = d.get("options", {})
        _keys(opts, _env_option_names(name), f"{where}.options")
    else:
        maps = ("empty2d", "simple2d", "complex2d")
        if name not in maps:
            raise ParameterError(f"{where}.stgcs: unknown ST-GCS map {name!r} (known: {', '.join(maps)})")
        if "options" in d:
            raise ParameterError(f"{where}.options: ST-GCS instances take no options")
        opts = {}
    if "sizes" not in d:
        raise ParameterError(f"{where}.sizes: missing (the team sizes to run)")
    return Source(kind, name, _sizes(d["sizes"], f"{where}.sizes"), dict(opts), model=model, seeds=seeds)


def _env_option_names(name: str) -> set:
    from dataclasses import fields

    from ..envs import options_class

    return {f.name for f in fields(options_class(name))}


def _planner(d, i: int) -> PlannerEntry:
    where = f"planners[{i}]"
    if isinstance(d, str):
        d = {"name": d}
    _keys(d, {"name", "params", "label"}, where)
    name, params, label = d.get("name"), d.get("params", {}), d.get("label", "")
    if not isinstance(name, str) or not name:
        raise ParameterError(f"{where}.name: missing (a registered planner, see `stlplan planners`)")
    if not isinstance(params, dict):
        raise ParameterError(f"{where}.params: must be a table of parameter overrides")
    if not isinstance(label, str):
        raise ParameterError(f"{where}.label: must be a string")
    from ..errors import DependencyError
    from ..planners import make_planner

    try:
        make_planner(name, **params)  # unknown planner or parameter: refused now, not in every run
    except DependencyError:
        pass  # recorded per run as an error: the sweep still runs the other planners
    except ParameterError as e:
        raise ParameterError(f"{where}: {e}") from None
    return PlannerEntry(name, dict(params), label)


def config_from_dict(doc, *, base: Path | None = None) -> SweepConfig:
    """Check a configuration document (as read from TOML/YAML) and build the :class:`SweepConfig`;
    relative scenario files are taken from ``base``."""
    _keys(doc, {"name", "time_limit", "memory_mb", "grace", "seeds", "trajectories", "scenarios", "planners"},
          "config")
    name = doc.get("name", "sweep")
    if not isinstance(name, str) or not name:
        raise ParameterError("name: must be a non-empty string")
    tl = doc.get("time_limit", 60.0)
    if isinstance(tl, bool) or not isinstance(tl, (int, float)) or not (tl > 0 and math.isfinite(tl)):
        raise ParameterError(f"time_limit: must be a positive number of seconds, got {tl!r}")
    mem = doc.get("memory_mb", 4096)
    if isinstance(mem, bool) or not isinstance(mem, int) or mem < 256:
        raise ParameterError(f"memory_mb: must be an integer >= 256 (MiB), got {mem!r}")
    grace = doc.get("grace", 60.0)
    if isinstance(grace, bool) or not isinstance(grace, (int, float)) or not (grace > 0 and math.isfinite(grace)):
        raise ParameterError(f"grace: must be a positive number of seconds, got {grace!r}")
    traj = doc.get("trajectories", False)
    if not isinstance(traj, bool):
        raise ParameterError(f"trajectories: must be true or false, got {traj!r}")
    srcs, pls = doc.get("scenarios"), doc.get("planners")
    if not isinstance(srcs, list) or not srcs:
        raise ParameterError("scenarios: must be a non-empty list of scenario sources")
    if not isinstance(pls, list) or not pls:
        raise ParameterError("planners: must be a non-empty list of planners")
    planners = tuple(_planner(p, i) for i, p in enumerate(pls))
    keys = [p.key for p in planners]
    for i, k in enumerate(keys):
        if k in keys[:i]:
            raise ParameterError(f"planners[{i}].label: {k!r} is used twice (give each entry its own label)")
    return SweepConfig(name, tuple(_source(s, i, base) for i, s in enumerate(srcs)),
                       _seeds(doc.get("seeds", [0]), "seeds"), planners, float(tl), mem, float(grace), traj)


def load_config(ref: str | Path) -> SweepConfig:
    """A preset by name (:data:`PRESETS`) or a TOML (``.toml``) / YAML (``.yaml``, ``.yml``) / JSON file."""
    if str(ref) in PRESETS:
        return config_from_dict(PRESETS[str(ref)]())
    path = Path(ref)
    if not path.is_file():
        raise ParameterError(f"config: no preset or file {str(ref)!r} (presets: {', '.join(PRESETS)})")
    text = path.read_text()
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            import tomllib

            doc = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            doc = yaml.safe_load(text)
        elif suffix == ".json":
            doc = json.loads(text)
        else:
            raise ParameterError(f"config: {path.name}: give a .toml, .yaml or .json file")
    except ParameterError:
        raise
    except Exception as e:  # the parser's own message carries line and column
        raise ParameterError(f"config: {path.name}: {str(e).splitlines()[0]}") from None
    return config_from_dict(doc, base=path.parent)
