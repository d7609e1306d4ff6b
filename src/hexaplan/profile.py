"""A sampled motion: everything along a batch of splines at their sample times.

:func:`sample_profile` evaluates the splines (pose and three derivatives), asks the machine for
the actuator motion and forces, and keeps what the objectives and the constraints read, in
the batch-first layout ``(n motions, s samples, ...)``. Work proceeds in blocks of samples so
that the temporaries stay in cache; :func:`profile_blocks` yields the same record block by
block in time for motions too long to hold at once (a 40,000 s motion at 1 kHz).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Iterator

import numpy as np

from .machine import MechanismModel
from .trajectory import Samples, Spline, evaluate_t

__all__ = ["Profile", "sample_profile", "profile_blocks", "compiled", "BLOCK"]

BLOCK = 8192
"""Samples evaluated together (about a megabyte of temporaries per array)."""


@dataclass(frozen=True)
class Profile:
    """Everything along a batch of sampled motions: ``n`` motions, ``s`` samples each (SI)."""

    samples: Samples
    pose: np.ndarray
    """(n, s, 4, 6) pose and its first three time derivatives."""
    lengths: np.ndarray
    """(n, s, 4, 6) leg length, velocity, acceleration and jerk."""
    force: np.ndarray
    """(n, s, 6) actuator forces (N, positive extending; ``inf`` where singular)."""
    legs: np.ndarray
    """(n, s, 6, 3) leg vectors ``L_i = p + R B_i - A_i`` (m)."""
    rotation: np.ndarray
    """(n, s, 3, 3) platform orientation ``R``."""
    cache: dict = field(default_factory=dict, compare=False, repr=False)
    """Derived quantities computed once per profile (see :meth:`cached`)."""
    compiled: bool = field(default=True, compare=False, repr=False)
    """Whether the compiled kernels may compute the derived quantities (:func:`compiled`);
    False for the few static poses of a check (:func:`hexaplan.task.static_profile`)."""

    def cached(self, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()``, remembered under ``key`` for this profile (several constraints and
        their bounds read the same derived quantity, such as the pair distances)."""
        if key not in self.cache:
            self.cache[key] = compute()
        return self.cache[key]

    def take(self, idx: np.ndarray) -> "Profile":
        """The samples ``idx`` (along the sample axis) of every motion; each array is copied
        when first read (the costly pose-only constraints read only three of them)."""
        return _Taken(self, idx)

    def with_weights(self, weights: np.ndarray) -> "Profile":
        """The same profile with other quadrature weights ``(n, s)``."""
        s = self.samples
        return Profile(samples=Samples(t=s.t, span=s.span, weights=weights, valid=s.valid),
                       pose=self.pose, lengths=self.lengths, force=self.force, legs=self.legs,
                       rotation=self.rotation, cache=self.cache, compiled=self.compiled)

    @property
    def power(self) -> np.ndarray:
        """(n, s, 6) actuator power ``tau_i l_i'`` (W)."""
        return self.force * self.lengths[..., 1, :]

    @property
    def t(self) -> np.ndarray:
        return self.samples.t


def compiled(prof: Profile) -> bool:
    """Whether the compiled kernels compute the derived quantities of ``prof`` (joint angles,
    conditioning, leg distances): when they are on (:func:`hexaplan.kernels.enabled`) and the
    profile allows it. Both paths compute the same values (``tests/test_kernels.py``)."""
    if not prof.compiled:
        return False
    from . import kernels

    return kernels.enabled()


def _taken(name: str) -> cached_property:
    def get(self):
        return getattr(self._whole, name)[:, self._idx]
    return cached_property(get)


class _Taken(Profile):
    """:meth:`Profile.take` of a profile: the same fields, each taken from the whole profile
    on first use."""

    def __init__(self, whole: Profile, idx: np.ndarray):
        object.__setattr__(self, "_whole", whole)
        object.__setattr__(self, "_idx", idx)
        object.__setattr__(self, "cache", {})
        object.__setattr__(self, "compiled", whole.compiled)

    @cached_property
    def samples(self) -> Samples:
        s, idx = self._whole.samples, self._idx
        return Samples(t=s.t[:, idx], span=s.span[:, idx], weights=s.weights[:, idx],
                       valid=s.valid[:, idx])

    pose = _taken("pose")
    lengths = _taken("lengths")
    force = _taken("force")
    legs = _taken("legs")
    rotation = _taken("rotation")


def sample_profile(machine: MechanismModel, spline: Spline, samples: Samples,
                   block: int = BLOCK) -> Profile:
    """Sample the splines and compute the actuator motion and forces at every sample (the
    machine's compiled ``sample`` when it has one, else block by block in numpy)."""
    fast = getattr(machine, "sample", None)
    if fast is not None:
        arrays = fast(spline, samples.t, samples.span)
        if arrays is not None:
            pose, lengths, force, legs, rotation = arrays
            return Profile(samples=samples, pose=pose, lengths=lengths, force=force, legs=legs,
                           rotation=rotation)
    n, s = samples.t.shape
    step = max(1, block // max(n, 1))
    n_act = len(machine.home_lengths)
    lengths = np.empty((n, s, 4, n_act))
    force = np.empty((n, s, n_act))
    pose = np.empty((n, s, 4, 6))
    legs = np.empty((n, s, n_act, 3))
    rotation = np.empty((n, s, 3, 3))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for a in range(0, s, step):
            b = min(s, a + step)
            m = b - a
            p = evaluate_t(spline, samples.t[:, a:b], samples.span[:, a:b], order=3)  # (6, 4, n*m)
            motion = machine.actuator_motion(p)
            f = machine.actuator_forces(motion)                                    # (6, n*m)
            pose[:, a:b] = p.transpose(2, 1, 0).reshape(n, m, 4, 6)
            lengths[:, a:b] = np.moveaxis(motion.lengths, -1, 0).reshape(n, m, 4, n_act)
            force[:, a:b] = f.T.reshape(n, m, n_act)
            legs[:, a:b] = np.transpose(motion.legs[:, :, 0], (2, 1, 0)).reshape(n, m, n_act, 3)
            rotation[:, a:b] = np.transpose(motion.rotation[:, :, 0], (2, 0, 1)).reshape(n, m, 3, 3)
    return Profile(samples=samples, pose=pose, lengths=lengths, force=force, legs=legs,
                   rotation=rotation)


def profile_blocks(machine: MechanismModel, spline: Spline, samples: Samples,
                   block: int = 65536) -> Iterator[tuple[slice, Profile]]:
    """The profile of one spline, ``block`` samples at a time: ``(slice, Profile)`` pairs.

    Consecutive blocks overlap by one sample (each starts where the last ended), so that
    anything computed between two samples sees every pair once.
    """
    s = samples.t.shape[1]
    a = 0
    while True:
        b = min(s, a + block)
        part = Samples(t=samples.t[:, a:b], span=samples.span[:, a:b],
                       weights=samples.weights[:, a:b], valid=samples.valid[:, a:b])
        yield slice(a, b), sample_profile(machine, spline, part)
        if b >= s:
            return
        a = b - 1
