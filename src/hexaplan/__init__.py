"""hexaplan: multi-objective B-spline trajectory planning for 6-DOF parallel manipulators.

The layers, each a module, data flowing one way::

    config -> mechanism -> kinematics -> trajectory -> dynamics -> problem -> optimize -> front
           -> io / report -> cli

Quick start::

    >>> import hexaplan as hp
    >>> config = hp.load_config()                      # the paper's machine and task
    >>> mech = hp.build_mechanism(config)
    >>> lengths = hp.leg_lengths(mech, hp.pose_to_si(config.task.goal))
"""

from importlib import import_module

__version__ = "0.1.0"

# The public API, imported lazily (PEP 562) so that ``import hexaplan`` runs no code of its
# own and the command line starts quickly.
_EXPORTS = {
    "Config": "config", "load_config": "config", "parse_config": "config",
    "Mechanism": "mechanism", "build_mechanism": "mechanism",
    "leg_lengths": "kinematics", "leg_motion": "kinematics", "jacobian": "kinematics",
    "pose_jacobian": "kinematics", "forward_kinematics": "kinematics",
    "rotation_matrix": "kinematics",
    "inverse_dynamics": "dynamics", "static_forces": "dynamics",
    "make_layout": "trajectory", "decode": "trajectory", "encode": "trajectory",
    "Problem": "problem", "Evaluation": "problem", "make_problem": "problem",
    "analyse_task": "task", "validate_task": "task",
    "pose_to_si": "units", "pose_from_si": "units",
    "UserError": "errors",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hexaplan' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_EXPORTS))


__all__ = [
    "Config", "load_config", "parse_config", "Mechanism", "build_mechanism",
    "leg_lengths", "leg_motion", "jacobian", "pose_jacobian", "forward_kinematics",
    "rotation_matrix", "inverse_dynamics", "static_forces", "make_layout", "decode", "encode",
    "Problem", "Evaluation", "make_problem", "analyse_task", "validate_task", "pose_to_si",
    "pose_from_si", "UserError", "__version__",
]
