"""Robot colours: one colour per robot, the same in every figure, animation and viewer page.

:func:`robot_colors` needs no plotting library, so the HTML viewer
(:mod:`stlplan.view`) gets the colours of :mod:`stlplan.plot` without
importing matplotlib (0.3-0.4 s). The palettes are matplotlib's ``tab10`` and
``tab20`` (``tests/test_view.py`` checks them against matplotlib's colormaps).
"""

from __future__ import annotations

import colorsys

__all__ = ["robot_colors", "to_hex"]

_TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
          "#17becf")
_TAB20 = ("#1f77b4", "#aec7e8", "#ff7f0e", "#ffbb78", "#2ca02c", "#98df8a", "#d62728", "#ff9896", "#9467bd",
          "#c5b0d5", "#8c564b", "#c49c94", "#e377c2", "#f7b6d2", "#7f7f7f", "#c7c7c7", "#bcbd22", "#dbdb8d",
          "#17becf", "#9edae5")


def _rgba(hex_: str) -> tuple:
    return tuple(int(hex_[k:k + 2], 16) / 255.0 for k in (1, 3, 5)) + (1.0,)


def robot_colors(n: int) -> list:
    """``n`` distinct RGBA colours (floats in [0, 1]), one per robot.

    tab10 up to 10 robots; up to 20 tab20 with its ten dark shades first (so
    robots next to each other never get two shades of one hue); beyond that
    hues a golden angle apart at three lightness levels.
    """
    if n <= 10:
        return [_rgba(_TAB10[i]) for i in range(n)]
    if n <= 20:
        order = list(range(0, 20, 2)) + list(range(1, 20, 2))
        return [_rgba(_TAB20[order[i]]) for i in range(n)]
    levels = ((0.9, 0.9), (0.85, 0.55), (0.6, 0.8))  # (saturation, value): bright, dark, muted
    out = []
    for i in range(n):
        sat, val = levels[i % 3]
        out.append(tuple(colorsys.hsv_to_rgb((i * 0.6180339887) % 1.0, sat, val)) + (1.0,))
    return out


def to_hex(rgba) -> str:
    """``#rrggbb`` of an RGB(A) tuple of floats in [0, 1] (alpha dropped)."""
    return "#" + "".join(f"{int(round(min(max(float(c), 0.0), 1.0) * 255)):02x}" for c in tuple(rgba)[:3])
