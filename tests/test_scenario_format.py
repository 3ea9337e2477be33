"""Tests of the scenario format ``stlplan.scenario/1`` (shared/spec/FORMATS.md).

Round trips, JSON and YAML loading, every field of FORMATS.md, defaults, a
table of bad documents with the exact error path, the JSON Schema file, and
fuzzing (hypothesis): nothing but ``ScenarioError`` ever comes out of the
loader, whatever it is fed.
"""

import copy
import json
import math

import jsonschema
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlplan.errors import ScenarioError
from stlplan.schema import SCHEMA_PATH, scenario_schema_text
from stlplan.scenario import (
    FORMAT,
    SCENARIO_SCHEMA,
    BoxObstacle,
    CircleObstacle,
    DynamicObstacle,
    PolygonObstacle,
    SingleIntegrator,
    Unicycle,
    check_semantics,
    indoor_lab,
    load_scenario,
    parse_scenario_text,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

VALIDATOR = jsonschema.Draft202012Validator(SCENARIO_SCHEMA)


# --------------------------------------------------------------------------- documents
def formats_example() -> dict:
    """The example of FORMATS.md, every field present, plus a second robot using the other options."""
    return {
        "format": "stlplan.scenario/1",
        "name": "indoor-3",
        "bounds": [-3.25, -2.75, 3.25, 2.75],
        "obstacles": [
            {"type": "box", "center": [1.0, 0.0], "size": [0.2, 0.2]},
            {"type": "circle", "center": [2.5, 2.0], "radius": 0.3},
            {"type": "polygon", "vertices": [[-2.5, 0.5], [-1.5, 0.5], [-1.5, 1.5]]},
        ],
        "dynamic_obstacles": [
            {"type": "circle", "radius": 0.15, "waypoints": [[0.0, [1.0, 1.0]], [4.0, [2.0, 1.5]]]},
            {"type": "box", "size": [0.2, 0.4], "waypoints": [[1.0, [-2.0, 2.0]]]},
            {"type": "polygon", "vertices": [[0, 0], [0.3, 0], [0, 0.3]],
             "waypoints": [[0.0, [-2.5, -2.5]], [2.0, [-2.0, -2.5]], [5.0, [-2.0, -2.0]]]},
        ],
        "robots": [
            {"name": "r0", "start": [0.50, 1.35, 0.0], "goal": [-0.18, -0.90],
             "shape": "box", "size": 0.17, "start_time": 0.0,
             "dynamics": {"model": "unicycle", "v_min": 0.0, "v_max": 1.0, "a_max": 0.5,
                          "omega_max": 0.6981, "alpha_max": 2.0472}},
            {"name": "r1", "start": [-1.87, -0.57], "goal": [2.8, 0.1], "shape": "disc", "size": 0.1,
             "start_time": 2.5, "dynamics": {"model": "single_integrator", "v_max": 0.5, "norm": "inf"}},
            {"name": "r2", "start": [0.16, -2.0, 1.2], "goal": [0.05, 0.82],
             "dynamics": {"model": "single_integrator", "v_max": 2.0, "norm": "2"}},
        ],
        "dt": 0.1,
        "horizon": 60.0,
        "goal_radius": 0.3,
        "epsilon": 0.01,
        "spec": "G[0,10] (dist_inf(r0, r1) > 0.5) & F[0,50] (x(r2) > 0)",
        "meta": {"note": "anything", "n": [1, 2]},
    }


def minimal() -> dict:
    return {"format": FORMAT, "bounds": [0, 0, 10, 10], "robots": [{"start": [1, 1], "goal": [5, 5]}]}


GOOD_DOCS = {
    "formats_example": formats_example(),
    "minimal": minimal(),
    "indoor_lab": scenario_to_dict(indoor_lab()),
    "spec_null": {**minimal(), "spec": None},
    "blank_spec_is_none": {**minimal(), "spec": "   "},
    "empty_lists": {**minimal(), "obstacles": [], "dynamic_obstacles": []},
    "int_numbers": {**minimal(), "dt": 1, "horizon": 30, "epsilon": 0},
    "reversing": {**minimal(), "robots": [{"name": "r0", "start": [1, 1], "goal": [8, 8],
                                           "dynamics": {"model": "unicycle", "v_min": -0.5, "v_max": 0.5}}]},
    "any_robot_names": {**minimal(), "bounds": [0, 0, 14, 10], "robots": [
        {"name": n, "start": [1 + 2 * i, 1], "goal": [1 + 2 * i, 8]}
        for i, n in enumerate(["amr-01", "uav.2", "Turtle Bot 3", "ロボット1", "G", " "])],
        "spec": 'G[0,60](clear("amr-01", "uav.2") > 0.1) & F[0,60](reach("ロボット1", 0.5)) & F x("G") > 0'},
}


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("name", sorted(GOOD_DOCS))
def test_round_trip(name):
    sc = scenario_from_dict(copy.deepcopy(GOOD_DOCS[name]))
    d = scenario_to_dict(sc)
    sc2 = scenario_from_dict(d)
    assert sc2 == sc
    assert scenario_to_dict(sc2) == d
    assert json.loads(json.dumps(d)) == d  # plain JSON values only
    assert sc2.meta == sc.meta


def test_json_and_yaml_files(tmp_path):
    doc = formats_example()
    ref = scenario_from_dict(copy.deepcopy(doc))
    (tmp_path / "a.json").write_text(json.dumps(doc))
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(doc))
    (tmp_path / "a.yml").write_text(yaml.safe_dump(doc, default_flow_style=True))
    for f in ("a.json", "a.yaml", "a.yml"):
        assert load_scenario(tmp_path / f) == ref
    save_scenario(ref, tmp_path / "out" / "b.json")
    back = load_scenario(tmp_path / "out" / "b.json")
    assert back == ref and back.meta == ref.meta
    assert parse_scenario_text(yaml.safe_dump(doc), suffix=".YAML") == ref


def test_every_field_is_read():
    sc = scenario_from_dict(formats_example())
    assert sc.name == "indoor-3" and sc.bounds == (-3.25, -2.75, 3.25, 2.75)
    assert sc.obstacles == (BoxObstacle((1.0, 0.0), (0.2, 0.2)), CircleObstacle((2.5, 2.0), 0.3),
                            PolygonObstacle(((-2.5, 0.5), (-1.5, 0.5), (-1.5, 1.5))))
    d0, d1, d2 = sc.dynamic_obstacles
    assert isinstance(d0, DynamicObstacle) and d0.shape == CircleObstacle((0.0, 0.0), 0.15)
    assert d0.times == (0.0, 4.0) and d0.points == ((1.0, 1.0), (2.0, 1.5))
    np.testing.assert_allclose(d0.position([-1.0, 2.0, 9.0]), [[1.0, 1.0], [1.5, 1.25], [2.0, 1.5]])
    assert d1.shape == BoxObstacle((0.0, 0.0), (0.2, 0.4)) and d1.points == ((-2.0, 2.0),)
    assert isinstance(d2.shape, PolygonObstacle) and len(d2.times) == 3
    assert d2.at(1.0).vertices()[0] == pytest.approx([-2.25, -2.5])
    r0, r1, r2 = sc.robots
    assert r0.start == (0.5, 1.35, 0.0) and r0.shape == "box" and r0.size == 0.17
    assert r0.dynamics == Unicycle(0.0, 1.0, 0.5, 0.6981, 2.0472)
    assert r1.start == (-1.87, -0.57, 0.0)  # theta defaults to 0
    assert r1.shape == "disc" and r1.start_time == 2.5
    assert r1.dynamics == SingleIntegrator(0.5, "inf") and r1.v_max == 0.5
    assert r2.start[2] == 1.2 and r2.dynamics == SingleIntegrator(2.0, "2")
    assert (sc.dt, sc.horizon, sc.goal_radius, sc.epsilon) == (0.1, 60.0, 0.3, 0.01)
    assert sc.spec.startswith("G[0,10]")
    assert sc.meta == {"note": "anything", "n": [1, 2]}
    assert sc.robot("r1") is r1 and sc.robot_index("r2") == 2 and sc.n_robots == 3


def test_defaults_applied():
    sc = scenario_from_dict(minimal())
    r = sc.robots[0]
    assert sc.name == "unnamed" and r.name == "r0"
    assert r.shape == "box" and r.size == 0.2 and r.start_time == 0.0 and r.start == (1.0, 1.0, 0.0)
    assert r.dynamics == Unicycle() == Unicycle(0.0, 1.0, 0.5, 0.6981, 2.0472)
    assert (sc.dt, sc.horizon, sc.goal_radius, sc.epsilon, sc.spec) == (0.1, 60.0, 0.3, 0.0, None)
    assert sc.obstacles == () and sc.dynamic_obstacles == () and sc.meta == {}
    si = scenario_from_dict({**minimal(), "robots": [
        {"start": [1, 1], "goal": [2, 2], "dynamics": {"model": "single_integrator"}}]})
    assert si.robots[0].dynamics == SingleIntegrator(1.0, "2")
    partial = scenario_from_dict({**minimal(), "robots": [
        {"start": [1, 1], "goal": [2, 2], "dynamics": {"v_max": 2.0}}]})
    assert partial.robots[0].dynamics == Unicycle(v_max=2.0)


def test_robot_names_are_any_strings():
    """FORMATS.md: a name is any non-empty string, unique; kept exactly as written."""
    names = ["amr-01", "uav.2", "Turtle Bot 3", "ロボット1", "G", "inf", 'say "hi"\\', "tab\there", "r0"]
    doc = {**minimal(), "bounds": [0, 0, 30, 10], "robots": [
        {"name": n, "start": [1 + 3 * i, 1], "goal": [1 + 3 * i, 8]} for i, n in enumerate(names)]}
    sc = scenario_from_dict(doc)
    assert [r.name for r in sc.robots] == names
    assert [r.name for r in scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc)))).robots] == names
    assert [r.name for r in parse_scenario_text(yaml.safe_dump(scenario_to_dict(sc)), suffix=".yaml").robots] == names
    assert list(VALIDATOR.iter_errors(doc)) == []


def test_default_names_never_take_an_explicit_name():
    def names(robots):
        doc = {**minimal(), "bounds": [0, 0, 30, 10],
               "robots": [{**r, "start": [1 + 3 * i, 1], "goal": [1 + 3 * i, 8]} for i, r in enumerate(robots)]}
        return [r.name for r in scenario_from_dict(doc).robots]

    assert names([{}, {}, {}]) == ["r0", "r1", "r2"]
    assert names([{}, {"name": "r0"}]) == ["r1", "r0"]
    assert names([{}, {"name": "r0"}, {"name": "r1"}, {}]) == ["r2", "r0", "r1", "r3"]
    assert names([{"name": "r1"}, {}, {}]) == ["r1", "r2", "r3"]
    assert names([{}, {}, {"name": "r1"}, {"name": "r3"}]) == ["r0", "r2", "r1", "r3"]
    assert names([{}, {"name": "amr-01"}]) == ["r0", "amr-01"]


def test_moving_shape_center_is_an_offset():
    doc = {**minimal(), "dynamic_obstacles": [
        {"type": "circle", "center": [0.5, 0.0], "radius": 0.2, "waypoints": [[0, [7, 7]], [1, [8, 7]]]}]}
    d = scenario_from_dict(doc).dynamic_obstacles[0]
    assert d.points == ((7.5, 7.0), (8.5, 7.0)) and d.shape.center == (0.0, 0.0)


def test_inf_norm_single_integrator_horizon_uses_the_inf_norm():
    """(3, 4) is 5 m Euclidean but 4 s for a per-axis speed limit of 1 m/s."""
    doc = {**minimal(), "horizon": 4.5, "robots": [
        {"start": [1, 1], "goal": [4, 5], "dynamics": {"model": "single_integrator", "v_max": 1.0, "norm": "inf"}}]}
    scenario_from_dict(doc)
    doc["robots"][0]["dynamics"]["norm"] = "2"
    with pytest.raises(ScenarioError, match=r"^horizon: too short for r0"):
        scenario_from_dict(doc)


def test_semantic_false_skips_geometry():
    doc = {**minimal(), "obstacles": [{"type": "box", "center": [1, 1], "size": [1, 1]}]}
    sc = scenario_from_dict(doc, semantic=False)
    with pytest.raises(ScenarioError, match=r"^robots\[0\]\.start: footprint is inside"):
        check_semantics(sc)


# --------------------------------------------------------------------------- bad documents
def _with(path, value, base=None):
    """``base`` (default: FORMATS example) with the field at ``path`` set (``...`` deletes it)."""
    d = copy.deepcopy(formats_example() if base is None else base)
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is ...:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


TWO = {**minimal(), "robots": [{"start": [1, 1], "goal": [5, 5]}, {"start": [3, 1], "goal": [5, 8]}]}

BAD = [
    # (id, document, exact start of the message)
    ("not_object", [1, 2], "scenario: must be an object, got list"),
    ("format_missing", _with(["format"], ...), "format: must be 'stlplan.scenario/1', got None"),
    ("format_bad", _with(["format"], "stlplan.scenario/2"),
     "format: must be 'stlplan.scenario/1', got 'stlplan.scenario/2'"),
    ("unknown_top", _with(["colour"], "red"), "colour: unknown field"),
    ("name_empty", _with(["name"], ""), "name: must be a non-empty string"),
    ("bounds_missing", _with(["bounds"], ...), "bounds: must be a list of 4 numbers"),
    ("bounds_len", _with(["bounds"], [0, 0, 1]), "bounds: must have 4 entries, got 3"),
    ("bounds_str", _with(["bounds", 1], "0"), "bounds[1]: must be a number, got str"),
    ("bounds_bool", _with(["bounds", 0], True), "bounds[0]: must be a number, got bool"),
    ("bounds_order", _with(["bounds"], [1, 0, 0, 1]), "bounds: xmin must be < xmax"),
    ("bounds_order_y", _with(["bounds"], [0, 1, 1, 1]), "bounds: ymin must be < ymax"),
    ("obstacles_not_list", _with(["obstacles"], {}), "obstacles: must be a list, got dict"),
    ("obstacle_type", _with(["obstacles", 0, "type"], "ellipse"),
     "obstacles[0].type: must be 'box', 'circle' or 'polygon', got 'ellipse'"),
    ("obstacle_unknown", _with(["obstacles", 0, "height"], 1), "obstacles[0].height: unknown field"),
    ("box_no_size", _with(["obstacles", 0, "size"], ...), "obstacles[0].size: must be a list of 2 numbers"),
    ("box_size_zero", _with(["obstacles", 0, "size"], [0.2, 0]), "obstacles[0].size[1]: must be > 0"),
    ("circle_radius", _with(["obstacles", 1, "radius"], -1), "obstacles[1].radius: must be > 0"),
    ("circle_no_center", _with(["obstacles", 1, "center"], ...), "obstacles[1].center: must be a list of 2"),
    ("poly_two", _with(["obstacles", 2, "vertices"], [[0, 0], [1, 1]]),
     "obstacles[2].vertices: must have at least 3 vertices"),
    ("poly_bowtie", _with(["obstacles", 2, "vertices"], [[0, 0], [1, 1], [1, 0], [0, 1]]),
     "obstacles[2].vertices: must form a simple polygon with positive area"),
    ("poly_flat", _with(["obstacles", 2, "vertices"], [[0, 0], [1, 1], [2, 2]]),
     "obstacles[2].vertices: must form a simple polygon"),
    ("poly_vertex", _with(["obstacles", 2, "vertices", 1], [0, "a"]),
     "obstacles[2].vertices[1][1]: must be a number, got str"),
    ("dyn_no_waypoints", _with(["dynamic_obstacles", 0, "waypoints"], []),
     "dynamic_obstacles[0].waypoints: must have at least one waypoint"),
    ("dyn_waypoint_shape", _with(["dynamic_obstacles", 0, "waypoints", 0], [0.0, 1.0, 1.0]),
     "dynamic_obstacles[0].waypoints[0]: must be [t, [x, y]]"),
    ("dyn_times", _with(["dynamic_obstacles", 0, "waypoints", 1, 0], 0.0),
     "dynamic_obstacles[0].waypoints[1][0]: waypoint times must increase"),
    ("dyn_unknown", _with(["dynamic_obstacles", 0, "speed"], 1), "dynamic_obstacles[0].speed: unknown field"),
    ("robots_empty", _with(["robots"], []), "robots: must list at least one robot"),
    ("robots_missing", _with(["robots"], ...), "robots: must list at least one robot"),
    ("robot_not_object", _with(["robots", 1], "r1"), "robots[1]: must be an object, got str"),
    ("robot_unknown", _with(["robots", 0, "colour"], "red"), "robots[0].colour: unknown field"),
    ("robot_size", _with(["robots", 2, "size"], 0), "robots[2].size: must be > 0"),
    ("robot_size_neg", _with(["robots", 2, "size"], -0.1), "robots[2].size: must be > 0"),
    ("robot_name_empty", _with(["robots", 1, "name"], ""), "robots[1].name: must be a non-empty string, got ''"),
    ("robot_name_number", _with(["robots", 0, "name"], 3), "robots[0].name: must be a non-empty string, got int"),
    ("robot_name_null", _with(["robots", 2, "name"], None), "robots[2].name: must be a non-empty string, got NoneType"),
    ("robot_name_list", _with(["robots", 0, "name"], ["r0"]), "robots[0].name: must be a non-empty string, got list"),
    ("robot_name_dup", _with(["robots", 2, "name"], "r0"),
     "robots[2].name: duplicate robot name 'r0' (also robots[0])"),
    ("robot_name_dup_any", _with(["robots", 2, "name"], "amr-01", _with(["robots", 0, "name"], "amr-01")),
     "robots[2].name: duplicate robot name 'amr-01' (also robots[0])"),
    ("start_missing", _with(["robots", 0, "start"], ...), "robots[0].start: must be a list of 2 or 3 numbers"),
    ("start_len", _with(["robots", 0, "start"], [0, 0, 0, 0]), "robots[0].start: must have 2 or 3 entries, got 4"),
    ("goal_len", _with(["robots", 0, "goal"], [0, 0, 0]), "robots[0].goal: must have 2 entries, got 3"),
    ("start_nan", _with(["robots", 0, "start", 0], float("nan")), "robots[0].start[0]: must be finite"),
    ("shape_bad", _with(["robots", 0, "shape"], "circle"), "robots[0].shape: must be 'box' or 'disc', got 'circle'"),
    ("start_time_neg", _with(["robots", 0, "start_time"], -1), "robots[0].start_time: must be >= 0"),
    ("dynamics_not_object", _with(["robots", 0, "dynamics"], "unicycle"),
     "robots[0].dynamics: must be an object, got str"),
    ("model_bad", _with(["robots", 0, "dynamics", "model"], "car"),
     "robots[0].dynamics.model: must be 'unicycle' or 'single_integrator', got 'car'"),
    ("unicycle_norm", _with(["robots", 0, "dynamics", "norm"], "inf"), "robots[0].dynamics.norm: unknown field"),
    ("si_a_max", _with(["robots", 1, "dynamics", "a_max"], 1.0), "robots[1].dynamics.a_max: unknown field"),
    ("norm_bad", _with(["robots", 1, "dynamics", "norm"], "1"),
     "robots[1].dynamics.norm: must be '2' or 'inf', got '1'"),
    ("v_max_zero", _with(["robots", 1, "dynamics", "v_max"], 0), "robots[1].dynamics.v_max: must be > 0"),
    ("a_max_zero", _with(["robots", 0, "dynamics", "a_max"], 0.0), "robots[0].dynamics.a_max: must be > 0"),
    ("v_min_pos", _with(["robots", 0, "dynamics", "v_min"], 0.2), "robots[0].dynamics.v_min: must be <= 0"),
    ("v_min_gt_v_max", _with(["robots", 0, "dynamics", "v_min"], 2.0), "robots[0].dynamics.v_min: must be <= 0"),
    ("dt_zero", _with(["dt"], 0), "dt: must be > 0"),
    ("dt_str", _with(["dt"], "0.1"), "dt: must be a number, got str"),
    ("dt_gt_horizon", _with(["dt"], 100.0), "dt: must be <= horizon"),
    ("horizon_inf", _with(["horizon"], float("inf")), "horizon: must be finite"),
    ("horizon_huge_int", _with(["horizon"], 10**400), "horizon: must be finite"),
    ("goal_radius_zero", _with(["goal_radius"], 0), "goal_radius: must be > 0"),
    ("epsilon_neg", _with(["epsilon"], -0.01), "epsilon: must be >= 0"),
    ("spec_type", _with(["spec"], 3), "spec: must be a string in the STL grammar or null"),
    ("spec_syntax", _with(["spec"], "G[0,10] (x(r0) >"), "spec: "),
    ("spec_unknown_robot", _with(["spec"], "F (x(r9) > 0)"),
     "spec: column 4: x(r9): unknown robot 'r9' (robots: 'r0', 'r1', 'r2')"),
    ("spec_unknown_signal", _with(["spec"], "G[0,60](!inbox(r1, 4, 2.5, 6, 5.5))"),
     "spec: column 10: inbox(r1, 4, 2.5, 6, 5.5): unknown signal 'inbox' (did you mean 'in_box'? built-ins: "),
    ("spec_arity", _with(["spec"], "F[0,60] reach(r0)"), "spec: column 9: reach(r0) takes 2 arguments (robot, radius), got 1"),
    ("spec_swapped", _with(["spec"], "F[0,60] reach(0.3, r0)"),
     "spec: column 9: reach(0.3, r0): argument 1 (robot) must be a robot name, got the number 0.3"),
    ("meta_type", _with(["meta"], [1]), "meta: must be an object"),
    # semantic checks
    ("start_outside_bounds", _with(["robots", 0, "start"], [3.2, 0.0]),
     "robots[0].start: footprint leaves the bounds by"),
    ("goal_outside_bounds", _with(["robots", 2, "goal"], [0.0, -2.7]),
     "robots[2].goal: footprint leaves the bounds by"),
    ("start_in_obstacle", _with(["robots", 0, "start"], [1.0, 0.1]),
     "robots[0].start: footprint is inside or touching an obstacle"),
    ("goal_in_obstacle", _with(["robots", 1, "goal"], [2.5, 2.0]),
     "robots[1].goal: footprint is inside or touching an obstacle"),
    ("start_hit_by_moving", _with(["robots", 1, "start"], [-2.0, 1.9]),
     "robots[1].start: footprint is hit by a moving obstacle at its start_time"),
    ("starts_overlap", _with(["robots", 1, "start"], [1.3, 1.0], TWO), "robots[1].start: footprint overlaps robots[0] (r0)'s start"),
    ("goals_overlap", _with(["robots", 1, "goal"], [5.3, 5.3], TWO), "robots[1].goal: footprint overlaps robots[0] (r0)'s goal"),
    ("horizon_short", _with(["horizon"], 3.0), "horizon: too short for r1"),
    ("horizon_short_start_time", _with(["robots", 0, "start_time"], 59.0, {**minimal(), "horizon": 60}),
     "horizon: too short for r0"),
]


@pytest.mark.parametrize("doc,expected", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_document_names_the_field(doc, expected):
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(doc)
    assert str(ei.value).startswith(expected), str(ei.value)


def test_start_touching_obstacle_within_epsilon():
    doc = {**minimal(), "obstacles": [{"type": "box", "center": [2.0, 1.0], "size": [1.0, 1.0]}],
           "robots": [{"start": [1.0, 1.0], "goal": [5, 5]}]}  # footprint gap 0.3 m
    scenario_from_dict(doc)
    doc["epsilon"] = 0.3
    with pytest.raises(ScenarioError, match=r"^robots\[0\]\.start: footprint is inside or touching"):
        scenario_from_dict(doc)


def test_bad_text_and_files(tmp_path):
    with pytest.raises(ScenarioError, match=r"^scenario: not valid JSON"):
        parse_scenario_text("{")
    with pytest.raises(ScenarioError, match=r"^scenario: not valid YAML"):
        parse_scenario_text("a: [", suffix=".yaml")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(ScenarioError, match="not a text file"):
        load_scenario(tmp_path / "bin.json")
    with pytest.raises(ScenarioError, match=r"^dt: must be finite"):
        parse_scenario_text(json.dumps(minimal())[:-1] + ', "dt": NaN}')


# --------------------------------------------------------------------------- the JSON Schema
def test_schema_file_matches_the_model():
    assert SCHEMA_PATH.read_text() == scenario_schema_text(), \
        "regenerate: python -c 'from stlplan.schema import write_scenario_schema; write_scenario_schema()'"
    assert json.loads(SCHEMA_PATH.read_text()) == SCENARIO_SCHEMA
    jsonschema.Draft202012Validator.check_schema(SCENARIO_SCHEMA)


@pytest.mark.parametrize("name", sorted(GOOD_DOCS))
def test_schema_accepts_good_documents(name):
    doc = copy.deepcopy(GOOD_DOCS[name])
    assert list(VALIDATOR.iter_errors(doc)) == []
    assert list(VALIDATOR.iter_errors(scenario_to_dict(scenario_from_dict(doc)))) == []


def test_schema_accepts_generated_scenarios():
    from stlplan.envs import ENV_NAMES, make_env

    for name in ENV_NAMES:
        assert list(VALIDATOR.iter_errors(json.loads(json.dumps(scenario_to_dict(make_env(name, 3, 0)))))) == []


def test_schema_accepts_imported_stgcs_scenarios():
    from stlplan.importers import load_stgcs, stgcs_data_dir

    try:
        stgcs_data_dir()
    except ScenarioError:
        pytest.skip("ST-GCS anchor data (shared/anchors/stgcs) not found beside this checkout")
    doc = json.loads(json.dumps(scenario_to_dict(load_stgcs("simple2d", 3, 1))))
    assert list(VALIDATOR.iter_errors(doc)) == []


STRUCTURAL_IDS = {"not_object", "format_missing", "format_bad", "unknown_top", "name_empty", "bounds_missing",
                "bounds_len", "bounds_str", "obstacles_not_list", "obstacle_type", "obstacle_unknown",
                "box_no_size", "box_size_zero", "circle_radius", "circle_no_center", "poly_two", "poly_vertex",
                "dyn_no_waypoints", "dyn_waypoint_shape", "dyn_unknown", "robots_empty", "robots_missing",
                "robot_not_object", "robot_unknown", "robot_size", "robot_name_empty", "robot_name_number",
                "robot_name_null", "robot_name_list", "start_missing", "start_len", "goal_len", "shape_bad", "start_time_neg",
                "dynamics_not_object", "model_bad", "unicycle_norm", "si_a_max", "norm_bad", "v_max_zero",
                "a_max_zero", "v_min_pos", "dt_zero", "dt_str", "goal_radius_zero", "epsilon_neg", "spec_type",
                "meta_type", "bounds_bool"}
STRUCTURAL = [b for b in BAD if b[0] in STRUCTURAL_IDS]


@pytest.mark.parametrize("doc", [b[1] for b in STRUCTURAL], ids=[b[0] for b in STRUCTURAL])
def test_schema_rejects_structural_errors(doc):
    assert list(VALIDATOR.iter_errors(doc)), "the schema accepted a structurally bad document"


def test_schema_table_names_exist():
    assert len(STRUCTURAL) == len(STRUCTURAL_IDS)


# --------------------------------------------------------------------------- fuzzing
_LEAVES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-(10**30), max_value=10**30),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(["box", "circle", "polygon", "disc", "unicycle", "single_integrator", "inf", "2", FORMAT,
                     "G[0,1] x(r0) > 0", "F (", "r0"]),
)
_JSONISH = st.recursive(
    _LEAVES,
    lambda kids: st.one_of(st.lists(kids, max_size=5),
                           st.dictionaries(st.sampled_from(sorted(set(formats_example()) | {"type", "center",
                                           "size", "radius", "vertices", "waypoints", "start", "goal", "shape",
                                           "dynamics", "model", "v_max", "norm", "x"})) | st.text(max_size=5),
                                           kids, max_size=6)),
    max_leaves=25,
)


def _raises_only_scenario_error(fn, *args, **kw):
    try:
        fn(*args, **kw)
    except ScenarioError:
        pass


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_JSONISH)
def test_fuzz_random_values(doc):
    _raises_only_scenario_error(scenario_from_dict, doc)
    if isinstance(doc, dict):
        _raises_only_scenario_error(scenario_from_dict, {"format": FORMAT, **doc})


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated_documents(draw):
    doc = formats_example()
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["delete", "replace", "retype", "duplicate", "scale"]))
        key = path[-1]
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(_JSONISH)
        elif op == "retype":
            v = parent[key]
            parent[key] = (str(v) if not isinstance(v, str) else draw(st.sampled_from([[v], {"v": v}, 1.0, None])))
        elif op == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
        elif op == "scale" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            f = draw(st.sampled_from([-1, 0, 1e300, 1e-300, "huge int"]))
            try:
                parent[key] = 10**400 if f == "huge int" else parent[key] * f
            except OverflowError:  # a huge int (an earlier mutation) times a float
                parent[key] = 10**400
    return doc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_documents())
def test_fuzz_mutated_documents(doc):
    _raises_only_scenario_error(scenario_from_dict, doc)
    try:
        text = json.dumps(doc)
    except (ValueError, OverflowError):
        return
    _raises_only_scenario_error(parse_scenario_text, text)
    _raises_only_scenario_error(parse_scenario_text, text, suffix=".yaml")  # JSON is YAML too


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_fuzz_random_text(text):
    for suffix in (".json", ".yaml"):
        _raises_only_scenario_error(parse_scenario_text, text, suffix=suffix)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_random_bytes(data):
    for text in (data.decode("latin-1"), data.decode("utf-8", errors="surrogateescape")):
        for suffix in (".json", ".yml"):
            _raises_only_scenario_error(parse_scenario_text, text, suffix=suffix)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=100))
def test_fuzz_random_files(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    p.write_bytes(data)
    _raises_only_scenario_error(load_scenario, p)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("GFU!&|()[],<>=-+*/ 0123456789.x_r(0)1infandortrue")), max_size=60))
def test_fuzz_spec_strings(spec):
    doc = {**minimal(), "spec": spec}
    _raises_only_scenario_error(scenario_from_dict, doc)


def test_absurd_magnitudes_are_refused_not_crashed():
    """Coordinates near the float limit overflow inside the geometry: refused, never a warning."""
    doc = {**minimal(), "bounds": [-1e308, -1e308, 1e308, 1e308],
           "obstacles": [{"type": "circle", "center": [1e308, 1e308], "radius": 1e308}],
           "robots": [{"start": [1e307, -1e307], "goal": [-1e307, 1e307]}]}
    with pytest.raises(ScenarioError):
        scenario_from_dict(doc)
    assert math.isfinite(scenario_from_dict(minimal()).horizon)
