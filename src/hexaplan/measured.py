"""Your own trajectories: a motion given as sampled poses or leg lengths, judged like a plan.

``hexaplan evaluate --poses FILE.csv`` reads a pose trajectory: columns ``t_s, x_mm, y_mm,
z_mm, alpha_deg, beta_deg, gamma_deg`` (times increasing, spacing free), optionally with its
time derivatives as columns ``x_mm_s, ..., gamma_deg_s`` (first), ``x_mm_s2, ...`` (second)
and ``x_mm_s3, ...`` (third). ``--legs FILE.csv`` reads leg lengths ``t_s, len1_mm ..
len6_mm`` instead; each sample's pose comes from forward kinematics (Newton's method, started
from the previous sample's pose, the first from the home pose).

**Derivatives.** Given columns are used as they are, once each is checked to integrate
(trapezoidal rule, step by step) to the column it differentiates. Otherwise each pose coordinate is fitted
with a quintic B-spline (scipy's ``make_splrep``, ``k = 5``): an interpolating one by default
(exact for a sampled polynomial motion up to degree 5 between samples, and accurate to
about ``h^(6-k) |p^(6)|`` for the k-th derivative of a smooth one), or, with ``--smooth S``, a
smoothing one whose residuals have an RMS of about ``S`` (mm and deg: the measurement noise),
scipy's ``s = n S^2``. Its derivatives up to the third give the leg velocities,
accelerations, jerks and the forces at every sample.

The result is judged at the file's samples (and, with a fitted spline, on a 1 kHz grid
between them): the summary reports the peaks found there, *sampled, not certified* (a motion
known only at samples has no rigorous bound between them).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import UserError, option
from .text import printable
from .units import MM, POSE_SCALE

__all__ = ["MeasuredMotion", "read_pose_csv", "read_leg_csv", "fit_pose", "measured_profile",
           "POSE_NAMES"]

POSE_NAMES = ["x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"]
_DERIV_SUFFIX = ("_s", "_s2", "_s3")
MAX_ROWS = 5_000_000


@dataclass(frozen=True)
class MeasuredMotion:
    """A sampled motion: times ``t (n,)`` (s) and poses with derivatives ``(n, 4, 6)`` (SI), or
    poses only (``derivs`` None) to be fitted."""

    t: np.ndarray
    poses: np.ndarray
    """(n, 6) SI."""
    derivs: np.ndarray | None
    """(n, 4, 6) SI: pose and three time derivatives, when the file gives them."""
    source: str
    resolution: tuple[str, float] | None = None
    """The coarsest step the file's pose (or leg) columns are written to, with that column's
    name (``("x_mm", 1e-06)``: rounded to micrometres), by :func:`resolution`; None when a
    column is written more finely than :data:`FINEST_STEP` decimal places, or the file gives
    derivatives (nothing is fitted)."""


FINEST_STEP = 9
"""Most decimal places :func:`resolution` looks for: finer rounding is no concern at the
rates a motion file has (at 1 kHz, 1e-9 mm of rounding is about 1 mm/s^3 of jerk noise)."""


def resolution(names: list[str], values: np.ndarray) -> tuple[str, float] | None:
    """The coarsest step the columns ``values (n, k)`` (as written in the file: mm, deg) are
    rounded to, and that column's name: per value, the fewest decimal places (0 to
    :data:`FINEST_STEP`) that write it exactly; per column, the median of those (a few
    rounded values end in zeros by chance, and a column written to significant digits gives
    its smaller values more places). None when the typical value of a column needs more than
    :data:`FINEST_STEP` places (written finely enough)."""
    best: tuple[str, float] | None = None
    with np.errstate(invalid="ignore", over="ignore"):
        for c, name in enumerate(names):
            v = np.abs(values[:, c])
            places = np.full(len(v), FINEST_STEP + 1)
            for k in range(FINEST_STEP, -1, -1):
                # v * 10^k is within a few units of its last bit of the whole number that a
                # value written with k places gives
                scaled = v * 10.0**k
                exact = np.abs(scaled - np.round(scaled)) <= 1e-14 * scaled + 1e-12
                places = np.where(exact, k, places)
            # the typical value's places: a few end in zeros by chance (fewer places), and a
            # column written to significant digits has more places in its small values
            typical = int(np.median(places)) if len(v) else FINEST_STEP + 1
            if typical > FINEST_STEP:
                return None
            step = 10.0 ** -typical
            if best is None or step > best[1]:
                best = (name, step)
    return best


def _read(path: str | Path, what: str) -> tuple[list[str], np.ndarray]:
    """The header and the values of a CSV file of samples (comment lines ``# ...`` and blank
    lines skipped). A value that is not a number, not finite or larger than
    :data:`~hexaplan.io.MAX_COORDINATE` in magnitude (as a solution file's) is refused with its
    row (the header is row 1), its column and, where the file has skipped lines, its line."""
    from .io import MAX_COORDINATE

    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:     # a spreadsheet's BOM too
            reader = csv.reader(fh)
            rows, lines = [], []
            for r in reader:
                if r and not r[0].lstrip().startswith("#"):
                    rows.append(r)
                    lines.append(reader.line_num)
    except FileNotFoundError:
        raise UserError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a {what} file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path}: cannot read: {exc}") from None
    if rows and rows[0] and rows[0][0].lstrip().startswith(("{", "[")):
        raise UserError(f"{path}: this is JSON; a {what} file is CSV with a header row (a "
                        "solution JSON is evaluated without --poses or --legs)")
    if len(rows) < 3:
        has = ("no rows" if not rows else "only a header row" if len(rows) == 1 else
               "a header row and one sample")
        raise UserError(f"{path}: needs a header row and at least two samples; it has {has}")
    if len(rows) > MAX_ROWS:
        raise UserError(f"{path}: {len(rows) - 1} samples; at most {MAX_ROWS} are read")
    header = [h.strip() for h in rows[0]]
    if header and all(_is_float(h) for h in header):
        raise UserError(f"{path}: the first row is numbers, not a header: a {what} file starts "
                        "with a header row naming its columns (t_s, ...)")
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        raise UserError(f"{path}: the header is one column, {printable(header[0][:60])!r}: the "
                        "values must be separated by commas (with a decimal point)")
    twice = sorted({h for h in header if header.count(h) > 1})
    if twice:
        raise UserError(f"{path}: column {twice[0]} appears {header.count(twice[0])} times in "
                        "the header; which one is meant is not clear")
    def row(i: int) -> str:           # i: the row's index in rows (the header's is 0)
        return f"row {i + 1}" + (f" (line {lines[i]})" if lines[i] != i + 1 else "")

    body = np.empty((len(rows) - 1, len(header)))
    for i, cells in enumerate(rows[1:], start=1):
        if len(cells) != len(header):
            raise UserError(f"{path}: {row(i)} has {len(cells)} values, the header {len(header)}")
        try:
            body[i - 1] = [float(v) for v in cells]
        except ValueError:
            j = next(j for j, v in enumerate(cells) if not _is_float(v))
            shown = printable(repr(cells[j] if len(cells[j]) <= 40 else cells[j][:37] + "..."))
            raise UserError(f"{path}: {row(i)}, column {printable(header[j])}: not a number: "
                            f"{shown}") from None
    if not np.isfinite(body).all():
        i, j = np.argwhere(~np.isfinite(body))[0]
        raise UserError(f"{path}: {row(i + 1)}, column {printable(header[j])}: not a finite number")
    if np.abs(body).max(initial=0.0) > MAX_COORDINATE:
        i, j = np.argwhere(np.abs(body) > MAX_COORDINATE)[0]
        raise UserError(f"{path}: {row(i + 1)}, column {printable(header[j])}: must be at most "
                        f"{MAX_COORDINATE:g} in magnitude, got {body[i, j]:g}")
    return header, body


def _close(name: str, header: list[str], expected: list[str] = ()) -> str:
    """`` (is gama_deg it?)`` when a column of ``header`` is near ``name``, else ``""``: one
    that differs in case first (``Y_mm``: the names are case-sensitive), never one of the
    ``expected`` columns present (``y_mm`` missing was "is z_mm it?")."""
    import difflib

    cased = [h for h in header if h.lower() == name.lower()]
    if cased:
        return f" (is {printable(cased[0])} it? column names are case-sensitive)"
    close = difflib.get_close_matches(name, [h for h in header if h not in expected], n=1,
                                      cutoff=0.75)
    return f" (is {printable(close[0])} it?)" if close else ""


def _is_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _times(path, header, body) -> np.ndarray:
    if "t_s" not in header:
        raise UserError(f"{path}: missing column t_s")
    t = body[:, header.index("t_s")]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        raise UserError(f"{path}: times must increase, but row {bad[0] + 3} (t = {t[bad[0] + 1]:g} s) "
                        f"does not come after row {bad[0] + 2} (t = {t[bad[0]]:g} s)")
    return t


def read_pose_csv(path: str | Path) -> MeasuredMotion:
    """A pose trajectory file (see the module docstring)."""
    header, body = _read(path, "pose trajectory")
    missing = [c for c in ["t_s"] + POSE_NAMES if c not in header]
    if missing:
        hint = _close(missing[0], header, ["t_s"] + POSE_NAMES)
        raise UserError(f"{path}: missing column {missing[0]}{hint} (a "
                        "pose file has t_s, " + ", ".join(POSE_NAMES) + ")")
    t = _times(path, header, body)
    poses = body[:, [header.index(c) for c in POSE_NAMES]] * POSE_SCALE
    names = [[c + suffix for c in POSE_NAMES] for suffix in _DERIV_SUFFIX]
    known = {c.lower(): c for c in ["t_s"] + POSE_NAMES + sum(names, [])}
    for h in header:
        if h not in known.values() and h.lower() in known:
            raise UserError(f"{path}: column {h}: did you mean {known[h.lower()]}? (column "
                            "names are case-sensitive)")
    given = [all(c in header for c in group) for group in names]
    partial = [any(c in header for c in group) and not g for group, g in zip(names, given)]
    if any(partial):
        group = names[partial.index(True)]
        raise UserError(f"{path}: derivative columns must come in full sets; missing "
                        f"{next(c for c in group if c not in header)}")
    derivs = None
    if all(given):
        derivs = np.empty((len(t), 4, 6))
        derivs[:, 0] = poses
        for k, group in enumerate(names, start=1):
            derivs[:, k] = body[:, [header.index(c) for c in group]] * POSE_SCALE
    elif any(given):
        raise UserError(f"{path}: give all three derivative sets (_s, _s2, _s3) or none")
    if derivs is not None:
        _check_derivatives(path, t, derivs, names)
    raw = body[:, [header.index(c) for c in POSE_NAMES]]
    return MeasuredMotion(t=t, poses=poses, derivs=derivs, source=Path(path).name,
                          resolution=resolution(POSE_NAMES, raw) if derivs is None else None)


DERIVATIVE_MISMATCH = 0.2
"""Given derivative columns whose trapezoidal integral between samples misses the change of
the quantity they differentiate by more than this fraction of its largest change are refused
(zeros, another unit, another column's values)."""


def _check_derivatives(path, t: np.ndarray, derivs: np.ndarray, names: list[list[str]]) -> None:
    """Refuse given derivatives that do not integrate to the columns they differentiate: over
    every step, ``q[i+1] - q[i]`` against ``(dq[i] + dq[i+1]) dt / 2`` (off by ``dt^3 / 12``
    times the next derivative, far inside :data:`DERIVATIVE_MISMATCH` at any sampling a
    motion needs)."""
    dt = np.diff(t)[:, None]
    labels = [POSE_NAMES] + names
    for k in range(3):
        q, dq = derivs[:, k], derivs[:, k + 1]
        change = np.diff(q, axis=0)
        integral = 0.5 * (dq[1:] + dq[:-1]) * dt
        scale = np.maximum(np.abs(change).max(axis=0), np.abs(integral).max(axis=0))
        miss = np.abs(change - integral).max(axis=0)
        bad = np.flatnonzero((miss > DERIVATIVE_MISMATCH * scale) & (scale > 1e-12))
        if len(bad):
            c = int(bad[0])
            i = int(np.argmax(np.abs(change[:, c] - integral[:, c])))
            unit = POSE_SCALE[c]
            raise UserError(
                f"{path}: column {labels[k + 1][c]} does not match {labels[k][c]}: from row "
                f"{i + 2} to {i + 3} (t = {t[i]:g} to {t[i + 1]:g} s) {labels[k][c]} changes by "
                f"{change[i, c] / unit:.6g} but {labels[k + 1][c]} integrates to "
                f"{integral[i, c] / unit:.6g}; check its values and unit (per second, in "
                "the unit of the column it differentiates)")


STALLED = 1e-6
"""A forward-kinematics search that ends with a leg-length residual under this (m) found the
neighbourhood of a pose but could not close on it (not: no pose has these lengths)."""


def read_leg_csv(path: str | Path, mechanism) -> MeasuredMotion:
    """A leg-length trajectory file; poses by forward kinematics, sample after sample, each
    from the one before (at a gimbal lock of the machine's angle convention, where the leg
    lengths fix only the sum or difference of two angles, they are split as the row before
    split them: :func:`~hexaplan.kinematics.forward_kinematics`)."""
    from .kinematics import forward_kinematics

    header, body = _read(path, "leg trajectory")
    names = [f"len{i}_mm" for i in range(1, 7)]
    missing = [c for c in ["t_s"] + names if c not in header]
    if missing:
        hint = _close(missing[0], header, names)
        raise UserError(f"{path}: missing column {missing[0]}{hint} (a "
                        "leg file has t_s, len1_mm .. len6_mm)")
    t = _times(path, header, body)
    lengths = body[:, [header.index(c) for c in names]] * MM
    bad = np.argwhere(lengths <= 0.0)
    if len(bad):
        i, j = bad[0]
        raise UserError(f"{path}: row {i + 2}, column {names[j]}: a leg length must be positive, "
                        f"got {lengths[i, j] / MM:g} mm")
    poses = np.empty((len(t), 6))
    guess = np.asarray(mechanism.home, dtype=float)
    for i, row in enumerate(lengths):
        fk = forward_kinematics(mechanism, row, guess)
        if not bool(fk.converged):
            where = f"{path}: row {i + 2} (t = {t[i]:g} s)"
            near = "the home pose, where the search starts" if i == 0 else "the previous row's pose"
            if np.isfinite(fk.residual) and float(fk.residual) < STALLED:
                raise UserError(f"{where}: the search for the pose near {near} stalled at a "
                                f"residual of {float(fk.residual) / MM:.3g} mm (the pose's "
                                "Jacobian is near singular)")
            why = (f"residual {float(fk.residual) / MM:.3g} mm" if np.isfinite(fk.residual)
                   else "the search met a singular pose")
            raise UserError(f"{where}: no pose has these leg lengths near {near} ({why})")
        poses[i] = guess = fk.pose
    return MeasuredMotion(t=t, poses=poses, derivs=None, source=Path(path).name,
                          resolution=resolution(names, body[:, [header.index(c) for c in names]]))


def fit_pose(t: np.ndarray, poses: np.ndarray, smooth: float = 0.0, source: str = "a motion"):
    """Quintic B-splines through (or, with ``smooth`` > 0, near) the poses; returns a callable
    ``f(times) -> (m, 4, 6)`` pose and three derivatives (SI)."""
    from scipy.interpolate import make_interp_spline, make_splrep

    smooth = _smoothing(smooth)
    if len(t) < 6:
        raise UserError(f"{source}: fitting a quintic spline needs at least 6 samples, got "
                        f"{len(t)}; give the derivative columns instead")
    if smooth > 0:
        scale = POSE_SCALE
        splines = [make_splrep(t, poses[:, c] / scale[c], k=5, s=len(t) * smooth**2)
                   for c in range(6)]
        return lambda times: np.stack([np.stack([s(times, nu=k) * scale[c] for c, s in enumerate(splines)],
                                                axis=-1) for k in range(4)], axis=1)
    spline = make_interp_spline(t, poses, k=5)
    return lambda times: np.stack([spline(times, nu=k) for k in range(4)], axis=1)


def _smoothing(smooth) -> float:
    """``smooth`` (the RMS of a smoothing fit's residuals, mm and deg) as a float, refused
    unless a non-negative number of at most :data:`~hexaplan.io.MAX_COORDINATE` (the largest
    value a motion file may hold; ``s = n smooth^2`` overflows long before 1e308)."""
    import math
    import numbers

    from .io import MAX_COORDINATE
    from .text import expected_number

    name = option("--smooth", "smooth=")
    real = isinstance(smooth, numbers.Real) and not isinstance(smooth, (bool, np.bool_))
    value = float(smooth) if real else math.nan
    if not (real and math.isfinite(value) and value >= 0.0):
        want = expected_number("nonnegative", value if real else None)
        raise UserError(f"{name} must be {want} (the RMS of the fit's residuals, mm and deg), "
                        f"got {printable(repr(smooth))[:60]}")
    if value > MAX_COORDINATE:
        raise UserError(f"{name} must be at most {MAX_COORDINATE:g} (the RMS of the fit's "
                        f"residuals, mm and deg), got {value:g}")
    return value


def measured_profile(machine, t: np.ndarray, derivs: np.ndarray):
    """The :class:`~hexaplan.profile.Profile` of one motion given by its pose derivatives
    ``(n, 4, 6)`` at times ``t`` (trapezoidal weights)."""
    from .profile import Profile
    from .trajectory import Samples

    n = len(t)
    pose = np.ascontiguousarray(np.transpose(derivs, (2, 1, 0)))         # (6, 4, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = machine.actuator_motion(pose)
        f = machine.actuator_forces(m)
    w = np.zeros(n)
    dt = np.diff(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    samples = Samples(t=t[None], span=np.zeros((1, n), int), weights=w[None],
                      valid=np.ones((1, n), bool))
    return Profile(samples=samples, pose=derivs[None], lengths=np.moveaxis(m.lengths, -1, 0)[None],
                   force=f.T[None], legs=np.transpose(m.legs[:, :, 0], (2, 1, 0))[None],
                   rotation=np.transpose(m.rotation[:, :, 0], (2, 0, 1))[None])
