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
        self._pproblem = PymooProblem(n_var=lay.n_var, n_obj=len(problem.objectives),
                                      n_ieq_constr=len(problem.constraints),
                                      xl=np.array(lay.lower), xu=np.array(lay.upper))
        self.algorithm = NSGA2(pop_size=population, eliminate_duplicates=True)
        self._archive: tuple[np.ndarray, Evaluation] | None = None

    @classmethod
    def from_config(cls, problem: Problem, config, rng: np.random.Generator,
                    evaluate=None) -> "NSGA2Stepper":
        """NSGA-II of ``config``'s population (:mod:`hexaplan.optimize.algorithms`)."""
        return cls(problem, config.optimizer.population, rng, evaluate=evaluate)

    def _tell(self, pop) -> None:
        X = pop.get("X")
        ev = self._evaluate(X)
        self.evaluations += len(X)
        pop.set("F", search_objectives(ev.F, self.problem.log_objectives), "G", ev.G)
        # keep the true objectives beside pymoo's population
        for ind, f, u, e in zip(pop, ev.F, ev.utilisation, ev.energies):
            ind.data["true"] = (f, u, e)
        self.algorithm.tell(infills=pop)

    def start_setup(self) -> None:
        self.algorithm.setup(self._pproblem, seed=0, verbose=False)
        self.algorithm.random_state = self.rng     # one generator for the whole run

    def start(self) -> None:
        self.start_setup()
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
        ev = self.problem.evaluation(F, U, E)
        from .pareto import constrained_ranks

        best = np.flatnonzero(constrained_ranks(F, ev.violation, self.problem.log_objectives) == 0)
        return X[best].copy(), ev.take(best)

    def state(self) -> dict:
        """A snapshot as data: the population's arrays (decision vectors, what pymoo's
        selection reads: objectives, constraints, violation, rank, crowding) and the random
        generator's state; :meth:`restore` rebuilds the pymoo algorithm from it."""
        pop = self.algorithm.pop
        true = [ind.data["true"] for ind in pop]
        return {"generation": self.generation, "evaluations": self.evaluations,
                "n_iter": int(self.algorithm.n_iter),
                "rng": self.rng.bit_generator.state,
                "X": pop.get("X"), "F": pop.get("F"), "G": pop.get("G"), "CV": pop.get("CV"),
                "rank": pop.get("rank").astype(float), "crowding": pop.get("crowding").astype(float),
                "ind_n_gen": pop.get("n_gen").astype(float),
                "true_F": np.array([t[0] for t in true]), "true_U": np.array([t[1] for t in true]),
                "true_E": np.array([t[2] for t in true])}

    def restore(self, state: dict) -> None:
        from pymoo.core.population import Population

        self.start_setup()
        self.rng.bit_generator.state = state["rng"]
        self.algorithm.random_state = self.rng
        X = np.asarray(state["X"], dtype=float)
        if X.ndim != 2 or X.shape[1] != self.problem.n_var:
            raise ValueError(f"population of shape {X.shape}")
        pop = Population.new(X=X)
        pop.set("F", np.asarray(state["F"]), "G", np.asarray(state["G"]),
                "CV", np.asarray(state["CV"]))
        rank = np.asarray(state["rank"])
        pop.set("rank", rank.astype(int) if np.all(np.isfinite(rank)) else rank,
                "crowding", np.asarray(state["crowding"]))
        n_gen = np.asarray(state["ind_n_gen"])
        pop.set("n_gen", n_gen.astype(int), "n_iter", n_gen.astype(int))
        for ind, f, u, e in zip(pop, state["true_F"], state["true_U"], state["true_E"]):
            ind.data["true"] = (np.asarray(f), np.asarray(u), np.asarray(e))
            ind.evaluated = {"F", "G", "H"}
        alg = self.algorithm
        alg.pop = pop
        alg.off = None
        alg.n_iter = int(state["n_iter"])
        alg.is_initialized = True
        self.generation = int(state["generation"])
        self.evaluations = int(state["evaluations"])
