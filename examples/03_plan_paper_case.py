"""Plan the paper's case with a small budget and look at the three extremes of the front.

``hexaplan.optimize.run.plan`` runs the whole study on a config: the search (the paper's
immune algorithm by default), the gradient refinement of the front, and the certification
of every member (every instant within every limit). Here the budget is cut to a few generations so the example
finishes in seconds (and each refinement sub-problem gets 25 SLSQP iterations instead of
60); ``hexaplan plan`` runs the paper's full budget (180 antibodies, 500 generations). The
paper's Table III is the default config's ``[reference]``.

Run: ``python examples/03_plan_paper_case.py [GENERATIONS]``
"""

import sys

import hexaplan as hp
from hexaplan.front import choose
from hexaplan.optimize.run import plan
from hexaplan.reference import dominating_members, reference_points


def main() -> None:
    generations = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    config = hp.load_config().with_optimizer(population=40, generations=generations,
                                             refine_iterations=25)
    result = plan(config)
    F = result.evaluation.objectives_out          # time_s, energy_J, max_jerk_mm_s3
    print(f"{len(F)} certified Pareto solutions after {result.evaluations} evaluations "
          f"({result.timings['total_s']:.1f} s)")
    for name in ("min-time", "min-energy", "min-jerk"):
        t, e, j = F[choose(F, name)]
        print(f"{name:>10}: {t:8.3f} s {e:8.1f} J {j:10.4g} mm/s^3")
    table = reference_points(config)
    matched = sum(m is not None for m in dominating_members(F, table))
    print(f"{config.reference.label} solutions matched or beaten on time and jerk: "
          f"{matched}/{len(table)}")


if __name__ == "__main__":
    main()
