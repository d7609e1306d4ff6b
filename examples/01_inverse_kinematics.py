"""Inverse kinematics is one closed-form line per leg; forward kinematics inverts it numerically.

At the paper's start and goal poses this example computes the six leg lengths
(``l_i = |p + R B_i - A_i|``), the Jacobian that maps the platform twist to leg rates (and its
pose-coordinate form, checked against a finite difference), and then recovers the goal pose
from the goal's leg lengths alone by forward kinematics (Newton's method), closing the round
trip. Interfaces speak mm and degrees; the library works in SI, so every value is converted
at the edges with ``pose_to_si`` / ``pose_from_si``.

Run: ``python examples/01_inverse_kinematics.py``
"""

import numpy as np

import hexaplan as hp
from hexaplan.units import MM

np.set_printoptions(precision=4, suppress=True, linewidth=110)

config = hp.load_config()                       # the paper's machine and task
mech = hp.build_mechanism(config)
start = hp.pose_to_si(config.task.start)        # (x, y, z, alpha, beta, gamma) in m, rad
goal = hp.pose_to_si(config.task.goal)

# --- inverse kinematics -------------------------------------------------------------------
l_start = hp.leg_lengths(mech, start)
l_goal = hp.leg_lengths(mech, goal)
print("Inverse kinematics (leg lengths, mm)")
print(f"{'leg':>4} {'start':>10} {'goal':>10} {'change':>9}")
for i in range(6):
    print(f"{i + 1:>4} {l_start[i] / MM:>10.2f} {l_goal[i] / MM:>10.2f} "
          f"{(l_goal[i] - l_start[i]) / MM:>+9.2f}")

# --- Jacobian -----------------------------------------------------------------------------
# J maps the twist (v, w) -- origin velocity and angular velocity in {S} -- to leg rates l'.
J = hp.jacobian(mech, goal)
sv = np.linalg.svd(J, compute_uv=False)
print()
print("Jacobian at the goal, rows [s_i^T, ((R B_i) x s_i)^T]:")
print(J)
print(f"condition number of this SI Jacobian {sv[0] / sv[-1]:.2f} (far from singular; "
      "limits.condition_number applies to the scaled one of hexaplan check, twist at the "
      "joints' centroid and angular rows over the characteristic length)")

# Its pose-coordinate form dl/dP agrees with a central finite difference of the IK.
dP = hp.pose_jacobian(mech, goal)
h = 1e-6
fd = np.stack([(hp.leg_lengths(mech, goal + h * e) - hp.leg_lengths(mech, goal - h * e)) / (2 * h)
               for e in np.eye(6)], axis=1)
print(f"dl/dP vs finite difference: max |difference| = {np.abs(dP - fd).max():.1e}")

# --- forward kinematics round trip --------------------------------------------------------
fk = hp.forward_kinematics(mech, l_goal, guess=start)
pose_mm_deg = hp.pose_from_si(fk.pose)
print()
print("Forward kinematics from the goal's leg lengths (start pose as the first guess):")
print("recovered pose (mm, deg):", np.round(pose_mm_deg, 4).tolist())
print("configured goal (mm, deg):", list(config.task.goal))
print(f"converged: {bool(fk.converged)} in {fk.iterations} Newton iterations; "
      f"leg-length residual {float(fk.residual):.1e} m; "
      f"pose error {np.abs(pose_mm_deg - np.array(config.task.goal)).max():.1e} (mm / deg)")
assert fk.converged and np.allclose(pose_mm_deg, config.task.goal, atol=1e-6)
print("round trip OK")
