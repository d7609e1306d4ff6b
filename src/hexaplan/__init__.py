"""hexaplan: multi-objective B-spline trajectory planning for 6-DOF parallel manipulators.

The layers, each a module, data flowing one way::

    config -> mechanism -> kinematics -> trajectory -> dynamics -> problem -> optimize -> front
           -> io / report -> cli

Quick start (interface units: mm, degrees, s, kg, N, J)::

    >>> import hexaplan as hp
    >>> config = hp.load_config()                      # the paper's machine and task
    >>> result = hp.plan(config, generations=20)       # doctest: +SKIP
    >>> result.select("knee").export("knee.csv", rate=250)   # doctest: +SKIP

The model itself speaks SI (:mod:`hexaplan.kinematics`, :mod:`hexaplan.dynamics`); the
:mod:`hexaplan.mm` functions are its millimetre/degree edge.
"""

from importlib import import_module

from . import _numerics

_numerics.pin()          # before numpy loads: the same last bits on every AVX2 processor

__version__ = "0.2.0"

# The public API, imported lazily (PEP 562) so that ``import hexaplan`` runs no code of its
# own and the command line starts quickly.
_EXPORTS = {
    "Config": "config", "load_config": "config", "parse_config": "config",
    "Machine": "config", "Body": "config", "Segment": "config", "Task": "config",
    "Limits": "config", "Stage": "config", "TrajectorySettings": "config",
    "OptimizerSettings": "config", "Objectives": "config", "Reference": "config",
    "plan": "api", "make_config": "api", "limits": "api", "PlanResult": "api",
    "Solution": "api", "load_solution": "api", "load_sequence": "api", "plan_sequence": "api",
    "SequencePlanResult": "api", "SequenceSolution": "api",
    "Mechanism": "mechanism", "build_mechanism": "mechanism",
    "leg_lengths": "kinematics", "leg_motion": "kinematics", "jacobian": "kinematics",
    "pose_jacobian": "kinematics", "forward_kinematics": "kinematics",
    "rotation_matrix": "rotations",
    "inverse_dynamics": "dynamics", "static_forces": "dynamics",
    "make_layout": "trajectory", "decode": "trajectory", "encode": "trajectory",
    "Problem": "problem", "Evaluation": "problem", "make_problem": "problem",
    "analyse_task": "task", "validate_task": "task",
    "pose_to_si": "units", "pose_from_si": "units",
    "UserError": "errors", "Interrupted": "errors",
    "simulate": "sim", "simulate_sequence": "sim", "write_simulation": "sim",
}


_SUBMODULES = ("mm",)
"""Submodules reachable as attributes without their own import (``hp.mm.leg_lengths``)."""


def __getattr__(name: str):
    if name in _SUBMODULES:
        value = import_module(f".{name}", __name__)
        globals()[name] = value
        return value
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hexaplan' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS) | set(_SUBMODULES))


__all__ = [
    "plan", "make_config", "limits", "PlanResult", "Solution", "load_solution",
    "plan_sequence", "SequencePlanResult", "SequenceSolution", "load_sequence",
    "Machine", "Body", "Segment", "Task", "Limits", "Stage", "TrajectorySettings",
    "OptimizerSettings", "Objectives", "Reference",
    "Config", "load_config", "parse_config", "Mechanism", "build_mechanism",
    "leg_lengths", "leg_motion", "jacobian", "pose_jacobian", "forward_kinematics",
    "rotation_matrix", "inverse_dynamics", "static_forces", "make_layout", "decode", "encode",
    "Problem", "Evaluation", "make_problem", "analyse_task", "validate_task", "pose_to_si",
    "pose_from_si", "UserError", "Interrupted", "simulate", "simulate_sequence",
    "write_simulation", "mm", "__version__",
]
