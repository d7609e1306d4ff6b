/* hexaplan report: the machine moving (plain canvas 2-D, no dependencies).
 *
 * HexaMachine.create(D, elements) draws the base, the platform and the six legs of the
 * report's mechanism at one instant of a front member's motion, and plays it (play, pause,
 * scrub, speed). Everything is computed here from the member's spline (HexaModel): the pose
 * and its derivatives, each leg's length, velocity, acceleration and jerk. A leg's colour is
 * its worst utilisation at that instant: the largest of |stroke|/limit, |velocity|/limit,
 * |acceleration|/limit, |jerk|/limit (and the leg-length range when the config sets one), and
 * |force|/limit where the page carries the member's sampled forces (the extremes and the
 * selected solutions; the browser has no dynamics model).
 */
"use strict";

const HexaMachine = (function () {
  const M = HexaModel;
  const QUANTITIES = [["stroke", "stroke"], ["vel", "velocity"], ["acc", "acceleration"], ["jerk", "jerk"]];

  function hexToRgb(h) { return [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)); }

  /** Colour of a utilisation on the page's scale (D.util_stops: [[u, "#rrggbb"], ...]). */
  function utilColour(stops, u) {
    if (!(u >= 0)) u = stops[stops.length - 1][0];
    if (u <= stops[0][0]) return stops[0][1];
    for (let k = 1; k < stops.length; k++) {
      if (u <= stops[k][0]) {
        const [u0, c0] = stops[k - 1], [u1, c1] = stops[k], f = (u - u0) / (u1 - u0 || 1);
        const a = hexToRgb(c0), b = hexToRgb(c1);
        return `rgb(${a.map((v, i) => Math.round(v + f * (b[i] - v))).join(",")})`;
      }
    }
    return stops[stops.length - 1][1];
  }

  /** Order of points around their centroid, in the plane across their smallest spread. */
  function ringOrder(points) {
    const c = [0, 1, 2].map((k) => points.reduce((s, p) => s + p[k], 0) / points.length);
    const spread = [0, 1, 2].map((k) => Math.max(...points.map((p) => p[k])) - Math.min(...points.map((p) => p[k])));
    const normal = spread.indexOf(Math.min(...spread));
    const [u, v] = [[1, 2], [2, 0], [0, 1]][normal];
    return points.map((p, i) => [Math.atan2(p[v] - c[v], p[u] - c[u]), i]).sort((a, b) => a[0] - b[0]).map((e) => e[1]);
  }

  function setupCanvas(canvas) {
    const w = Number(canvas.dataset.w), h = Number(canvas.dataset.h), dpr = window.devicePixelRatio || 1;
    canvas.style.width = w + "px"; canvas.style.height = h + "px";
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx, w, h };
  }

  class View {
    constructor(D, el) {
      this.D = D; this.el = el; this.mech = D.mechanism;
      Object.assign(this, setupCanvas(el.canvas));
      this.limits = D.limits; this.stops = D.util_stops;
      this.order = { base: ringOrder(this.mech.base_joints), top: ringOrder(this.mech.platform_joints) };
      // the drawing frame: rows are right, up (against gravity) and out of the screen, in {S}
      this.basis = this.mech.view || [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
      this.t = 0; this.playing = false; this.speed = 1; this.member = null; this.draws = 0;
      this.frame = null; this.last = null;
      this.fitScene();
      this.resetView(false);
      this.bind();
    }

    /** The scene: the base and the platform at both ends of the task (mm in {S}). */
    fitScene() {
      const pts = this.mech.base_joints.slice();
      for (const pose of [this.mech.start, this.mech.goal]) {
        const r = M.rotation(this.mech.euler, pose.slice(3).map((a) => (a * Math.PI) / 180));
        for (const b of this.mech.platform_joints)
          pts.push([0, 1, 2].map((c) => pose[c] + r[c][0] * b[0] + r[c][1] * b[1] + r[c][2] * b[2]));
      }
      const view = pts.map((p) => this.toView(p));
      const lo = [0, 1, 2].map((k) => Math.min(...view.map((p) => p[k])));
      const hi = [0, 1, 2].map((k) => Math.max(...view.map((p) => p[k])));
      this.scene = pts;
      this.centre = lo.map((v, k) => (v + hi[k]) / 2);
      this.radius = 0.5 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
      this.reach = 0.6 * Math.max(hi[0] - lo[0], hi[2] - lo[2]) || this.radius;
      this.floor = lo[1];
    }

    /** Reset the camera and fit the scene into the drawing area (below the text, above the
     * colour scale) at that view. */
    resetView(redraw = true) {
      this.yaw = 0.6; this.pitch = 0.32;
      this.scale = 1; this.cx = 0; this.cy = 0;
      const q = this.scene.map((p) => this.project(p));
      const x0 = Math.min(...q.map((p) => p.x)), x1 = Math.max(...q.map((p) => p.x));
      const y0 = Math.min(...q.map((p) => p.y)), y1 = Math.max(...q.map((p) => p.y));
      const top = 62, bottom = this.h - 62, margin = 30;
      this.scale = Math.min((this.w - 2 * margin) / (x1 - x0 || 1), (bottom - top - 2 * margin) / (y1 - y0 || 1));
      this.cx = this.w / 2 - (this.scale * (x0 + x1)) / 2;
      this.cy = (top + bottom) / 2 - (this.scale * (y0 + y1)) / 2;
      if (redraw) this.draw();
    }

    /** {S} point (mm) -> the drawing frame (right, up, towards the viewer; mm). */
    toView(p) {
      return this.basis.map((e) => e[0] * p[0] + e[1] * p[1] + e[2] * p[2]);
    }

    /** {S} point (mm) -> screen {x, y, depth}; up is against gravity, the camera orbits
     * about the scene. */
    project(p) { return this.projectView(this.toView(p)); }

    /** Drawing-frame point (mm) -> screen {x, y, depth}. */
    projectView(v) {
      const x = v[0] - this.centre[0], y = v[1] - this.centre[1], z = v[2] - this.centre[2];
      const cy = Math.cos(this.yaw), sy = Math.sin(this.yaw), cp = Math.cos(this.pitch), sp = Math.sin(this.pitch);
      const xr = x * cy - z * sy, zr = x * sy + z * cy;
      const up = y * cp - zr * sp, depth = zr * cp + y * sp;
      const f = 4.5 / (4.5 - depth / this.radius);
      return { x: this.cx + this.scale * xr * f, y: this.cy - this.scale * up * f, depth };
    }

    setMember(i) {
      this.pause();
      this.member = i;
      const f = this.D.front[i];
      this.spline = M.spline(this.mech, f);
      this.derivs = M.derivatives(this.spline, 3);
      this.tf = this.spline.tf;
      this.force = (this.D.force || {})[String(i)] || null;
      const s = M.sample(this.mech, f, 240);
      this.trace = s.pose.map((p) => p.slice(0, 3));
      this.el.slider.max = "1000";
      this.el.note.textContent = this.force
        ? "Colour: each leg's largest utilisation at this instant (stroke, velocity, acceleration, jerk, force" +
          (this.limits.leg_length ? ", length range" : "") + ")."
        : "Colour: each leg's largest utilisation at this instant (stroke, velocity, acceleration, jerk" +
          (this.limits.leg_length ? ", length range" : "") + "); force is not included: the page carries sampled forces only for the extremes and the selected solutions.";
      return this.setTime(0);
    }

    /** Everything at time t (clipped to [0, t_f]); draws it and returns it. */
    setTime(t) {
      this.t = Math.min(this.tf, Math.max(0, Number(t) || 0));
      this.state = this.evaluate(this.t);
      this.draw();
      this.el.slider.value = String(Math.round((1000 * this.t) / (this.tf || 1)));
      this.readout();
      return this.snapshot();
    }

    evaluate(t) {
      const P = M.poseDerivs(this.derivs, t);
      const legs = M.legMotion(this.mech, P);
      legs.stroke = legs.len.map((l, i) => l - this.mech.stroke_zero[i]);
      const ratios = legs.len.map(() => ({}));
      for (const [key, lim] of QUANTITIES) {
        const limit = this.limits[lim];
        if (limit > 0) legs[key].forEach((v, i) => { ratios[i][lim] = Math.abs(v) / limit; });
      }
      const range = this.limits.leg_length;
      if (range) {
        const mid = (range[0] + range[1]) / 2, half = (range[1] - range[0]) / 2;
        legs.len.forEach((l, i) => { ratios[i]["length range"] = Math.abs(l - mid) / half; });
      }
      if (this.force && this.limits.force > 0) {
        const f = this.forceAt(t);
        legs.force = f;
        f.forEach((v, i) => { ratios[i].force = Math.abs(v) / this.limits.force; });
      }
      legs.util = ratios.map((r) => Math.max(...Object.values(r)));
      legs.by = ratios.map((r) => Object.keys(r).reduce((a, b) => (r[b] > r[a] ? b : a)));
      legs.pose = P[0];
      return legs;
    }

    /** Sampled forces (N) of the member, linearly interpolated at t. */
    forceAt(t) {
      const ts = this.force.t, fs = this.force.force;
      let lo = 0, hi = ts.length - 1;
      if (t <= ts[0]) return fs[0].slice();
      if (t >= ts[hi]) return fs[hi].slice();
      while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (ts[mid] <= t) lo = mid; else hi = mid; }
      const w = (t - ts[lo]) / (ts[hi] - ts[lo] || 1);
      return fs[lo].map((v, i) => v + w * (fs[hi][i] - v));
    }

    snapshot() {
      const s = this.state;
      // the lengths of the legs as drawn: the distance between the joint centres on screen data
      const shown = s.top.map((p, i) => Math.hypot(p[0] - s.base[i][0], p[1] - s.base[i][1], p[2] - s.base[i][2]));
      return { member: this.member, t: this.t, tf: this.tf, playing: this.playing, speed: this.speed,
        draws: this.draws, lengths: shown, velocity: s.vel.slice(), acceleration: s.acc.slice(),
        jerk: s.jerk.slice(), stroke: s.stroke.slice(), force: s.force ? s.force.slice() : null,
        util: s.util.slice(), by: s.by.slice(), pose: s.pose.slice(), top: s.top.map((p) => p.slice()) };
    }

    // -- drawing ------------------------------------------------------------------------------

    line(a, b) { this.lineView(this.toView(a), this.toView(b)); }

    /** A line between two drawing-frame points. */
    lineView(a, b) { const p = this.projectView(a), q = this.projectView(b); const c = this.ctx; c.beginPath(); c.moveTo(p.x, p.y); c.lineTo(q.x, q.y); c.stroke(); }

    polygon(points, fill, stroke) {
      const c = this.ctx;
      c.beginPath();
      points.forEach((p, k) => { const q = this.project(p); if (k) c.lineTo(q.x, q.y); else c.moveTo(q.x, q.y); });
      c.closePath();
      if (fill) { c.fillStyle = fill; c.fill(); }
      if (stroke) { c.strokeStyle = stroke; c.lineWidth = 1.5; c.stroke(); }
    }

    floorGrid() {
      const c = this.ctx, r = this.reach, y = this.floor;
      const step = M.niceTicks(0, 2 * r, 8);
      const d = step.length > 1 ? step[1] - step[0] : r / 4;
      const n = Math.ceil(r / d);
      c.strokeStyle = "#e4e7eb"; c.lineWidth = 1;
      for (let k = -n; k <= n; k++) {
        this.lineView([this.centre[0] + k * d, y, this.centre[2] - n * d], [this.centre[0] + k * d, y, this.centre[2] + n * d]);
        this.lineView([this.centre[0] - n * d, y, this.centre[2] + k * d], [this.centre[0] + n * d, y, this.centre[2] + k * d]);
      }
      return d;
    }

    axes() {
      const c = this.ctx, o = [0, 0, 0], len = 0.22 * this.radius;
      const names = ["x", "y", "z"], colours = ["#c0392b", "#27ae60", "#2c6fbb"];
      c.lineWidth = 2; c.font = "bold 12px system-ui, sans-serif"; c.textAlign = "center"; c.textBaseline = "middle";
      for (let k = 0; k < 3; k++) {
        const e = [0, 0, 0]; e[k] = len;
        c.strokeStyle = colours[k]; this.line(o, e);
        const q = this.project(e.map((v) => v * 1.15));
        c.fillStyle = colours[k]; c.fillText(names[k], q.x, q.y);
      }
    }

    draw() {
      if (!this.state) return;
      const c = this.ctx, s = this.state;
      c.clearRect(0, 0, this.w, this.h);
      c.fillStyle = "white"; c.fillRect(0, 0, this.w, this.h);
      const cell = this.floorGrid();
      this.axes();
      this.polygon(this.order.base.map((i) => s.base[i]), "rgba(120,130,145,0.22)", "#7b8594");
      // the path of the platform origin over the whole motion, and where it is now
      c.setLineDash([4, 3]); c.strokeStyle = "#9aa3ad"; c.lineWidth = 1.2; c.beginPath();
      this.trace.forEach((p, k) => { const q = this.project(p); if (k) c.lineTo(q.x, q.y); else c.moveTo(q.x, q.y); });
      c.stroke(); c.setLineDash([]);
      // legs far to near, then the platform over them
      const legs = [0, 1, 2, 3, 4, 5].map((i) => ({ i, depth: this.project(s.base[i]).depth + this.project(s.top[i]).depth }));
      legs.sort((a, b) => a.depth - b.depth);
      c.lineCap = "round";
      for (const { i } of legs) {
        const a = this.project(s.base[i]), b = this.project(s.top[i]);
        c.strokeStyle = "rgba(30,30,30,0.55)"; c.lineWidth = 9;
        c.beginPath(); c.moveTo(a.x, a.y); c.lineTo(b.x, b.y); c.stroke();
        c.strokeStyle = utilColour(this.stops, s.util[i]); c.lineWidth = 6.5;
        c.beginPath(); c.moveTo(a.x, a.y); c.lineTo(b.x, b.y); c.stroke();
        for (const q of [a, b]) { c.beginPath(); c.arc(q.x, q.y, 3.6, 0, 2 * Math.PI); c.fillStyle = "#333"; c.fill(); }
      }
      this.polygon(this.order.top.map((i) => s.top[i]), "rgba(70,110,160,0.30)", "#3d5f86");
      const o = this.project(s.pose.slice(0, 3));
      c.beginPath(); c.arc(o.x, o.y, 4, 0, 2 * Math.PI); c.fillStyle = "#3d5f86"; c.fill();
      c.font = "bold 12px system-ui, sans-serif"; c.textAlign = "center"; c.textBaseline = "middle";
      for (const { i } of legs) {
        const a = this.project(s.base[i]), b = this.project(s.top[i]);
        const x = a.x + 0.58 * (b.x - a.x) + 11, y = a.y + 0.58 * (b.y - a.y);
        c.lineWidth = 3.5; c.strokeStyle = "rgba(255,255,255,0.9)"; c.strokeText(String(i + 1), x, y);
        c.fillStyle = "#111"; c.fillText(String(i + 1), x, y);
      }
      this.hud(cell);
      this.draws += 1;
      document.body.dataset.machineDraws = String(this.draws);
    }

    hud(cell) {
      const c = this.ctx, s = this.state;
      c.textAlign = "left"; c.textBaseline = "top"; c.font = "bold 13px system-ui, sans-serif"; c.fillStyle = "#111";
      c.fillText(`#${this.member}   t = ${this.t.toFixed(M.places(this.tf))} s of ${M.fmt(this.tf, 5)} s`, 10, 8);
      const worst = s.util.indexOf(Math.max(...s.util));
      c.font = "12px system-ui, sans-serif"; c.fillStyle = "#333";
      c.fillText(`worst: leg ${worst + 1}, ${s.by[worst]} ${M.pct(s.util[worst])} of its limit`, 10, 27);
      c.fillText(`floor grid ${M.fmt(cell, 3)} mm; dashed: path of the platform origin`, 10, 44);
      // colour scale
      const x0 = 14, x1 = this.w - 14, y = this.h - 38, top = this.stops[this.stops.length - 1][0];
      for (let x = x0; x < x1; x++) { c.fillStyle = utilColour(this.stops, ((x - x0) / (x1 - x0)) * top); c.fillRect(x, y, 1.5, 10); }
      c.strokeStyle = "#777"; c.lineWidth = 1; c.strokeRect(x0, y, x1 - x0, 10);
      c.textAlign = "center"; c.fillStyle = "#333"; c.font = "11px system-ui, sans-serif";
      for (const u of [0, 0.25, 0.5, 0.8, 1, 1.25]) {
        const x = x0 + (u / top) * (x1 - x0);
        c.beginPath(); c.moveTo(x, y + 10); c.lineTo(x, y + 13); c.stroke();
        c.fillText(`${Math.round(100 * u)} %`, Math.min(x1 - 14, Math.max(x0 + 10, x)), y + 15);
      }
      c.textAlign = "left"; c.textBaseline = "bottom"; c.fillText("leg utilisation at this instant (largest ratio to a limit)", x0, y - 2);
    }

    readout() {
      // a micrometre stage's legs need more decimals than a motion base's: 6 significant digits
      const s = this.state, mm = M.places(Math.max(...s.len.map(Math.abs)), 2, 6);
      const rows = [["leg", (i) => `<b>${i + 1}</b>`], ["length (mm)", (i) => M.fixed(s.len[i], mm)],
        ["stroke (mm)", (i) => M.fixed(s.stroke[i], mm)], ["velocity (mm/s)", (i) => M.fmt(s.vel[i], 4)],
        ["utilisation", (i) => `<span class="swatch" style="background:${utilColour(this.stops, s.util[i])}"></span>${M.pct(s.util[i])}`],
        ["largest", (i) => s.by[i]]];
      this.el.table.innerHTML = rows.map(([h, f]) => `<tr><th>${h}</th>${[0, 1, 2, 3, 4, 5].map((i) => `<td>${f(i)}</td>`).join("")}</tr>`).join("");
      this.el.clock.textContent = `${this.t.toFixed(M.places(this.tf))} / ${M.fmt(this.tf, 5)} s`;
      this.el.play.textContent = this.playing ? "❚❚ pause" : "▶ play";
      document.body.dataset.machineTime = String(this.t);
    }

    // -- playing ------------------------------------------------------------------------------

    play() {
      if (this.playing || this.member === null) return this.snapshot();
      if (this.t >= this.tf) this.t = 0;
      this.playing = true; this.last = null;
      const step = (now) => {
        if (!this.playing) return;
        if (this.last !== null) {
          const t = this.t + ((now - this.last) / 1000) * this.speed;
          if (t >= this.tf) { this.setTime(this.tf); this.pause(); return; }
          this.setTime(t);
        }
        this.last = now;
        this.frame = requestAnimationFrame(step);
      };
      this.frame = requestAnimationFrame(step);
      this.readout();
      return this.snapshot();
    }

    pause() {
      this.playing = false;
      if (this.frame !== null) cancelAnimationFrame(this.frame);
      this.frame = null;
      if (this.state) this.readout();
      return this.state ? this.snapshot() : null;
    }

    setSpeed(f) { this.speed = Number(f) > 0 ? Number(f) : 1; this.el.speed.value = String(this.speed); return this.speed; }

    bind() {
      const { canvas, play, slider, speed } = this.el;
      play.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
      slider.addEventListener("input", () => { this.pause(); this.setTime((Number(slider.value) / 1000) * this.tf); });
      speed.addEventListener("change", () => this.setSpeed(speed.value));
      let drag = null;
      canvas.addEventListener("pointerdown", (e) => {
        drag = { x: e.clientX, y: e.clientY, yaw: this.yaw, pitch: this.pitch };
        try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* synthetic pointer */ }
      });
      canvas.addEventListener("pointermove", (e) => {
        if (!drag) return;
        this.yaw = drag.yaw + (e.clientX - drag.x) * 0.008;
        this.pitch = Math.max(-1.4, Math.min(1.4, drag.pitch + (e.clientY - drag.y) * 0.008));
        this.draw();
      });
      canvas.addEventListener("pointerup", () => { drag = null; });
      canvas.addEventListener("dblclick", () => this.resetView());
      // keyboard: space plays or pauses, the arrows step by 1 % of the motion
      canvas.addEventListener("keydown", (e) => {
        if (e.key === " ") { e.preventDefault(); if (this.playing) this.pause(); else this.play(); }
        const step = { ArrowLeft: -0.01, ArrowRight: 0.01 }[e.key];
        if (step) { e.preventDefault(); this.pause(); this.setTime(this.t + step * this.tf); }
      });
    }
  }

  /** The machine view on the page's elements {canvas, play, slider, speed, clock, table, note}. */
  function create(D, elements) { return new View(D, elements); }

  return { create, utilColour };
})();
