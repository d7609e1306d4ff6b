"""The tracking controller: computed-torque feed-forward plus joint-space PD.

Every control period ``T = 1 / rate`` the controller reads each leg's length ``l_i`` and rate
``l_i'`` and commands the force

    ``u_i = tau_ff,i + kp (l_ref,i - l_i) + kd (l_ref,i' - l_i') + noise``

held until the next update (zero-order hold). ``tau_ff`` is hexaplan's inverse dynamics of
the plan (:func:`hexaplan.dynamics.inverse_dynamics`, the planned machine, not the simulated
one), taken at the middle of the hold interval so that the hold adds no half-period delay;
``l_ref`` and ``l_ref'`` are the planned leg length and rate at the sampling instant. The
``pd`` controller has no feed-forward.

Gains (the same for every leg) come from the effective leg mass of the planned machine at the
start pose,

    ``m_eff = trace(M_l) / 6``,  ``kp = m_eff (2 pi f)^2``,  ``kd = 2 zeta m_eff (2 pi f)``,

with ``M_l`` the joint-space inertia (``tau - tau_static = M_l l''`` at rest), ``f`` the
bandwidth (default 20 Hz) and ``zeta`` the damping ratio (default 1).

One gain for all legs fits the modes of ``M_l`` differently: a mode lighter than ``m_eff`` sees a
stiffer, more damped loop. Sampled every ``T`` with a zero-order hold, a PD loop on a mass
``m`` goes unstable as ``kd T / m`` nears 2 (its fast pole, ``1 - kd T / m``, leaves the unit
circle). So the default bandwidth is lowered where needed to keep
``kd T <= KD_MARGIN * lambda_min(M_l)`` (:func:`stable_bandwidth`), with ``lambda_min`` the
lightest mode anywhere along the motion (:data:`POSES` poses of the plan, both ends included):
the gains are fixed, the inertia is not, and a mode that is 3.9 kg at the start and 2.7 kg
half-way takes a loop stable at the start into oscillation half-way. A machine whose
joint-space inertia spreads widely (a light mode of a few kg beside modes of hundreds) gets a
slower but stable loop. A bandwidth the user asks for is used as given
(``Gains.stable_bandwidth`` tells how high it may go).

A loop slowed that much may be too soft to hold the load: a payload high above a small
platform, or hanging below it, softens some mode of the machine by the change of its static
leg forces with the pose (:func:`load_stiffness`), and a ``kp`` below that lets the platform
tip over however well it is damped. So the default ``kp`` is at least :data:`LOAD_MARGIN`
times the load stiffness along the motion (``kd`` kept: the damping ratio falls instead),
within half of the sampled loop's limit ``kp T < 2 kd`` (a PD loop on a mass, zero-order
hold). A slow controller rate may then not hold the load (``Gains.holds_load`` false; the
command warns and names a faster ``--rate``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..dynamics import inverse_dynamics, static_forces
from ..kinematics import pose_jacobian
from ..mechanism import Mechanism
from ..rotations import rotation_matrix

__all__ = ["Gains", "joint_space_inertia", "load_stiffness", "pd_gains", "default_bandwidth",
           "stable_bandwidth", "CONTROLLERS", "BANDWIDTH", "DAMPING", "KD_MARGIN", "LOAD_MARGIN",
           "KP_SHARE",
           "POSES"]

CONTROLLERS = ("feedforward-pd", "pd")
"""Controller names: feed-forward plus PD, or PD alone."""
BANDWIDTH = 20.0
"""Default closed-loop bandwidth ``f`` (Hz)."""
DAMPING = 1.0
"""Default damping ratio ``zeta``."""
KD_MARGIN = 1.5
"""Largest ``kd T / lambda_min(M_l)`` of the default gains: the lightest mode's fast pole stays at
``1 - kd T / m >= -0.5``, well inside the unit circle (it leaves it at 2)."""
POSES = 201
"""Poses of the plan, evenly spaced in time, at which the lightest joint-space mode is sought
(:func:`pd_gains`' ``along``)."""


@dataclass(frozen=True)
class Gains:
    """Joint-space PD gains, the same for every leg."""

    kp: float
    """Stiffness (N/m)."""
    kd: float
    """Damping (N s/m)."""
    effective_mass: float
    """``m_eff = trace(M_l) / 6`` (kg)."""
    bandwidth: float
    """``f`` (Hz)."""
    damping: float
    """``zeta``."""
    lightest_mass: float = float("nan")
    """``lambda_min(M_l)`` (kg): the lightest joint-space mode (along the motion, when the
    gains were made for one)."""
    stable_bandwidth: float = float("inf")
    """The largest ``f`` with ``kd T <= KD_MARGIN * lambda_min(M_l)`` at the control period
    (Hz; ``inf`` when no period was given)."""
    load_stiffness: float = 0.0
    """:func:`load_stiffness` (N/m) over the poses the gains were made for: ``kp`` must exceed
    it for the loop to hold the load."""

    @property
    def bandwidth_kp(self) -> float:
        """``m_eff (2 pi f)^2`` (N/m): the ``kp`` of the bandwidth alone."""
        return self.effective_mass * (2.0 * np.pi * self.bandwidth) ** 2

    @property
    def raised_for_load(self) -> bool:
        """True when ``kp`` was raised above :attr:`bandwidth_kp` to hold the load
        (:data:`LOAD_MARGIN`)."""
        return self.kp > self.bandwidth_kp * (1 + 1e-9)

    @property
    def holds_load(self) -> bool:
        """False when ``kp`` is at most the :attr:`load_stiffness`: the load tips the
        platform over (a bandwidth given by hand, or a controller rate too slow for the
        stiffness the load needs)."""
        return self.kp > self.load_stiffness

    @property
    def stable(self) -> bool:
        """False when the bandwidth is above :attr:`stable_bandwidth` (the loop on the lightest
        mode is then near or past instability)."""
        return self.bandwidth <= self.stable_bandwidth * (1 + 1e-9)

    def to_dict(self) -> dict:
        """Interface units: N/mm and N s/mm would hide the SI formula, so SI is kept."""
        return {"kp_N_per_m": self.kp, "kd_N_s_per_m": self.kd,
                "effective_mass_kg": self.effective_mass, "bandwidth_Hz": self.bandwidth,
                "damping_ratio": self.damping, "lightest_mode_kg": self.lightest_mass,
                "stable_bandwidth_Hz": (self.stable_bandwidth
                                        if np.isfinite(self.stable_bandwidth) else None),
                "load_stiffness_N_per_m": self.load_stiffness,
                "formula": "m_eff = trace(M_l)/6 at the start pose (M_l: joint-space inertia, "
                           "tau - tau_static = M_l l'' at rest); kp = m_eff (2 pi f)^2; "
                           "kd = 2 zeta m_eff (2 pi f); the default f is lowered to keep "
                           f"kd T <= {KD_MARGIN} lambda_min(M_l) (T: control period; "
                           "lambda_min: the lightest mode along the motion), and the default "
                           f"kp is at least {LOAD_MARGIN:g} times the load stiffness (the "
                           "largest -lambda_min of sym(d tau_static / d l) along the motion)"}


def joint_space_inertia(mech: Mechanism, poses) -> np.ndarray:
    """Joint-space inertia ``M_l (..., 6, 6)`` (kg) at rest at ``poses (..., 6)`` (SI).

    At zero velocity ``l'' = (dl/dP) P''``, so column ``j`` is the inverse-dynamics force of
    the pose acceleration ``P'' = (dl/dP)^-1 e_j`` minus the static force. ``M_l`` is a
    property of the machine, not of how its orientation is written: the angles are first
    rewritten in a convention that is regular at each pose (``"xyz"``, or ``"yzx"`` where the
    former's middle angle is nearer 90 degrees), since ``dl/dP`` has no inverse where the
    config's own convention is singular (``"ZXZ"`` with its middle angle at 0).
    """
    poses = np.asarray(poses, dtype=float)
    flat = poses.reshape(-1, 6)
    out = np.empty((len(flat), 6, 6))
    for euler, rows, regular in _regular_angles(flat, mech.euler):
        if len(rows):
            out[rows] = _inertia(dataclasses.replace(mech, euler=euler), regular)
    return out.reshape(poses.shape[:-1] + (6, 6))


def _regular_angles(poses: np.ndarray, euler: str):
    """``(convention, rows, poses)``: the poses ``(n, 6)`` with their angles rewritten in
    ``"xyz"`` where its middle angle is within 60 degrees of 0, else in ``"yzx"`` (whose middle
    angle is then small: the two are not singular together)."""
    import warnings

    from scipy.spatial.transform import Rotation

    rot = Rotation.from_matrix(rotation_matrix(poses[:, 3:], euler))
    out = []
    rest = np.arange(len(poses))
    for i, seq in enumerate(("xyz", "yzx")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            angles = rot[rest].as_euler(seq) if len(rest) else np.zeros((0, 3))
        ok = np.abs(angles[:, 1]) <= np.radians(60.0) if i == 0 else np.ones(len(rest), bool)
        if seq == euler:                     # already in it: the config's angles as they are
            angles = poses[rest, 3:]
        out.append((seq, rest[ok], np.concatenate([poses[rest[ok], :3], angles[ok]], axis=1)))
        rest = rest[~ok]
    return out


def _inertia(mech: Mechanism, poses: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(pose_jacobian(mech, poses))                 # (..., 6 pose, 6 legs)
    derivs = np.zeros(poses.shape[:-1] + (6, 3, 6))
    derivs[..., 0, :] = poses[..., None, :]
    derivs[..., 2, :] = np.swapaxes(inv, -1, -2)                    # [..., j] = column j
    tau = inverse_dynamics(mech, derivs)                            # (..., j, i)
    return np.swapaxes(tau, -1, -2) - static_forces(mech, poses)[..., :, None]


def load_stiffness(mech: Mechanism, poses) -> float:
    """The stiffness (N/m) the machine's static load takes from a position loop on its legs,
    over ``poses (n, 6)`` (SI): the largest ``-lambda_min`` of the symmetric part of
    ``S = d tau_static / d l``, 0 where the load stiffens every mode.

    Legs held at their lengths by a stiffness ``kp`` push back on a small change ``dl`` of
    the pose with ``-kp dl``, while holding the load at the changed pose takes
    ``tau_static + S dl``: the loop keeps the pose only where ``kp I + S`` is positive
    definite. A load high above a small platform, or a hanging one, makes ``S`` negative in
    some mode (the platform tips over as an inverted pendulum does), however well the loop
    is damped. ``S`` is taken by central differences along ``dP = (dl/dP)^-1 dl``, the
    angles rewritten in a convention regular at each pose (as :func:`joint_space_inertia`)."""
    flat = np.atleast_2d(np.asarray(poses, dtype=float)).reshape(-1, 6)
    worst = 0.0
    for euler, rows, regular in _regular_angles(flat, mech.euler):
        if not len(rows):
            continue
        m = dataclasses.replace(mech, euler=euler)
        with np.errstate(all="ignore"):
            steps = np.swapaxes(np.linalg.inv(pose_jacobian(m, regular)), -1, -2)  # [n, j] = dP
            up = static_forces(m, regular[:, None, :] + LOAD_STEP * steps)        # [n, j, i]
            down = static_forces(m, regular[:, None, :] - LOAD_STEP * steps)
            stiff = np.swapaxes(up - down, -1, -2) / (2.0 * LOAD_STEP)            # d tau_i / d l_j
            sym = 0.5 * (stiff + np.swapaxes(stiff, -1, -2))
        sym = sym[np.isfinite(sym).all(axis=(-1, -2))]
        if len(sym):
            worst = max(worst, float(-np.linalg.eigvalsh(sym).min()))
    return worst


LOAD_STEP = 1e-6
"""Leg-length step (m) of :func:`load_stiffness`' central differences."""
LOAD_MARGIN = 4.0
"""The default gains' ``kp`` is at least this many times the :func:`load_stiffness` (the load
takes at most a quarter of the loop's stiffness), where the sampled loop allows it."""
KP_SHARE = 0.5
"""A ``kp`` raised for the load stays within this share of the sampled loop's limit
``kp T < 2 kd`` (a PD loop on a mass, zero-order hold: its poles leave the unit circle
there)."""


def default_bandwidth(rate: float) -> float:
    """The default bandwidth at a controller ``rate`` (Hz), before the stability rule:
    ``min(BANDWIDTH, rate / 50)``."""
    return min(BANDWIDTH, rate / 50.0)


def stable_bandwidth(inertia: np.ndarray, period: float, damping: float = DAMPING,
                     lightest: float | None = None) -> float:
    """The largest bandwidth ``f`` (Hz) whose gains keep ``kd T <= KD_MARGIN lambda_min`` for
    the joint-space inertia ``inertia (6, 6)`` (which sets ``m_eff``) and control period ``T``
    (s); ``lightest``: ``lambda_min`` when it is not ``inertia``'s own (the lightest mode
    along a motion)."""
    own, m_eff = _masses(inertia)
    lightest = own if lightest is None else lightest
    if not (lightest > 0 and m_eff > 0):           # not a mass matrix: nothing to judge by
        return float("inf")
    return KD_MARGIN * lightest / (2.0 * damping * m_eff * period * 2.0 * np.pi)


def _masses(inertia: np.ndarray) -> tuple[float, float]:
    """``(lambda_min, trace / 6)`` of a joint-space inertia (its symmetric part)."""
    inertia = np.asarray(inertia, dtype=float)
    lightest = float(np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min())
    return lightest, float(np.trace(inertia)) / 6.0


def lightest_mode(mech: Mechanism, poses) -> float:
    """The lightest joint-space mode (kg) over ``poses (n, 6)`` (SI), judged on the poses that
    have a mass matrix (a singular pose has none); NaN when none has."""
    inertia = joint_space_inertia(mech, np.atleast_2d(np.asarray(poses, dtype=float)))
    sym = 0.5 * (inertia + np.swapaxes(inertia, -1, -2))
    sym = sym[np.isfinite(sym).all(axis=(-1, -2))]
    if not len(sym):
        return float("nan")
    return float(np.linalg.eigvalsh(sym).min())


def pd_gains(mech: Mechanism, pose, bandwidth: float = BANDWIDTH, damping: float = DAMPING,
             period: float | None = None, stable: bool = False, along=None) -> Gains:
    """The PD gains of the module docstring at ``pose (6,)`` (SI). With the control ``period``
    (s), :attr:`Gains.stable_bandwidth` is computed, and ``stable=True`` lowers ``bandwidth``
    to it where it is higher (the default gains of :func:`hexaplan.sim.simulate`). ``along
    (n, 6)``: the poses of the motion the gains are for; the stability rule then takes the
    lightest mode over them and ``pose``. ``stable=True`` also raises ``kp`` to
    :data:`LOAD_MARGIN` times the :func:`load_stiffness` over them where it is lower (``kd``
    kept)."""
    inertia = joint_space_inertia(mech, pose)
    lightest, m_eff = _masses(inertia)
    if along is not None and len(along):
        on_path = lightest_mode(mech, along)
        if np.isfinite(on_path):
            lightest = min(lightest, on_path)
    f_max = (stable_bandwidth(inertia, period, damping, lightest) if period
             else float("inf"))
    if stable:
        bandwidth = min(bandwidth, f_max)
    omega = 2.0 * np.pi * bandwidth
    poses = np.atleast_2d(np.asarray(pose, dtype=float))
    if along is not None and len(along):
        poses = np.concatenate([poses, np.atleast_2d(np.asarray(along, dtype=float))])
    k_load = load_stiffness(mech, poses)
    kp = m_eff * omega ** 2
    kd = 2.0 * damping * m_eff * omega
    if stable and LOAD_MARGIN * k_load > kp:
        # the same damping: kd is what the sampled loop's stability allows; and kp within
        # half of that loop's own limit, kp T < 2 kd (a slow rate cannot hold every load:
        # Gains.holds_load then says so)
        kp = LOAD_MARGIN * k_load if not period else max(kp, min(LOAD_MARGIN * k_load,
                                                                 KP_SHARE * 2.0 * kd / period))
    return Gains(kp=kp, kd=kd,
                 effective_mass=m_eff, bandwidth=float(bandwidth), damping=float(damping),
                 lightest_mass=lightest, stable_bandwidth=float(f_max),
                 load_stiffness=float(k_load))
