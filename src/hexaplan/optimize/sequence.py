"""Planning a sequence of stages: way-poses, each reached at rest, with dwells between.

A task with ``[[task.stages]]`` is planned stage by stage: each stage is a rest-to-rest motion
from the previous pose (the task's start for the first) to the stage's pose, under the
config's limits with the stage's overrides (:func:`hexaplan.config.stage_configs`), with its
own search, refinement and certification (:func:`hexaplan.optimize.run.plan`). The stage
fronts are then combined into a front of whole sequences:

* time: the sum of the stages' durations plus the dwells;
* energy: the sum of the stages' energies (a dwell at rest does no mechanical work);
* max leg jerk: the largest of the stages';
* each ``[objectives] extra`` objective by its rule
  (:meth:`hexaplan.objectives.Objective.across_stages`): the largest of the stages' for the
  peak force, the sum for an objective that adds up.

The combination is built stage by stage, keeping the non-dominated partial sequences
(thinned by epsilon boxes to at most ``PARTIAL_LIMIT``), so it never enumerates the full
product of the fronts. The result is non-dominated among the combinations it keeps, and every
member is made of certified stage motions, so the whole sequence is certified: each stage
within its own limits at every instant, continuous, at rest at every way-pose.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import Config, stage_configs
from ..errors import option
from ..objectives import make_objectives
from .pareto import epsilon_screen, final_front, nondominated, search_objectives
from ..progress import sequence_stage
from ..text import printable
from .run import FRONT_LIMIT, Interrupted, RunResult, plan, resumed_payload

__all__ = ["SequenceResult", "plan_sequence", "combine_fronts", "sequence_objectives",
           "stage_folder", "PARTIAL_LIMIT"]

PARTIAL_LIMIT = 2000
"""Partial sequences kept between two stages of the combination."""


STAGE_SLUG = 60
"""Most characters of a stage's name in its folder's name (a name of 300 passed ``check``
and failed the plan: a folder name has at most 255 bytes; the number before it keeps the
folders apart)."""


def stage_folder(k: int, name: str) -> str:
    """The run folder of stage ``k`` (0-based) inside a sequence's folder."""
    slug = "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in name.lower()).strip("-")
    return f"stages/{k + 1:02d}-{slug[:STAGE_SLUG].strip('-') or 'stage'}"


def _stage_rules(objectives) -> list:
    """How each objective of a whole sequence follows from its stages' (numpy ufuncs, by
    :meth:`~hexaplan.objectives.Objective.across_stages`): summed, or the largest."""
    return [np.add if o.across_stages() == "sum" else np.maximum for o in objectives]


def sequence_objectives(stage_values, dwell: float = 0.0, objectives=None) -> np.ndarray:
    """The objectives (m,) of one whole sequence from its stages' ``(k, m)``, by the rules
    :func:`combine_fronts` combines fronts with: time and energy summed, the time plus
    ``dwell`` seconds (all the dwells), the jerk and the peak force the largest."""
    objectives = tuple(objectives or make_objectives())
    values = np.asarray(stage_values, dtype=float)
    out = np.array([rule.reduce(values[:, c]) for c, rule in enumerate(_stage_rules(objectives))])
    out[[o.name for o in objectives].index("time_s")] += dwell
    return out


def combine_fronts(fronts: list[np.ndarray], dwell: float = 0.0, limit: int = FRONT_LIMIT,
                   objectives=None) -> tuple[np.ndarray, np.ndarray]:
    """Combine stage fronts ``[(n_k, m)]`` (SI, the columns of ``objectives``; default time
    (s), energy (J), jerk) into sequences.

    Returns ``(members (n, k), F (n, m))``: for each kept sequence the index of its member in
    every stage's front, and its objectives (each by its
    :meth:`~hexaplan.objectives.Objective.across_stages` rule: time and energy summed, the time
    plus ``dwell`` seconds, jerk the maximum), non-dominated, at most ``limit`` of them
    (extremes always kept).
    """
    objectives = tuple(objectives or make_objectives())
    log = tuple(o.log for o in objectives)
    rules = _stage_rules(objectives)
    col = {o.name: k for k, o in enumerate(objectives)}
    t_col = col["time_s"]
    m = len(objectives)
    if any(len(f) == 0 for f in fronts):
        return np.zeros((0, len(fronts)), dtype=int), np.zeros((0, m))
    members = np.arange(len(fronts[0]))[:, None]
    F = np.asarray(fronts[0], dtype=float)
    for k, nxt in enumerate(fronts[1:], start=1):
        nxt = np.asarray(nxt, dtype=float)
        i, j = np.meshgrid(np.arange(len(F)), np.arange(len(nxt)), indexing="ij")
        i, j = i.ravel(), j.ravel()
        cand = np.column_stack([rule(F[i, c], nxt[j, c]) for c, rule in enumerate(rules)])
        last = k == len(fronts) - 1
        if last:
            # the final filter sees the final times: adding the dwell rounds, and two times an
            # ulp apart become equal (one sequence then dominates the other)
            cand[:, t_col] += dwell
        S = search_objectives(cand, log)
        keep = final_front(cand, objectives) if last else nondominated(S)
        keep = keep[epsilon_screen(S[keep], 0.0 if last else 0.002,
                                   limit if last else PARTIAL_LIMIT, log)]
        members = np.column_stack([members[i[keep]], j[keep]])
        F = cand[keep]
    if len(fronts) == 1:
        F = F.copy()
        F[:, t_col] += dwell
        S = search_objectives(F, log)
        keep = final_front(F, objectives)
        keep = keep[epsilon_screen(S[keep], 0.0, limit, log)]
        members, F = members[keep], F[keep]
    order = np.lexsort((F[:, col.get("max_jerk_mm_s3", t_col)], F[:, t_col]))
    return members[order], F[order]


@dataclass(frozen=True)
class SequenceResult:
    """A planned sequence: each stage's run and the combined front of whole sequences."""

    config: Config
    stages: list[RunResult]
    members: np.ndarray
    """(n, k) index into each stage's front of every member of the combined front."""
    F: np.ndarray
    """(n, m) objectives of the whole sequences (SI): time (s), energy (J), max jerk (m/s^3),
    then the config's extra objectives."""
    dwell: tuple[float, ...]
    timings: dict = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return len(self.F) == 0

    @property
    def objectives(self) -> tuple:
        """The objectives of :attr:`F`'s columns (the config's, as every stage's)."""
        return make_objectives(self.config.objectives.energy, self.config.objectives.extra)

    @property
    def objective_names(self) -> list[str]:
        return [o.name for o in self.objectives]

    @property
    def objectives_out(self) -> np.ndarray:
        """:attr:`F` in interface units (jerk in mm/s^3)."""
        return np.asarray(self.F, dtype=float).reshape(-1, len(self.objectives)) * np.array(
            [o.scale for o in self.objectives])

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.config.task.stages]


def plan_sequence(config: Config, out_dir: str | Path | None = None, *, resume: bool = False,
                  progress: Callable[[dict], None] | None = None,
                  workers: int | None = None) -> SequenceResult:
    """Plan every stage of ``config``'s sequence and combine their fronts.

    Each stage's checkpoint lives in its own folder ``out_dir/stages/NN-name/`` (so
    ``--resume`` continues the stage that was interrupted and redoes the later ones).
    ``progress`` receives the stages' records with ``"sequence_stage": k`` added.
    """
    from ..mechanism import build_mechanism
    from ..task import validate_task

    t0 = time.perf_counter()
    # the whole sequence first, as check does: a stage's own check calls the way-pose it
    # starts from "task.start" (a trial's refusal of stage 2 named the task's start)
    validate_task(config, build_mechanism(config))
    n = len(config.task.stages)
    folders = [None if out_dir is None else Path(out_dir) / stage_folder(k, stage.name)
               for k, stage in enumerate(config.task.stages)]
    if resume:
        # every stage's checkpoint is this run's, before any stage is planned and the folder
        # cleared: a later stage's refusal came after the finished run's outputs were gone
        for cfg, folder in zip(stage_configs(config), folders):
            if folder is not None and (folder / "checkpoint.bin").exists():
                resumed_payload(cfg, folder)
    results: list = []
    try:
        for k, (stage, cfg) in enumerate(zip(config.task.stages, stage_configs(config))):
            def notify(rec, k=k):
                if progress is not None:
                    progress(rec | sequence_stage(k, config.task.stages[k].name, n))
            folder = folders[k]
            has_ckpt = folder is not None and (folder / "checkpoint.bin").exists()
            try:
                results.append(plan(cfg, folder, resume=resume and has_ckpt, progress=notify,
                                    workers=workers))
            except Interrupted as exc:
                if exc.path is not None or k == 0 or out_dir is None:
                    raise
                # this stage kept nothing yet, but the stages before it did
                done = ", ".join(f"{j + 1} ({printable(s.name)})"
                                 for j, s in enumerate(config.task.stages[:k]))
                raise Interrupted(exc.generation, None, message=(
                    f"interrupted as stage {k + 1} of {n} started; "
                    + (f"the checkpoints of stages {done} are" if k > 1 else
                       f"the checkpoint of stage {done} is")
                    + f" kept under {Path(out_dir)}/stages/: "
                    + option("continue with the same command and --resume",
                             "plan again with resume=True"))) from None
        fronts = [np.asarray(r.evaluation.F) for r in results]
        dwell = tuple(float(s.dwell) for s in config.task.stages)
        members, F = combine_fronts(fronts, sum(dwell), objectives=results[0].problem.objectives)
    except KeyboardInterrupt:
        # between the stages' own runs (one finished, the next not yet started): each finished
        # stage is checkpointed in its folder
        if not results:
            raise                       # as the first stage started: the caller's to say
        if out_dir is None:
            raise Interrupted(0, None, message=(
                f"interrupted after stage {len(results)} of {n}; nothing was kept (the run had "
                "no output folder for checkpoints)")) from None
        raise Interrupted(0, None, message=(
            f"interrupted after stage {len(results)} of {n}; every finished stage's checkpoint "
            f"is kept under {Path(out_dir)}/stages/: "
            + option("continue with the same command and --resume",
                     "plan again with resume=True"))) from None
    return SequenceResult(config=config, stages=results, members=members, F=F, dwell=dwell,
                          timings={"total_s": time.perf_counter() - t0})
