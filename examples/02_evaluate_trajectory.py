"""A trajectory is just a decision vector: encode one, check it densely, export it.

This example builds the simplest rest-to-rest motion between the paper's start and goal poses
-- the five free control points evenly spaced on the straight segment from start to goal,
evenly spaced knots -- encodes it as the optimiser's 36-value decision vector
(``hexaplan.encode``), certifies it (``hexaplan.certify.certify_x``: duration, energy under
the three definitions, largest leg jerk, and one utilisation per constraint, bounded at every
instant; a trajectory is feasible when all are at most 1), and writes its trajectory CSV with
``hexaplan.io.write_trajectory``.

Run: ``python examples/02_evaluate_trajectory.py [OUTPUT_FOLDER] [--duration SECONDS]``
(without a folder the CSV goes to a temporary folder that is removed at the end).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import hexaplan as hp
from hexaplan.certify import certify_x
from hexaplan.io import TRAJECTORY_COLUMNS, write_trajectory
from hexaplan.objectives import ENERGIES
from hexaplan.trajectory import decode, uniform_samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", help="where to write straight_line.csv "
                        "(default: a temporary folder)")
    parser.add_argument("--duration", type=float, default=30.0, help="t_f in s (30)")
    args = parser.parse_args()
    if not args.duration > 0:
        parser.error(f"--duration must be a positive number of seconds, got {args.duration:g}")

    config = hp.load_config()
    problem = hp.make_problem(config)
    layout = problem.layout                       # SI: m, rad, s

    # Free control points d_3..d_7 evenly spaced strictly between start and goal; d_0..d_2 are
    # pinned to the start and d_8..d_10 to the goal, so the motion starts and ends at rest.
    free = np.linspace(layout.start, layout.goal, layout.n_free + 2)[1:-1]
    tf = args.duration
    knots = tf * np.arange(1, layout.n_times) / layout.n_times     # t_1..t_5, evenly spaced
    x = hp.encode(layout, free, knots, tf)
    print(f"decision vector: {x.size} values ({layout.n_free} control points x 6, "
          f"{layout.n_times - 1} knots, t_f)")

    cert = certify_x(problem, x)
    ev = cert.evaluation
    duration, _, max_jerk = ev.objectives_out[0]
    print(f"duration      {duration:.3f} s")
    print("energy        " + ", ".join(f"{name} {e:.1f} J" for name, e in zip(ENERGIES, ev.energies[0])))
    print(f"max leg jerk  {max_jerk:.4f} mm/s^3")
    print("certified     " + ", ".join(f"{n} {u:.3f}" for n, u in zip(ev.names, cert.bound)))
    name, worst = cert.worst()
    print(f"{'feasible' if cert.passed else 'INFEASIBLE'}: largest utilisation {name} {worst:.3f}")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.folder) if args.folder else Path(tmp)
        spline = decode(layout, x)
        path = folder / "straight_line.csv"
        rows = write_trajectory(path, problem, spline, uniform_samples(spline, 100.0))
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        where = path if args.folder else f"{path} (temporary; pass a folder to keep it)"
        print(f"wrote {rows} samples at 100 Hz, {len(TRAJECTORY_COLUMNS)} columns -> {where}")
        col = TRAJECTORY_COLUMNS.index("len4_mm")
        print(f"leg 4 length: {table[0, col]:.2f} mm at t = 0 -> {table[-1, col]:.2f} mm at "
              f"t = {table[-1, 0]:.2f} s")


if __name__ == "__main__":
    main()
