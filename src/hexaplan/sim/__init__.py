"""Run a plan on a simulated machine: a MuJoCo model of the config and a tracking controller.

* :mod:`hexaplan.sim.model`: the MJCF of a machine, its joint states, MuJoCo's inverse
  dynamics with the loops closed;
* :mod:`hexaplan.sim.controller`: computed-torque feed-forward plus joint-space PD, gains from
  the effective leg mass;
* :mod:`hexaplan.sim.run`: :func:`simulate`, :func:`simulate_sequence` and
  :func:`simulate_run_folder`;
* :mod:`hexaplan.sim.output`: ``simulation.csv``, ``simulation.json``, ``tracking.png``;
* :mod:`hexaplan.sim.command`: ``hexaplan simulate``.

Nothing else in hexaplan imports this package, and importing it runs no code: the names below
are loaded on first use (PEP 562), so ``mujoco`` is needed only when something is simulated.
"""

from importlib import import_module

_EXPORTS = {
    "simulate": "run", "simulate_sequence": "run", "simulate_run_folder": "run",
    "SimulationResult": "run",
    "RUN_NAMES": "run", "is_sequence_solution": "run",
    "MachineModel": "model", "build_model": "model", "model_xml": "model",
    "simulated_mechanism": "model", "joint_state": "model",
    "mujoco_inverse_dynamics": "model",
    "Gains": "controller", "pd_gains": "controller", "joint_space_inertia": "controller",
    "write_simulation": "output",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hexaplan.sim' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_EXPORTS))


__all__ = sorted(_EXPORTS)
