// sidestep: drawing the field in SVG, shared by `sidestep view` and demo.html.
// World coordinates are metres with y up; one <g> flips the axis, so every
// shape below is drawn in metres. No dependencies, nothing from a network.
"use strict";

const SVGNS = "http://www.w3.org/2000/svg";

/** A new SVG element `tag` with attributes `attrs`, appended to `parent`. */
function svgEl(tag, attrs, parent) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

const pts = (list) => list.map((p) => p[0].toFixed(3) + "," + p[1].toFixed(3)).join(" ");

const OPPONENT_COLORS = ["#d32f2f", "#f57c00", "#616161", "#00897b", "#5d4037", "#c2185b"];

/** The field picture: layers drawn back to front, redrawn by the setters. */
class FieldView {
  /** `svg`: an <svg> element; `field`: {min: [x, y], max: [x, y]}. */
  constructor(svg, field) {
    this.svg = svg;
    const m = 0.5;
    const [x0, y0] = [field.min[0] - m, field.min[1] - m];
    const [x1, y1] = [field.max[0] + m, field.max[1] + m];
    svg.setAttribute("viewBox", `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);
    this.world = svgEl("g", { transform: "scale(1,-1)" }, svg);
    svgEl("rect", {
      x: field.min[0], y: field.min[1],
      width: field.max[0] - field.min[0], height: field.max[1] - field.min[1],
      fill: "#e8f4e8", stroke: "#6a6", "stroke-width": 0.05,
    }, this.world);
    this.layers = {};
    for (const name of ["region", "zones", "obstacles", "predicted", "trace", "plan", "horizon", "marks", "robot"]) {
      this.layers[name] = svgEl("g", { id: "layer-" + name }, this.world);
    }
  }

  /** Empties layer `name` and returns it. */
  clear(name) {
    const g = this.layers[name];
    while (g.firstChild) g.removeChild(g.firstChild);
    return g;
  }

  /** The world point (m) under a mouse or pointer event. */
  toWorld(evt) {
    const p = this.svg.createSVGPoint();
    p.x = evt.clientX;
    p.y = evt.clientY;
    const q = p.matrixTransform(this.world.getScreenCTM().inverse());
    return [q.x, q.y];
  }

  /** DAVG's active region (four corners) or nothing. */
  setRegion(corners) {
    const g = this.clear("region");
    if (corners) {
      svgEl("polygon", {
        points: pts(corners), fill: "#fff3c4", "fill-opacity": 0.6,
        stroke: "#c90", "stroke-width": 0.03, "stroke-dasharray": "0.12 0.08",
      }, g);
    }
  }

  /** No-go zones: lists of vertices; `active` holds the indices the planner used. */
  setZones(zones, active) {
    const g = this.clear("zones");
    zones.forEach((z, i) => {
      const on = active && active.includes(i);
      svgEl("polygon", {
        points: pts(z), fill: "#e57373", "fill-opacity": on ? 0.45 : 0.25,
        stroke: "#b71c1c", "stroke-width": 0.03, class: "zone",
      }, g);
    });
  }

  /**
   * Obstacles: [{x, y, r, inflated?, polygon?, active?, slack?, color?}].
   * The body is a filled disc (class "obstacle", data-index i); the
   * inflated disc or polygon is what the planner goes round, red when active.
   */
  setObstacles(list) {
    const g = this.clear("obstacles");
    list.forEach((o, i) => {
      const stroke = o.active ? "#d33" : "#777";
      if (o.polygon) {
        svgEl("polygon", { points: pts(o.polygon), fill: "none", stroke, "stroke-width": 0.03 }, g);
      }
      if (o.inflated) {
        svgEl("circle", {
          cx: o.x, cy: o.y, r: o.inflated, fill: "none", stroke: o.polygon ? "#aaa" : stroke,
          "stroke-width": 0.02, "stroke-dasharray": o.polygon ? "0.06 0.06" : "",
        }, g);
      }
      const body = svgEl("circle", {
        cx: o.x, cy: o.y, r: o.r, fill: o.color || "#555", "fill-opacity": 0.8,
        class: "obstacle", "data-index": i,
      }, g);
      if (o.slack > 1e-4) {
        // Slack: how far the MPC's horizon cuts into this obstacle.
        svgEl("circle", {
          cx: o.x, cy: o.y, r: o.r + o.slack, fill: "none", stroke: "#e91e63",
          "stroke-width": 0.04,
        }, g);
      }
      body.style.cursor = "grab";
    });
  }

  /**
   * Where the MPC predicts the moving obstacles over its horizon: one list
   * of [x, y] per obstacle (class "predicted"), from its handed centre on.
   */
  setPredictions(tracks) {
    const g = this.clear("predicted");
    for (const t of tracks || []) {
      if (t.length < 2) continue;
      svgEl("polyline", {
        class: "predicted", points: pts(t), fill: "none", stroke: "#8e24aa",
        "stroke-width": 0.025, "stroke-dasharray": "0.08 0.06",
      }, g);
      for (const p of t.slice(1)) svgEl("circle", { cx: p[0], cy: p[1], r: 0.03, fill: "#8e24aa" }, g);
    }
  }

  /** The plan: a polyline of [x, y]. */
  setPlan(points) {
    const g = this.clear("plan");
    if (points && points.length) {
      svgEl("polyline", {
        id: "plan", points: pts(points), fill: "none", stroke: "#1565c0", "stroke-width": 0.06,
        "stroke-linejoin": "round",
      }, g);
    }
  }

  /** The MPC's predicted horizon: states [x, y, θ] from the robot on. */
  setHorizon(states) {
    const g = this.clear("horizon");
    if (!states || !states.length) return;
    svgEl("polyline", {
      id: "horizon", points: pts(states), fill: "none", stroke: "#ef6c00", "stroke-width": 0.035,
    }, g);
    for (const s of states) svgEl("circle", { cx: s[0], cy: s[1], r: 0.035, fill: "#ef6c00" }, g);
  }

  /** The robot's trace so far. */
  setTrace(points) {
    const g = this.clear("trace");
    if (points.length > 1) {
      svgEl("polyline", { points: pts(points), fill: "none", stroke: "#90a4ae", "stroke-width": 0.03 }, g);
    }
  }

  /** Start and goal markers (classes "start" and "goal" for dragging). */
  setMarks(start, goal, radius) {
    const g = this.clear("marks");
    const s = svgEl("circle", {
      cx: start[0], cy: start[1], r: radius, fill: "#2e7d32", "fill-opacity": 0.35,
      stroke: "#2e7d32", "stroke-width": 0.03, class: "start",
    }, g);
    svgEl("line", {
      x1: start[0], y1: start[1],
      x2: start[0] + 0.5 * Math.cos(start[2] || 0), y2: start[1] + 0.5 * Math.sin(start[2] || 0),
      stroke: "#2e7d32", "stroke-width": 0.05,
    }, g);
    const b = svgEl("circle", {
      cx: goal[0], cy: goal[1], r: 0.12, fill: "#f9a825", stroke: "#333", "stroke-width": 0.03,
      class: "goal",
    }, g);
    s.style.cursor = b.style.cursor = "grab";
  }

  /** The robot: a disc and its heading. */
  setRobot(x, y, theta, radius) {
    const g = this.clear("robot");
    svgEl("circle", { id: "robot", cx: x, cy: y, r: radius, fill: "#1565c0", "fill-opacity": 0.55 }, g);
    svgEl("line", {
      x1: x, y1: y, x2: x + 0.5 * Math.cos(theta), y2: y + 0.5 * Math.sin(theta),
      stroke: "#0d47a1", "stroke-width": 0.05,
    }, g);
  }
}

/** Round tick steps (1, 2, 5 × 10^k) covering [lo, hi] with about `n` ticks. */
function niceTicks(lo, hi, n) {
  const span = Math.max(hi - lo, 1e-12);
  const raw = span / Math.max(n, 1);
  const mag = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = [1, 2, 5, 10].map((f) => f * mag).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) out.push(+v.toPrecision(12));
  return out;
}

/**
 * A time-series plot in an <svg> (pixel units): axes with ticks and labels,
 * one series, and a cursor at the current time; a click seeks (`onSeek(t)`).
 */
class Plot {
  constructor(svg, { label, unit, t, y, color, onSeek }) {
    const W = 840, H = 120, L = 56, R = 10, T = 18, B = 26;
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    svg.setAttribute("width", W);
    svg.setAttribute("height", H);
    const t1 = t.length ? t[t.length - 1] : 1;
    const ymax = Math.max(1e-9, ...y);
    const yt = niceTicks(0, ymax, 3);
    const top = Math.max(ymax, yt[yt.length - 1]);
    this.x = (v) => L + (v / Math.max(t1, 1e-9)) * (W - L - R);
    const py = (v) => H - B - (v / top) * (H - T - B);
    svgEl("rect", { x: L, y: T, width: W - L - R, height: H - T - B, fill: "#fafafa", stroke: "#ccc" }, svg);
    for (const v of yt) {
      svgEl("line", { x1: L - 4, x2: W - R, y1: py(v), y2: py(v), stroke: "#e0e0e0" }, svg);
      svgEl("text", { x: L - 6, y: py(v) + 4, "text-anchor": "end", "font-size": 11 }, svg).textContent = +v.toPrecision(3);
    }
    for (const v of niceTicks(0, t1, 10)) {
      svgEl("line", { x1: this.x(v), x2: this.x(v), y1: H - B, y2: H - B + 4, stroke: "#666" }, svg);
      svgEl("text", { x: this.x(v), y: H - B + 16, "text-anchor": "middle", "font-size": 11 }, svg).textContent = v;
    }
    svgEl("text", { x: W - R, y: H - 2, "text-anchor": "end", "font-size": 11 }, svg).textContent = "t (s)";
    svgEl("text", { x: L + 4, y: T - 5, "font-size": 12, fill: color }, svg).textContent =
      `${label} (${unit}), max ${+ymax.toPrecision(3)}`;
    svgEl("polyline", {
      points: t.map((v, i) => this.x(v).toFixed(1) + "," + py(y[i]).toFixed(1)).join(" "),
      fill: "none", stroke: color, "stroke-width": 1.2, class: "series",
    }, svg);
    this.cursor = svgEl("line", { y1: T, y2: H - B, stroke: "#000", "stroke-width": 1, class: "cursor" }, svg);
    if (onSeek) {
      svg.style.cursor = "pointer";
      svg.addEventListener("click", (e) => {
        const p = svg.createSVGPoint();
        p.x = e.clientX;
        p.y = e.clientY;
        const q = p.matrixTransform(svg.getScreenCTM().inverse());
        onSeek(Math.min(t1, Math.max(0, ((q.x - L) / (W - L - R)) * t1)));
      });
    }
  }

  /** Moves the cursor to time `t` (s). */
  setCursor(t) {
    const x = this.x(t);
    this.cursor.setAttribute("x1", x);
    this.cursor.setAttribute("x2", x);
  }
}
