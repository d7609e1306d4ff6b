"""The paper's Artificial Immune Algorithm (section III.C, parameters of section IV.A).

Antibodies are binary-coded decision vectors; the three objectives are the antigens. Each
generation follows the paper's seven steps:

1. **Binary coding and initialisation.** Each of the ``n_var`` variables is an unsigned
   ``bits``-bit integer mapped linearly onto its bounds; the initial group ``A_0`` is drawn
   uniformly at random.
2. **Affinity and constraints.** Antibodies are ranked by constrained non-dominated sorting
   (Deb's feasibility rules: a feasible antibody beats an infeasible one, two infeasible ones
   compare by total violation, two feasible ones by Pareto dominance). The affinity of an
   antibody of rank ``r`` (0 = best) is ``1 / (1 + r)``.
3. **Pareto split.** Rank 0 is the Pareto set ``A*``; the rest is ``A^n``.
4. **Similarity, concentration and memory.** The allelic similarity of two antibodies is the
   fraction of equal bits; the concentration of an antibody is the fraction of the pool whose
   similarity to it is at least ``similarity_threshold`` (0.6). ``A*`` is cloned into the
   memory set; duplicates are deleted, and *dense* antibodies are screened out: objective space
   is cut into relative boxes of width ``log(1 + screening_threshold)`` in each log objective
   (an epsilon-Pareto archive in the sense of Laumanns, Thiele, Deb and Zitzler, Evol. Comput.
   10(3), 2002) and one antibody per box survives, the one nearest the box's ideal corner.
   This keeps the memory evenly spread, which is what the paper asks of the threshold.
5. **Expected reproduction rate and clonal selection.** As in the classical immune algorithm
   (Chun, Jung and Hahn, IEEE Trans. Magn. 34(5), 1998), ``P_v = alpha A_v / sum A +
   (1 - alpha) (1 / C_v) / sum(1 / C)``: high affinity promotes an antibody, high
   concentration suppresses it. ``N`` antibodies are cloned by roulette wheel on ``P`` from the
   pool (the current group and the memory set).
6. **Crossover and elitist crossover.** Pairs of clones cross with probability ``crossover``
   (0.8) by uniform crossover of whole variables (each variable's bits come from one parent);
   with probability ``elitist_rate`` a clone instead crosses with a random memory cell.
7. **Mutation and renewal.** Each clone mutates with probability ``mutation`` (0.2); a
   mutating clone flips each bit with probability ``1 / bits`` (one flip per variable on
   average, at a random significance, so steps of every scale occur). The clones are the new
   group; the memory set carries the elite between generations.

Where the paper is silent (the affinity of a multi-objective antibody, the meaning of the
screening threshold, the reproduction weighting ``alpha``, the crossover operator) the choices
above follow the cited immune-algorithm literature; they are parameters of
:class:`ImmuneParameters`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..problem import Evaluation, Problem
from .pareto import constrained_ranks, epsilon_screen, search_objectives

__all__ = ["ImmuneParameters", "ImmuneAlgorithm", "encode_bits", "decode_bits", "similarity",
           "concentration", "reproduction_rate", "crossover", "mutate"]


@dataclass(frozen=True)
class ImmuneParameters:
    """Parameters of the immune algorithm (defaults: the paper's section IV.A)."""

    population: int = 180
    crossover: float = 0.8
    mutation: float = 0.2
    similarity_threshold: float = 0.6
    screening_threshold: float = 0.1
    bits: int = 16
    alpha: float = 0.7
    """Weight of affinity against (inverse) concentration in the reproduction rate."""
    elitist_rate: float = 0.2
    """Probability that a clone crosses with a memory cell instead of another clone."""
    memory_limit: int = 400
    """Largest memory set kept after screening (crowding truncation beyond it)."""


# ---------------------------------------------------------------------------------------------
# binary coding


def _weights(bits: int) -> np.ndarray:
    return 2.0 ** np.arange(bits - 1, -1, -1)


def encode_bits(X, lower, upper, bits: int) -> np.ndarray:
    """Decision vectors ``(n, n_var)`` -> antibodies ``(n, n_var * bits)`` (uint8 0/1),
    most significant bit first; values are rounded to the nearest of ``2^bits`` levels."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    span = np.where(upper > lower, upper - lower, 1.0)
    levels = np.rint(np.clip((X - lower) / span, 0.0, 1.0) * (2**bits - 1)).astype(np.int64)
    shifts = np.arange(bits - 1, -1, -1)
    out = (levels[..., None] >> shifts) & 1
    return out.reshape(len(X), -1).astype(np.uint8)


def decode_bits(B, lower, upper, bits: int) -> np.ndarray:
    """Antibodies ``(n, n_var * bits)`` -> decision vectors ``(n, n_var)``."""
    B = np.atleast_2d(B)
    levels = B.reshape(len(B), -1, bits) @ _weights(bits)
    return lower + levels / (2**bits - 1) * (upper - lower)


# ---------------------------------------------------------------------------------------------
# the immune operators


def similarity(B: np.ndarray) -> np.ndarray:
    """Allelic similarity ``(n, n)``: the fraction of bit positions where two antibodies agree.

    With ``c = 2 b - 1`` (bits as +-1), ``c_i . c_j`` counts agreements minus disagreements, so
    one matrix product gives every count; in float32 it is exact (the counts are integers far
    below 2^24)."""
    c = B.astype(np.float32) * 2.0 - 1.0
    length = B.shape[1]
    agree = (c @ c.T + length) * 0.5
    return agree.astype(np.float64) / length


def concentration(S: np.ndarray, threshold: float) -> np.ndarray:
    """Concentration ``(n,)``: the fraction of antibodies at least ``threshold`` similar
    (an antibody counts itself, so every concentration is positive)."""
    return (S >= threshold).mean(axis=1)


def reproduction_rate(affinity: np.ndarray, conc: np.ndarray, alpha: float) -> np.ndarray:
    """Expected reproduction rate ``P = alpha A / sum A + (1 - alpha) C^-1 / sum C^-1``."""
    inv = 1.0 / conc
    return alpha * affinity / affinity.sum() + (1.0 - alpha) * inv / inv.sum()


def crossover(parents: np.ndarray, memory: np.ndarray, rate: float, elitist_rate: float,
              bits: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform crossover of whole variables between consecutive pairs of ``parents``; with
    probability ``elitist_rate`` a child's partner is a random memory cell instead."""
    n, length = parents.shape
    n_var = length // bits
    children = parents.copy()
    partners = np.roll(parents, -1, axis=0)
    elite = rng.random(n) < elitist_rate
    if len(memory):
        picks = rng.integers(0, len(memory), size=n)
        partners = np.where(elite[:, None], memory[picks], partners)
    cross = rng.random(n) < rate
    mask = rng.random((n, n_var)) < 0.5
    take = (cross[:, None] & mask).repeat(bits, axis=1)
    children[take] = partners[take]
    return children


def mutate(B: np.ndarray, rate: float, bits: int, rng: np.random.Generator) -> np.ndarray:
    """Each antibody mutates with probability ``rate``; a mutating one flips each bit with
    probability ``1 / bits``."""
    chosen = rng.random(len(B)) < rate
    flips = (rng.random(B.shape) < 1.0 / bits) & chosen[:, None]
    return B ^ flips.astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# the algorithm


def _keys(bits: np.ndarray) -> list[bytes]:
    """One hashable key per antibody (its packed bits)."""
    packed = np.packbits(bits, axis=1)
    return [row.tobytes() for row in packed]


@dataclass
class _Group:
    """Antibodies with their decision vectors and evaluation."""

    bits: np.ndarray
    X: np.ndarray
    F: np.ndarray
    U: np.ndarray
    E: np.ndarray

    @staticmethod
    def of(bits, X, ev: Evaluation) -> "_Group":
        return _Group(bits, X, ev.F, ev.utilisation, ev.energies)

    def take(self, idx) -> "_Group":
        return _Group(self.bits[idx], self.X[idx], self.F[idx], self.U[idx], self.E[idx])

    def __len__(self) -> int:
        return len(self.bits)

    @staticmethod
    def join(a: "_Group", b: "_Group") -> "_Group":
        return _Group(*(np.concatenate([x, y]) for x, y in
                        zip((a.bits, a.X, a.F, a.U, a.E), (b.bits, b.X, b.F, b.U, b.E))))

    def violation(self) -> np.ndarray:
        return np.maximum(self.U - 1.0, 0.0).sum(axis=1)


class ImmuneAlgorithm:
    """The paper's AIA as a stepper: :meth:`start`, then :meth:`step` once per generation.

    Its whole state (group, memory, generation, random generator) is :meth:`state` and
    :meth:`restore` takes it back, so a run can be checkpointed and resumed bit for bit.
    """

    name = "aia"

    def __init__(self, problem: Problem, params: ImmuneParameters, rng: np.random.Generator,
                 evaluate=None):
        self.problem = problem
        self._evaluate_X = evaluate or problem.evaluate
        self.params = params
        self.rng = rng
        self.lower, self.upper = problem.layout.lower, problem.layout.upper
        self.generation = 0
        self.evaluations = 0
        self.group: _Group | None = None
        self.memory: _Group | None = None

    @classmethod
    def from_config(cls, problem: Problem, config, rng: np.random.Generator,
                    evaluate=None) -> "ImmuneAlgorithm":
        """The algorithm with ``config``'s ``[optimizer]`` parameters
        (:mod:`hexaplan.optimize.algorithms`)."""
        opt = config.optimizer
        params = ImmuneParameters(population=opt.population, crossover=opt.crossover,
                                  mutation=opt.mutation,
                                  similarity_threshold=opt.similarity_threshold,
                                  screening_threshold=opt.screening_threshold, bits=opt.bits)
        return cls(problem, params, rng, evaluate=evaluate)

    # -- evaluation
    def _evaluate(self, bits: np.ndarray) -> _Group:
        """The group of antibodies ``bits``, scored. An antibody equal to one of the current
        group or memory (a clone that neither crossed with another nor mutated, about one in
        six) or to an earlier one of ``bits`` takes that one's scores instead of being scored
        again: an evaluation depends on the antibody alone, so the numbers are the same."""
        X = decode_bits(bits, self.lower, self.upper, self.params.bits)
        self.evaluations += len(X)
        known = [g for g in (self.group, self.memory) if g is not None and len(g)]
        held = _Group.join(*known) if len(known) == 2 else known[0] if known else None
        lookup = {row: i for i, row in enumerate(_keys(held.bits))} if held else {}
        base = len(held) if held else 0
        fresh, source = [], np.empty(len(X), dtype=np.int64)
        for i, row in enumerate(_keys(bits)):
            if row not in lookup:                 # new: scored, after the held rows
                lookup[row] = base + len(fresh)
                fresh.append(i)
            source[i] = lookup[row]
        ev = self._evaluate_X(X[fresh]) if fresh else self.problem.empty()
        rows = [(held.F, held.U, held.E)] if held else []
        F, U, E = (np.concatenate([r[k] for r in rows] + [a])[source]
                   for k, a in enumerate((ev.F, ev.utilisation, ev.energies)))
        return _Group(bits, X, F, U, E)

    # -- steps 1-3
    def start(self) -> None:
        p = self.params
        bits = (self.rng.random((p.population, self.problem.n_var * p.bits)) < 0.5).astype(np.uint8)
        self.group = self._evaluate(bits)
        self.memory = self._update_memory(self.group.take(np.arange(0)), self.group)
        self.generation = 0

    def _update_memory(self, memory: _Group, group: _Group) -> _Group:
        """Step 4 (memory): clone the Pareto set of memory + group, drop duplicates and dense
        antibodies."""
        pool = _Group.join(memory, group)
        packed = np.packbits(pool.bits, axis=1)
        rows = np.ascontiguousarray(packed).view(np.dtype((np.void, packed.shape[1])))[:, 0]
        _, unique = np.unique(rows, return_index=True)
        pool = pool.take(np.sort(unique))
        ranks = constrained_ranks(pool.F, pool.violation(), self.problem.log_objectives)
        best = pool.take(np.flatnonzero(ranks == 0))
        log = self.problem.log_objectives
        keep = epsilon_screen(search_objectives(best.F, log), self.params.screening_threshold,
                              self.params.memory_limit, log)
        return best.take(keep)

    # -- steps 4-7
    def step(self) -> None:
        p, rng = self.params, self.rng
        pool = _Group.join(self.group, self.memory)
        ranks = constrained_ranks(pool.F, pool.violation(), self.problem.log_objectives)
        affinity = 1.0 / (1.0 + ranks)
        conc = concentration(similarity(pool.bits), p.similarity_threshold)
        rate = reproduction_rate(affinity, conc, p.alpha)
        picks = rng.choice(len(pool), size=p.population, p=rate / rate.sum())
        clones = crossover(pool.bits[picks], self.memory.bits, p.crossover, p.elitist_rate,
                           p.bits, rng)
        clones = mutate(clones, p.mutation, p.bits, rng)
        self.group = self._evaluate(clones)
        self.memory = self._update_memory(self.memory, self.group)
        self.generation += 1

    # -- results and checkpoints
    def front(self) -> tuple[np.ndarray, Evaluation]:
        """The memory set: decision vectors and their (coarse-grid) evaluation."""
        m = self.memory
        return m.X.copy(), self.problem.evaluation(m.F.copy(), m.U.copy(), m.E.copy())

    def state(self) -> dict:
        return {"generation": self.generation, "evaluations": self.evaluations,
                "group_bits": self.group.bits, "memory_bits": self.memory.bits,
                "rng": self.rng.bit_generator.state}

    def restore(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.generation = int(state["generation"])
        self.group = self._evaluate(np.asarray(state["group_bits"], dtype=np.uint8))
        self.memory = self._evaluate(np.asarray(state["memory_bits"], dtype=np.uint8))
        self.evaluations = int(state["evaluations"])
