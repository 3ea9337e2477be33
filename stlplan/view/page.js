/* stlplan viewer: draws the embedded plan data (stlplan.view/1) on canvases. No network, no libraries. */
(function () {
  "use strict";
  var D = JSON.parse(document.getElementById("stlplan-data").textContent);
  var U = D.units, S = D.scenario, NR = S.robots.length;
  var OBSTACLE = "#b0307a", MOVING = "#4d4d4d";
  var PLOT_H = 96;

  // ------------------------------------------------------------------ decoding
  function undelta(a, unit) {
    var out = new Float64Array(a.length), acc = 0;
    for (var i = 0; i < a.length; i++) { acc += a[i]; out[i] = acc * unit; }
    return out;
  }
  function absolute(a, unit) {
    var out = new Float64Array(a.length);
    for (var i = 0; i < a.length; i++) out[i] = a[i] === null ? NaN : a[i] * unit;
    return out;
  }
  // the k with t[k] <= tt < t[k+1] (0 before the first sample, the last index after the last)
  function seek(t, tt) {
    var lo = 0, hi = t.length - 1;
    if (tt <= t[0]) return 0;
    if (tt >= t[hi]) return hi;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (t[mid] <= tt) lo = mid; else hi = mid; }
    return lo;
  }
  // linear interpolation, held at both ends (numpy.interp)
  function interp(t, a, tt, k) {
    var n = t.length;
    if (k >= n - 1) return a[n - 1];
    if (tt <= t[0]) return a[0];
    return a[k] + (tt - t[k]) / (t[k + 1] - t[k]) * (a[k + 1] - a[k]);
  }
  function gridAt(arr, dt, tt) {  // a series on the grid k * dt, linear between steps
    var n = arr.length;
    if (!n) return NaN;
    var f = tt / dt, k = Math.floor(f);
    if (k >= n - 1) return arr[n - 1];
    if (k < 0) return arr[0];
    return arr[k] + (f - k) * (arr[k + 1] - arr[k]);
  }

  var T_END = 0;
  var panels = D.results.map(function (P, pi) {
    var robots = P.robots.map(function (r) {
      var o = { model: r.model, t: undelta(r.t, U.t), x: undelta(r.x, U.pos), y: undelta(r.y, U.pos) };
      if (r.theta) { o.theta = undelta(r.theta, U.theta); o.v = undelta(r.v, U.v); o.omega = undelta(r.omega, U.omega); }
      else { o.vp = undelta(r.v_piece, U.v); }
      T_END = Math.max(T_END, o.t[o.t.length - 1]);
      return o;
    });
    var s = P.series, u = U.series;
    var series = {
      dt: s.dt, n: s.n,
      clearRobots: s.clear_robots.map(function (a) { return absolute(a, u); }),
      clearObstacles: s.clear_obstacles.map(function (a) { return absolute(a, u); }),
      minPair: absolute(s.min_pair, u), safety: absolute(s.safety, u),
      spec: s.spec ? absolute(s.spec, u) : null
    };
    var obsMin = new Float64Array(s.n);
    for (var k = 0; k < s.n; k++) {
      var m = Infinity;
      for (var i = 0; i < NR; i++) { var c = series.clearObstacles[i][k]; if (c < m) m = c; }
      obsMin[k] = m === Infinity ? NaN : m;
    }
    series.obsMin = obsMin;
    var runs = [];
    if (P.runs) {
      P.runs.runs.forEach(function (run) {
        run.forEach(function (e) {
          runs.push({ ri: e[0], t: undelta(e[1], U.t), x: undelta(e[2], U.runs), y: undelta(e[3], U.runs) });
        });
      });
    }
    return { info: P, index: pi, robots: robots, series: series, runs: runs, nRuns: P.runs ? P.runs.runs.length : 0 };
  });
  if (!(T_END > 0)) {  // a plan of one sample: the moving obstacles' time, else one second
    S.moving.forEach(function (m) { T_END = Math.max(T_END, m.times[m.times.length - 1]); });
    if (!(T_END > 0)) T_END = 1;
  }

  // ------------------------------------------------------------------ state at a time
  function wrap(a) { a = (a + Math.PI) % (2 * Math.PI); if (a < 0) a += 2 * Math.PI; return a - Math.PI; }
  function robotState(P, i, tt) {
    var r = P.robots[i], k = seek(r.t, tt), n = r.t.length;
    var st = { x: interp(r.t, r.x, tt, k), y: interp(r.t, r.y, tt, k), theta: null, v: 0, omega: null };
    if (r.theta) {
      st.theta = wrap(interp(r.t, r.theta, tt, k)); st.v = interp(r.t, r.v, tt, k); st.omega = interp(r.t, r.omega, tt, k);
    } else {
      st.v = (tt >= r.t[n - 1] || n < 2) ? 0 : r.vp[k];
    }
    var s = P.series;
    st.clear_robots = gridAt(s.clearRobots[i], s.dt, tt);
    st.clear_obstacles = gridAt(s.clearObstacles[i], s.dt, tt);
    return st;
  }
  function movingAt(m, tt) {
    var ts = m.times, n = ts.length, k;
    if (tt <= ts[0]) return m.points[0];
    if (tt >= ts[n - 1]) return m.points[n - 1];
    for (k = 0; k < n - 1 && ts[k + 1] < tt; k++) { }
    var f = (tt - ts[k]) / (ts[k + 1] - ts[k]);
    return [m.points[k][0] + f * (m.points[k + 1][0] - m.points[k][0]), m.points[k][1] + f * (m.points[k + 1][1] - m.points[k][1])];
  }

  // ------------------------------------------------------------------ page
  var view = { t: 0, playing: false, speed: 1, hover: null, flush: false,
               stats: { frames: 0, total: 0, max: 0, last: 0, times: [] } };
  var slider = document.getElementById("time"), clock = document.getElementById("clock");
  var playBtn = document.getElementById("play"), speedSel = document.getElementById("speed");
  var tip = document.getElementById("tip");
  slider.max = String(T_END);
  document.getElementById("title").textContent = S.name + " \u00b7 " + NR + " robot" + (NR === 1 ? "" : "s") +
    " \u00b7 " + T_END.toFixed(1) + " s";

  var root = document.getElementById("panels");
  panels.forEach(function (P) {
    var div = document.createElement("div"); div.className = "panel";
    var h = document.createElement("h2"); h.textContent = P.info.label; div.appendChild(h);
    var meta = document.createElement("div"); meta.className = "meta"; div.appendChild(meta);
    fillMeta(meta, P);
    P.map = document.createElement("canvas"); P.map.className = "map"; div.appendChild(P.map);
    P.plots = [
      { key: "v", title: "speed v [m/s]" }, { key: "omega", title: "turn rate \u03c9 [rad/s]" },
      { key: "clear", title: "min clearance [m]: robot pairs (black), obstacles (grey); dashed 2\u03b5" },
      { key: "rob", title: "safety robustness \u03bc(t) [m]" + (P.series.spec ? ", spec \u03c1(t) (blue)" : "") +
        "; dashed: mission \u03c1" }
    ].map(function (pl) {
      pl.canvas = document.createElement("canvas"); pl.canvas.className = "plot"; div.appendChild(pl.canvas); return pl;
    });
    P.div = div; root.appendChild(div);
    P.map.addEventListener("mousemove", function (ev) { onHover(P, ev); });
    P.map.addEventListener("mouseleave", function () { view.hover = null; tip.hidden = true; draw(); });
  });
  var foot = document.getElementById("foot");
  foot.textContent = "stlplan viewer (" + D.format + "): positions to 1 mm, times to 1 ms; clearances and robustness " +
    "computed by stlplan on the grid k\u00b7dt (dt = " + S.dt + " s). Hover a robot for its state; space: play/pause.";

  function fmt(v, d) { return (v === null || v === undefined || isNaN(v)) ? "\u2013" : (v === Infinity ? "\u221e" : v.toFixed(d)); }
  function fillMeta(meta, P) {
    var I = P.info, parts = [];
    var add = function (text, cls) { var s = document.createElement("span"); s.textContent = text; if (cls) s.className = cls; parts.push(s); };
    add(I.planner + ", " + I.status);
    if (I.verified) {
      if (I.verified.success) add("verified", "ok");
      else add("NOT verified: " + (I.verified.problems[0] || ""), "bad");
    }
    add("path " + fmt(I.path_length_total, 2) + " m");
    add("makespan " + fmt(I.makespan, 1) + " s");
    add("mission \u03c1 = " + fmt(I.robustness, 4) + " m");
    add("min \u03bc at t = " + fmt(I.safety_min_t, 2) + " s");
    if (I.runs) add(I.runs.runs.length + " executed run" + (I.runs.runs.length === 1 ? "" : "s") + " drawn (" +
                    I.runs.total + " in " + I.runs.sources.join(", ") + ")");
    parts.forEach(function (s, k) { if (k) meta.appendChild(document.createTextNode(" \u00b7 ")); meta.appendChild(s); });
  }

  // ------------------------------------------------------------------ layout and static layers
  var DPR = 1;
  function settle(c) { c.getContext("2d").getImageData(0, 0, 1, 1); }  // draw what was recorded, now
  function layout() {
    var t0 = performance.now();
    DPR = window.devicePixelRatio || 1;
    var n = panels.length, avail = Math.max(320, (document.documentElement.clientWidth - 20 - 10 * (n - 1)) / n - 14);
    var W = Math.floor(Math.min(avail, 900));
    var b = S.bounds, bw = b[2] - b[0], bh = b[3] - b[1], m = 8;
    var s = (W - 2 * m) / bw, maxH = Math.max(240, window.innerHeight * 0.7);
    if (bh * s + 2 * m > maxH) s = (maxH - 2 * m) / bh;
    var H = Math.ceil(bh * s + 2 * m);
    panels.forEach(function (P) {
      P.W = W; P.H = H; P.s = s; P.m = m; P.div.style.width = W + "px";
      P.ox = m + (W - 2 * m - bw * s) / 2;
      sizeCanvas(P.map, W, H);
      P.bg = document.createElement("canvas"); P.bg.width = P.map.width; P.bg.height = P.map.height;
      drawBackground(P);
      buildKeys(P);
      P.plots.forEach(function (pl) {
        sizeCanvas(pl.canvas, W, PLOT_H);
        pl.bg = document.createElement("canvas"); pl.bg.width = pl.canvas.width; pl.bg.height = pl.canvas.height;
        drawPlotBackground(P, pl);
      });
      // the static layers are drawn here, at load (and on resize), not lazily by the first frame
      P.keys.forEach(settle); P.plots.forEach(function (pl) { settle(pl.bg); });
    });
    view.layoutMs = performance.now() - t0;
  }
  function sizeCanvas(c, w, h) {
    c.width = Math.round(w * DPR); c.height = Math.round(h * DPR); c.style.width = w + "px"; c.style.height = h + "px";
  }
  function px(P, x) { return P.ox + (x - S.bounds[0]) * P.s; }
  function py(P, y) { return P.m + (S.bounds[3] - y) * P.s; }
  function ctxOf(c) { var g = c.getContext("2d"); g.setTransform(DPR, 0, 0, DPR, 0, 0); return g; }

  function shapePath(g, P, sh, cx, cy) {  // an obstacle shape, offset by (cx, cy)
    g.beginPath();
    if (sh.type === "box") g.rect(px(P, sh.lo[0] + cx), py(P, sh.hi[1] + cy), (sh.hi[0] - sh.lo[0]) * P.s, (sh.hi[1] - sh.lo[1]) * P.s);
    else if (sh.type === "circle") g.arc(px(P, sh.c[0] + cx), py(P, sh.c[1] + cy), sh.r * P.s, 0, 2 * Math.PI);
    else { sh.v.forEach(function (v, k) { if (k) g.lineTo(px(P, v[0] + cx), py(P, v[1] + cy)); else g.moveTo(px(P, v[0] + cx), py(P, v[1] + cy)); }); g.closePath(); }
  }
  function hatch(g) {
    var c = document.createElement("canvas"); c.width = c.height = 8;
    var h = c.getContext("2d"); h.strokeStyle = "rgba(178,34,34,0.5)"; h.lineWidth = 1;
    h.beginPath(); h.moveTo(0, 8); h.lineTo(8, 0); h.moveTo(-2, 2); h.lineTo(2, -2); h.moveTo(6, 10); h.lineTo(10, 6); h.stroke();
    return g.createPattern(c, "repeat");
  }
  function rgba(hex, a) {
    var v = parseInt(hex.slice(1), 16);
    return "rgba(" + ((v >> 16) & 255) + "," + ((v >> 8) & 255) + "," + (v & 255) + "," + a + ")";
  }
  function regionColor(reg) {
    if (reg.kind === "avoid") return ["#b22222", "rgba(178,34,34,0.10)"];
    if (reg.kind === "stay") return ["#1a7f37", "rgba(26,127,55,0.06)"];
    var c = reg.robots.length === 1 ? S.robots[reg.robots[0]].color : "#222222";
    return [c, rgba(c, 0.18)];
  }
  function boxPath(g, P, b) { g.beginPath(); g.rect(px(P, b[0]), py(P, b[3]), (b[2] - b[0]) * P.s, (b[3] - b[1]) * P.s); }
  function star(g, x, y, r) {
    g.beginPath();
    for (var k = 0; k < 10; k++) {
      var a = -Math.PI / 2 + k * Math.PI / 5, rr = k % 2 ? r * 0.45 : r;
      if (k) g.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a)); else g.moveTo(x + rr * Math.cos(a), y + rr * Math.sin(a));
    }
    g.closePath();
  }
  function drawBackground(P) {
    var g = ctxOf(P.bg), b = S.bounds;
    g.fillStyle = "#fafafa"; g.fillRect(0, 0, P.W, P.H);
    g.fillStyle = "#ffffff"; g.fillRect(px(P, b[0]), py(P, b[3]), (b[2] - b[0]) * P.s, (b[3] - b[1]) * P.s);
    g.strokeStyle = "#333"; g.lineWidth = 1.5; g.strokeRect(px(P, b[0]), py(P, b[3]), (b[2] - b[0]) * P.s, (b[3] - b[1]) * P.s);
    var pat = hatch(g);
    S.regions.forEach(function (reg) {
      var c = regionColor(reg);
      boxPath(g, P, reg.box); g.fillStyle = c[1]; g.fill();
      if (reg.kind === "avoid") { g.fillStyle = pat; g.fill(); }
      g.setLineDash(reg.kind === "stay" ? [6, 4] : []); g.strokeStyle = c[0]; g.lineWidth = 1.2; g.stroke(); g.setLineDash([]);
    });
    g.font = "10px sans-serif"; g.textBaseline = "bottom";  // what each region is (kind, robots, window)
    S.regions.forEach(function (reg) {
      g.fillStyle = regionColor(reg)[0]; g.fillText(reg.label, px(P, reg.box[0]), py(P, reg.box[3]) - 1);
    });
    g.fillStyle = rgba(OBSTACLE, 0.85); g.strokeStyle = OBSTACLE; g.lineWidth = 1;
    S.obstacles.forEach(function (o) { shapePath(g, P, o, 0, 0); g.fill(); g.stroke(); });
    g.strokeStyle = rgba(MOVING, 0.7); g.setLineDash([5, 4]); g.lineWidth = 1;
    S.moving.forEach(function (m) {
      g.beginPath(); m.points.forEach(function (p, k) { if (k) g.lineTo(px(P, p[0]), py(P, p[1])); else g.moveTo(px(P, p[0]), py(P, p[1])); }); g.stroke();
    });
    g.setLineDash([]);
    // executed runs: faint trails
    if (P.runs.length) {
      g.globalAlpha = Math.min(0.2, Math.max(0.025, 1.2 / Math.max(1, P.nRuns))); g.lineWidth = 1;
      P.runs.forEach(function (e) {
        g.strokeStyle = S.robots[e.ri].color; g.beginPath();
        for (var k = 0; k < e.x.length; k++) { var X = px(P, e.x[k]), Y = py(P, e.y[k]); if (k) g.lineTo(X, Y); else g.moveTo(X, Y); }
        g.stroke();
      });
      g.globalAlpha = 1;
    }
    // the whole plan, faint
    g.lineWidth = 1; g.globalAlpha = 0.3;
    P.robots.forEach(function (r, i) {
      g.strokeStyle = S.robots[i].color; g.beginPath();
      for (var k = 0; k < r.x.length; k++) { var X = px(P, r.x[k]), Y = py(P, r.y[k]); if (k) g.lineTo(X, Y); else g.moveTo(X, Y); }
      g.stroke();
    });
    g.globalAlpha = 1;
    // goals (square of half-width goal_radius, star) and starts (circle)
    S.robots.forEach(function (rb) {
      var c = rb.color, gx = px(P, rb.goal[0]), gy = py(P, rb.goal[1]), gr = S.goal_radius * P.s;
      g.strokeStyle = rgba(c, 0.8); g.lineWidth = 1; g.strokeRect(gx - gr, gy - gr, 2 * gr, 2 * gr);
      star(g, gx, gy, 5); g.fillStyle = c; g.fill();
      g.beginPath(); g.arc(px(P, rb.start[0]), py(P, rb.start[1]), 3.5, 0, 2 * Math.PI); g.strokeStyle = c; g.lineWidth = 1.5; g.stroke();
    });
  }

  // Trails since t = 0, drawn in bounded time: keyframes every KEY_STEP seconds hold the background and
  // every trail up to their time; a frame copies the last keyframe and adds the trails since it.
  var KEYS = Math.max(1, Math.min(16, Math.ceil(T_END / 1.0))), KEY_STEP = T_END / KEYS;
  function trailStyle(g) { g.lineWidth = 2; g.lineJoin = "round"; g.lineCap = "round"; }
  function trailPiece(g, P, i, ta, tb) {  // robot i's trail from time ta to tb
    var r = P.robots[i], ka = seek(r.t, ta), kb = seek(r.t, tb);
    g.strokeStyle = S.robots[i].color; g.beginPath();
    g.moveTo(px(P, interp(r.t, r.x, ta, ka)), py(P, interp(r.t, r.y, ta, ka)));
    for (var j = ka + 1; j <= kb; j++) if (r.t[j] > ta) g.lineTo(px(P, r.x[j]), py(P, r.y[j]));
    g.lineTo(px(P, interp(r.t, r.x, tb, kb)), py(P, interp(r.t, r.y, tb, kb)));
    g.stroke();
  }
  function buildKeys(P) {
    P.keys = [];
    var prev = P.bg;
    for (var k = 0; k <= KEYS; k++) {
      var c = document.createElement("canvas"); c.width = P.bg.width; c.height = P.bg.height;
      var g = ctxOf(c); g.drawImage(prev, 0, 0, P.W, P.H);
      if (k > 0) { trailStyle(g); for (var i = 0; i < NR; i++) trailPiece(g, P, i, (k - 1) * KEY_STEP, k * KEY_STEP); }
      P.keys.push(c); prev = c;
    }
  }

  function finiteRange(arrs) {
    var lo = Infinity, hi = -Infinity;
    arrs.forEach(function (a) { if (!a) return; for (var k = 0; k < a.length; k++) { var v = a[k]; if (v === v && isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; } } });
    if (lo > hi) { lo = 0; hi = 1; }
    var data = [lo, hi];
    if (hi - lo < 1e-9) { lo -= 0.5; hi += 0.5; }
    var pad = 0.06 * (hi - lo); return [lo - pad, hi + pad, data];
  }
  function plotData(P, key) {  // [[times, values, colour, width, dash]], the y range
    var lines = [], S2 = P.series, grid = null;
    function gridTimes() {
      if (!grid) { grid = new Float64Array(S2.n); for (var k = 0; k < S2.n; k++) grid[k] = k * S2.dt; }
      return grid;
    }
    if (key === "v" || key === "omega") {
      P.robots.forEach(function (r, i) {
        var c = S.robots[i].color;
        if (key === "v" && r.v) lines.push([r.t, r.v, c, 1, null]);
        else if (key === "omega" && r.omega) lines.push([r.t, r.omega, c, 1, null]);
        else if (key === "v" && r.vp) {  // piecewise constant
          var n = r.t.length, tt = new Float64Array(2 * n), vv = new Float64Array(2 * n);
          for (var k = 0; k < n; k++) { tt[2 * k] = r.t[k]; tt[2 * k + 1] = k + 1 < n ? r.t[k + 1] : r.t[k]; vv[2 * k] = vv[2 * k + 1] = r.vp[k]; }
          lines.push([tt, vv, c, 1, null]);
        }
      });
    } else if (key === "clear") {
      lines.push([gridTimes(), S2.obsMin, "#999999", 1, null]);
      lines.push([gridTimes(), S2.minPair, "#111111", 1.3, null]);
    } else {
      if (S2.spec) lines.push([gridTimes(), S2.spec, "#1f5fbf", 1.2, null]);
      lines.push([gridTimes(), S2.safety, "#111111", 1.3, null]);
    }
    var range = finiteRange(lines.map(function (l) { return l[1]; }));
    var refs = [];
    if (key === "clear") refs.push([2 * S.epsilon, "#b22222", [4, 3]]);
    if (key === "rob") { refs.push([0, "#b22222", null]); if (P.info.robustness !== null) refs.push([P.info.robustness, "#555555", [5, 3]]); }
    if (key === "v" || key === "omega") refs.push([0, "#bbbbbb", null]);
    refs.forEach(function (r) {
      var span = range[1] - range[0];
      if (r[0] < range[0]) range[0] = r[0] - 0.02 * span; if (r[0] > range[1]) range[1] = r[0] + 0.02 * span;
    });
    return { lines: lines, range: range, refs: refs };
  }
  var PL = 44, PR = 8, PT = 14, PB = 14;
  function drawPlotBackground(P, pl) {
    var g = ctxOf(pl.bg), W = P.W, H = PLOT_H, d = plotData(P, pl.key);
    pl.range = d.range;
    var x0 = PL, x1 = W - PR, y0 = PT, y1 = H - PB;
    var X = function (t) { return x0 + (x1 - x0) * t / T_END; };
    var Y = function (v) { return y1 - (y1 - y0) * (v - d.range[0]) / (d.range[1] - d.range[0]); };
    pl.X = X; pl.Y = Y;
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, W, H);
    g.strokeStyle = "#999"; g.lineWidth = 1; g.strokeRect(x0, y0, x1 - x0, y1 - y0);
    g.fillStyle = "#333"; g.font = "11px sans-serif"; g.textBaseline = "top"; g.fillText(pl.title, x0, 1);
    g.font = "10px sans-serif"; g.textBaseline = "middle"; g.textAlign = "right";
    if (d.lines.length) {  // the data's own smallest and largest values, at their heights
      var lab = function (v) { return Math.abs(v) < 5e-4 ? "0" : v.toPrecision(3); };
      g.fillText(lab(d.range[2][1]), x0 - 3, Math.max(y0 + 4, Y(d.range[2][1])));
      g.fillText(lab(d.range[2][0]), x0 - 3, Math.min(y1 - 4, Y(d.range[2][0])));
    }
    g.textAlign = "center"; g.textBaseline = "top";
    var step = niceStep(T_END);
    for (var t = 0; t <= T_END + 1e-9; t += step) { g.fillText(String(Math.round(t * 100) / 100), X(t), y1 + 2); }
    g.textAlign = "left";
    g.save(); g.beginPath(); g.rect(x0, y0, x1 - x0, y1 - y0); g.clip();
    d.refs.forEach(function (r) {
      g.strokeStyle = r[1]; g.setLineDash(r[2] || []); g.beginPath(); g.moveTo(x0, Y(r[0])); g.lineTo(x1, Y(r[0])); g.stroke();
    });
    g.setLineDash([]);
    d.lines.forEach(function (l) {
      var ts = l[0], vs = l[1], on = false;
      g.strokeStyle = l[2]; g.lineWidth = l[3]; g.beginPath();
      for (var k = 0; k < vs.length; k++) {
        var v = vs[k];
        if (!(v === v) || !isFinite(v)) { on = false; continue; }
        if (on) g.lineTo(X(ts[k]), Y(v)); else { g.moveTo(X(ts[k]), Y(v)); on = true; }
      }
      g.stroke();
    });
    if (!d.lines.length) {
      g.fillStyle = "#666"; g.font = "11px sans-serif"; g.textAlign = "center"; g.textBaseline = "middle";
      g.fillText(pl.key === "omega" ? "single integrators: no turn rate" : "no data", (x0 + x1) / 2, (y0 + y1) / 2);
      g.textAlign = "left";
    }
    if (pl.key === "rob" && P.info.safety_min_t !== null) {
      var vm = gridAt(P.series.safety, P.series.dt, P.info.safety_min_t);
      g.fillStyle = "#b22222"; g.beginPath(); g.arc(X(P.info.safety_min_t), Y(vm), 3, 0, 2 * Math.PI); g.fill();
    }
    g.restore();
  }
  function niceStep(T) {
    var raw = T / 8, p = Math.pow(10, Math.floor(Math.log10(raw || 1))), m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }

  // ------------------------------------------------------------------ frames
  function drawMap(P, tt) {
    var g = ctxOf(P.map), key = Math.min(KEYS, Math.max(0, Math.floor(tt / KEY_STEP + 1e-9)));
    g.drawImage(P.keys[key], 0, 0, P.W, P.H);
    trailStyle(g);
    if (tt > key * KEY_STEP) for (var i = 0; i < NR; i++) trailPiece(g, P, i, key * KEY_STEP, tt);
    // regions whose window opens or closes during the plan, outlined while open
    S.regions.forEach(function (reg) {
      var b = reg.b === null ? Infinity : reg.b;
      if ((reg.a > 0 || b < T_END) && reg.a <= tt && tt <= b) {
        boxPath(g, P, reg.box); g.strokeStyle = regionColor(reg)[0]; g.lineWidth = 3; g.stroke();
      }
    });
    g.fillStyle = rgba(MOVING, 0.75); g.strokeStyle = "#000"; g.lineWidth = 1;
    S.moving.forEach(function (m) { var c = movingAt(m, tt); shapePath(g, P, m.shape, c[0], c[1]); g.fill(); g.stroke(); });
    if (P.runs.length) {  // executed positions now
      g.globalAlpha = Math.min(0.5, Math.max(0.12, 6 / Math.max(1, P.nRuns)));
      P.runs.forEach(function (e) {
        var k = seek(e.t, tt); g.fillStyle = S.robots[e.ri].color;
        g.fillRect(px(P, interp(e.t, e.x, tt, k)) - 1.5, py(P, interp(e.t, e.y, tt, k)) - 1.5, 3, 3);
      });
      g.globalAlpha = 1;
    }
    var states = [];
    for (var i = 0; i < NR; i++) {
      var st = robotState(P, i, tt);
      st.px = px(P, st.x); st.py = py(P, st.y); states.push(st);
    }
    var font = NR > 20 ? 10 : 11;
    g.font = font + "px sans-serif"; g.textBaseline = "bottom";
    states.forEach(function (st, i) {  // footprints, headings, names
      var rb = S.robots[i], c = rb.color, h = rb.size * P.s, hov = view.hover && view.hover.panel === P.index && view.hover.robot === i;
      g.beginPath();
      if (rb.shape === "box") g.rect(st.px - h, st.py - h, 2 * h, 2 * h); else g.arc(st.px, st.py, h, 0, 2 * Math.PI);
      g.fillStyle = rgba(c, 0.7); g.fill(); g.strokeStyle = "#000"; g.lineWidth = hov ? 2.5 : 0.8; g.stroke();
      if (S.epsilon > 0) {  // the footprint grown by epsilon, as the verifier checks it against obstacles
        var he = h + S.epsilon * P.s;
        g.beginPath();
        if (rb.shape === "box") g.rect(st.px - he, st.py - he, 2 * he, 2 * he); else g.arc(st.px, st.py, he, 0, 2 * Math.PI);
        g.strokeStyle = rgba(c, 0.9); g.lineWidth = 0.7; g.setLineDash([2, 2]); g.stroke(); g.setLineDash([]);
      }
      g.beginPath(); g.arc(st.px, st.py, 2.2, 0, 2 * Math.PI); g.fillStyle = c; g.fill();
      if (st.theta !== null) {
        var L = Math.max(1.3 * h, 7);
        g.beginPath(); g.moveTo(st.px, st.py); g.lineTo(st.px + L * Math.cos(st.theta), st.py - L * Math.sin(st.theta));
        g.strokeStyle = "#000"; g.lineWidth = 1.2; g.stroke();
      }
      g.fillStyle = "#000"; g.fillText(rb.name, st.px + h + 2, st.py - h);
    });
    g.font = "12px monospace"; g.textAlign = "right"; g.textBaseline = "top"; g.fillStyle = "#000";
    g.fillText("t = " + tt.toFixed(2) + " s", P.W - 10, 10); g.textAlign = "left";
    P.states = states;
    if (view.flush) g.getImageData(0, 0, 1, 1);
  }
  function drawPlots(P, tt) {
    P.plots.forEach(function (pl) {
      var g = ctxOf(pl.canvas);
      g.drawImage(pl.bg, 0, 0, P.W, PLOT_H);
      var X = pl.X(tt);
      g.strokeStyle = "#d62728"; g.lineWidth = 1; g.beginPath(); g.moveTo(X, PT); g.lineTo(X, PLOT_H - PB); g.stroke();
      var text = "";
      if (pl.key === "clear") text = "pairs " + fmt(gridAt(P.series.minPair, P.series.dt, tt), 3) + ", obstacles " + fmt(gridAt(P.series.obsMin, P.series.dt, tt), 3);
      else if (pl.key === "rob") text = "\u03bc " + fmt(gridAt(P.series.safety, P.series.dt, tt), 3) + (P.series.spec ? ", spec \u03c1 " + fmt(gridAt(P.series.spec, P.series.dt, tt), 3) : "");
      if (text) { g.font = "11px sans-serif"; g.textAlign = "right"; g.textBaseline = "top"; g.fillStyle = "#000"; g.fillText(text, P.W - PR - 2, 1); g.textAlign = "left"; }
      if (view.flush) g.getImageData(0, 0, 1, 1);
    });
  }
  function draw() {
    var t0 = performance.now();
    var tt = view.t;
    panels.forEach(function (P) { drawMap(P, tt); drawPlots(P, tt); });
    clock.textContent = "t = " + tt.toFixed(2) + " s";
    if (view.hover) showTip();
    var ms = performance.now() - t0, st = view.stats;
    st.frames += 1; st.total += ms; st.last = ms; if (ms > st.max) st.max = ms;
    if (st.times.length < 2000) st.times.push(ms);
  }

  // ------------------------------------------------------------------ hover
  function onHover(P, ev) {
    var rect = P.map.getBoundingClientRect(), mx = ev.clientX - rect.left, my = ev.clientY - rect.top;
    var best = null, bd = Infinity;
    (P.states || []).forEach(function (st, i) {
      var d = Math.hypot(st.px - mx, st.py - my), reach = Math.max(S.robots[i].size * P.s * 1.45, 9);
      if (d <= reach && d < bd) { bd = d; best = i; }
    });
    var was = view.hover;
    view.hover = best === null ? null : { panel: P.index, robot: best, cx: ev.clientX, cy: ev.clientY };
    if (!view.hover) { tip.hidden = true; if (was) draw(); return; }
    draw();
  }
  function showTip() {
    var H = view.hover, P = panels[H.panel], i = H.robot, st = P.states[i], rb = S.robots[i];
    var lines = [rb.name + "  (" + P.info.label + "; " + rb.model + ", " + rb.shape + " " + rb.size + " m)",
      "t      " + view.t.toFixed(2) + " s",
      "x      " + st.x.toFixed(3) + " m", "y      " + st.y.toFixed(3) + " m",
      "theta  " + (st.theta === null ? "\u2013" : st.theta.toFixed(3) + " rad (" + (st.theta * 180 / Math.PI).toFixed(1) + "\u00b0)"),
      "v      " + st.v.toFixed(3) + " m/s",
      "omega  " + (st.omega === null ? "\u2013" : st.omega.toFixed(3) + " rad/s"),
      "clearance  " + fmt(st.clear_robots, 3) + " m to robots, " + fmt(st.clear_obstacles, 3) + " m to obstacles"];
    tip.textContent = lines.join("\n");
    tip.dataset.robot = rb.name; tip.dataset.panel = String(H.panel);
    tip.style.left = (H.cx + 14) + "px"; tip.style.top = (H.cy + 14) + "px"; tip.hidden = false;
  }

  // ------------------------------------------------------------------ controls
  function setTime(tt) {
    view.t = Math.min(Math.max(+tt || 0, 0), T_END);
    if (String(slider.value) !== String(view.t) && document.activeElement !== slider) slider.value = String(view.t);
    draw();
  }
  slider.addEventListener("input", function () { view.t = Math.min(Math.max(+slider.value, 0), T_END); draw(); });
  speedSel.addEventListener("change", function () { view.speed = +speedSel.value; });
  var lastFrame = null;
  function tick(now) {
    if (!view.playing) return;
    if (lastFrame !== null) {
      var tt = view.t + (now - lastFrame) / 1000 * view.speed;
      if (tt >= T_END) { tt = T_END; view.playing = false; playBtn.innerHTML = "&#9654;"; }
      view.t = tt; slider.value = String(tt); draw();
    }
    lastFrame = now;
    if (view.playing) requestAnimationFrame(tick);
  }
  function play(on) {
    view.playing = on; playBtn.innerHTML = on ? "&#10074;&#10074;" : "&#9654;";
    if (on) { if (view.t >= T_END) view.t = 0; lastFrame = null; requestAnimationFrame(tick); }
  }
  playBtn.addEventListener("click", function () { play(!view.playing); });
  document.addEventListener("keydown", function (ev) {
    if (ev.key === " " && ev.target.tagName !== "SELECT" && ev.target.tagName !== "BUTTON") { ev.preventDefault(); play(!view.playing); }
  });
  window.addEventListener("resize", function () { layout(); draw(); });

  // ------------------------------------------------------------------ for scripts (and the browser tests)
  window.stlplanView = {
    state: function () {
      return { t: view.t, t_end: T_END, playing: view.playing,
               moving: S.moving.map(function (m) { return movingAt(m, view.t); }), panels: panels.map(function (P) {
        return { label: P.info.label, robots: P.states.map(function (st, i) {
          return { name: S.robots[i].name, x: st.x, y: st.y, theta: st.theta, v: st.v, omega: st.omega,
                   clear_robots: isFinite(st.clear_robots) ? st.clear_robots : null,
                   clear_obstacles: isFinite(st.clear_obstacles) ? st.clear_obstacles : null, px: st.px, py: st.py };
        }) };
      }) };
    },
    setTime: setTime,
    play: play,
    frameStats: function () {
      var s = view.stats, sorted = s.times.slice().sort(function (a, b) { return a - b; });
      return { frames: s.frames, max_ms: s.max, mean_ms: s.frames ? s.total / s.frames : 0, last_ms: s.last,
               median_ms: sorted.length ? sorted[sorted.length >> 1] : 0, flush: view.flush,
               layout_ms: view.layoutMs };
    },
    resetStats: function () { view.stats = { frames: 0, total: 0, max: 0, last: 0, times: [] }; },
    setFlush: function (on) { view.flush = !!on; }
  };
  layout();
  draw();
})();
