"""Batch planning: many tasks (a CSV file or a grid of goals) on a Dask cluster.

* :mod:`hexaplan.batch.tasks`: task files and grids, parsed and validated before any work;
* :mod:`hexaplan.batch.run`: :func:`plan_batch`, the Dask orchestration and ``batch.csv``;
* :mod:`hexaplan.batch.map`: the workspace map of a grid batch;
* :mod:`hexaplan.batch.progress`: the progress bar of a batch;
* :mod:`hexaplan.batch.command`: ``hexaplan batch``.

The names below are loaded on first use, so that importing the package (as the command line
does at every start) costs nothing.
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["plan_batch", "BatchResult", "BatchInterrupted", "BatchTask", "Grid", "read_tasks",
           "parse_tasks", "write_tasks", "build_grid", "draw_map"]

_HOMES = {"plan_batch": "run", "BatchResult": "run", "BatchInterrupted": "run",
          "BatchTask": "tasks", "Grid": "tasks", "read_tasks": "tasks", "parse_tasks": "tasks",
          "write_tasks": "tasks", "build_grid": "tasks", "draw_map": "map"}


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
