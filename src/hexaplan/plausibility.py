"""Notes on a machine description that is valid but unlikely: a unit mistake, most often.

The config's units are fixed (mm, kg, kg m^2; SPEC "Units"), and a number in other units
passes every check of the loader and, when the limits still hold, of the task as well: an
inertia in kg mm^2 is a million times too large, a machine described in metres a thousand
times too small. The dynamics then plan for a machine that does not exist. ``hexaplan check``
prints these notes (it still says ``task OK``: the description may be meant) and ``hexaplan
plan`` repeats them on stderr; each names the key, what is unlikely about it and the unit it
should be in.

The rules are physical bounds with a wide margin, so that a real machine never trips them:

* **Principal moments of a rigid body** satisfy ``I1 + I2 >= I3`` for any mass distribution
  (``I1 + I2 - I3 = 2 sum m z^2`` about the principal axes).
* **The size of a moment.** Every moment of a body of mass ``m`` whose mass lies within ``r``
  of its centre is at most ``m r^2``. A platform (with its payload) whose largest moment is
  above ``m (10 R)^2``, ``R`` the radius of the platform joints, would need its mass 10 radii
  away; below ``m (R / 1000)^2``, within a thousandth of a radius. A leg segment is judged the
  same way against the longest leg at the start pose (above ``m (3 L)^2`` or below
  ``m (L / 1000)^2``).
* **Lengths.** Joints within 5 mm of their centroid, or more than 100 m from it, are not a
  hexapod's; a segment's centre of mass more than 1.5 leg lengths from its joint is off the
  leg.
* **Joint-angle limits** of at most pi degrees are a cone that hardly turns: radians?
* **Gravity** above 100 m/s^2 (ten times the Earth's, four times Jupiter's) is not a planet's:
  ``9810`` is the Earth's in mm/s^2. Zero (a machine in orbit) and a moon's are accepted.

A task refused by :func:`hexaplan.task.validate_task` names these notes too: the mistake is
then the likely cause. :func:`setting_notes` adds the valid settings that are probably not
meant (a leg clearance limit on legs without a diameter), :func:`home_notes` a home pose
outside the legs' hard stops.
"""

from __future__ import annotations

import numpy as np

from .config import Config
from .text import sig

__all__ = ["machine_notes", "unit_notes", "limit_notes", "setting_notes", "home_notes",
           "config_notes"]

PLATFORM_REACH = 10.0
"""A platform's mass is taken to lie within this many joint radii of its centre of mass."""
SEGMENT_REACH = 3.0
"""A leg segment's mass within this many leg lengths of its centre of mass."""
LEAST_REACH = 1e-3
"""Below this fraction of the radius (or leg length) a body is taken as a unit mistake."""
JOINT_SPAN_MM = (5.0, 1e5)
"""Plausible distances (mm) of the joints from their centroid."""
GRAVITY_MAX = 100.0
"""Largest plausible magnitude of ``mechanism.gravity`` (m/s^2)."""


def _radius_mm(points) -> float:
    p = np.asarray(points, dtype=float)
    return float(np.linalg.norm(p - p.mean(axis=0), axis=1).max())


def _moments(key: str, mass: float, inertia, reach_m: float, what: str) -> list[str]:
    """Notes on the principal moments ``inertia`` (kg m^2) of a body of ``mass`` kg whose size
    is ``reach_m`` (the radius or length it is judged against, m)."""
    notes = []
    moments = sorted(float(v) for v in np.atleast_1d(inertia))
    if len(moments) == 3 and moments[0] + moments[1] < moments[2] * (1 - 1e-9):
        notes.append(f"{key} {[float(v) for v in np.atleast_1d(inertia)]}: no rigid body has "
                     f"these principal moments (the two smaller add up to less than the largest, "
                     f"{moments[0]:g} + {moments[1]:g} < {moments[2]:g}); the dynamics use "
                     "them as given")
    top = moments[-1]
    if mass <= 0 < top:
        notes.append(f"{key}: a body of {mass:g} kg with moments of inertia up to {top:g} kg m^2 "
                     "(a body without mass has none); the dynamics use them as given")
    if mass <= 0 or top <= 0 or reach_m <= 0:
        return notes
    far = PLATFORM_REACH if what == "platform" else SEGMENT_REACH
    if top > mass * (far * reach_m) ** 2:
        notes.append(f"{key}: {top:g} kg m^2 is more than a {mass:g} kg body can have unless "
                     f"its mass lies over {_size_text(what, reach_m, far)} from its centre: "
                     "inertias are in kg m^2 (kg mm^2 is a million times larger, kg cm^2 ten "
                     "thousand)")
    elif top < mass * (LEAST_REACH * reach_m) ** 2:
        notes.append(f"{key}: {top:g} kg m^2 puts all of the {mass:g} kg within "
                     f"{_size_text(what, reach_m, LEAST_REACH)} of its centre: inertias are in "
                     "kg m^2")
    return notes


def _size_text(what: str, size_m: float, times: float) -> str:
    size = "the platform joints' radius" if what == "platform" else "the longest leg"
    return f"{times:g} times {size} ({size_m * 1e3:.4g} mm)"


def machine_notes(config: Config, longest_leg_m: float) -> list[str]:
    """Notes on the mechanism of ``config`` that point to a unit mistake (empty for a
    plausible machine). ``longest_leg_m`` is the longest leg at the start pose (m), the size a
    leg segment is judged against."""
    mc = config.mechanism
    notes = []
    for key, points in (("base_joints", mc.base_joints), ("platform_joints", mc.platform_joints)):
        r = _radius_mm(points)
        lo, hi = JOINT_SPAN_MM
        if 0 < r < lo or r > hi:
            notes.append(f"mechanism.{key}: the joints lie within {r:.4g} mm of their centroid; "
                         f"lengths are in mm (a machine described in "
                         f"{'metres' if r < lo else 'micrometres'}?)")
    g = float(np.linalg.norm(mc.gravity))
    if g > GRAVITY_MAX:
        notes.append(f"mechanism.gravity: {g:g} m/s^2 is {g / 9.80665:.4g} times the Earth's; "
                     "gravity is in m/s^2 (the Earth's 9.81; 9810 is mm/s^2)")
    radius_m = _radius_mm(mc.platform_joints) * 1e-3
    for name in ("platform", "payload"):
        body = getattr(mc, name)
        if body is not None:
            notes += _moments(f"mechanism.{name}.inertia", body.mass, body.inertia, radius_m,
                              "platform")
    for name in ("lower_segment", "upper_segment"):
        seg = getattr(mc, name)
        notes += _moments(f"mechanism.{name}.inertia", seg.mass, seg.inertia, longest_leg_m,
                          "segment")
        if longest_leg_m > 0 and seg.center_of_mass * 1e-3 > 1.5 * longest_leg_m:
            notes.append(f"mechanism.{name}.center_of_mass: {seg.center_of_mass:g} mm from its "
                         f"joint is past the end of the longest leg ({longest_leg_m * 1e3:.4g} "
                         "mm at the start pose); it is in mm along the leg")
    bodies = [mc.platform, mc.payload, mc.lower_segment, mc.upper_segment]
    if all(b is None or float(b.mass) == 0.0 for b in bodies) and \
            not any(mc.external_force) and not any(mc.external_moment):
        notes.append("mechanism: every body has zero mass, so every leg force and every energy "
                     "is zero: the force limit is never reached and the energy does not tell "
                     "motions apart (masses are in kg)")
    return notes


def unit_notes(config: Config, mechanism=None) -> list[str]:
    """:func:`machine_notes` of ``config``, its legs measured at the task's start pose (the
    first stage's start for a sequence), and :func:`angle_notes`: the likely unit and
    convention mistakes, which a refusal of the task also names
    (:func:`hexaplan.task.validate_task`)."""
    from .kinematics import leg_lengths
    from .mechanism import build_mechanism
    from .units import pose_to_si

    from .task import metres_reach, metres_task_hint

    mech = mechanism if mechanism is not None else build_mechanism(config)
    longest = float(np.max(leg_lengths(mech, pose_to_si(config.task.start))))
    machine = (machine_notes(config, longest if np.isfinite(longest) else 0.0)
               + gravity_notes(config, mech))
    metres = metres_task_hint(config, mech)
    # a start typed in metres beside a home pose in mm (its refusal asks) is near a singular
    # pose too: the joints' layout is then not the likely cause (a trial got both readings)
    in_metres = bool(metres) or metres_reach([config.task.start], config.task.home) is not None
    # a machine note (gravity in mm/s^2, joints in metres ...) explains a static force far
    # above the limit: the force limit's own note would then ask for a limit a thousand
    # times larger as well (a trial's gravity of 9810 got both)
    return (machine + ([metres] if metres else []) + angle_notes(config)
            + limit_notes(config, mech, kn=not machine and not in_metres,
                          layout=not in_metres))


CONE_LEAST_DEG = float(np.pi)
"""A joint-angle limit at most this many degrees is read as one in radians (a universal or
spherical joint's cone is tens of degrees; pi degrees would be a joint that hardly turns)."""


SLOWEST_STROKE_S = 3600.0
"""``limit_notes`` notes a velocity limit at which the full stroke takes longer than this (s):
``velocity = 0.015`` reads 0.015 mm/s, an hour for 50 mm, and 0.015 m/s is 15 mm/s."""

QUICKEST_REACH_S = 1e-3
"""``limit_notes`` also notes a velocity limit that the acceleration limit reaches from rest in
less than this (s): ``velocity = 0.05`` beside ``acceleration = 500`` is reached in 0.1 ms,
where 50 mm/s takes 0.1 s (a small machine's full stroke at 0.05 mm/s takes well under an
hour, so :data:`SLOWEST_STROKE_S` alone missed it)."""

LONGEST_REACH = 10.0
"""``limit_notes`` notes an acceleration limit under which reaching the velocity limit and
stopping again takes more than this many times a leg's travel from one end of its stroke to
the other: most likely one in m/s^2 (``acceleration = 0.2`` beside 50 mm/s and a 20 mm
stroke: 12.5 m, 312 times; the shipped machines need 0.02 to 0.05 of their travel, so their
limits typed in m/s^2 would need 20 to 50 times)."""

STROKE_LEAST = 1e-3
"""``limit_notes`` notes a stroke limit below this fraction of the shortest leg at home: a
stroke typed in metres (``stroke = 0.025`` on legs of 300 mm; the precision stage's 15 mm
stroke on 100 mm legs is 0.15 of them)."""

FORCE_SHORT = 10.0
"""``limit_notes`` notes a force limit the static force at the start pose exceeds this many
times over, and which read in kN would hold it (``force = 3.5`` reads 3.5 N, and 3.5 kN is
3500 N)."""

GRAMS_REACH = 0.1
"""``limit_notes`` asks whether the masses are in grams when reading them so holds the machine
within the force limit and the platform's radius of gyration (``sqrt(I_max / m)``) is below
this fraction of its joint radius: a mass typed in grams beside an inertia in kg m^2 makes a
body 32 times too compact (a 5 kg optic as 5000: 1.6 mm on a 60 mm platform)."""


NEAR_SINGULAR_START = 20.0
"""Above this condition number of the scaled Jacobian at the start, a static force far above
the force limit is put down to the pose's nearness to a singular one, not to a limit in kN
(the shipped machines start at 2 to 4)."""


def _start_condition(config: Config, mechanism) -> float:
    """The condition number of the scaled Jacobian at the task's start (inf when singular)."""
    from .constraints.conditioning import condition_numbers
    from .task import static_profile
    from .units import pose_to_si

    with np.errstate(all="ignore"):
        prof = static_profile(mechanism, pose_to_si(config.task.start)[None])
        kappa = float(condition_numbers(prof, mechanism)[0].max())
    return kappa if np.isfinite(kappa) else float("inf")


def _compact(mechanism) -> bool:
    """Whether the platform's radius of gyration is below :data:`GRAMS_REACH` of its joint
    radius (its mass likely typed in grams beside an inertia in kg m^2)."""
    m = float(mechanism.platform_mass)
    if not m > 0:
        return False
    top = float(np.linalg.eigvalsh(np.asarray(mechanism.platform_inertia, dtype=float)).max())
    radius = float(np.linalg.norm(mechanism.platform - mechanism.platform.mean(axis=0), axis=1).max())
    return np.sqrt(max(top, 0.0) / m) < GRAMS_REACH * radius


def _start_peak(config: Config, mechanism, loaded: bool = True, mass_scale: float = 1.0) -> float:
    """The largest static actuator force (N) at the task's start (without the external load
    unless ``loaded``; with every mass ``mass_scale`` times as heavy)."""
    import dataclasses

    from .dynamics import static_forces
    from .units import pose_to_si

    if not loaded:
        mechanism = dataclasses.replace(mechanism, external_wrench=np.zeros(6))
    if mass_scale != 1.0:
        mechanism = dataclasses.replace(
            mechanism, platform_mass=mechanism.platform_mass * mass_scale,
            lower_mass=mechanism.lower_mass * mass_scale,
            upper_mass=mechanism.upper_mass * mass_scale)
    with np.errstate(all="ignore"):
        tau = static_forces(mechanism, pose_to_si(config.task.start)[None])
    return float(np.max(np.abs(tau)))


def limit_notes(config: Config, mechanism=None, kn: bool = True,
                layout: bool = True) -> list[str]:
    """Limits whose value reads as one in another unit:

    * a joint-angle limit in degrees small enough to be one meant in radians
      (:data:`CONE_LEAST_DEG`): ``base_joint_angle = 0.6`` reads 0.6 deg, and 0.6 rad is 34 deg;
    * a velocity limit at which a leg would take more than an hour over its stroke
      (:data:`SLOWEST_STROKE_S`), or that the acceleration limit reaches from rest in under a
      millisecond (:data:`QUICKEST_REACH_S`): most likely one in m/s;
    * an acceleration limit under which a leg would reach its velocity limit and stop again
      only over ten times its whole stroke's travel (:data:`LONGEST_REACH`): most likely
      one in m/s^2;
    * a stroke limit below a thousandth of the shortest leg at home (:data:`STROKE_LEAST`,
      with ``mechanism``): most likely one in metres;
    * a force limit that the static force at the task's start exceeds ten times over and
      that would hold it read in kN (:data:`FORCE_SHORT`, with ``mechanism``): most likely
      one in kN (not with ``kn=False``: :func:`unit_notes` leaves it out when a note on the
      machine already explains the force); when the machine without its external load is
      within the limit, whatever the excess, the note names the load instead; and when the
      start is near a singular pose, the note names the joints' layout (not with
      ``layout=False``: a task typed in metres is the likelier cause, which
      :func:`unit_notes` names instead).
    """
    notes = []
    lim = config.limits
    velocity, stroke = float(lim.velocity), float(lim.stroke)
    acceleration = float(lim.acceleration)
    if 0 < velocity and stroke / velocity > SLOWEST_STROKE_S:
        notes.append(f"limits.velocity = {velocity:g}: rate limits are in mm/s (mm/s^2, "
                     f"mm/s^3), so a leg would take {stroke / velocity / 3600:.3g} h over its "
                     f"{stroke:g} mm stroke ({velocity:g} m/s would be {velocity * 1e3:g} mm/s)")
    elif 0 < velocity and 0 < acceleration and velocity / acceleration < QUICKEST_REACH_S:
        notes.append(f"limits.velocity = {velocity:g}: rate limits are in mm/s (mm/s^2, "
                     f"mm/s^3), so the {acceleration:g} mm/s^2 acceleration limit would reach "
                     f"it from rest in {velocity / acceleration * 1e3:.3g} ms ({velocity:g} m/s "
                     f"would be {velocity * 1e3:g} mm/s)")
    reach = velocity ** 2 / acceleration if 0 < acceleration else 0.0     # mm, up and down
    shortest = (float(np.min(mechanism.stroke_zero)) / 1e-3 if mechanism is not None
                else 0.0)                                                  # mm at home
    stroke_in_metres = 0 < stroke < STROKE_LEAST * shortest
    if 0 < stroke and reach > LONGEST_REACH * 2 * stroke and not stroke_in_metres:
        # a trial's acceleration = 0.2 (m/s^2, or g) was refused by the time floor alone
        notes.append(f"limits.acceleration = {acceleration:g}: rate limits are in mm/s^2, so a "
                     f"leg would need {sig(reach, 3)} mm, {sig(reach / (2 * stroke), 3)} times its "
                     f"{2 * stroke:g} mm from one end of its stroke to the other, to reach its "
                     f"{velocity:g} mm/s velocity limit and stop ({acceleration:g} m/s^2 would be "
                     f"{acceleration * 1e3:g} mm/s^2)")
    if mechanism is not None:
        if stroke_in_metres:
            notes.append(f"limits.stroke = {stroke:g}: strokes are in mm, so legs "
                         f"{sig(shortest, 4)} mm long at home may move {stroke:g} mm "
                         f"({stroke:g} m would be {stroke * 1e3:g} mm)")
        span = _leg_range_in_metres(config, mechanism)
        if span is not None:
            lo, hi = span
            short, long = (sig(v / 1e-3, 4) for v in (mechanism.stroke_zero.min(),
                                                       mechanism.stroke_zero.max()))
            notes.append(f"limits.leg_length = [{lo:g}, {hi:g}]: leg lengths are in mm, and "
                         f"the legs are {short if short == long else f'{short} to {long}'} mm "
                         f"long at home ([{lo:g}, {hi:g}] m would be [{lo * 1e3:g}, "
                         f"{hi * 1e3:g}] mm)")
        peak, force = _start_peak(config, mechanism), float(lim.force)
        if np.isfinite(peak) and 0 < force and FORCE_SHORT * force < peak:
            kappa = _start_condition(config, mechanism)
            if peak > 1e3 * force and not any(mechanism.external_wrench):
                pass                             # beyond a limit read in kN: no reading of it
            elif kappa > NEAR_SINGULAR_START:
                # the geometry, not the unit: near a singular pose small loads need large
                # forces (a trial's two legs on the same joints read as a limit in kN)
                if layout:
                    notes.append(f"limits.force = {force:g}: the legs hold {peak:.4g} N at rest at "
                                 f"the start because it is near a singular pose (the "
                                 f"scaled Jacobian's condition number there is {kappa:.3g}): "
                                 f"the joints' layout, not the force limit, is the likely "
                                 f"cause")
            elif any(mechanism.external_wrench) and _start_peak(config, mechanism, loaded=False) <= force:
                # the external load, not the limit's unit: without it the legs hold the
                # machine within the limit (a trial's external force 1000 times too large got
                # the limit's kN note)
                notes.append(f"limits.force = {force:g}: the legs hold {peak:.4g} N at rest at "
                             f"the start, and within the limit without the external load "
                             f"(mechanism.external_force, external_moment): it is what exceeds "
                             f"the limit (forces are in N, moments in N m)")
            elif kn and peak <= 1e3 * force:
                # masses in grams hold the same 1000 times too much (a trial's 5000 "kg"
                # payload of a 5 kg optic was told only of kN)
                grams = (_compact(mechanism)
                         and _start_peak(config, mechanism, mass_scale=1e-3) <= force)
                notes.append(f"limits.force = {force:g}: forces are in N, and the legs hold "
                             f"{peak:.4g} N at rest at the start ({force:g} kN would be "
                             f"{force * 1e3:g} N" + (
                                 f"; or are the masses in grams? they are in kg, and the "
                                 f"platform and payload weigh {mechanism.platform_mass:.4g} kg"
                                 if grams else "") + ")")
    for key in ("base_joint_angle", "platform_joint_angle"):
        value = config.limits.get(key)
        if value is not None and 0 < float(value) <= CONE_LEAST_DEG:
            notes.append(f"limits.{key} = {float(value):g}: angle limits are in degrees, so "
                         f"this is a cone of {float(value):g} deg ({float(value):g} rad would "
                         f"be {np.degrees(float(value)):.3g} deg)")
    return notes


SIDEWAYS = 0.5
"""``gravity_notes`` notes a gravity whose component along the legs' mean direction is less
than this fraction of it (more than 60 degrees from the base-platform axis)."""


FLAT = 0.1
"""``gravity_notes`` says nothing when the legs' mean vector is shorter than this fraction of a
leg: the platform (nearly) in the base's plane, a singular pose, gives no base-platform axis
(a trial's such pose got a note naming an axis picked by rounding)."""


def gravity_notes(config: Config, mechanism) -> list[str]:
    """A gravity nearly in the base's plane: at the task's start the legs, on average, point
    from the base towards the platform, and gravity on a standing (or a hanging) machine lies
    along that direction; one more than 60 degrees from it is most often the default's y-up
    ``[0, -9.81, 0]`` left in the config of a z-up machine (a machine on a wall has it so, and
    keeps the note)."""
    from .kinematics import leg_vectors
    from .units import pose_to_si

    g = np.asarray(config.mechanism.gravity, dtype=float)
    legs = leg_vectors(mechanism, pose_to_si(config.task.start))
    axis = np.mean(legs, axis=0)
    gn, an = float(np.linalg.norm(g)), float(np.linalg.norm(axis))
    if gn == 0.0 or an == 0.0 or not (np.isfinite(gn) and np.isfinite(an)):
        return []
    if an < FLAT * float(np.mean(np.linalg.norm(legs, axis=-1))):
        return []        # the legs lie nearly in one plane: they point along no axis
    along = abs(float(g @ axis)) / (gn * an)
    if along >= SIDEWAYS:
        return []
    up = axis / an
    closest = int(np.argmax(np.abs(up)))
    suggest = [0.0, 0.0, 0.0]
    suggest[closest] = -round(gn, 4) * float(np.sign(up[closest]))
    angle = float(np.degrees(np.arccos(min(along, 1.0))))
    pull = "xyz"[int(np.argmax(np.abs(g)))]
    # the default's y-up gravity in a z-up machine's config is the usual slip; on a machine
    # whose own axis is y, gravity along x or z is another convention's (or a wall's)
    what = ("the default's y-up gravity" if pull == "y"
            else f"{'an' if pull == 'x' else 'a'} {pull}-up convention's gravity")
    return [f"mechanism.gravity {list(map(float, g))} m/s^2 is {angle:.0f} deg from the axis "
            f"from the base to the platform ({'xyz'[closest]} on this machine): gravity nearly "
            f"in the base's plane is most often {what} left in the config of a "
            f"{'xyz'[closest]}-up machine (a machine on a wall has it so); a machine standing "
            f"on its base has gravity = {suggest}"]


ANGLES = ("alpha", "beta", "gamma")


def angle_notes(config: Config) -> list[str]:
    """A task pose whose Euler angle differs from the pose before it by more than 180 degrees:
    angles are not wrapped, so the platform turns the long way (175 to -175 degrees is a turn
    of 350, through every pose in between; 185 is the 10-degree turn)."""
    task = config.task
    poses = [("task.start", task.start)]
    poses += ([(f"task.stages[{i}].pose", st.pose) for i, st in enumerate(task.stages)]
              if task.stages else [("task.goal", task.goal)])
    notes = []
    for (_, a), (name, b) in zip(poses, poses[1:]):
        for k, angle in enumerate(ANGLES, start=3):
            turn = float(b[k]) - float(a[k])
            if abs(turn) > 180.0:
                short = (turn + 180.0) % 360.0 - 180.0
                notes.append(f"{name}: {angle} {float(b[k]):g} deg is {abs(turn):g} deg from the "
                             f"pose before ({float(a[k]):g}): angles are not wrapped, so the "
                             f"platform turns {abs(turn):g} deg; {float(a[k]) + short:g} is the "
                             f"{abs(short):g}-degree turn")
    return notes


KNOT_CROWD = 2.0
"""``trajectory.time_bounds`` bounds every time value, the interior knots as well as the
duration; a lower bound above this many times the even knot spacing of the fastest motion
(the task's lower bound on time over the spline's intervals) crowds every motion's knots
towards its end, and is noted."""


def time_bound_notes(config: Config, min_time: float,
                     key: str = "trajectory.time_bounds") -> list[str]:
    """A note when ``trajectory.time_bounds``' lower bound is far above the knot spacing of
    the fastest possible motion (``min_time``, :attr:`hexaplan.task.TaskReport.min_time`;
    :data:`KNOT_CROWD`): it reads as a bound on the duration, and it is one on every knot.
    ``key`` names where the bounds were set (a sequence's stage may set its own)."""
    from .text import sig
    from .trajectory import make_layout

    lo, hi = config.trajectory.time_bounds
    n = make_layout(config).n_intervals
    if not lo > KNOT_CROWD * min_time / n:
        return []
    return [f"{key} = [{lo:g}, {hi:g}] bounds every time value, the {n - 1} "
            f"interior knots as well as the duration: no knot comes before {lo:g} s, so every "
            f"motion's first knot interval lasts at least {lo:g} s, "
            f"{100 * lo / min_time:.0f}% of the fastest possible motion ({sig(min_time, 4)} s), "
            "and its shape is crowded into what is left (motions slower and rougher than the "
            f"machine allows); to bound the duration only, lower it to {sig(min_time / (2 * n), 1)}"
            " or less"]


def config_notes(config: Config, mechanism=None) -> list[str]:
    """What ``check`` prints and ``plan`` repeats: the likely unit mistakes
    (:func:`unit_notes`), then settings that are valid but probably not meant
    (:func:`setting_notes`)."""
    return unit_notes(config, mechanism) + setting_notes(config) + home_notes(config, mechanism)


def _leg_range_in_metres(config: Config, mechanism) -> tuple[float, float] | None:
    """``limits.leg_length`` when it reads as a range typed in metres: every leg at home is
    outside it and within it read in metres, a thousand times larger; else None."""
    span = config.limits.get("leg_length")
    if span is None:
        return None
    lo, hi = (float(v) for v in span)
    home = mechanism.stroke_zero / 1e-3                                    # mm
    if (home > hi).all() and ((lo * 1e3 <= home) & (home <= hi * 1e3)).all():
        return lo, hi
    return None


def home_notes(config: Config, mechanism=None) -> list[str]:
    """A home pose whose leg lengths lie outside ``limits.leg_length`` (the legs' hard
    stops): the stroke is counted from a pose the machine cannot take, most likely a typo in
    ``task.home`` or the range (a start and goal inside the range passed without a word)."""
    span = config.limits.get("leg_length")
    if span is None:
        return []
    from .kinematics import leg_lengths
    from .mechanism import build_mechanism
    from .units import MM, pose_to_si

    mech = mechanism if mechanism is not None else build_mechanism(config)
    lengths = leg_lengths(mech, pose_to_si(config.task.home)) / MM
    lo, hi = (float(v) for v in span)
    outside = [i for i, v in enumerate(lengths) if not lo <= v <= hi]
    if not outside or _leg_range_in_metres(config, mech) is not None:    # limit_notes says it
        return []
    i = outside[0]
    return [f"task.home puts leg {i + 1} at {sig(lengths[i], 5)} mm, outside limits.leg_length "
            f"[{lo:g}, {hi:g}] mm: the stroke is counted from a pose the legs cannot take; "
            "check task.home and the range"]


def setting_notes(config: Config) -> list[str]:
    """Valid settings that are probably not meant: a leg clearance limit on legs without a
    diameter (``mechanism.leg_diameter`` is 0 unless given, so the clearance is then measured
    between the legs' axes), and reference solutions made for another problem (a copy of the
    paper's config with another goal: they are not compared)."""
    from .config import reference_mismatch

    notes = []
    limited = any(k == "leg_clearance" for k, _ in config.limits.optional) or any(
        k == "leg_clearance" for stage in config.task.stages for k, _ in stage.limits)
    if limited and config.mechanism.leg_diameter == 0:
        notes.append("limits.leg_clearance is measured between the legs' axes, as "
                     "mechanism.leg_diameter is 0 (its default); for the clearance between the "
                     "legs' surfaces, set it to their outer diameter in mm")
    changed = reference_mismatch(config)
    if changed and not config.is_sequence:         # a sequence is never compared with them
        sections = " and ".join(f"[{name}]" for name in changed)
        notes.append(f"the [reference] solutions ({config.reference.label}) were made for another "
                     f"problem (this config's {sections} "
                     f"{'differs' if len(changed) == 1 else 'differ'} from theirs), so the front "
                     "is not compared with them; delete reference.made_for to compare anyway, "
                     "or [reference] to drop them")
    return notes
