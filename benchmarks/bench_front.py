"""Front quality at equal search budget: the paper's AIA, AIA + refinement, NSGA-II (+ refinement).

Every variant runs :func:`hexaplan.optimize.run.plan` on the paper's task with the same
population and generations (so the search evaluates the same number of trajectories), for
several seeds, and the table gives, as medians over the seeds:

* the hypervolume of the certified front (:func:`hexaplan.optimize.pareto.hypervolume`) in the
  task's own box (:func:`hexaplan.task.hypervolume_box`: time from its lower bound to the
  largest duration, energy from 0 to twice the quasi-static work of the straight path, log10
  jerk from its floor to the jerk limit; reference point at the upper corner, unit cube = 1);
* the extremes of the front: fastest time, least energy, smallest max leg jerk;
* the front size;
* how many of the config's reference solutions (the paper's Table III) are matched or beaten
  on time and jerk by some member (:func:`hexaplan.reference.dominating_members`);
* the wall time of the whole run (search, refinement, certification).

``--free-control-points N`` sets ``trajectory.free_control_points`` (the paper's 5 by default);
``--free-control-points 5,8`` runs both and reports each.

Refinement's SLSQP sub-problems evaluate trajectories on top of the search budget; the
"search evals" column counts the search only.

Usage::

    python benchmarks/bench_front.py [--seeds 3] [--generations 500] [--population 180]
                                     [--variants aia,aia+refine,nsga2,nsga2+refine]
                                     [--workers 2] [--quick]

``--quick`` is 60 generations and 2 seeds (unless given explicitly).
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import hexaplan  # noqa: E402
from hexaplan.config import load_config  # noqa: E402
from dataclasses import replace  # noqa: E402

from hexaplan.optimize.pareto import hypervolume  # noqa: E402
from hexaplan.optimize.parallel import default_workers  # noqa: E402
from hexaplan.optimize.run import plan  # noqa: E402
from hexaplan.reference import dominating_members, reference_points  # noqa: E402

VARIANTS = {
    "aia": ("aia", False),
    "aia+refine": ("aia", True),
    "nsga2": ("nsga2", False),
    "nsga2+refine": ("nsga2", True),
}


def run_one(variant: str, seed: int, population: int, generations: int, workers: int,
            free: int = 5) -> dict:
    algorithm, refine = VARIANTS[variant]
    config = load_config().with_optimizer(algorithm=algorithm, refine=refine, seed=seed,
                                          population=population, generations=generations)
    config = replace(config, trajectory=replace(config.trajectory, free_control_points=free))
    t0 = time.perf_counter()
    result = plan(config, None, workers=workers)
    wall = time.perf_counter() - t0
    F = result.evaluation.objectives_out
    table = reference_points(config)
    matches = dominating_members(F, table) if len(F) else [None] * len(table)
    return {"variant": f"{variant}/{free}cp", "seed": seed, "evaluations": result.evaluations,
            "hv": hypervolume(F, result.box) if len(F) else 0.0, "box": result.box,
            "t_min": float(F[:, 0].min()) if len(F) else np.nan,
            "e_min": float(F[:, 1].min()) if len(F) else np.nan,
            "j_min": float(F[:, 2].min()) if len(F) else np.nan,
            "size": int(len(F)), "matched": sum(m is not None for m in matches),
            "wall": wall, "timings": result.timings}


def median(rows, key):
    return statistics.median(r[key] for r in rows)


def print_table(results: list[dict], variants: list[str], args) -> None:
    box = results[0]["box"]
    print()
    print(f"Equal search budget: population {args.population} x {args.generations} generations, "
          f"seeds {args.seed_list}, {args.workers} worker(s)")
    print("Hypervolume in the task's box: " + ", ".join(
        f"{'log10 ' if b['log'] else ''}{b['name']} [{b['lo']:.4g}, {b['hi']:.4g}]" for b in box)
        + "; reference point = upper corner, unit cube = 1")
    print("Medians over seeds. Table III: paper solutions matched or beaten on time and jerk "
          "(of 10). Refinement's own evaluations are not in 'search evals'.")
    print()
    head = (f"{'variant':<14}{'search evals':>13}{'HV':>9}{'fastest s':>11}{'least E J':>11}"
            f"{'min jerk':>11}{'size':>7}{'TabIII':>8}{'wall s':>9}")
    print(head)
    print("-" * len(head))
    for v in dict.fromkeys(r["variant"] for r in results):
        rows = [r for r in results if r["variant"] == v]
        if not rows:
            continue
        print(f"{v:<14}{int(median(rows, 'evaluations')):>13d}{median(rows, 'hv'):>9.4f}"
              f"{median(rows, 't_min'):>11.3f}{median(rows, 'e_min'):>11.1f}"
              f"{median(rows, 'j_min'):>11.4g}{median(rows, 'size'):>7g}"
              f"{median(rows, 'matched'):>8g}{median(rows, 'wall'):>9.1f}")
    print()
    print("Per run:")
    print(f"{'variant':<14}{'seed':>5}{'HV':>9}{'fastest s':>11}{'least E J':>11}{'min jerk':>11}"
          f"{'size':>7}{'TabIII':>8}{'search s':>10}{'refine s':>10}{'certify s':>11}")
    for r in results:
        t = r["timings"]
        print(f"{r['variant']:<14}{r['seed']:>5d}{r['hv']:>9.4f}{r['t_min']:>11.3f}"
              f"{r['e_min']:>11.1f}{r['j_min']:>11.4g}{r['size']:>7d}{r['matched']:>8d}"
              f"{t['search_s']:>10.1f}{t['refine_s']:>10.1f}{t['certify_s']:>11.1f}")
    print()
    print("Paper (Table III): fastest 13.229 s, least energy 534.98 J, min jerk 0.0710 mm/s^3; "
          "floors: time 9.74 s, jerk 0.0197 mm/s^3.")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=None, help="number of seeds (3; --quick 2)")
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--generations", type=int, default=None, help="500 (--quick 60)")
    parser.add_argument("--population", type=int, default=180)
    parser.add_argument("--variants", default=",".join(VARIANTS),
                        help=f"comma-separated subset of {', '.join(VARIANTS)}")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: up to 2)")
    parser.add_argument("--quick", action="store_true", help="60 generations, 2 seeds")
    parser.add_argument("--free-control-points", default="5",
                        help="comma-separated counts of free control points (5: the paper's)")
    args = parser.parse_args(argv)
    if args.seeds is None:
        args.seeds = 2 if args.quick else 3
    if args.generations is None:
        args.generations = 60 if args.quick else 500
    args.workers = args.workers or default_workers()
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant(s): {', '.join(unknown)}")
    args.seed_list = list(range(args.first_seed, args.first_seed + args.seeds))

    print(f"hexaplan {hexaplan.__version__ if hasattr(hexaplan, '__version__') else ''}; "
          f"python {platform.python_version()}; numpy {np.__version__}; {platform.machine()}, "
          f"{os.cpu_count()} cpus", flush=True)
    results = []
    t0 = time.perf_counter()
    frees = [int(v) for v in str(args.free_control_points).split(",") if v.strip()]
    for seed in args.seed_list:
        for v in variants:
            for free in frees:
                r = run_one(v, seed, args.population, args.generations, args.workers, free)
                results.append(r)
                print(f"  {r['variant']:<16} seed {seed}: HV {r['hv']:.4f}, fastest {r['t_min']:.3f} s, "
                      f"least E {r['e_min']:.1f} J, min jerk {r['j_min']:.4g} mm/s^3, "
                      f"{r['size']} members, reference {r['matched']}, {r['wall']:.1f} s",
                      flush=True)
    print_table(results, variants, args)
    print(f"total wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
