"""Figures of scenarios and plans (matplotlib, Agg, no pyplot); the animations are in :mod:`stlplan.animate`.

:func:`plot_plan` draws the world (bounds, static obstacles, moving obstacles
with their dashed paths), the regions of the scenario's spec (avoid: hatched
red, stay: dashed green, visit: in the robot's colour, each with its robots
and time window in the legend, :func:`stlplan.regions.spec_regions`), every
robot's goal (star and the goal square of half-width ``goal_radius``) and
start (circle, drawn over the goals, so a start on another robot's goal
leaves its star showing) and, given a result, each robot's path with
footprints along the way. A robot has one colour (:func:`robot_colors`) in
every figure and animation; time is shown by fading (faint at t = 0, solid
at the end) and, with up to 4 robots, by dots at round times.
Animations are in :mod:`stlplan.animate` (:func:`~stlplan.animate.animate_plan`).

matplotlib is imported inside the functions, so ``import stlplan`` stays
fast; figures are made with :class:`matplotlib.figure.Figure` and an Agg
canvas, never through pyplot, so no global backend state is touched.
Files are written atomically (rendered in memory, then renamed into place).

Robot and scenario names are drawn exactly as written: never read as
mathtext (``$`` is a dollar sign), and in the default font with, for
characters it lacks (``ロボット1``), the first installed fonts that have them
(matplotlib's per-glyph fallback). A character no installed font has is
drawn as an empty box and reported once, as a :class:`MissingGlyphWarning`.

Examples
--------
>>> from stlplan.scenario import indoor_lab
>>> from stlplan.plot import plot_plan
>>> fig = plot_plan(indoor_lab())
>>> len(fig.axes)
1
"""

from __future__ import annotations

import io
import logging
import math
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import ParameterError
from .result import Result, check_result_matches
from .model import BoxObstacle, CircleObstacle, Scenario

__all__ = ["robot_colors", "draw_world", "draw_regions", "draw_starts_goals", "mission_legend", "scenario_regions",
           "plot_plan", "save_plan", "check_result_matches", "footprint_times",
           "MissingGlyphWarning"]

OBSTACLE_COLOR = "#b0307a"  # the paper's magenta obstacles
MOVING_COLOR = "#4d4d4d"
_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg", ".jpg": "jpg", ".jpeg": "jpg"}


class MissingGlyphWarning(UserWarning):
    """A name holds characters that no installed font can draw (drawn as empty boxes)."""


# --------------------------------------------------------------------------- names in figures
_CHARMAPS: dict[str, frozenset] = {}


def _charmap(path: str) -> frozenset:
    cm = _CHARMAPS.get(path)
    if cm is None:
        from matplotlib.ft2font import FT2Font

        try:
            cm = frozenset(chr(c) for c in FT2Font(path).get_charmap())
        except Exception:  # an unreadable font file covers nothing
            cm = frozenset()
        _CHARMAPS[path] = cm
    return cm


def _name_families(texts, stacklevel: int = 3) -> list[str] | None:
    """Font families (the default one, then fallbacks) that draw every character of ``texts``.

    ``None`` when the default font has them all. Warns once
    (:class:`MissingGlyphWarning`) about characters no installed font has.
    """
    from matplotlib import font_manager as fm

    chars = {ch for t in texts for ch in t if ch.isprintable() and not ch.isspace()}
    if all(ch < "\x7f" for ch in chars):
        return None
    default = fm.FontProperties()
    need = chars - _charmap(fm.findfont(default))
    if not need:
        return None
    families = list(default.get_family())
    log = logging.getLogger("matplotlib.font_manager")
    level = log.level
    log.setLevel(logging.ERROR)  # (findfont logs a warning for a family without a normal weight)
    try:
        _fallbacks(fm, need, families)
    finally:
        log.setLevel(level)
    if need:
        shown = ", ".join(f"'{ch}' (U+{ord(ch):04X})" for ch in sorted(need)[:6])
        warnings.warn(f"plot: no installed font has {shown}{', ...' if len(need) > 6 else ''}: drawn as empty "
                      "boxes (install a font that has them, e.g. a Noto font)", MissingGlyphWarning,
                      stacklevel=stacklevel)
    return families


def _fallbacks(fm, need: set, families: list) -> None:
    """Append to ``families`` installed families that have characters of ``need`` (removed from it)."""
    seen = set()
    for entry in fm.fontManager.ttflist:
        if not need:
            break
        if entry.name in seen or entry.name.startswith("Last Resort"):
            continue  # (Last Resort has a placeholder box for every character, not the letters)
        seen.add(entry.name)
        try:  # the file matplotlib draws this family's normal weight and style from
            path = fm.findfont(fm.FontProperties(family=entry.name), fallback_to_default=False)
        except ValueError:
            continue
        have = need & _charmap(path)
        if have:
            families.append(entry.name)
            need -= have


def _font(families: list[str] | None, size: float):
    from matplotlib.font_manager import FontProperties

    return FontProperties(family=families, size=size)


def _literal(text_artist, prop=None) -> None:
    """Draw a text artist's string as written (no mathtext), in ``prop``."""
    text_artist.set_parse_math(False)
    if prop is not None:
        text_artist.set_fontproperties(prop)


@contextmanager
def _quiet_glyphs():
    """matplotlib's per-glyph warnings silenced: :func:`_name_families` already reported missing glyphs once."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from font", category=UserWarning)
        yield


# --------------------------------------------------------------------------- helpers
def robot_colors(n: int) -> list:
    """``n`` distinct RGBA colours, one per robot, the same in every figure and animation.

    tab10 up to 10 robots; up to 20 tab20 with its ten dark shades first (so
    robots next to each other never get two shades of one hue); beyond that
    hues a golden angle apart at three lightness levels (:func:`stlplan.colors.robot_colors`,
    which the HTML viewer shares).
    """
    from .colors import robot_colors as colors

    return colors(n)


def _makespan(result: Result | None) -> float:
    if result is None or not result.trajectories:
        return 0.0
    return max(tr.duration for tr in result.trajectories)


def footprint_times(duration: float, every: float | None = None) -> np.ndarray:
    """Times at which footprints are drawn: every ~1 s (2 s on long plans), and the end."""
    if duration <= 0:
        return np.array([0.0])
    if every is None:
        every = 1.0 if duration <= 20 else 2.0 if duration <= 60 else duration / 30.0
    ts = list(np.arange(0.0, duration, every))
    if len(ts) > 1 and duration - ts[-1] < 0.25 * every:
        ts[-1] = duration
    else:
        ts.append(duration)
    ts = np.asarray(ts, dtype=float)
    return ts


def _spread(pos: np.ndarray, min_step: float, index: bool = False):
    """Drop footprints less than ``min_step`` from the last kept one (a robot waiting or
    creeping would stack them); the first and the last are always kept. With ``index``
    also the indices kept."""
    keep = [0]
    for k in range(1, len(pos)):
        if np.max(np.abs(pos[k] - pos[keep[-1]])) >= min_step:
            keep.append(k)
    if keep[-1] != len(pos) - 1:
        if len(keep) > 1 and np.max(np.abs(pos[-1] - pos[keep[-1]])) < min_step:
            keep[-1] = len(pos) - 1
        else:
            keep.append(len(pos) - 1)
    return (pos[keep], np.asarray(keep)) if index else pos[keep]


def _shape_patch(o, *, offset=(0.0, 0.0), **kw):
    """A matplotlib patch for a box, circle or polygon, shifted by ``offset``."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    ox, oy = offset
    if isinstance(o, BoxObstacle):
        lo = o.lo
        return Rectangle((lo[0] + ox, lo[1] + oy), o.size[0], o.size[1], **kw)
    if isinstance(o, CircleObstacle):
        return Circle((o.center[0] + ox, o.center[1] + oy), o.radius, **kw)
    return Polygon(o.vertices() + np.array([ox, oy]), closed=True, **kw)


def _footprint_patch(shape: str, size: float, xy, **kw):
    from matplotlib.patches import Circle, Rectangle

    if shape == "box":
        return Rectangle((xy[0] - size, xy[1] - size), 2 * size, 2 * size, **kw)
    return Circle((xy[0], xy[1]), size, **kw)


def _outline(shape: str, size: float, n: int = 28) -> np.ndarray:
    """Footprint outline around the origin: (4, 2) square of half-width ``size`` or (n, 2) disc."""
    if shape == "box":
        return size * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return size * np.stack([np.cos(a), np.sin(a)], axis=1)


def _shape_outline(o, n: int = 28) -> np.ndarray:
    """Outline of an obstacle shape (as given: relative to its reference point for moving ones)."""
    if isinstance(o, BoxObstacle):
        return o.vertices()
    if isinstance(o, CircleObstacle):
        return _outline("disc", o.radius, n) + np.asarray(o.center, dtype=float)
    return o.vertices()


def _figsize(scenario: Scenario, width: float) -> tuple[float, float]:
    x0, y0, x1, y1 = scenario.bounds
    aspect = (y1 - y0) / (x1 - x0)
    return width, float(np.clip(width * aspect * 0.92 + 0.8, 3.0, 2.0 * width))


def _new_figure(figsize, dpi):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


# --------------------------------------------------------------------------- static figure
def draw_world(ax, scenario: Scenario, *, moving: bool = True, label_waypoints: bool = True) -> None:
    """Bounds, static obstacles and (with ``moving``) moving obstacles and their dashed paths."""
    from matplotlib.patches import Rectangle

    x0, y0, x1, y1 = scenario.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="black", linewidth=1.5, zorder=1))
    mx, my = 0.03 * (x1 - x0), 0.03 * (y1 - y0)
    ax.set_xlim(x0 - mx, x1 + mx)
    ax.set_ylim(y0 - my, y1 + my)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    for o in scenario.obstacles:
        ax.add_patch(_shape_patch(o, facecolor=OBSTACLE_COLOR, edgecolor="#5a1440", alpha=0.85, linewidth=0.8,
                                  zorder=2))
    if not moving:
        return
    for ob in scenario.dynamic_obstacles:
        pts = np.asarray(ob.points, dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], linestyle="--", color=MOVING_COLOR, linewidth=1.2, zorder=2)
        ax.add_patch(_shape_patch(ob.shape, offset=pts[0], facecolor=MOVING_COLOR, edgecolor=MOVING_COLOR,
                                  alpha=0.45, hatch="//", zorder=2))
        if len(pts) > 1:
            ax.add_patch(_shape_patch(ob.shape, offset=pts[-1], fill=False, edgecolor=MOVING_COLOR,
                                      linestyle="--", linewidth=1.0, zorder=2))
        if label_waypoints and len(pts) <= 6:
            for t, p in zip(ob.times, pts):
                ax.annotate(f"t={t:g}", p, xytext=(3, 3), textcoords="offset points", fontsize=7,
                            color=MOVING_COLOR, zorder=6)


REGION_STYLE = {  # kind -> (edge colour, face colour, hatch, line style)
    "avoid": ("#b22222", (0.70, 0.13, 0.13, 0.10), "xx", "-"),
    "stay": ("#1a7f37", (0.10, 0.50, 0.22, 0.06), None, "--"),
    "visit": (None, None, None, "-"),  # the robot's colour (black when it binds several robots)
}
MAX_REGION_ENTRIES = 10  # legend entries for regions; the rest are counted in one entry per kind


def scenario_regions(scenario: Scenario) -> list:
    """The spec's regions (:func:`stlplan.regions.spec_regions`) with the robots' goals for goal visits."""
    from .regions import spec_regions

    return spec_regions(scenario.spec, goals={r.name: r.goal_xy for r in scenario.robots})


def _region_colors(region, color_of):
    edge, face, hatch, ls = REGION_STYLE[region.kind]
    if region.kind == "visit":
        edge = color_of.get(region.robots[0], "black") if len(region.robots) == 1 else "#222222"
        from matplotlib.colors import to_rgba

        face = to_rgba(edge, 0.18)
    return edge, face, hatch, ls


def draw_regions(ax, scenario: Scenario, regions, color_of, *, label_windows: bool = True) -> list:
    """Draw the spec's regions (avoid: hatched red, stay: dashed green, visit: in the robot's colour).

    Returns the legend handles, labelled with kind, robots and window
    (:meth:`stlplan.regions.Region.label`); at most :data:`MAX_REGION_ENTRIES`
    of them, the rest counted per kind. Visit regions also get their window
    written beside them (``label_windows``, up to 20 regions).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    names = [r.name for r in scenario.robots]
    handles, left = [], {}
    for i, reg in enumerate(regions):
        edge, face, hatch, ls = _region_colors(reg, color_of)
        x0, y0, x1, y1 = reg.box
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=face, edgecolor=edge, hatch=hatch,
                               linestyle=ls, linewidth=1.6, zorder=2.5))
        if reg.point is not None and reg.kind == "visit":
            ax.plot([reg.point[0]], [reg.point[1]], marker="P", markersize=7, markerfacecolor=edge,
                    markeredgecolor="white", markeredgewidth=0.6, linestyle="none", zorder=6)
        if label_windows and reg.kind == "visit" and len(regions) <= 20:
            _literal(ax.annotate(reg.window_text(), (x0, y1), xytext=(1, 2), textcoords="offset points",
                                 fontsize=7, color=edge, zorder=6, va="bottom"))
        if len(handles) < MAX_REGION_ENTRIES:
            h = Patch(facecolor=face, edgecolor=edge, hatch=hatch, linestyle=ls, linewidth=1.4,
                      label=reg.label(names))
            if reg.point is not None and reg.kind == "visit":
                h = Line2D([], [], marker="P", markersize=7, markerfacecolor=edge, markeredgecolor="white",
                           color=edge, linestyle="none", label=reg.label(names))
            handles.append(h)
        else:
            left[reg.kind] = left.get(reg.kind, 0) + 1
    for kind, k in left.items():
        edge, face, hatch, ls = REGION_STYLE[kind]
        handles.append(Patch(facecolor=face or "none", edgecolor=edge or "#222222", hatch=hatch, linestyle=ls,
                             label=f"{k} more {kind} region{'s' * (k != 1)}"))
    return handles


def draw_starts_goals(ax, scenario: Scenario, colors) -> None:
    """Goal squares, goals (stars) and starts (circles) in each robot's colour.

    Every goal is drawn before any start and a start's circle is smaller than
    a goal's star, so a start that stands on another robot's goal leaves
    that goal's star showing around it.
    """
    from matplotlib.patches import Rectangle

    g = scenario.goal_radius
    for r, c in zip(scenario.robots, colors):
        gx, gy = r.goal_xy
        ax.add_patch(Rectangle((gx - g, gy - g), 2 * g, 2 * g, facecolor=c, alpha=0.12, edgecolor=c,
                               linestyle=":", linewidth=1.0, zorder=3))
    for r, c in zip(scenario.robots, colors):
        gx, gy = r.goal_xy
        ax.plot([gx], [gy], marker="*", markersize=14, markerfacecolor=c, markeredgecolor="black",
                markeredgewidth=0.7, linestyle="none", zorder=7)
    for r, c in zip(scenario.robots, colors):
        sx, sy = r.start_xy
        ax.plot([sx], [sy], marker="o", markersize=6, markerfacecolor=c, markeredgecolor="black",
                markeredgewidth=0.7, linestyle="none", zorder=8)


def mission_legend(ax, scenario: Scenario, color_of, extra=(), *, families=None, fontsize: float = 8,
                   width_in: float = 7.5, max_names: int = 12, on_figure: bool = False):
    """A legend below the axes (``on_figure``: at the bottom of the figure): robot names (up to
    ``max_names`` robots), start, goal, ``extra`` handles.

    Names and labels are drawn as written (no mathtext, a leading ``_`` kept).
    """
    from matplotlib.lines import Line2D

    handles = []
    if scenario.n_robots <= max_names:
        handles += [Line2D([], [], color=color_of[r.name], marker="s", linestyle="-", linewidth=2.5,
                           markersize=6, label=r.name) for r in scenario.robots]
    handles += [Line2D([], [], color="black", marker="o", linestyle="none", markerfacecolor="white",
                       label="start"),
                Line2D([], [], color="black", marker="*", linestyle="none", markersize=10,
                       markerfacecolor="white", label="goal")]
    handles += list(extra)
    if scenario.dynamic_obstacles:
        handles.append(Line2D([], [], color=MOVING_COLOR, linestyle="--", label="moving obstacle"))
    labels = [h.get_label() for h in handles]  # as written: a name may start with '_' or hold '$'
    widest = max(len(t) for t in labels)
    ncol = int(max(1, min(len(handles), 6, (width_in * 72.0) // (0.6 * fontsize * widest + 3.2 * fontsize))))
    kw = dict(ncol=ncol, frameon=False, handlelength=1.6, columnspacing=1.2, prop=_font(families, fontsize))
    if on_figure:
        leg = ax.figure.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0), **kw)
    else:
        leg = ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.1), **kw)
    for t in leg.get_texts():
        _literal(t)
    return leg


def _title(scenario: Scenario, result: Result | None) -> str:
    if result is None:
        return (f"{scenario.name}: {scenario.n_robots} robot{'s' * (scenario.n_robots != 1)}, "
                f"{len(scenario.obstacles)} obstacles"
                + (f", {len(scenario.dynamic_obstacles)} moving" if scenario.dynamic_obstacles else ""))
    total = result.metrics.get("path_length_total")
    if total is None and result.trajectories:
        total = sum(tr.path_length() for tr in result.trajectories)
    parts = [scenario.name, f"planner {result.planner or '?'}", str(result.status.value)]
    if total is not None:
        parts.append(f"total path length {float(total):.3f} m")
    return " | ".join(parts)


def _fade(color, ts, T: float, lo: float, hi: float) -> np.ndarray:
    """(len(ts), 4) RGBA rows of ``color`` whose alpha goes from ``lo`` at t = 0 to ``hi`` at ``T``."""
    from matplotlib.colors import to_rgba

    rgba = np.tile(np.asarray(to_rgba(color), dtype=float), (len(ts), 1))
    rgba[:, 3] = lo + (hi - lo) * np.clip(np.asarray(ts, dtype=float) / max(T, 1e-9), 0.0, 1.0)
    return rgba


def _nice_step(T: float) -> float:
    """A round time step giving 3 to 7 ticks over ``[0, T]``."""
    for step in (1, 2, 5, 10, 20, 30, 60, 120, 300, 600):
        if T / step <= 7:
            return float(step)
    return float(math.ceil(T / 7))


def plot_plan(scenario: Scenario, result: Result | None = None, *, footprint_every: float | None = None,
              footprints: bool = True, title: str | None = None, width: float = 7.5, dpi: int = 120):
    """A figure of the scenario, its spec's regions and, given ``result``, of its plan.

    Each robot has one colour (:func:`robot_colors`, as in
    :func:`stlplan.animate.animate_plan`): its start, goal, path and
    footprints. Time is told apart by fading: a path and its footprints go
    from faint at t = 0 to solid at the end of the plan, and with up to 4
    robots dots along each path mark round times (labelled ``10 s``, ...).
    The spec's avoid, stay and visit regions (:func:`stlplan.regions.spec_regions`)
    are in the legend with their robots and windows.

    Parameters
    ----------
    scenario : Scenario
    result : Result, optional
        Trajectories are matched to robots by name.
    footprint_every : float, optional
        Seconds between drawn footprints (default ~1 s, 2 s on long plans).
    footprints : bool
        Draw footprints along the paths.
    title : str, optional
        Overrides the default title (scenario, planner, status, total path length).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.lines import Line2D

    if result is not None:
        check_result_matches(scenario, result)
    regions = scenario_regions(scenario)
    names = [r.name for r in scenario.robots]
    text = title if title is not None else _title(scenario, result)
    families = _name_families([text] + (names if scenario.n_robots <= 12 else [])
                              + [reg.label(names) for reg in regions[:MAX_REGION_ENTRIES]])
    fig = _new_figure(_figsize(scenario, width), dpi)
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, scenario)
    colors = robot_colors(scenario.n_robots)
    color_of = {r.name: c for r, c in zip(scenario.robots, colors)}
    extra = draw_regions(ax, scenario, regions, color_of)
    draw_starts_goals(ax, scenario, colors)

    T = _makespan(result)
    if result is not None and result.trajectories:
        ticks = _nice_step(T) if scenario.n_robots <= 4 and T > 0 else None
        for tr in result.trajectories:
            r = scenario.robot(tr.robot)
            c = color_of[tr.robot]
            xy = tr.xy
            if len(xy) > 1:
                segs = np.stack([xy[:-1], xy[1:]], axis=1)
                ax.add_collection(LineCollection(segs, colors=_fade(c, 0.5 * (tr.t[:-1] + tr.t[1:]), T, 0.3, 1.0),
                                                 linewidths=2.0, capstyle="round", zorder=5))
            if footprints:
                ts = footprint_times(tr.duration, footprint_every)
                pos, keep = _spread(tr.position_at(ts), 0.5 * r.size, index=True)
                patches = [_footprint_patch(r.shape, r.size, p) for p in pos]
                pc = PatchCollection(patches, linewidth=0.6, zorder=4, match_original=False)
                pc.set_facecolor(_fade(c, ts[keep], T, 0.05, 0.3))
                pc.set_edgecolor(_fade(c, ts[keep], T, 0.15, 0.6))
                ax.add_collection(pc)
            if ticks is not None:
                tt = np.arange(ticks, tr.duration - 0.25 * ticks, ticks)
                if len(tt):
                    pt = tr.position_at(tt)
                    ax.plot(pt[:, 0], pt[:, 1], marker="o", markersize=3.5, linestyle="none", color=c,
                            markeredgecolor="white", markeredgewidth=0.5, zorder=6)
                    for t, p in zip(tt, pt):
                        ax.annotate(f"{t:g} s", p, xytext=(3, -3), textcoords="offset points", fontsize=6.5,
                                    color=c, va="top", zorder=6)
        extra.insert(0, Line2D([], [], color="#777777", linewidth=2.0, marker="s", markersize=7,
                               markerfacecolor="#bbbbbb", markeredgecolor="#777777", alpha=0.8,
                               label="fainter = earlier"))
    mission_legend(ax, scenario, color_of, extra, families=families, width_in=width)
    _literal(ax.set_title(text, fontsize=10), _font(families, 10))
    ax.grid(True, linewidth=0.3, alpha=0.5)
    return fig


def _write_atomic(path: Path, data: bytes) -> None:
    from .jsonio import write_bytes_atomic

    write_bytes_atomic(path, data)


def save_plan(scenario: Scenario, result: Result | None, path: str | Path, *, dpi: int = 120, **kw) -> Path:
    """Draw :func:`plot_plan` and write it to ``path`` (.png, .pdf, .svg, .jpg) atomically."""
    p = Path(path)
    fmt = _FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise ParameterError(f"path: {p}: unsupported figure format {p.suffix!r} (use .png, .pdf, .svg or .jpg)")
    fig = plot_plan(scenario, result, dpi=dpi, **kw)
    buf = io.BytesIO()
    with _quiet_glyphs():
        fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    _write_atomic(p, buf.getvalue())
    return p

