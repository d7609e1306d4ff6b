"""The millimetre/degree edge of the model: kinematics and statics in interface units.

The model's functions (:mod:`hexaplan.kinematics`, :mod:`hexaplan.dynamics`) speak SI and take
a :class:`~hexaplan.mechanism.Mechanism`; these take a config (or a shipped name or file) and
poses in mm and degrees, and return mm, degrees and N, batched over leading dimensions (a
pose or a set of leg lengths that is not six finite numbers raises ValueError)::

    >>> import hexaplan.mm as hm
    >>> hm.leg_lengths("pap", [0, 1005.07, 0, 0, 0, 0]).round(2)
    array([1312.99, 1312.9 , 1312.9 , 1312.99, 1312.73, 1312.73])
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .config import Config, load_config
from .units import MM, pose_from_si, pose_to_si

__all__ = ["leg_lengths", "static_forces", "forward_kinematics", "stroke"]


@lru_cache(maxsize=16)
def _mechanism_of_name(name):
    from .mechanism import build_mechanism

    return build_mechanism(load_config(name))


def _mechanism(config):
    from .mechanism import build_mechanism

    if isinstance(config, Config):
        return build_mechanism(config)
    return _mechanism_of_name(None if config is None else str(config))


def _six(values, what: str) -> np.ndarray:
    """``values`` as a float array of shape ``(..., 6)`` of finite numbers, else ValueError
    naming ``what`` (a pose of five numbers raised numpy's broadcasting error, a NaN gave NaN)."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numbers, shape (..., 6)") from None
    if arr.ndim == 0 or arr.shape[-1] != 6:
        meaning = ("six lengths in mm per pose" if what == "leg lengths"
                   else "x, y, z in mm, alpha, beta, gamma in deg")
        raise ValueError(f"{what} must have shape (..., 6) ({meaning}), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{what} must be finite numbers (NaN or infinity given)")
    return arr


def leg_lengths(config: Config | str | None, poses) -> np.ndarray:
    """Leg lengths ``(..., 6)`` (mm) at poses ``(..., 6)`` (mm, deg)."""
    from .kinematics import leg_lengths as ik

    return ik(_mechanism(config), pose_to_si(_six(poses, "poses"))) / MM


def stroke(config: Config | str | None, poses) -> np.ndarray:
    """Stroke ``l_i - l_i(home)`` ``(..., 6)`` (mm) at poses ``(..., 6)`` (mm, deg)."""
    mech = _mechanism(config)
    from .kinematics import leg_lengths as ik

    return (ik(mech, pose_to_si(_six(poses, "poses"))) - mech.stroke_zero) / MM


def static_forces(config: Config | str | None, poses) -> np.ndarray:
    """Actuator forces ``(..., 6)`` (N, positive extending) holding the platform still at
    poses ``(..., 6)`` (mm, deg)."""
    from .dynamics import static_forces as statics

    return statics(_mechanism(config), pose_to_si(_six(poses, "poses")))


def forward_kinematics(config: Config | str | None, lengths_mm, guess=None) -> np.ndarray:
    """The pose ``(..., 6)`` (mm, deg) with leg lengths ``(..., 6)`` (mm), by Newton's method
    from ``guess`` (mm, deg; default the config's home pose). Raises ValueError where it does
    not converge."""
    from .kinematics import forward_kinematics as fk

    mech = _mechanism(config)
    lengths = _six(lengths_mm, "leg lengths") * MM
    if not np.all(lengths > 0.0):
        raise ValueError(f"leg lengths must be positive (mm), got {lengths[lengths <= 0.0][0] / MM:g}")
    start = mech.home if guess is None else pose_to_si(_six(guess, "guess"))
    result = fk(mech, lengths, np.broadcast_to(start, lengths.shape[:-1] + (6,)))
    if not np.all(result.converged):
        worst = np.max(result.residual) if np.isfinite(result.residual).all() else np.inf
        raise ValueError("forward kinematics did not converge " + (
            f"(largest residual {worst / MM:.3g} mm)" if np.isfinite(worst) else
            "(the iteration left the machine's poses: are these lengths reachable, in mm, "
            "and the guess near the pose?)"))
    from .task import assembly_crossing

    crossing = assembly_crossing(mech, result.pose.reshape(-1, 6), mech.home)
    if crossing is not None:
        # the same leg lengths, but a mirror image the machine cannot reach from home
        _, what, i, plane = crossing
        raise ValueError(f"forward kinematics found a pose in another assembly mode than the "
                         f"home pose ({what} {i + 1} on the other side of {plane}); give a "
                         "guess near the pose you expect")
    return pose_from_si(result.pose)
