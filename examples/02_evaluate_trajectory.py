"""A trajectory is just a decision vector: encode one, check it densely, export it.

This example builds the simplest rest-to-rest motion between the paper's start and goal poses
-- the five free control points evenly spaced on the straight segment from start to goal,
evenly spaced knots -- encodes it as the optimiser's 36-value decision vector
(``hexaplan.encode``), scores it on a dense 1 kHz grid (``Problem.evaluate_dense``: duration,
energy under the three definitions, largest leg jerk, and the five utilisations, where a
trajectory is feasible when all are at most 1), and writes its trajectory CSV with
``hexaplan.io.trajectory_table`` + ``write_csv``.

Run: ``python examples/02_evaluate_trajectory.py [OUTPUT_FOLDER] [--duration SECONDS]``
(without a folder the CSV goes to a temporary folder that is removed at the end).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import hexaplan as hp
from hexaplan.io import TRAJECTORY_COLUMNS, trajectory_table, write_csv
from hexaplan.problem import ENERGIES, UTILISATIONS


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

    ev = problem.evaluate_dense(x, rate=1000.0)
    duration, _, max_jerk = ev.objectives_out[0]
    print(f"duration      {duration:.3f} s")
    print("energy        " + ", ".join(f"{name} {e:.1f} J" for name, e in zip(ENERGIES, ev.energies[0])))
    print(f"max leg jerk  {max_jerk:.4f} mm/s^3")
    print("utilisation   " + ", ".join(f"{n} {u:.3f}" for n, u in zip(UTILISATIONS, ev.utilisation[0])))
    verdict = "feasible" if ev.feasible[0] else "INFEASIBLE"
    print(f"{verdict}: binding limit {ev.binding()[0]}")

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.folder) if args.folder else Path(tmp)
        table, _ = trajectory_table(problem, x, rate=100.0)
        path = write_csv(folder / "straight_line.csv", TRAJECTORY_COLUMNS, table, fmt="%.9g")
        lines = path.read_text().splitlines()
        where = path if args.folder else f"{path} (temporary; pass a folder to keep it)"
        print(f"wrote {len(lines) - 1} samples at 100 Hz, {len(TRAJECTORY_COLUMNS)} columns -> {where}")
        col = TRAJECTORY_COLUMNS.index("len4_mm")
        print(f"leg 4 length: {table[0, col]:.2f} mm at t = 0 -> {table[-1, col]:.2f} mm at "
              f"t = {table[-1, 0]:.2f} s")


if __name__ == "__main__":
    main()
