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

from .config import Config, load_config, parse_config
from .dynamics import inverse_dynamics, static_forces
from .errors import UserError
from .kinematics import (forward_kinematics, jacobian, leg_lengths, leg_motion, pose_jacobian,
                         rotation_matrix)
from .mechanism import Mechanism, build_mechanism
from .problem import Evaluation, Problem, make_problem
from .task import analyse_task, validate_task
from .trajectory import decode, encode, make_layout
from .units import pose_from_si, pose_to_si

__version__ = "0.1.0"

__all__ = [
    "Config", "load_config", "parse_config", "Mechanism", "build_mechanism",
    "leg_lengths", "leg_motion", "jacobian", "pose_jacobian", "forward_kinematics",
    "rotation_matrix", "inverse_dynamics", "static_forces", "make_layout", "decode", "encode",
    "Problem", "Evaluation", "make_problem", "analyse_task", "validate_task", "pose_to_si",
    "pose_from_si", "UserError", "__version__",
]
