"""How long one population evaluation takes, stage by stage, on one thread.

Times, as medians over ``--repeats`` runs after one warm-up run, the evaluation of a population
of seeded random decision vectors drawn uniformly inside the task's bounds
(``problem.layout.lower`` / ``upper``), sampled the way the optimiser samples them
(``config.trajectory.samples_per_interval`` samples in each knot interval,
:func:`hexaplan.trajectory.interval_samples`):

(a) spline sampling only: decode, sample times, pose and three derivatives
    (:func:`hexaplan.trajectory.evaluate`);
(b) kinematics: (a) plus leg length, velocity, acceleration and jerk
    (:func:`hexaplan.kinematics.leg_motion`);
(c) everything the optimiser sees: (b) plus inverse dynamics, energy, objectives and
    utilisations (:meth:`hexaplan.problem.Problem.evaluate`);
(d) the dense 1 kHz re-check of one trajectory (:meth:`hexaplan.problem.Problem.evaluate_dense`).

Usage::

    python benchmarks/bench_evaluate.py [--population 180] [--repeats 20] [--seed 0]
"""

from __future__ import annotations

import os

# Pin every BLAS / OpenMP pool to one thread BEFORE numpy is imported.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
for _name in _THREAD_VARS:
    os.environ[_name] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import hexaplan  # noqa: E402
from hexaplan.config import load_config  # noqa: E402
from hexaplan.kinematics import leg_motion  # noqa: E402
from hexaplan.problem import make_problem  # noqa: E402
from hexaplan.trajectory import decode, evaluate, interval_samples  # noqa: E402

try:  # optional: also limit pools that ignore the environment variables
    from threadpoolctl import threadpool_limits  # type: ignore
except ImportError:  # pragma: no cover - threadpoolctl is optional
    threadpool_limits = None

GENERATIONS = 500
DENSE_RATE = 1000.0


def _median_ms(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in milliseconds, after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=_positive_int, default=180,
                        help="decision vectors per population (180, the paper's)")
    parser.add_argument("--repeats", type=_positive_int, default=20,
                        help="timed repeats after one warm-up (20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random population (0)")
    args = parser.parse_args(argv)

    config = load_config()
    problem = make_problem(config)
    layout, mech = problem.layout, problem.mechanism
    per_interval = config.trajectory.samples_per_interval
    rng = np.random.default_rng(args.seed)
    X = rng.uniform(layout.lower, layout.upper, size=(args.population, layout.n_var))

    def spline_only():
        spline = decode(layout, X)
        samples = interval_samples(spline, per_interval)
        return evaluate(spline, samples.t, samples.span, order=3)

    def kinematics():
        return leg_motion(mech, spline_only())

    def full():
        return problem.evaluate(X)

    def full_numpy():
        os.environ["HEXAPLAN_NO_NUMBA"] = "1"
        try:
            return problem.evaluate(X)
        finally:
            os.environ.pop("HEXAPLAN_NO_NUMBA", None)

    def dense():
        return problem.evaluate_dense(X[0], rate=DENSE_RATE)

    def certification():
        from hexaplan.certify import certify_x

        return certify_x(problem, X[0])

    n_coarse = interval_samples(decode(layout, X), per_interval).t.size
    dense_samples = max(int(np.ceil(float(decode(layout, X[0]).duration[0]) * DENSE_RATE - 1e-9)) + 1,
                        2000)

    pools = "=".join(_THREAD_VARS[:3]) + "=1 set before importing numpy"
    if threadpool_limits is not None:
        limiter = threadpool_limits(limits=1)
        pools += ", and threadpoolctl limits=1"
    else:
        limiter = None
        pools += "; threadpoolctl not installed"

    rows = []
    try:
        for label, fn, n_traj, n_samples, per_gen in (
            ("(a) spline sampling", spline_only, args.population, n_coarse, True),
            ("(b) + kinematics (numpy)", kinematics, args.population, n_coarse, True),
            ("(c) whole evaluation", full, args.population, n_coarse, True),
            ("(c') the same, numpy path", full_numpy, args.population, n_coarse, True),
            ("(d) 1 kHz sampling, 1 traj.", dense, 1, dense_samples, False),
            ("(e) certification, 1 traj.", certification, 1, dense_samples, False),
        ):
            ms = _median_ms(fn, args.repeats)
            rows.append((label, ms, n_traj, n_samples, per_gen))
    finally:
        if limiter is not None:
            limiter.unregister()

    print(f"hexaplan {hexaplan.__version__} | numpy {np.__version__} | Python "
          f"{platform.python_version()} | {platform.machine()}")
    print(f"threads: pinned to 1 thread ({pools})")
    print(f"population {args.population} random in-bounds decision vectors (seed {args.seed}), "
          f"{layout.n_intervals} knot intervals x {per_interval} samples = "
          f"{n_coarse // args.population} samples per trajectory; "
          f"median of {args.repeats} repeats after a warm-up")
    print(f"dense check: trajectory 0, t_f = {float(decode(layout, X[0]).duration[0]):.2f} s, "
          f"{dense_samples} samples at {DENSE_RATE:g} Hz")
    print()
    head = (f"{'stage':<28}{'ms / call':>11}{'us / traj':>12}{'samples/s':>12}"
            f"{f'{GENERATIONS} gens':>11}")
    print(head)
    print("-" * len(head))
    for label, ms, n_traj, n_samples, per_gen in rows:
        us_traj = 1e3 * ms / n_traj
        rate = n_samples / (ms * 1e-3)
        gens = f"{GENERATIONS * ms * 1e-3:>9.1f} s" if per_gen else f"{'-':>11}"
        print(f"{label:<28}{ms:>11.2f}{us_traj:>12.1f}{rate:>12.3g}{gens}")
    print()
    print(f"'{GENERATIONS} gens' = {GENERATIONS} x one population evaluation (the evaluation "
          "cost alone, without the optimiser's own work). (c) is what the search calls: the "
          "compiled sampled motion (hexaplan.kernels) and every constraint of the default "
          f"config ({', '.join(problem.names)}); (c') the same with HEXAPLAN_NO_NUMBA=1.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
