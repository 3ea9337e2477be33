"""The JSON Schema of ``stlplan.scenario/1`` and its file ``stlplan/data/scenario.schema.json``.

:data:`SCENARIO_SCHEMA` checks the structure of a scenario document (the
loader, :func:`stlplan.scenario.scenario_from_dict`, checks the same fields
and the geometry besides, with messages that name the field). The file is
generated from it for outside tools, never edited by hand; a test checks
that they agree. Regenerate with
``python -c "from stlplan.schema import write_scenario_schema; write_scenario_schema()"``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["SCENARIO_SCHEMA", "SCHEMA_PATH", "scenario_schema_text", "write_scenario_schema"]

FORMAT = "stlplan.scenario/1"

#: where the generated schema file lives
SCHEMA_PATH = Path(__file__).resolve().parent / "data" / "scenario.schema.json"


def _num_schema(**kw):
    return {"type": "number", **kw}


_VEC2 = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
_SIZE2 = {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2, "maxItems": 2}
_WAYPOINTS = {"type": "array", "minItems": 1, "items": {
    "type": "array", "minItems": 2, "maxItems": 2, "prefixItems": [{"type": "number"}, _VEC2]}}


def _shape_schema(typ: str, *, moving: bool) -> dict:
    """One obstacle type; a moving one needs ``waypoints`` and may omit ``center``."""
    props = {"type": {"const": typ}}
    required = ["type"]
    if typ in ("box", "circle"):
        props["center"] = _VEC2
        if not moving:
            required.append("center")
    if typ == "box":
        props["size"] = _SIZE2
        required.append("size")
    elif typ == "circle":
        props["radius"] = _num_schema(exclusiveMinimum=0)
        required.append("radius")
    else:
        props["vertices"] = {"type": "array", "items": _VEC2, "minItems": 3}
        required.append("vertices")
    if moving:
        props["waypoints"] = _WAYPOINTS
        required.append("waypoints")
    return {"type": "object", "required": required, "additionalProperties": False, "properties": props}


def _dispatch(types: dict) -> dict:
    """An object whose ``type`` field picks one of ``types`` (if/then, so errors name the type)."""
    return {"type": "object", "required": ["type"],
            "properties": {"type": {"enum": list(types)}},
            "allOf": [{"if": {"properties": {"type": {"const": t}}}, "then": sch} for t, sch in types.items()]}


_UNICYCLE_SCHEMA = {"type": "object", "additionalProperties": False, "properties": {
    "model": {"const": "unicycle"},
    "v_min": _num_schema(maximum=0), "v_max": _num_schema(exclusiveMinimum=0),
    "a_max": _num_schema(exclusiveMinimum=0), "omega_max": _num_schema(exclusiveMinimum=0),
    "alpha_max": _num_schema(exclusiveMinimum=0)}}
_SINGLE_INTEGRATOR_SCHEMA = {"type": "object", "additionalProperties": False, "required": ["model"], "properties": {
    "model": {"const": "single_integrator"},
    "v_max": _num_schema(exclusiveMinimum=0), "norm": {"enum": ["2", "inf"]}}}

SCENARIO_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "stlplan.scenario/1",
    "title": "stlplan scenario, version 1",
    "description": "See FORMATS.md. Checks the structure; geometry (starts clear of obstacles, "
                   "bounds ordered, horizon long enough) is checked by stlplan.scenario.check_semantics.",
    "type": "object",
    "required": ["format", "bounds", "robots"],
    "additionalProperties": False,
    "properties": {
        "format": {"const": FORMAT},
        "name": {"type": "string", "minLength": 1},
        "bounds": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
        "obstacles": {"type": "array", "items": _dispatch(
            {t: _shape_schema(t, moving=False) for t in ("box", "circle", "polygon")})},
        "dynamic_obstacles": {"type": "array", "items": _dispatch(
            {t: _shape_schema(t, moving=True) for t in ("box", "circle", "polygon")})},
        "robots": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["start", "goal"], "additionalProperties": False,
            "properties": {
                "name": {"type": "string", "minLength": 1},
                "start": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 3},
                "goal": _VEC2,
                "shape": {"enum": ["box", "disc"]},
                "size": _num_schema(exclusiveMinimum=0),
                "start_time": _num_schema(minimum=0),
                "dynamics": {"oneOf": [_UNICYCLE_SCHEMA, _SINGLE_INTEGRATOR_SCHEMA]},
            }}},
        "dt": _num_schema(exclusiveMinimum=0),
        "horizon": _num_schema(exclusiveMinimum=0),
        "goal_radius": _num_schema(exclusiveMinimum=0),
        "epsilon": _num_schema(minimum=0),
        "spec": {"type": ["string", "null"]},
        "meta": {"type": "object"},
    },
}


def scenario_schema_text() -> str:
    """:data:`SCENARIO_SCHEMA` as the text of ``data/scenario.schema.json``."""
    return json.dumps(SCENARIO_SCHEMA, indent=1) + "\n"


def write_scenario_schema(path: str | os.PathLike | None = None) -> Path:
    """Export the scenario JSON Schema for outside tools (default :data:`SCHEMA_PATH`)."""
    from .jsonio import write_bytes_atomic

    p = Path(path) if path is not None else SCHEMA_PATH
    write_bytes_atomic(p, scenario_schema_text().encode())
    return p
