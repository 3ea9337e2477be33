"""Tests of stlplan.plot: figures and GIFs of scenarios with every obstacle type,
moving obstacles of every shape, box and disc robots."""

import io

import numpy as np
import pytest

from stlplan.errors import ParameterError, ResultError
from stlplan.plot import animate_plan, check_result_matches, footprint_times, plot_plan, robot_colors, save_plan
from stlplan.result import Result, Status, Trajectory
from stlplan.scenario import scenario_from_dict


def world(n_robots=2):
    robots = [{"name": f"r{i}", "start": [0.0, 0.4 * i - 0.8, 0.0], "goal": [1.2, 0.4 * i - 0.8],
               "shape": "box" if i % 2 == 0 else "disc", "size": 0.1} for i in range(n_robots)]
    return scenario_from_dict({
        "format": "stlplan.scenario/1", "name": "zoo", "bounds": [-1.0, -1.0, 3.0, 2.0],
        "obstacles": [{"type": "box", "center": [2.0, 1.5], "size": [0.4, 0.3]},
                      {"type": "circle", "center": [2.3, -0.5], "radius": 0.3},
                      {"type": "polygon", "vertices": [[-0.8, 1.2], [-0.2, 1.2], [-0.5, 1.8]]}],
        "dynamic_obstacles": [
            {"type": "circle", "radius": 0.15, "waypoints": [[0.0, [1.0, 1.8]], [4.0, [2.5, 1.0]]]},
            {"type": "box", "size": [0.2, 0.3], "waypoints": [[0.0, [0.5, 1.5]], [2.0, [0.6, 1.0]], [5.0, [1.2, 1.4]]]},
            {"type": "polygon", "vertices": [[-0.1, -0.1], [0.1, -0.1], [0.0, 0.1]], "waypoints": [[1.0, [2.7, 0.5]]]},
        ],
        "robots": robots, "dt": 0.1, "horizon": 30.0, "goal_radius": 0.1,
    }, semantic=False)


def straight(name, y, T=4.0):
    t = np.linspace(0.0, T, int(round(T / 0.1)) + 1)
    s = 1.2 * (3 * (t / T) ** 2 - 2 * (t / T) ** 3)  # smooth start and stop
    return Trajectory(name, "unicycle", t, s, np.full_like(t, y), np.zeros_like(t), np.gradient(s, t),
                      np.zeros_like(t))


def plan(sc, T=4.0):
    trs = [straight(r.name, r.start[1], T + i) for i, r in enumerate(sc.robots)]
    return Result(sc.name, "hand", Status.SOLVED, trs, metrics={"path_length_total": 1.2 * len(trs)})


def _labels(fig):
    ax = fig.axes[0]
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def test_plot_plan_draws_everything():
    from matplotlib.collections import LineCollection, PatchCollection

    sc = world()
    fig = plot_plan(sc, plan(sc))
    ax, cax = fig.axes
    assert cax.get_ylabel() == "time [s]"
    assert "zoo" in ax.get_title() and "hand" in ax.get_title() and "solved" in ax.get_title()
    assert "2.400 m" in ax.get_title()
    # bounds + 3 static + per moving obstacle: 1 at its first waypoint, 1 at its last (when it moves)
    # + one goal square per robot
    assert len(ax.patches) == 1 + 3 + (2 + 2 + 1) + sc.n_robots
    lcs = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lcs) == sc.n_robots
    assert lcs[0].get_array().min() >= 0 and lcs[-1].get_array().max() <= 5.0
    feet = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(feet) == sc.n_robots and all(len(c.get_paths()) >= 3 for c in feet)
    assert _labels(fig)[:2] == ["r0", "r1"] and "moving obstacle" in _labels(fig)
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(dashed) == 3  # every moving obstacle's path


def test_plot_scenario_only_and_many_robots():
    sc = world()
    fig = plot_plan(sc)
    assert len(fig.axes) == 1  # no colorbar without a plan
    assert "2 robots, 3 obstacles, 3 moving" in fig.axes[0].get_title()
    big = world(13)
    fig = plot_plan(big, plan(big, T=2.0))
    assert _labels(fig) == []  # no legend beyond 12 robots
    assert len(robot_colors(13)) == 13 and len(set(robot_colors(25))) == 25


def test_plot_failed_result_and_single_sample():
    sc = world()
    fig = plot_plan(sc, Result(sc.name, "x", Status.TIMEOUT, message="late"))
    assert "timeout" in fig.axes[0].get_title() and len(fig.axes) == 1
    one = Trajectory("r0", "unicycle", [0.0], [0.0], [-0.8], [0.0], [0.0], [0.0])
    fig = plot_plan(sc, Result(sc.name, "x", Status.SOLVED, [one]))
    assert fig.axes[1].get_ylabel() == "time [s]"


def test_check_result_matches():
    sc = world()
    check_result_matches(sc, plan(sc))
    with pytest.raises(ResultError, match="'ghost'"):
        check_result_matches(sc, Result(sc.name, "x", Status.SOLVED, [straight("ghost", 0.0)]))


def test_footprint_times():
    assert footprint_times(0.0).tolist() == [0.0]
    ts = footprint_times(10.0)
    assert ts[0] == 0 and ts[-1] == 10.0 and np.allclose(np.diff(ts), 1.0)
    ts = footprint_times(45.0)
    assert np.allclose(np.diff(ts)[:-1], 2.0) and ts[-1] == 45.0
    ts = footprint_times(10.1)  # the end is not drawn twice, 0.1 s after the 10 s one
    assert ts[-1] == 10.1 and len(ts) == 11
    assert len(footprint_times(600.0)) <= 32


def test_save_plan_formats_and_atomicity(tmp_path):
    sc = world()
    p = save_plan(sc, plan(sc), tmp_path / "sub" / "fig.png", dpi=60)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    save_plan(sc, None, tmp_path / "fig.pdf")
    assert (tmp_path / "fig.pdf").read_bytes()[:4] == b"%PDF"
    with pytest.raises(ValueError, match="unsupported"):
        save_plan(sc, None, tmp_path / "fig.tiff")
    with pytest.raises(ResultError):
        save_plan(sc, Result(sc.name, "x", Status.SOLVED, [straight("ghost", 0.0)]), tmp_path / "g.png")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["fig.pdf", "sub"]


def test_animate_plan(tmp_path):
    from PIL import Image

    sc = world()
    res = plan(sc)  # r1 ends at 5 s
    info = animate_plan(sc, res, tmp_path / "a.gif", fps=10, speed=1.0)
    assert info["frames"] == 51 and info["frame_ms"] == 100 and info["sim_duration_s"] == pytest.approx(5.0)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 51
        im.seek(25)
        frame = np.asarray(im.convert("RGB"))
    assert frame.shape[2] == 3 and frame.std() > 10  # not blank
    info = animate_plan(sc, res, tmp_path / "b.gif", fps=30, speed=0.5, max_frames=40)
    assert info["frames"] == 40
    # 10 s of animation spread over 39 intervals
    assert info["frame_ms"] == round(10000 / 39)
    with pytest.raises(ResultError, match="no trajectories"):
        animate_plan(sc, Result(sc.name, "x", Status.FAILED), tmp_path / "c.gif")
    with pytest.raises(ValueError):
        animate_plan(sc, res, tmp_path / "c.png")
    for kw, name in ((dict(fps=0.0), "fps"), (dict(speed=-1.0), "speed")):
        with pytest.raises(ParameterError, match=rf"^{name}: "):
            animate_plan(sc, res, tmp_path / "c.gif", **kw)
    with pytest.raises(ParameterError, match=r"^path: .*\.gif"):
        animate_plan(sc, res, tmp_path / "c.png")
    with pytest.raises(ParameterError, match=r"^path: .*unsupported"):
        save_plan(sc, None, tmp_path / "fig.tiff")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a.gif", "b.gif"]


def test_animation_moves_the_footprints(tmp_path):
    from PIL import Image

    sc = world(1)
    animate_plan(sc, plan(sc), tmp_path / "a.gif", fps=5)
    with Image.open(tmp_path / "a.gif") as im:
        im.seek(0)
        first = np.asarray(im.convert("RGB")).astype(int)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB")).astype(int)
    assert np.abs(first - last).sum() > 0


def test_figure_renders_to_png_bytes():
    sc = world()
    buf = io.BytesIO()
    plot_plan(sc, plan(sc)).savefig(buf, format="png")
    assert len(buf.getvalue()) > 10000
