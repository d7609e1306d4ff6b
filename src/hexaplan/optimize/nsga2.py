"""NSGA-II from pymoo on the same problem and budget, for comparison with the paper's AIA.

pymoo's NSGA-II (Deb et al. 2002, with its default SBX crossover and polynomial mutation on
the real-coded decision vector) runs through its ask/tell interface, so hexaplan keeps the
loop, the progress bar and the checkpoints. The objectives it sees are the search objectives
``(t_f, E, log10 jerk)`` and the constraints ``G = utilisation - 1``.
"""

from __future__ import annotations

import numpy as np

from ..problem import Evaluation, Problem
from .pareto import search_objectives

__all__ = ["NSGA2Stepper"]


class NSGA2Stepper:
    """pymoo NSGA-II as a stepper with the interface of :class:`ImmuneAlgorithm`."""

    name = "nsga2"

    def __init__(self, problem: Problem, population: int, rng: np.random.Generator, evaluate=None):
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.problem import Problem as PymooProblem

        lay = problem.layout
        self.problem = problem
        self._evaluate = evaluate or problem.evaluate
        self.rng = rng
        self.generation = 0
        self.evaluations = 0
        self._pproblem = PymooProblem(n_var=lay.n_var, n_obj=3, n_ieq_constr=5,
                                      xl=np.array(lay.lower), xu=np.array(lay.upper))
        self.algorithm = NSGA2(pop_size=population, eliminate_duplicates=True)
        self._archive: tuple[np.ndarray, Evaluation] | None = None

    def _tell(self, pop) -> None:
        X = pop.get("X")
        ev = self._evaluate(X)
        self.evaluations += len(X)
        pop.set("F", search_objectives(ev.F), "G", ev.G)
        # keep the true objectives beside pymoo's population
        for ind, f, u, e in zip(pop, ev.F, ev.utilisation, ev.energies):
            ind.data["true"] = (f, u, e)
        self.algorithm.tell(infills=pop)

    def start(self) -> None:
        self.algorithm.setup(self._pproblem, seed=0, verbose=False)
        self.algorithm.random_state = self.rng     # one generator for the whole run
        self._tell(self.algorithm.ask())
        self.generation = 0

    def step(self) -> None:
        self._tell(self.algorithm.ask())
        self.generation += 1

    def front(self) -> tuple[np.ndarray, Evaluation]:
        """The feasible first front of the current population (or the least-violating)."""
        pop = self.algorithm.pop
        X = pop.get("X")
        true = [ind.data["true"] for ind in pop]
        F = np.array([t[0] for t in true])
        U = np.array([t[1] for t in true])
        E = np.array([t[2] for t in true])
        ev = Evaluation(F=F, utilisation=U, energies=E)
        from .pareto import constrained_ranks

        best = np.flatnonzero(constrained_ranks(F, ev.violation) == 0)
        return X[best].copy(), Evaluation(F=F[best], utilisation=U[best], energies=E[best])

    def state(self) -> dict:
        """A snapshot: the pymoo algorithm (with its random generator) pickled now, since the
        live object keeps changing."""
        import pickle

        return {"generation": self.generation, "evaluations": self.evaluations,
                "algorithm": pickle.dumps(self.algorithm, protocol=pickle.HIGHEST_PROTOCOL)}

    def restore(self, state: dict) -> None:
        import pickle

        self.algorithm = pickle.loads(state["algorithm"])
        self.rng = self.algorithm.random_state
        self.generation = int(state["generation"])
        self.evaluations = int(state["evaluations"])
