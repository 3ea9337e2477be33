"""Figures and animations of scenarios and plans (matplotlib, Agg, no pyplot).

:func:`plot_plan` draws the world (bounds, static obstacles, moving obstacles
with their dashed paths), every robot's start (circle) and goal (star and the
goal square of half-width ``goal_radius``) and, given a result, each robot's
path coloured by time with footprints drawn along the way.
:func:`animate_plan` writes a GIF of the footprints moving with their trails.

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

from .errors import ParameterError, ResultError
from .result import Result
from .model import BoxObstacle, CircleObstacle, Scenario

__all__ = ["robot_colors", "draw_world", "plot_plan", "save_plan", "animate_plan", "check_result_matches",
           "footprint_times", "MissingGlyphWarning"]

OBSTACLE_COLOR = "#b0307a"  # the paper's magenta obstacles
MOVING_COLOR = "#4d4d4d"
TIME_CMAP = "viridis"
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
    """``n`` distinct RGBA colours (tab10, tab20, then an evenly spaced hue wheel)."""
    import matplotlib

    if n <= 10:
        cmap = matplotlib.colormaps["tab10"]
        return [cmap(i) for i in range(n)]
    if n <= 20:
        cmap = matplotlib.colormaps["tab20"]
        return [cmap(i) for i in range(n)]
    cmap = matplotlib.colormaps["hsv"]
    return [cmap(i / n) for i in range(n)]


def check_result_matches(scenario: Scenario, result: Result) -> None:
    """Raise :class:`ResultError` when the result names a robot the scenario lacks."""
    names = {r.name for r in scenario.robots}
    for tr in result.trajectories:
        if tr.robot not in names:
            raise ResultError(f"trajectories: robot {tr.robot!r} is not in scenario {scenario.name!r} "
                              f"(robots: {', '.join(sorted(names))})")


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


def _spread(pos: np.ndarray, min_step: float) -> np.ndarray:
    """Drop footprints less than ``min_step`` from the last kept one (a robot waiting or
    creeping would stack them); the first and the last are always kept."""
    keep = [0]
    for k in range(1, len(pos)):
        if np.max(np.abs(pos[k] - pos[keep[-1]])) >= min_step:
            keep.append(k)
    if keep[-1] != len(pos) - 1:
        if len(keep) > 1 and np.max(np.abs(pos[-1] - pos[keep[-1]])) < min_step:
            keep[-1] = len(pos) - 1
        else:
            keep.append(len(pos) - 1)
    return pos[keep]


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


def _draw_starts_goals(ax, scenario: Scenario, colors) -> None:
    from matplotlib.patches import Rectangle

    g = scenario.goal_radius
    for r, c in zip(scenario.robots, colors):
        sx, sy = r.start_xy
        gx, gy = r.goal_xy
        ax.add_patch(Rectangle((gx - g, gy - g), 2 * g, 2 * g, facecolor=c, alpha=0.12, edgecolor=c,
                               linestyle=":", linewidth=1.0, zorder=3))
        ax.plot([sx], [sy], marker="o", markersize=7, markerfacecolor=c, markeredgecolor="black",
                markeredgewidth=0.7, linestyle="none", zorder=7)
        ax.plot([gx], [gy], marker="*", markersize=12, markerfacecolor=c, markeredgecolor="black",
                markeredgewidth=0.7, linestyle="none", zorder=7)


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


def plot_plan(scenario: Scenario, result: Result | None = None, *, footprint_every: float | None = None,
              footprints: bool = True, title: str | None = None, width: float = 7.5, dpi: int = 120):
    """A figure of the scenario and, given ``result``, of its plan.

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
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D

    if result is not None:
        check_result_matches(scenario, result)
    text = title if title is not None else _title(scenario, result)
    families = _name_families([text] + ([r.name for r in scenario.robots] if scenario.n_robots <= 12 else []))
    fig = _new_figure(_figsize(scenario, width), dpi)
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, scenario)
    colors = robot_colors(scenario.n_robots)
    color_of = {r.name: c for r, c in zip(scenario.robots, colors)}
    _draw_starts_goals(ax, scenario, colors)

    T = _makespan(result)
    if result is not None and result.trajectories:
        norm = Normalize(0.0, max(T, 1e-9))
        cmap = TIME_CMAP
        lc_last = None
        for tr in result.trajectories:
            r = scenario.robot(tr.robot)
            c = color_of[tr.robot]
            xy = tr.xy
            ax.plot(xy[:, 0], xy[:, 1], color=c, linewidth=5.0, alpha=0.25, solid_capstyle="round", zorder=4)
            if len(xy) > 1:
                segs = np.stack([xy[:-1], xy[1:]], axis=1)
                lc = LineCollection(segs, cmap=cmap, norm=norm, linewidths=2.0, zorder=5)
                lc.set_array(0.5 * (tr.t[:-1] + tr.t[1:]))
                ax.add_collection(lc)
                lc_last = lc
            if footprints:
                pos = _spread(tr.position_at(footprint_times(tr.duration, footprint_every)), 0.5 * r.size)
                patches = [_footprint_patch(r.shape, r.size, p) for p in pos]
                ax.add_collection(PatchCollection(patches, facecolor=c, edgecolor=c, alpha=0.13, linewidth=0.8,
                                                  zorder=4, match_original=False))
        if lc_last is None:  # only single-sample trajectories: still show the time scale
            from matplotlib.cm import ScalarMappable

            lc_last = ScalarMappable(norm=norm, cmap=cmap)
        from mpl_toolkits.axes_grid1 import make_axes_locatable

        cax = make_axes_locatable(ax).append_axes("right", size="3.5%", pad=0.12)
        cb = fig.colorbar(lc_last, cax=cax)
        cb.set_label("time [s]")

    if scenario.n_robots <= 12:
        handles = [Line2D([], [], color=color_of[r.name], marker="s", linestyle="-", linewidth=2.5,
                          markersize=6, label=r.name) for r in scenario.robots]
        handles += [Line2D([], [], color="black", marker="o", linestyle="none", markerfacecolor="white",
                           label="start"),
                    Line2D([], [], color="black", marker="*", linestyle="none", markersize=10,
                           markerfacecolor="white", label="goal")]
        if scenario.dynamic_obstacles:
            handles.append(Line2D([], [], color=MOVING_COLOR, linestyle="--", label="moving obstacle"))
        ncol = min(len(handles), 6)
        labels = [h.get_label() for h in handles]  # as written: a name may start with '_' or hold '$'
        leg = ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=ncol,
                        frameon=False, handlelength=1.6, prop=_font(families, 8))
        for t in leg.get_texts():
            _literal(t)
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


# --------------------------------------------------------------------------- animation
def animate_plan(scenario: Scenario, result: Result, path: str | Path, *, fps: float = 10.0,
                 speed: float = 1.0, max_frames: int = 300, dpi: int = 80, width: float = 6.0,
                 hold_s: float = 1.0) -> dict:
    """Write a GIF of the plan: footprints moving, trails, moving obstacles, a time stamp.

    Frames are drawn by blitting onto a pre-rendered background and encoded
    with Pillow on one shared palette. ``speed`` is simulated seconds per
    second of animation; when ``duration / speed * fps`` exceeds
    ``max_frames`` the frames are spaced further apart in time (the GIF still
    plays at ``speed``).

    Returns
    -------
    dict
        ``frames``, ``frame_ms``, ``sim_duration_s``, ``path``.
    """
    if not result.trajectories:
        raise ResultError(f"result has no trajectories to animate (status {result.status.value})")
    if not fps > 0:
        raise ParameterError(f"fps: must be > 0, got {fps!r}")
    if not speed > 0:
        raise ParameterError(f"speed: must be > 0, got {speed!r}")
    p = Path(path)
    if p.suffix.lower() != ".gif":
        raise ParameterError(f"path: {p}: animations are written as .gif")
    check_result_matches(scenario, result)

    T = _makespan(result)
    if scenario.dynamic_obstacles and T <= 0:
        T = max(ob.times[-1] for ob in scenario.dynamic_obstacles)
    n = int(math.floor(T / speed * fps)) + 1
    n = max(2, min(n, int(max_frames))) if T > 0 else 1
    times = np.linspace(0.0, T, n)
    frame_ms = max(20, int(round(1000.0 * (T / speed) / (n - 1)))) if n > 1 else 500

    fig = _new_figure(_figsize(scenario, width), dpi)
    ax = fig.add_subplot(1, 1, 1)
    draw_world(ax, scenario, moving=False)
    colors = robot_colors(scenario.n_robots)
    color_of = {r.name: c for r, c in zip(scenario.robots, colors)}
    _draw_starts_goals(ax, scenario, colors)
    for ob in scenario.dynamic_obstacles:  # the path stays in the background, the shape moves
        pts = np.asarray(ob.points, dtype=float)
        ax.plot(pts[:, 0], pts[:, 1], linestyle="--", color=MOVING_COLOR, linewidth=1.0, alpha=0.7, zorder=2)
    for tr in result.trajectories:  # the whole plan, faint, for context
        ax.plot(tr.x, tr.y, color=color_of[tr.robot], linewidth=1.0, alpha=0.25, zorder=3)
    total = result.metrics.get("path_length_total")
    text = (f"{scenario.name} | {result.planner or '?'} | {result.status.value}"
            + (f" | {float(total):.2f} m" if total is not None else ""))
    _literal(ax.set_title(text, fontsize=9, loc="left"), _font(_name_families([text]), 9))
    with _quiet_glyphs():
        fig.tight_layout()
        return _animate_frames(fig, ax, scenario, result, p, times, frame_ms, hold_s, color_of, T)


def _animate_frames(fig, ax, scenario, result, p, times, frame_ms, hold_s, color_of, T) -> dict:
    from PIL import Image

    # every moving thing lives in one of a few collections, updated in place and blitted
    from matplotlib.collections import LineCollection, PolyCollection

    robots = [(tr, scenario.robot(tr.robot), np.unwrap(tr.theta) if tr.theta is not None else None)
              for tr in result.trajectories]
    rcols = [color_of[tr.robot] for tr, _, _ in robots]
    trails = LineCollection([], colors=rcols, linewidths=2.0, zorder=5, animated=True)
    feet = PolyCollection([], facecolors=rcols, edgecolors="black", alpha=0.6, linewidths=0.8, zorder=6,
                          animated=True)
    heads = LineCollection([], colors="black", linewidths=1.2, zorder=7, animated=True)
    movers = PolyCollection([], facecolors=MOVING_COLOR, edgecolors="black", alpha=0.75, zorder=6, animated=True)
    for c in (trails, feet, heads, movers):
        ax.add_collection(c)
    foot_shapes = [_outline(r.shape, r.size) for _, r, _ in robots]
    mover_shapes = [_shape_outline(ob.shape) for ob in scenario.dynamic_obstacles]
    stamp = ax.text(1.0, 1.015, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=9, zorder=8,
                    family="monospace", animated=True)
    animated = [trails, feet, heads, movers, stamp]

    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for t in times:
        canvas.restore_region(background)
        segs, polys, hsegs = [], [], []
        for (tr, r, th_u), shp in zip(robots, foot_shapes):
            k = int(np.searchsorted(tr.t, t, side="right"))
            cur = tr.position_at(t)
            segs.append(np.vstack([tr.xy[:k], cur[None]]))
            polys.append(shp + cur)
            if th_u is not None:
                th = float(np.interp(t, tr.t, th_u))
                L = 1.3 * r.size
                hsegs.append(np.array([cur, cur + L * np.array([math.cos(th), math.sin(th)])]))
        trails.set_segments(segs)
        feet.set_verts(polys)
        heads.set_segments(hsegs)
        movers.set_verts([shp + ob.position(t) for ob, shp in zip(scenario.dynamic_obstacles, mover_shapes)])
        stamp.set_text(f"t = {t:6.2f} s")
        for a in animated:
            ax.draw_artist(a)
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(np.array(rgba[..., :3])))

    # one palette for all frames (from the last one, which shows every trail): fast and flicker-free
    palette = frames[-1].quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    pframes = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    durations = [frame_ms] * len(pframes)
    durations[-1] = frame_ms + int(1000 * hold_s)
    buf = io.BytesIO()
    pframes[0].save(buf, format="GIF", save_all=True, append_images=pframes[1:], duration=durations, loop=0,
                    optimize=False)
    _write_atomic(p, buf.getvalue())
    return {"frames": len(pframes), "frame_ms": frame_ms, "sim_duration_s": float(T), "path": str(p)}
