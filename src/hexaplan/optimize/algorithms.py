"""The search algorithms by name: ``[optimizer] algorithm`` and ``--algorithm`` choose one.

A search algorithm is a *stepper*. :func:`hexaplan.optimize.run.plan` owns the loop, the
progress bar, the checkpoints and the interruption, and asks the stepper for one generation at
a time. A stepper class provides:

* ``from_config(problem, config, rng, evaluate)`` (a classmethod) making one for a resolved
  config: ``problem`` is the :class:`~hexaplan.problem.Problem`, ``rng`` the run's only random
  generator (seeded by ``[optimizer] seed``; draw every random number from it), and
  ``evaluate(X)`` scores decision vectors ``(n, n_var)`` on every core the run has and returns
  an :class:`~hexaplan.problem.Evaluation` (the search objectives, utilisations, energies);
* attributes ``name``, ``problem``, ``generation`` (0 after :meth:`start`) and ``evaluations``
  (decision vectors scored so far);
* ``start()``: the initial population, scored (generation 0); ``step()``: one generation;
* ``front() -> (X, Evaluation)``: the current best set, what the refinement and the
  certification start from;
* ``state() -> dict`` and ``restore(state)``: a checkpoint (numpy arrays and JSON values, the
  generator's ``bit_generator.state`` among them), from which the run continues bit for bit as
  if it had not stopped.

:data:`ALGORITHMS` maps each name to its class as ``"module:Class"`` (imported when a run uses
it). Adding an optimiser is its module in ``hexaplan/optimize/`` and one entry here; a script
can also add one at run time, before the config is read: ``ALGORITHMS["mine"] =
"mypackage.search:MyStepper"``. ``tests/test_plan.py`` registers a plain random search that way
and holds it to the contract the shipped ones keep (a non-dominated, certified front; the same
front with one or two processes; interrupted and resumed equals uninterrupted).
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["ALGORITHMS", "algorithm_names", "stepper_class", "make_stepper"]

ALGORITHMS: dict[str, str] = {
    "aia": "hexaplan.optimize.immune:ImmuneAlgorithm",
    "nsga2": "hexaplan.optimize.nsga2:NSGA2Stepper",
}
"""Search algorithms by ``[optimizer] algorithm`` name: ``"module:Class"``."""


def algorithm_names() -> tuple[str, ...]:
    """The names ``[optimizer] algorithm`` accepts, in :data:`ALGORITHMS` order."""
    return tuple(ALGORITHMS)


def stepper_class(name: str) -> type:
    """The stepper class registered as ``name`` (KeyError when there is none)."""
    module, _, cls = ALGORITHMS[name].partition(":")
    return getattr(import_module(module), cls)


def make_stepper(name: str, problem, config, rng, evaluate):
    """A stepper of algorithm ``name`` for ``config`` (see the module docstring)."""
    return stepper_class(name).from_config(problem, config, rng, evaluate)
