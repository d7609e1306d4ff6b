/* hexaplan report: the trajectory model in the browser (no dependencies).
 *
 * A solution is a clamped B-spline in pose space (x, y, z in mm; alpha, beta, gamma in deg):
 * control points [start x REST, free..., goal x REST], knots [0 x (k+1), t_1..t_m, t_f x (k+1)],
 * evaluated by de Boor's algorithm. Leg i is L_i = p + R b_i - a_i with R from the configured
 * Euler convention (scipy's names: "xyz" is R = Rz(gamma) Ry(beta) Rx(alpha), fixed axes;
 * upper case is moving axes). This mirrors hexaplan.trajectory and hexaplan.kinematics, and the
 * page checks itself against the exported trajectories (HexaModel.selfCheck).
 *
 * Leg velocity, acceleration and jerk are exact too (HexaModel.legMotion): the pose derivatives
 * come from the derivative splines, those of R from the chain rule on each elementary rotation
 * and Leibniz's rule on their product, and those of l_i = |L_i| from q = L.L:
 *   l' = q'/(2l),  l'' = (q''/2 - l'^2)/l,  l''' = (q'''/2 - 3 l' l'')/l.
 */
"use strict";

const HexaModel = (function () {
  const DEG = Math.PI / 180;
  const PLANE = [[1, 2], [2, 0], [0, 1]];
  const AXIS = { x: 0, y: 1, z: 2 };

  /** Index mu with knots[mu] <= t < knots[mu+1] (the last non-empty span at t >= t_f). */
  function findSpan(knots, k, nCtrl, t) {
    const tf = knots[knots.length - 1];
    if (t >= tf) {
      let mu = nCtrl - 1;
      while (mu > k && knots[mu] >= tf) mu -= 1;
      return mu;
    }
    let lo = k, hi = nCtrl;
    if (t <= knots[k]) t = knots[k];
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (t < knots[mid]) hi = mid; else lo = mid;
    }
    return lo;
  }

  /** de Boor: the point of the spline (knots, ctrl rows, degree k) at time t. */
  function deBoor(knots, ctrl, k, t) {
    const mu = findSpan(knots, k, ctrl.length, t);
    const dim = ctrl[0].length;
    const d = [];
    for (let j = 0; j <= k; j++) d.push(ctrl[mu - k + j].slice());
    for (let r = 1; r <= k; r++) {
      for (let j = k; j >= r; j--) {
        const left = knots[j + mu - k], right = knots[j + 1 + mu - r];
        const alpha = right > left ? (t - left) / (right - left) : 0;
        for (let c = 0; c < dim; c++) d[j][c] = (1 - alpha) * d[j - 1][c] + alpha * d[j][c];
      }
    }
    return d[k];
  }

  /** The full spline of one front member: {knots, ctrl, k, tf}. */
  function spline(mech, sol) {
    const k = mech.degree, rest = mech.rest_points, tf = sol.duration;
    const ctrl = [];
    for (let i = 0; i < rest; i++) ctrl.push(mech.start.slice());
    for (const row of sol.control_points) ctrl.push(row.slice());
    for (let i = 0; i < rest; i++) ctrl.push(mech.goal.slice());
    const knots = [];
    for (let i = 0; i <= k; i++) knots.push(0);
    for (const t of sol.knots) knots.push(t);
    for (let i = 0; i <= k; i++) knots.push(tf);
    return { knots, ctrl, k, tf };
  }

  function matmul(a, b) {
    const out = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
    for (let i = 0; i < 3; i++)
      for (let j = 0; j < 3; j++)
        out[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    return out;
  }

  function elementary(axis, angle) {
    const m = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    const [i, j] = PLANE[axis];
    const c = Math.cos(angle), s = Math.sin(angle);
    m[i][i] = c; m[j][j] = c; m[i][j] = -s; m[j][i] = s;
    return m;
  }

  /** Rotation matrix from Euler angles (rad) in scipy's convention `euler`. */
  function rotation(euler, angles) {
    let factors = euler.split("").map((ch, i) => [AXIS[ch.toLowerCase()], i]);
    if (euler === euler.toLowerCase()) factors = factors.reverse();
    let r = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    for (const [axis, idx] of factors) r = matmul(r, elementary(axis, angles[idx]));
    return r;
  }

  /** Leg lengths (mm) at a pose (mm, deg). */
  function legLengths(mech, pose) {
    const r = rotation(mech.euler, [pose[3] * DEG, pose[4] * DEG, pose[5] * DEG]);
    const out = [];
    for (let i = 0; i < 6; i++) {
      const b = mech.platform_joints[i], a = mech.base_joints[i];
      let q = 0;
      for (let c = 0; c < 3; c++) {
        const v = pose[c] + r[c][0] * b[0] + r[c][1] * b[1] + r[c][2] * b[2] - a[c];
        q += v * v;
      }
      out.push(Math.sqrt(q));
    }
    return out;
  }

  /** n uniform samples of a member: {t, pose (n x 6), len (n x 6)}. */
  function sample(mech, sol, n) {
    const sp = spline(mech, sol);
    const t = [], pose = [], len = [];
    for (let s = 0; s < n; s++) {
      const ts = (sp.tf * s) / (n - 1);
      const p = deBoor(sp.knots, sp.ctrl, sp.k, ts);
      t.push(ts); pose.push(p); len.push(legLengths(mech, p));
    }
    return { t, pose, len };
  }

  /** Largest |difference| of pose and leg length between this model and reference samples. */
  function selfCheck(mech, front, check) {
    let pose = 0, len = 0, count = 0;
    for (const name of Object.keys(check)) {
      const ref = check[name];
      const sp = spline(mech, front[ref.index]);
      ref.t.forEach((ts, s) => {
        const p = deBoor(sp.knots, sp.ctrl, sp.k, ts);
        const l = legLengths(mech, p);
        for (let c = 0; c < 6; c++) {
          pose = Math.max(pose, Math.abs(p[c] - ref.pose[s][c]));
          len = Math.max(len, Math.abs(l[c] - ref.len[s][c]));
        }
        count += 1;
      });
    }
    return { pose, len, count };
  }

  /** The spline and its derivative splines up to `order`: [sp, sp', ...] (each {knots, ctrl, k}).
   * A derivative's control points are k (d_{i+1} - d_i) / (u_{i+k+1} - u_{i+1}), zero over an
   * empty interval; its knots drop the first and the last. */
  function derivatives(sp, order) {
    const out = [sp];
    let cur = sp;
    for (let r = 1; r <= order && cur.k > 0; r++) {
      const { knots, ctrl, k } = cur, q = [];
      for (let i = 0; i + 1 < ctrl.length; i++) {
        const den = knots[i + k + 1] - knots[i + 1];
        q.push(ctrl[i].map((c, d) => (den > 0 ? (k * (ctrl[i + 1][d] - c)) / den : 0)));
      }
      cur = { knots: knots.slice(1, -1), ctrl: q, k: k - 1, tf: sp.tf };
      out.push(cur);
    }
    return out;
  }

  /** Pose and its first three time derivatives at t (mm and deg, per s^n), from derivatives(). */
  function poseDerivs(derivs, t) {
    const out = derivs.slice(0, 4).map((d) => deBoor(d.knots, d.ctrl, d.k, t));
    while (out.length < 4) out.push([0, 0, 0, 0, 0, 0]);
    return out;
  }

  const ZERO3 = () => [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  /** sum of w_k m_k over pairs [w, m] of 3 x 3 matrices */
  function combine(pairs) {
    const out = ZERO3();
    for (const [w, m] of pairs)
      for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) out[i][j] += w * m[i][j];
    return out;
  }

  /** Time derivatives [E, E', E'', E'''] of an elementary rotation about `axis` by th[0] (rad)
   * moving at th[1..3]: d^n/dth^n turns the plane block by n pi/2 and clears the axis. */
  function elementaryDerivs(axis, th) {
    const E = (n) => {
      const m = ZERO3();
      if (n === 0) m[axis][axis] = 1;
      const [i, j] = PLANE[axis], a = th[0] + (n * Math.PI) / 2;
      const c = Math.cos(a), s = Math.sin(a);
      m[i][i] = c; m[j][j] = c; m[i][j] = -s; m[j][i] = s;
      return m;
    };
    const e1 = E(1), e2 = E(2), e3 = E(3), w1 = th[1], w2 = th[2], w3 = th[3];
    return [E(0), combine([[w1, e1]]), combine([[w1 * w1, e2], [w2, e1]]),
      combine([[w1 * w1 * w1, e3], [3 * w1 * w2, e2], [w3, e1]])];
  }

  const FACT = [1, 1, 2, 6];
  /** [R, R', R'', R'''] from pose derivatives P (angles in deg, deg/s^n), Leibniz's rule on the
   * product of the three elementary rotations of `euler` (same order as rotation()). */
  function rotationDerivs(euler, P) {
    let factors = euler.split("").map((ch, i) => [AXIS[ch.toLowerCase()], i]);
    if (euler === euler.toLowerCase()) factors = factors.reverse();
    const F = factors.map(([axis, idx]) => elementaryDerivs(axis, [0, 1, 2, 3].map((n) => P[n][3 + idx] * DEG)));
    const out = [];
    for (let n = 0; n <= 3; n++) {
      const terms = [];
      for (let a = 0; a <= n; a++)
        for (let b = 0; a + b <= n; b++) {
          const c = n - a - b;
          terms.push([FACT[n] / (FACT[a] * FACT[b] * FACT[c]), matmul(matmul(F[0][a], F[1][b]), F[2][c])]);
        }
      out.push(combine(terms));
    }
    return out;
  }

  /** The six legs at pose derivatives P = [P, P', P'', P''']: length, velocity, acceleration
   * and jerk (mm, mm/s, mm/s^2, mm/s^3) and the joint centres in {S} (mm): base a_i and
   * top p + R b_i. */
  function legMotion(mech, P) {
    const R = rotationDerivs(mech.euler, P);
    const dot = (u, v) => u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    const out = { len: [], vel: [], acc: [], jerk: [], base: [], top: [] };
    for (let i = 0; i < 6; i++) {
      const b = mech.platform_joints[i], a = mech.base_joints[i];
      const L = [0, 1, 2, 3].map((n) => [0, 1, 2].map((c) =>
        P[n][c] + R[n][c][0] * b[0] + R[n][c][1] * b[1] + R[n][c][2] * b[2] - (n === 0 ? a[c] : 0)));
      const q1 = 2 * dot(L[0], L[1]), q2 = 2 * (dot(L[1], L[1]) + dot(L[0], L[2]));
      const q3 = 2 * (3 * dot(L[1], L[2]) + dot(L[0], L[3]));
      const l = Math.sqrt(dot(L[0], L[0])), l1 = q1 / (2 * l);
      const l2 = (q2 / 2 - l1 * l1) / l, l3 = (q3 / 2 - 3 * l1 * l2) / l;
      out.len.push(l); out.vel.push(l1); out.acc.push(l2); out.jerk.push(l3);
      out.base.push(a.slice());
      out.top.push([0, 1, 2].map((c) => L[0][c] + a[c]));
    }
    return out;
  }

  // viridis, 9 stops
  const VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962",
    "#addc30", "#fde725"].map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)));

  /** viridis colour of u in [0, 1]. */
  function viridis(u) {
    const x = Math.min(1, Math.max(0, u)) * (VIRIDIS.length - 1);
    const i = Math.min(VIRIDIS.length - 2, Math.floor(x)), f = x - i;
    const c = VIRIDIS[i].map((v, k) => Math.round(v + f * (VIRIDIS[i + 1][k] - v)));
    return `rgb(${c[0]},${c[1]},${c[2]})`;
  }

  /** About n "nice" ticks covering [lo, hi]. */
  function niceTicks(lo, hi, n) {
    if (!(hi > lo)) { hi = lo + 1; lo -= 1; }
    const raw = (hi - lo) / Math.max(1, n);
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
    const out = [];
    for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step)
      out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }

  /** A number with `digits` significant digits, without trailing noise. */
  function fmt(v, digits = 4) {
    if (v === null || v === undefined || !isFinite(v)) return "–";
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e5 || a < 1e-3) return v.toExponential(Math.max(0, digits - 1));
    return String(Number(v.toPrecision(digits)));
  }

  /** Decimals of a fixed format that shows `digits` significant digits of `top` (at least
   *  `least`, at most 12): one format for a readout whose values change as it plays. */
  function places(top, least = 2, digits = 4) {
    const a = Math.abs(top);
    if (!isFinite(a) || a === 0) return least;
    return Math.min(12, Math.max(least, digits - 1 - Math.floor(Math.log10(a))));
  }

  /** `v.toFixed(decimals)`, without the minus sign of a value that rounds to zero ("-0.000"
   *  for a stroke a hair below its middle reads as a defect). */
  function fixed(v, decimals) {
    const text = v.toFixed(decimals);
    return /^-0\.?0*$/.test(text) ? text.slice(1) : text;
  }

  const SUP = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };
  /** "10⁻²" for a decade exponent. */
  function decade(e) {
    return "10" + String(e).split("").map((c) => SUP[c] || c).join("");
  }

  /** A utilisation (1 at the limit) as a percentage: one decimal, more where they are needed
   *  to read on the right side of 100 % (99.97 % is not "100.0 %"), two decimals below 1 %
   *  ("< 0.01 %" below that, "0 %" at zero); the text of hexaplan.text.percent. */
  function pct(v) {
    const p = 100 * v;
    if (p === 0) return "0 %";
    if (Math.abs(p) < 1) return Math.abs(p) >= 0.01 ? p.toFixed(2) + " %" : "< 0.01 %";
    for (let d = 1; d < 17; d++) {
      const s = p.toFixed(d), r = Number(s);
      if (p === 100 || !Number.isFinite(p) || ((r > 100) === (p > 100) && r !== 100)) return s + " %";
    }
    return String(p) + " %";
  }

  return { deBoor, spline, rotation, legLengths, sample, selfCheck, viridis, niceTicks, fmt, fixed, places, decade, pct,
    derivatives, poseDerivs, rotationDerivs, legMotion };
})();
