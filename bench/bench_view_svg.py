"""Canvas or SVG for the viewer's map (docs/decisions/031): the same 50-robot frame drawn both ways.

Writes two small probe pages from one plan's positions (50 robots on circles, 60 s, dt 0.1, as in
``tests/test_view.py``): ``canvas``, the viewer's own page (:func:`stlplan.view.write_html`), and ``svg``,
the same map content kept in SVG elements (a ``<polyline>`` per trail whose ``points`` grow with the
time, a ``<rect>``/``<circle>`` footprint, a heading ``<line>`` and a ``<text>`` name per robot, updated
in place). Each is played in headless Chromium with requestAnimationFrame for 3 s at 10x; the number
reported is the time between successive frames' callbacks (script, style, layout, paint and raster of
a frame), median and max, and the frames drawn.

Usage::

    python bench/bench_view_svg.py
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1400,1000"]

SVG_PAGE = """<!DOCTYPE html><html><head><meta charset="utf-8"></head><body>
<svg id="map" width="900" height="900" viewBox="0 0 40 40" style="background:#fff"></svg>
<script>
var D = %s, NS = "http://www.w3.org/2000/svg", svg = document.getElementById("map"), R = D.x.length;
var els = [];
for (var i = 0; i < R; i++) {
  var faint = document.createElementNS(NS, "polyline"); faint.setAttribute("fill", "none");
  faint.setAttribute("stroke", D.c[i]); faint.setAttribute("stroke-opacity", "0.3"); faint.setAttribute("stroke-width", "0.03");
  faint.setAttribute("points", D.x[i].map(function (x, k) { return x + "," + (40 - D.y[i][k]); }).join(" ")); svg.appendChild(faint);
}
for (var i = 0; i < R; i++) {
  var e = {trail: document.createElementNS(NS, "polyline"), foot: document.createElementNS(NS, "rect"),
           head: document.createElementNS(NS, "line"), name: document.createElementNS(NS, "text")};
  e.trail.setAttribute("fill", "none"); e.trail.setAttribute("stroke", D.c[i]); e.trail.setAttribute("stroke-width", "0.07");
  e.foot.setAttribute("width", "0.4"); e.foot.setAttribute("height", "0.4"); e.foot.setAttribute("fill", D.c[i]);
  e.foot.setAttribute("stroke", "#000"); e.foot.setAttribute("stroke-width", "0.03");
  e.head.setAttribute("stroke", "#000"); e.head.setAttribute("stroke-width", "0.04");
  e.name.setAttribute("font-size", "0.4"); e.name.textContent = "r" + i;
  for (var k in e) svg.appendChild(e[k]);
  els.push(e);
}
function frame(tt) {
  var k = Math.min(D.t.length - 1, Math.floor(tt / 0.1));
  for (var i = 0; i < R; i++) {
    var e = els[i], pts = [];
    for (var j = 0; j <= k; j++) pts.push(D.x[i][j] + "," + (40 - D.y[i][j]));
    e.trail.setAttribute("points", pts.join(" "));
    var x = D.x[i][k], y = 40 - D.y[i][k], th = D.th[i][k];
    e.foot.setAttribute("x", x - 0.2); e.foot.setAttribute("y", y - 0.2);
    e.head.setAttribute("x1", x); e.head.setAttribute("y1", y);
    e.head.setAttribute("x2", x + 0.3 * Math.cos(th)); e.head.setAttribute("y2", y - 0.3 * Math.sin(th));
    e.name.setAttribute("x", x + 0.25); e.name.setAttribute("y", y - 0.25);
  }
}
window.probe = {gaps: [], run: function (speed) {
  var t = 0, last = null, self = this; self.gaps = [];
  function tick(now) { if (last !== null) { self.gaps.push(now - last); t += (now - last) / 1000 * speed; }
    last = now; if (t < D.t[D.t.length - 1]) { frame(t); requestAnimationFrame(tick); } }
  requestAnimationFrame(tick);
}};
</script></body></html>"""

CANVAS_PROBE = """window.probe = {gaps: [], run: function (speed) {
  var t = 0, last = null, self = this; self.gaps = [];
  function tick(now) { if (last !== null) { self.gaps.push(now - last); t += (now - last) / 1000 * speed; }
    last = now; if (t < stlplanView.state().t_end) { stlplanView.setTime(t); requestAnimationFrame(tick); } }
  requestAnimationFrame(tick);
}};"""


def main() -> int:
    sys.path.insert(0, str(REPO))
    sys.path.insert(0, str(REPO / "tests"))
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    from stlplan.colors import robot_colors, to_hex
    from stlplan.view import write_html
    from test_view import circle_result, circle_scenario

    sc = circle_scenario(50, spec=None)
    res = circle_result(sc)
    tmp = Path(tempfile.mkdtemp(prefix="bench-svg-"))
    write_html(sc, [res], tmp / "canvas.html")
    text = (tmp / "canvas.html").read_text().replace("</body>", f"<script>{CANVAS_PROBE}</script></body>")
    (tmp / "canvas.html").write_text(text)
    data = {"t": res.trajectories[0].t.round(3).tolist(),
            "x": [np.round(tr.x, 3).tolist() for tr in res.trajectories],
            "y": [np.round(tr.y, 3).tolist() for tr in res.trajectories],
            "th": [np.round(tr.theta if tr.theta is not None else np.zeros_like(tr.t), 3).tolist()
                   for tr in res.trajectories],
            "c": [to_hex(c) for c in robot_colors(50)]}
    (tmp / "svg.html").write_text(SVG_PAGE % json.dumps(data))
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in FLAGS + [f"--user-data-dir={tempfile.mkdtemp(prefix='bench-svg-profile-')}"]:
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    try:
        for rep in range(2):
            for kind in ("canvas", "svg"):
                drv.get((tmp / f"{kind}.html").as_uri())
                drv.execute_script("probe.run(20);")
                time.sleep(3.2)
                gaps = sorted(drv.execute_script("return probe.gaps;"))
                print(f"{kind:6s} run {rep}: {len(gaps)} frames, frame-to-frame median {gaps[len(gaps) // 2]:.1f} ms, "
                      f"p95 {gaps[int(0.95 * (len(gaps) - 1))]:.1f} ms, max {gaps[-1]:.1f} ms", flush=True)
    finally:
        drv.quit()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
