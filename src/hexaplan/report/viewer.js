/* hexaplan report: the interactive Pareto front and the selected trajectory (plain canvas 2-D).
 *
 * Reads the JSON in <script id="hexaplan-data">. Drag the 3-D plot to rotate it, double-click
 * to reset the view, click a point (or a table row) to select that front member; its pose and
 * leg lengths over time are computed here from its control points, knots and duration
 * (HexaModel), and the machine view plays its motion (HexaMachine). When the first frame is
 * drawn: window.hexaplanReady = true and document.body.dataset.plotted = the number of front
 * points drawn. window.hexaplanViewer = {select(i), selected(), machine} (the machine view:
 * setTime(t) -> its state at t, play(), pause(), setSpeed(f), snapshot()).
 */
"use strict";

(function () {
  const D = JSON.parse(document.getElementById("hexaplan-data").textContent);
  const M = HexaModel;
  const C = D.colours;
  const FRONT = D.front;
  const LOG = Math.log10;

  /** Size a canvas for the device pixel ratio; returns its 2-D context in CSS pixels. */
  function setup(canvas) {
    const w = Number(canvas.dataset.w), h = Number(canvas.dataset.h);
    const dpr = window.devicePixelRatio || 1;
    canvas.style.width = w + "px";
    canvas.style.height = h + "px";
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx, w, h };
  }

  const POLYGONS = {"D": [4, Math.PI / 2, 0], "v": [3, -Math.PI / 2, 0], "<": [3, Math.PI, 0],
                    "p": [5, Math.PI / 2, 0], "h": [6, Math.PI / 2, 0],
                    ">": [3, 0, 0], "*": [10, Math.PI / 2, 0.45]};

  function marker(ctx, kind, x, y, r, fill, stroke) {
    ctx.beginPath();
    if (kind === "^") {
      ctx.moveTo(x, y - 1.2 * r); ctx.lineTo(x + 1.1 * r, y + 0.8 * r); ctx.lineTo(x - 1.1 * r, y + 0.8 * r);
      ctx.closePath();
    } else if (kind === "s") {
      ctx.rect(x - 0.9 * r, y - 0.9 * r, 1.8 * r, 1.8 * r);
    } else if (kind in POLYGONS) {
      // matplotlib's other markers (diamond, triangles down, left and right, pentagon, hexagon,
      // star) as polygons: corners, the angle of the first, every other one pulled in (a star)
      const [n, start, inner] = POLYGONS[kind];
      for (let k = 0; k < n; k++) {
        const a = start + 2 * Math.PI * k / n, rr = (inner && k % 2) ? inner * r : r;
        const px = x + rr * Math.cos(a), py = y - rr * Math.sin(a);
        if (k === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
      }
      ctx.closePath();
    } else if (kind === "x") {
      ctx.lineCap = "round";
      ctx.strokeStyle = "white"; ctx.lineWidth = 4.5;
      ctx.moveTo(x - r, y - r); ctx.lineTo(x + r, y + r); ctx.moveTo(x + r, y - r); ctx.lineTo(x - r, y + r);
      ctx.stroke();
      ctx.strokeStyle = stroke; ctx.lineWidth = 2.2; ctx.stroke();
      return;
    } else {
      ctx.arc(x, y, r, 0, 2 * Math.PI);
    }
    if (fill) { ctx.fillStyle = fill; ctx.fill(); }
    if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 1.2; ctx.stroke(); }
  }

  function haloText(ctx, text, x, y, colour) {
    ctx.lineWidth = 3.5; ctx.strokeStyle = "rgba(255,255,255,0.92)"; ctx.lineJoin = "round";
    ctx.strokeText(text, x, y);
    ctx.fillStyle = colour; ctx.fillText(text, x, y);
  }

  // -------------------------------------------------------------------------------------------
  // 3-D scatter of the front: x = time, y = energy, z = log10(jerk)

  class Plot3D {
    constructor(canvas, onSelect) {
      this.canvas = canvas;
      Object.assign(this, setup(canvas));
      this.onSelect = onSelect;
      this.selected = null; this.hover = null; this.drag = null; this.pending = false;
      this.persp = true;
      this.reset(false);
      const pts = FRONT.map((f) => f.o).concat(D.reference);
      const lo = [0, 1, 2].map((i) => Math.min(...pts.map((p) => (i === 2 ? LOG(p[i]) : p[i]))));
      const hi = [0, 1, 2].map((i) => Math.max(...pts.map((p) => (i === 2 ? LOG(p[i]) : p[i]))));
      lo[2] = Math.floor(lo[2]); hi[2] = Math.ceil(hi[2]);
      for (const i of [0, 1]) { const pad = 0.04 * (hi[i] - lo[i] || 1); lo[i] -= pad; hi[i] += pad; }
      this.lo = lo; this.hi = hi;
      this.jlo = Math.min(...pts.map((p) => LOG(p[2]))); this.jhi = Math.max(...pts.map((p) => LOG(p[2])));
      this.bind();
    }

    reset(redraw = true) {
      this.yaw = -0.5; this.pitch = 0.38;
      if (redraw) this.draw();
    }

    colour(j) { return M.viridis((LOG(j) - this.jlo) / (this.jhi - this.jlo || 1)); }

    unit(p) {
      return [0, 1, 2].map((i) => {
        const v = i === 2 ? LOG(p[i]) : p[i];
        return (2 * (v - this.lo[i])) / (this.hi[i] - this.lo[i] || 1) - 1;
      });
    }

    project(u) {
      const [x, y, z0] = u, z = 0.8 * z0;
      const cy = Math.cos(this.yaw), sy = Math.sin(this.yaw);
      const cp = Math.cos(this.pitch), sp = Math.sin(this.pitch);
      const a = x * cy - y * sy, b = x * sy + y * cy;
      const up = z * cp + b * sp, depth = b * cp - z * sp;
      const f = this.persp ? 4.2 / (4.2 + depth) : 1;
      const s = Math.min(this.w, this.h) * 0.31;
      return { x: this.w * 0.47 + s * a * f, y: this.h * 0.5 - s * up * f, depth, f };
    }

    line(ctx, u, v) {
      const p = this.project(u), q = this.project(v);
      ctx.beginPath(); ctx.moveTo(p.x, p.y); ctx.lineTo(q.x, q.y); ctx.stroke();
    }

    /** Panes behind the data (matplotlib style): the far x wall, far y wall and floor. */
    frame(ctx) {
      const far = (axis) => {
        const a = [0, 0, 0], b = [0, 0, 0];
        a[axis] = 1; b[axis] = -1;
        return this.project(a).depth > this.project(b).depth ? 1 : -1;
      };
      const xb = far(0), yb = far(1), zb = this.pitch >= 0 ? -1 : 1;
      const ticks = [
        M.niceTicks(this.lo[0], this.hi[0], 6).filter((v) => v >= this.lo[0] && v <= this.hi[0]),
        M.niceTicks(this.lo[1], this.hi[1], 5).filter((v) => v >= this.lo[1] && v <= this.hi[1]),
        [],
      ];
      for (let e = this.lo[2]; e <= this.hi[2] + 1e-9; e++) ticks[2].push(e);
      const u = (i, v) => (i === 2 ? (2 * (v - this.lo[2])) / (this.hi[2] - this.lo[2]) - 1
        : (2 * (v - this.lo[i])) / (this.hi[i] - this.lo[i]) - 1);
      ctx.strokeStyle = "#e6e6e6"; ctx.lineWidth = 1;
      for (const v of ticks[0]) { const x = u(0, v); this.line(ctx, [x, -1, zb], [x, 1, zb]); this.line(ctx, [x, yb, -1], [x, yb, 1]); }
      for (const v of ticks[1]) { const y = u(1, v); this.line(ctx, [-1, y, zb], [1, y, zb]); this.line(ctx, [xb, y, -1], [xb, y, 1]); }
      for (const v of ticks[2]) { const z = u(2, v); this.line(ctx, [xb, -1, z], [xb, 1, z]); this.line(ctx, [-1, yb, z], [1, yb, z]); }
      ctx.strokeStyle = "#9a9a9a"; ctx.lineWidth = 1;
      for (const s of [-1, 1]) for (const t of [-1, 1]) {
        this.line(ctx, [-1, s, t], [1, s, t]); this.line(ctx, [s, -1, t], [s, 1, t]); this.line(ctx, [s, t, -1], [s, t, 1]);
      }
      // tick labels on the near edges
      ctx.font = "12px system-ui, sans-serif"; ctx.fillStyle = "#333";
      // each label is pushed away from the box, along the screen direction from `ref` to `pt`
      const label = (pt, ref, text, push, vertical = false) => {
        const p = this.project(pt), c = this.project(ref);
        let dx = p.x - c.x, dy = p.y - c.y; const n = Math.hypot(dx, dy) || 1;
        dx /= n; dy /= n;
        let x = p.x + dx * push, y = p.y + dy * push;
        const wd = ctx.measureText(text).width;
        if (vertical) {
          ctx.save(); ctx.translate(Math.max(16, Math.min(this.w - 16, x)), y); ctx.rotate(-Math.PI / 2);
          ctx.textAlign = "center"; ctx.textBaseline = "middle"; ctx.fillText(text, 0, 0); ctx.restore();
          return;
        }
        const align = dx > 0.3 ? "left" : dx < -0.3 ? "right" : "center";
        const left = align === "left" ? x : align === "right" ? x - wd : x - wd / 2;
        x += Math.max(0, 4 - left) - Math.max(0, left + wd - (this.w - 4));
        ctx.textAlign = align;
        ctx.textBaseline = dy > 0.3 ? "top" : dy < -0.3 ? "bottom" : "middle";
        ctx.fillText(text, x, y);
      };
      const zf = zb, yn = -yb, xn = -xb;
      for (const v of ticks[0]) label([u(0, v), yn, zf], [u(0, v), 0, 0], M.fmt(v, 3), 9);
      for (const v of ticks[1]) label([xn, u(1, v), zf], [0, u(1, v), 0], M.fmt(v, 4), 9);
      const corners = [[-1, -1], [-1, 1], [1, -1], [1, 1]].filter(([x, y]) => !(x === xb && y === yb));
      const [zx, zy] = corners.reduce((best, c) => (this.project([c[0], c[1], 0]).x < this.project([best[0], best[1], 0]).x ? c : best));
      for (const v of ticks[2]) label([zx, zy, u(2, v)], [0, 0, u(2, v)], M.decade(v), 9);
      ctx.font = "bold 13px system-ui, sans-serif"; ctx.fillStyle = "#222";
      label([0, yn, zf], [0, 0, 0], "time (s)", 38);
      label([xn, 0, zf], [0, 0, 0], "energy (J)", 44);
      label([zx, zy, 0], [0, 0, 0], "max leg jerk (mm/s³)", 48, true);
    }

    draw() {
      this.pending = false;
      const ctx = this.ctx;
      ctx.clearRect(0, 0, this.w, this.h);
      ctx.fillStyle = "white"; ctx.fillRect(0, 0, this.w, this.h);
      this.frame(ctx);
      const items = [];
      FRONT.forEach((f, i) => items.push({ kind: "front", i, p: this.project(this.unit(f.o)) }));
      D.reference.forEach((row, i) => items.push({ kind: "paper", i, p: this.project(this.unit(row)) }));
      items.sort((a, b) => b.p.depth - a.p.depth);
      const extreme = {};
      for (const [name, i] of Object.entries(D.extremes)) extreme[i] = extreme[i] || name;
      this.screen = [];
      let plotted = 0;
      for (const it of items) {
        const { x, y, f } = it.p;
        if (it.kind === "paper") { marker(ctx, "x", x, y, 5 * f, null, "#000"); continue; }
        const name = extreme[it.i];
        if (name) marker(ctx, D.markers[name], x, y, 8 * f, C.solutions[name], "#000");
        else marker(ctx, "o", x, y, 4 * f, this.colour(FRONT[it.i].o[2]), "rgba(0,0,0,0.25)");
        this.screen.push({ x, y, i: it.i });
        plotted += 1;
      }
      ctx.font = "bold 13px system-ui, sans-serif"; ctx.textBaseline = "middle"; ctx.textAlign = "left";
      const boxes = [];           // extremes' labels, nudged apart vertically when they collide
      for (const [name, i] of Object.entries(D.extremes)) {
        const p = this.project(this.unit(FRONT[i].o)), wd = ctx.measureText(D.labels[name]).width;
        const x = p.x + 12 + wd > this.w - 70 ? p.x - 12 - wd : p.x + 12;
        let y = p.y - 2;
        for (const dy of [0, 16, -16, 32, -32, 48]) {
          if (!boxes.some((b) => x < b.x + b.w && b.x < x + wd && Math.abs(b.y - (p.y - 2 + dy)) < 15)) { y = p.y - 2 + dy; break; }
        }
        boxes.push({ x, y, w: wd });
        haloText(ctx, D.labels[name], x, y, C.solutions[name]);
      }
      for (const [i, ring] of [[this.hover, "#777"], [this.selected, "#000"]]) {
        if (i === null || i === undefined) continue;
        const p = this.project(this.unit(FRONT[i].o));
        ctx.beginPath(); ctx.arc(p.x, p.y, 11, 0, 2 * Math.PI);
        ctx.strokeStyle = ring; ctx.lineWidth = 2.2; ctx.stroke();
      }
      if (this.hover !== null && this.hover !== this.selected) this.tooltip(ctx, this.hover);
      this.colourbar(ctx);
      this.legend(ctx);
      return plotted;
    }

    tooltip(ctx, i) {
      const p = this.project(this.unit(FRONT[i].o)), o = FRONT[i].o;
      const text = `#${i}: ${M.fmt(o[0], 4)} s, ${M.fmt(o[1], 4)} J, ${M.fmt(o[2], 3)} mm/s³`;
      ctx.font = "12px system-ui, sans-serif";
      const w = ctx.measureText(text).width + 12;
      const x = Math.min(p.x + 14, this.w - w - 4), y = Math.max(p.y - 30, 4);
      ctx.fillStyle = "rgba(255,255,255,0.95)"; ctx.strokeStyle = "#888"; ctx.lineWidth = 1;
      ctx.fillRect(x, y, w, 20); ctx.strokeRect(x, y, w, 20);
      ctx.fillStyle = "#111"; ctx.textAlign = "left"; ctx.textBaseline = "middle";
      ctx.fillText(text, x + 6, y + 10);
    }

    colourbar(ctx) {
      const x = this.w - 62, top = 70, bottom = this.h - 90, width = 14;
      for (let y = top; y < bottom; y++) {
        ctx.fillStyle = M.viridis(1 - (y - top) / (bottom - top)); ctx.fillRect(x, y, width, 1.5);
      }
      ctx.strokeStyle = "#666"; ctx.strokeRect(x, top, width, bottom - top);
      ctx.font = "11px system-ui, sans-serif"; ctx.fillStyle = "#333"; ctx.textAlign = "left"; ctx.textBaseline = "middle";
      for (let e = Math.ceil(this.jlo); e <= Math.floor(this.jhi); e++) {
        const y = bottom - ((e - this.jlo) / (this.jhi - this.jlo)) * (bottom - top);
        ctx.fillText(M.decade(e), x + width + 4, y);
        ctx.beginPath(); ctx.moveTo(x + width, y); ctx.lineTo(x + width + 3, y); ctx.stroke();
      }
      ctx.save(); ctx.translate(x - 8, (top + bottom) / 2); ctx.rotate(-Math.PI / 2);
      ctx.textAlign = "center"; ctx.textBaseline = "bottom"; ctx.font = "12px system-ui, sans-serif";
      ctx.fillText("colour: max leg jerk (mm/s³, log)", 0, 0); ctx.restore();
    }

    legend(ctx) {
      const rows = [["o", M.viridis(0.55), "#444", `hexaplan front (${FRONT.length})`],
        ["x", null, "#000", D.reference_label]].filter((e) => e[3] !== D.reference_label || D.reference.length);
      for (const name of Object.keys(D.extremes)) rows.push([D.markers[name], C.solutions[name], "#000", D.labels[name]]);
      rows.push(["ring", null, "#000", "selected"]);
      ctx.font = "12px system-ui, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "middle";
      ctx.fillStyle = "rgba(255,255,255,0.85)"; ctx.fillRect(6, 6, 168, 18 * rows.length + 8);
      rows.forEach(([kind, fill, stroke, text], k) => {
        const y = 18 + 18 * k;
        if (kind === "ring") { ctx.beginPath(); ctx.arc(18, y, 7, 0, 2 * Math.PI); ctx.strokeStyle = "#000"; ctx.lineWidth = 2; ctx.stroke(); }
        else marker(ctx, kind, 18, y, kind === "o" ? 4.5 : 6, fill, stroke);
        ctx.fillStyle = "#222"; ctx.fillText(text, 34, y);
      });
    }

    request() { if (!this.pending) { this.pending = true; requestAnimationFrame(() => this.draw()); } }

    nearest(x, y, within) {
      let best = null, bd = within * within;
      for (const s of this.screen || []) {
        const d = (s.x - x) ** 2 + (s.y - y) ** 2;
        if (d < bd) { bd = d; best = s.i; }
      }
      return best;
    }

    bind() {
      const c = this.canvas;
      const pos = (e) => { const r = c.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; };
      c.addEventListener("pointerdown", (e) => {
        const [x, y] = pos(e);
        this.drag = { x, y, yaw: this.yaw, pitch: this.pitch, moved: 0 };
        try { c.setPointerCapture(e.pointerId); } catch (err) { /* synthetic or finished pointer */ }
      });
      c.addEventListener("pointermove", (e) => {
        const [x, y] = pos(e);
        if (this.drag) {
          const dx = x - this.drag.x, dy = y - this.drag.y;
          this.drag.moved = Math.max(this.drag.moved, Math.abs(dx) + Math.abs(dy));
          this.yaw = this.drag.yaw - dx * 0.008;
          this.pitch = Math.max(-1.5, Math.min(1.5, this.drag.pitch + dy * 0.008));
          this.request();
        } else {
          const h = this.nearest(x, y, 10);
          if (h !== this.hover) { this.hover = h; c.style.cursor = h === null ? "grab" : "pointer"; this.request(); }
        }
      });
      c.addEventListener("pointerup", (e) => {
        const [x, y] = pos(e);
        if (this.drag && this.drag.moved < 5) {
          const i = this.nearest(x, y, Infinity);
          if (i !== null) this.onSelect(i);
        }
        this.drag = null;
      });
      c.addEventListener("pointerleave", () => { if (!this.drag && this.hover !== null) { this.hover = null; this.request(); } });
      c.addEventListener("dblclick", () => this.reset());
      c.addEventListener("keydown", (e) => {
        const step = { ArrowLeft: [0.08, 0], ArrowRight: [-0.08, 0], ArrowUp: [0, -0.08], ArrowDown: [0, 0.08] }[e.key];
        if (!step) return;
        e.preventDefault();
        this.yaw += step[0]; this.pitch = Math.max(-1.5, Math.min(1.5, this.pitch + step[1]));
        this.request();
      });
    }
  }

  // -------------------------------------------------------------------------------------------
  // small time plots

  function linePlot(canvas, opt) {
    const { ctx, w, h } = setup(canvas);
    const L = 60, R = 10, T = 40, B = 34, pw = w - L - R, ph = h - T - B;
    const xs = opt.x, x1 = xs[xs.length - 1] || 1;
    let lo = Infinity, hi = -Infinity;
    for (const s of opt.series) for (const v of s.y) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    const pad = 0.06 * (hi - lo || Math.abs(hi) || 1); lo -= pad; hi += pad;
    const X = (t) => L + (pw * t) / x1, Y = (v) => T + ph * (1 - (v - lo) / (hi - lo));
    ctx.fillStyle = "white"; ctx.fillRect(0, 0, w, h);
    ctx.font = "12px system-ui, sans-serif"; ctx.strokeStyle = "#e3e3e3"; ctx.lineWidth = 1; ctx.fillStyle = "#333";
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (const t of M.niceTicks(0, x1, 6).filter((t) => t <= x1 + 1e-9)) {
      ctx.beginPath(); ctx.moveTo(X(t), T); ctx.lineTo(X(t), T + ph); ctx.stroke();
      ctx.fillText(M.fmt(t, 3), X(t), T + ph + 4);
    }
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of M.niceTicks(lo, hi, 4).filter((v) => v >= lo && v <= hi)) {
      ctx.beginPath(); ctx.moveTo(L, Y(v)); ctx.lineTo(L + pw, Y(v)); ctx.stroke();
      ctx.fillText(M.fmt(v, 5), L - 5, Y(v));
    }
    ctx.strokeStyle = "#888"; ctx.strokeRect(L, T, pw, ph);
    ctx.save(); ctx.beginPath(); ctx.rect(L, T, pw, ph); ctx.clip();
    for (const s of opt.series) {
      ctx.beginPath(); ctx.strokeStyle = s.colour; ctx.lineWidth = 1.8; ctx.setLineDash(s.dash || []);
      s.y.forEach((v, k) => (k ? ctx.lineTo(X(xs[k]), Y(v)) : ctx.moveTo(X(xs[k]), Y(v))));
      ctx.stroke();
    }
    ctx.restore(); ctx.setLineDash([]);
    ctx.fillStyle = "#111"; ctx.font = "bold 13px system-ui, sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    ctx.fillText(opt.title, 4, 3);
    ctx.font = "12px system-ui, sans-serif"; ctx.fillStyle = "#333"; ctx.textAlign = "center";
    ctx.fillText("time (s)", L + pw / 2, h - 15);
    ctx.save(); ctx.translate(13, T + ph / 2); ctx.rotate(-Math.PI / 2); ctx.textBaseline = "middle";
    ctx.fillText(opt.ylabel, 0, 0); ctx.restore();
    // legend: one row under the title
    let lx = 6; ctx.textAlign = "left"; ctx.textBaseline = "middle"; ctx.font = "11.5px system-ui, sans-serif";
    for (const s of opt.series) {
      ctx.beginPath(); ctx.strokeStyle = s.colour; ctx.lineWidth = 2; ctx.setLineDash(s.dash || []);
      ctx.moveTo(lx, 28); ctx.lineTo(lx + 20, 28); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = "#222"; ctx.fillText(s.label, lx + 24, 28);
      lx += 30 + ctx.measureText(s.label).width;
    }
  }

  // -------------------------------------------------------------------------------------------
  // the selection panel

  const UTIL = D.util_keys;
  function select(i) {
    plot.selected = i; plot.request();
    const f = FRONT[i], mech = D.mechanism;
    const names = Object.entries(D.extremes).filter(([, k]) => k === i).map(([n]) => n);
    const paper = D.reference_matches.map((r, k) => (r.index === i ? k + 1 : null)).filter((k) => k !== null);
    const badges = names.map((n) => `<span class="badge" style="background:${C.solutions[n]}">${D.labels[n]}</span>`);
    if (paper.length) badges.push(`<span class="badge paper">matches ${D.reference_label} ${paper.map((k) => "#" + k).join(", ")}</span>`);
    document.getElementById("sel-title").innerHTML = `Front member #${i} ${badges.join(" ")}`;
    const e = f.e || [];
    document.getElementById("sel-objectives").innerHTML =
      `<tr><th>time t<sub>f</sub></th><td>${M.fmt(f.o[0], 6)} s</td></tr>` +
      `<tr><th>energy</th><td>${M.fmt(f.o[1], 5)} J` + (e.length ? ` <span class="muted">(net ${M.fmt(e[1], 4)} J, regenerative ${M.fmt(e[2], 4)} J)</span>` : "") + `</td></tr>` +
      `<tr><th>max leg jerk</th><td>${M.fmt(f.o[2], 5)} mm/s³</td></tr>` +
      (D.extra_objectives || []).map((o, k) => `<tr><th>${o.label}</th><td>${M.fmt(f.o[3 + k], 5)} ${o.unit}</td></tr>`).join("") +
      `<tr><th>interior knots</th><td>${f.knots.map((t) => M.fmt(t, 4)).join(", ")} s</td></tr>`;
    // the bars are the certified bounds (every instant), the sampled peaks where a front has none
    const bound = f.c || f.u;
    const heading = f.c ? "certified utilisation: the bound over every instant"
      : "utilisation: the sampled peak (this front has no certified bounds)";
    document.getElementById("sel-util").innerHTML = `<div class="muted">${heading}</div>` +
      UTIL.map((u, k) => {
        const v = bound[k], pct = Math.min(100, 100 * v);
        const cls = v > 0.98 ? "hot" : v > 0.8 ? "warm" : "";
        return `<div class="util"><span class="ulabel">${u.replace(/_/g, " ")}</span><span class="ubar"><span class="${cls}" style="width:${pct}%"></span></span>` +
          `<span class="uval">${M.pct(v)} (limit ${D.limit_text[u]})</span></div>`;
      }).join("");
    const s = M.sample(mech, f, 400);
    const coord = (lo, labels, offset) => labels.map((lab, k) => ({
      y: s.pose.map((p) => p[lo + k] - (offset ? mech.start[lo + k] : 0)),
      colour: C.coords[k][0], dash: C.coords[k][1],
      label: offset && mech.start[lo + k] ? `${lab} ${mech.start[lo + k] < 0 ? "+" : "−"} ${M.fmt(Math.abs(mech.start[lo + k]), 6)}` : lab,
    }));
    linePlot(document.getElementById("plot-pos"), { title: "platform position", ylabel: "from start (mm)", x: s.t, series: coord(0, ["x", "y", "z"], true) });
    linePlot(document.getElementById("plot-ori"), { title: "platform orientation", ylabel: "angle (deg)", x: s.t, series: coord(3, ["α", "β", "γ"], false) });
    linePlot(document.getElementById("plot-len"), {
      title: "leg lengths", ylabel: "length (mm)", x: s.t,
      series: C.legs.map((colour, k) => ({ y: s.len.map((l) => l[k]), colour, label: `leg ${k + 1}` })),
    });
    document.querySelectorAll("tr[data-index]").forEach((tr) => tr.classList.toggle("current", Number(tr.dataset.index) === i));
    document.body.dataset.selected = String(i);
    current = i;
    if (machine) machine.setMember(i);
  }

  // -------------------------------------------------------------------------------------------

  let current = null;
  const byId = (id) => document.getElementById(id);
  const machine = FRONT.length && byId("machine") ? HexaMachine.create(D, {
    canvas: byId("machine"), play: byId("mv-play"), slider: byId("mv-time"), speed: byId("mv-speed"),
    clock: byId("mv-clock"), table: byId("mv-legs"), note: byId("mv-note"),
  }) : null;
  const plot = new Plot3D(document.getElementById("plot3d"), select);
  document.getElementById("btn-reset").addEventListener("click", () => plot.reset());
  const proj = document.getElementById("btn-proj");
  proj.addEventListener("click", () => {
    plot.persp = !plot.persp;
    proj.textContent = plot.persp ? "orthographic view" : "perspective view";
    plot.draw();
  });
  document.querySelectorAll("[data-select]").forEach((b) => b.addEventListener("click", () => select(Number(b.dataset.select))));
  document.querySelectorAll("tr[data-index]").forEach((tr) => tr.addEventListener("click", () => select(Number(tr.dataset.index))));

  const check = M.selfCheck(D.mechanism, FRONT, D.check);
  const ok = check.len < 1e-3 && check.pose < 1e-3;
  const out = document.getElementById("selfcheck");
  if (check.count) {
    out.innerHTML = `${ok ? "✔" : "✘"} browser model against the exported 1 kHz trajectories (${check.count} samples): ` +
      `max |Δpose| ${check.pose.toExponential(1)} mm/deg, max |Δleg length| ${check.len.toExponential(1)} mm`;
    out.className = ok ? "ok" : "bad";
    document.body.dataset.selfcheck = String(check.len);
  }

  const first = D.extremes.min_energy ?? D.extremes.min_time ?? (FRONT.length ? 0 : null);
  if (first !== null && first !== undefined) select(first);
  const plotted = plot.draw();
  document.body.dataset.plotted = String(plotted);

  // report.html#select=N opens with member N selected; #pick=N clicks on member N's point
  // (a synthetic pointer click that goes through the picking code, used by the tests)
  const hash = new URLSearchParams(window.location.hash.slice(1));
  const member = (key) => {
    const i = Number(hash.get(key));
    return hash.has(key) && Number.isInteger(i) && i >= 0 && i < FRONT.length ? i : null;
  };
  if (member("select") !== null) select(member("select"));
  if (member("pick") !== null) {
    const p = plot.project(plot.unit(FRONT[member("pick")].o));
    const r = plot.canvas.getBoundingClientRect();
    for (const type of ["pointerdown", "pointerup"])
      plot.canvas.dispatchEvent(new PointerEvent(type, { clientX: r.left + p.x, clientY: r.top + p.y, pointerId: 1, bubbles: true }));
  }
  window.hexaplanViewer = { select, selected: () => current, machine };
  window.hexaplanReady = true;
})();
