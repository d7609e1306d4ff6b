"""Unit tests of each step of the paper's Artificial Immune Algorithm (hexaplan.optimize.immune)
and of the Pareto machinery it uses (hexaplan.optimize.pareto).

Steps, in the order of the module docstring: binary coding, affinity by constrained ranking,
similarity and concentration, memory screening, reproduction rate, crossover, mutation, and
the stepper's checkpoint round trip.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hexaplan.optimize import pareto
from hexaplan.optimize.immune import (ImmuneAlgorithm, ImmuneParameters, _Group, concentration,
                                      crossover, decode_bits, encode_bits, mutate,
                                      reproduction_rate, similarity)
from hexaplan.optimize.pareto import (constrained_ranks, epsilon_screen, nondominated,
                                      search_objectives)
from hexaplan.problem import Evaluation


def random_bits(rng, n, length):
    return (rng.random((n, length)) < 0.5).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# step 1: binary coding


@pytest.mark.parametrize("bits", [4, 8, 16])
def test_decode_of_encode_is_within_half_a_quantum(problem, rng, bits):
    lo, hi = problem.layout.lower, problem.layout.upper
    X = lo + rng.random((500, problem.n_var)) * (hi - lo)
    B = encode_bits(X, lo, hi, bits)
    assert B.shape == (500, problem.n_var * bits)
    assert B.dtype == np.uint8 and set(np.unique(B)) <= {0, 1}
    Y = decode_bits(B, lo, hi, bits)
    quantum = (hi - lo) / (2**bits - 1)
    err = np.abs(Y - X)
    assert np.all(err <= 0.5 * quantum * (1 + 1e-9) + 1e-15)
    # the decoded values stay inside the bounds
    assert np.all(Y >= lo) and np.all(Y <= hi)


@pytest.mark.parametrize("bits", [3, 8, 16])
def test_grid_levels_round_trip_exactly(problem, rng, bits):
    lo, hi = problem.layout.lower, problem.layout.upper
    levels = rng.integers(0, 2**bits, size=(200, problem.n_var))
    levels[0], levels[1] = 0, 2**bits - 1                  # both ends of every variable
    X = lo + levels / (2**bits - 1) * (hi - lo)
    B = encode_bits(X, lo, hi, bits)
    np.testing.assert_array_equal(decode_bits(B, lo, hi, bits), X)
    np.testing.assert_array_equal(encode_bits(decode_bits(B, lo, hi, bits), lo, hi, bits), B)
    np.testing.assert_array_equal(decode_bits(B[0], lo, hi, bits)[0], lo)
    np.testing.assert_array_equal(decode_bits(B[1], lo, hi, bits)[0], hi)


def test_bit_order_is_most_significant_first():
    lo, hi = np.array([0.0, 0.0]), np.array([15.0, 15.0])   # 4 bits: value == level
    B = encode_bits(np.array([[1.0, 8.0], [6.0, 15.0], [0.0, 10.0]]), lo, hi, 4)
    np.testing.assert_array_equal(B, [[0, 0, 0, 1, 1, 0, 0, 0],
                                      [0, 1, 1, 0, 1, 1, 1, 1],
                                      [0, 0, 0, 0, 1, 0, 1, 0]])
    np.testing.assert_array_equal(decode_bits(np.array([1, 0, 0, 0, 0, 0, 1, 1]), lo, hi, 4),
                                  [[8.0, 3.0]])


def test_encoding_rounds_to_the_nearest_level_and_clips_to_the_bounds():
    lo, hi = np.array([0.0]), np.array([15.0])
    B = encode_bits(np.array([[2.4], [2.6], [-3.0], [99.0]]), lo, hi, 4)
    np.testing.assert_array_equal(decode_bits(B, lo, hi, 4)[:, 0], [2.0, 3.0, 0.0, 15.0])


def test_a_variable_with_empty_bounds_decodes_to_its_bound():
    lo, hi = np.array([0.0, 2.0]), np.array([1.0, 2.0])
    B = encode_bits(np.array([[0.5, 2.0]]), lo, hi, 8)
    Y = decode_bits(B, lo, hi, 8)
    assert Y[0, 1] == 2.0 and np.isfinite(Y).all()


# ---------------------------------------------------------------------------------------------
# step 2: affinity by constrained non-dominated ranking


def test_constrained_ranks_put_feasible_before_infeasible(rng):
    F = rng.random((60, 3)) + 0.1
    violation = np.where(rng.random(60) < 0.4, rng.random(60), 0.0)
    ranks = constrained_ranks(F, violation)
    feasible = violation <= 0
    assert ranks[feasible].max() < ranks[~feasible].min()
    assert ranks[feasible].min() == 0


def test_infeasible_rows_are_ordered_by_violation(rng):
    F = rng.random((40, 3)) + 0.1
    violation = rng.random(40) + 0.01
    violation[5] = violation[9]                 # a tie shares a rank
    ranks = constrained_ranks(F, violation)
    order = np.argsort(violation)
    assert np.all(np.diff(ranks[order]) >= 0)
    assert ranks[5] == ranks[9]
    a, b = np.argmin(violation), np.argmax(violation)
    assert ranks[a] == 0 and ranks[b] == len(np.unique(violation)) - 1
    # objectives play no part among infeasible rows: the least-violating one wins even if
    # it is dominated by every other row
    F2 = F.copy()
    F2[a] = F.max(axis=0) + 1.0
    assert constrained_ranks(F2, violation)[a] == 0


def test_first_front_is_exactly_the_nondominated_feasible_set(rng):
    F = rng.random((80, 3)) + 0.01
    F[:, 2] = 10.0 ** rng.uniform(-5, -1, 80)          # jerk spans decades (m/s^3)
    violation = np.where(rng.random(80) < 0.3, 0.5, 0.0)
    ranks = constrained_ranks(F, violation)
    feas = np.flatnonzero(violation <= 0)
    first = np.flatnonzero(ranks == 0)
    np.testing.assert_array_equal(first, feas[nondominated(F[feas])])
    # no member of the first front is dominated by any feasible row
    for i in first:
        dominated = np.all(F[feas] <= F[i], axis=1) & np.any(F[feas] < F[i], axis=1)
        assert not dominated.any()
    # and every later feasible rank is dominated by some row of the rank before
    for r in range(1, ranks[feas].max() + 1):
        prev = F[ranks == r - 1]
        for i in np.flatnonzero((ranks == r) & (violation <= 0)):
            assert np.any(np.all(prev <= F[i], axis=1) & np.any(prev < F[i], axis=1))


def test_all_infeasible_pool_ranks_by_violation_only():
    F = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [3.0, 3.0, 3.0]])
    ranks = constrained_ranks(F, np.array([0.3, 0.1, np.inf]))
    np.testing.assert_array_equal(ranks, [1, 0, 2])


# ---------------------------------------------------------------------------------------------
# step 4: similarity and concentration


def test_similarity_of_identical_and_complementary_antibodies(rng):
    b = random_bits(rng, 1, 96)
    S = similarity(np.vstack([b, b, 1 - b]))
    assert S[0, 1] == 1.0 and S[0, 0] == 1.0
    assert S[0, 2] == 0.0 and S[1, 2] == 0.0
    np.testing.assert_array_equal(np.diag(S), 1.0)


def test_similarity_is_symmetric_and_in_the_unit_interval(rng):
    S = similarity(random_bits(rng, 30, 64))
    np.testing.assert_array_equal(S, S.T)
    assert S.min() >= 0.0 and S.max() <= 1.0


def test_similarity_hand_computed_case():
    B = np.array([[1, 0, 1, 1, 0, 0, 1, 0],
                  [1, 1, 1, 0, 0, 1, 1, 0],
                  [0, 0, 0, 0, 0, 0, 0, 0]], dtype=np.uint8)
    S = similarity(B)
    # rows 0, 1 agree at positions 0, 2, 4, 6, 7: 5 of 8
    assert S[0, 1] == pytest.approx(5 / 8)
    # row 0 has four zeros (positions 1, 4, 5, 7), row 1 three (3, 4, 7)
    assert S[0, 2] == pytest.approx(4 / 8)
    assert S[1, 2] == pytest.approx(3 / 8)


def test_concentration_threshold_semantics():
    S = np.array([[1.0, 0.6, 0.59, 0.2],
                  [0.6, 1.0, 0.7, 0.6],
                  [0.59, 0.7, 1.0, 0.1],
                  [0.2, 0.6, 0.1, 1.0]])
    C = concentration(S, 0.6)
    # at least the threshold counts (0.6 counts, 0.59 does not), and each counts itself
    np.testing.assert_allclose(C, [2 / 4, 4 / 4, 2 / 4, 2 / 4])
    np.testing.assert_allclose(concentration(S, 1.0), [1 / 4] * 4)   # only itself
    np.testing.assert_allclose(concentration(S, 0.0), [1.0] * 4)     # everybody


def test_concentration_of_a_real_group_is_in_the_half_open_unit_interval(rng):
    B = random_bits(rng, 50, 36 * 16)
    B[10:20] = B[10]                                  # a clump of identical antibodies
    C = concentration(similarity(B), 0.6)
    assert np.all(C > 0) and np.all(C <= 1)
    assert np.all(C >= 1 / 50)                       # counts itself
    assert np.all(C[10:20] >= 10 / 50)               # the clump sees itself ten times
    assert C[10:20].min() > np.median(C)


# ---------------------------------------------------------------------------------------------
# step 4: the memory set (duplicates, epsilon boxes, extremes, feasibility)


def make_group(F, violation=None, bits=None, n_var=36, nbits=16, rng=None):
    """A synthetic group: objectives F (SI: s, J, m/s^3); one violated utilisation per row."""
    F = np.asarray(F, dtype=float)
    n = len(F)
    rng = rng or np.random.default_rng(0)
    if bits is None:
        bits = random_bits(rng, n, n_var * nbits)
    U = np.full((n, 5), 0.5)
    if violation is not None:
        U[:, 1] = 1.0 + np.asarray(violation, dtype=float)
    ev = Evaluation(F=F, utilisation=U, energies=np.zeros((n, 3)))
    return _Group.of(bits, np.zeros((n, n_var)), ev)


@pytest.fixture
def aia(problem):
    def build(**kw):
        params = ImmuneParameters(**({"population": 16} | kw))
        return ImmuneAlgorithm(problem, params, np.random.default_rng(5))
    return build


def empty_group(n_var=36, nbits=16):
    return make_group(np.zeros((0, 3)), bits=np.zeros((0, n_var * nbits), dtype=np.uint8))


def box_centre(eps, k):
    """A value in the middle of relative box number k (width log(1 + eps) in log space)."""
    return float(np.exp((k + 0.5) * np.log1p(eps)))


def test_memory_drops_duplicate_antibodies(aia, rng):
    alg = aia(screening_threshold=0.0)                    # no box screening: only dedup
    F = np.array([[10.0, 600.0, 1e-3], [20.0, 500.0, 1e-4], [30.0, 550.0, 1e-5]])
    bits = random_bits(rng, 3, 36 * 16)
    group = make_group(np.vstack([F, F[:2]]), bits=np.vstack([bits, bits[:2]]))
    mem = alg._update_memory(empty_group(), group)
    assert len(mem) == 3
    rows = {m.tobytes() for m in mem.bits}
    assert len(rows) == 3 and rows == {b.tobytes() for b in bits}
    # the memory itself passed again through the update keeps no duplicate either
    again = alg._update_memory(mem, group)
    assert len(again) == 3


def test_memory_keeps_one_antibody_per_epsilon_box(aia):
    eps = 0.1
    alg = aia(screening_threshold=eps)
    t, e, j = box_centre(eps, 30), box_centre(eps, 66), box_centre(eps, -80)
    d = 0.01                                        # well inside the box (width ~0.095)
    F = np.array([
        [t * (1 - 2 * d), e * (1 + d), j],          # a: nearer the box's ideal corner
        [t * (1 + d), e * (1 - d / 2), j],          # b: same box, not dominated by a
        [t * 0.5, e * 3.0, j * 5.0],                # extremes elsewhere, so a, b are no extreme
        [t * 3.0, e * 0.5, j * 5.0],
        [t * 3.0, e * 3.0, j * 0.2],
    ])
    S = search_objectives(F)
    assert len(nondominated(S)) == 5
    mem = alg._update_memory(empty_group(), make_group(F))
    kept = {tuple(f) for f in mem.F}
    assert tuple(F[0]) in kept and tuple(F[1]) not in kept
    assert len(mem) == 4
    # with the same screening through pareto.epsilon_screen
    np.testing.assert_array_equal(epsilon_screen(S, eps), [0, 2, 3, 4])


def test_screening_always_keeps_the_extremes():
    eps = 0.1
    t, e, j = box_centre(eps, 30), box_centre(eps, 66), box_centre(eps, -80)
    d = 0.01
    F = np.array([
        [t * (1 - d), e * (1 + 2 * d), j * (1 + 2 * d)],    # c: least time, far from corner
        [t * (1 + d / 4), e * (1 - d), j * (1 - d)],        # d: same box, nearer the corner
    ])
    S = search_objectives(F)
    np.testing.assert_array_equal(epsilon_screen(S, eps), [0, 1])
    # a memory limit drops the most crowded rows, never an extreme
    rng = np.random.default_rng(3)
    t = 10 + 50 * rng.random(200)
    G = search_objectives(np.column_stack([t, 30000.0 / t, 10.0 ** rng.uniform(-4, -1, 200)]))
    keep = epsilon_screen(G, 1e-6, limit=8)
    assert len(keep) == 8
    assert set(np.argmin(G, axis=0)) <= set(keep)


def test_epsilon_screen_one_survivor_per_occupied_box(rng):
    # a random non-dominated cloud on the plane t * E = const, spread over several boxes
    t = 10 + 50 * rng.random(400)
    F = np.column_stack([t, 30000.0 / t, 10.0 ** rng.uniform(-4, -1, 400)])
    S = search_objectives(F)
    S = S[nondominated(S)]
    eps = 0.1
    keep = epsilon_screen(S, eps)
    logs = np.column_stack([np.log(S[:, 0]), np.log(S[:, 1]), S[:, 2] * np.log(10)])
    boxes = np.floor(logs / np.log1p(eps))
    extremes = set(np.unique(np.argmin(S, axis=0)))
    plain = [i for i in keep if i not in extremes]
    kept_boxes = [tuple(b) for b in boxes[plain]]
    assert len(kept_boxes) == len(set(kept_boxes)), "two survivors share a box"
    occupied = {tuple(b) for b in boxes}
    assert occupied == {tuple(b) for b in boxes[keep]}, "an occupied box lost every member"
    assert extremes <= set(keep)
    # the survivor of each box is the one nearest the box's ideal corner
    offset = (logs / np.log1p(eps) - boxes).sum(axis=1)
    for i in plain:
        same = np.flatnonzero(np.all(boxes == boxes[i], axis=1))
        assert offset[i] == offset[same].min()


def test_memory_is_nondominated_and_feasible_first(aia, rng):
    alg = aia(screening_threshold=0.0)
    F = rng.random((60, 3)) + 0.5
    violation = np.where(rng.random(60) < 0.5, 0.2, 0.0)
    F[violation > 0] *= 0.1                         # the infeasible rows dominate everything
    mem = alg._update_memory(empty_group(), make_group(F, violation))
    assert np.all(mem.violation() == 0), "an infeasible antibody entered a memory with feasible ones"
    feas = F[violation == 0]
    expected = feas[nondominated(search_objectives(feas))]
    assert {tuple(f) for f in mem.F} == {tuple(f) for f in expected}
    assert len(nondominated(search_objectives(mem.F))) == len(mem)


def test_memory_of_an_infeasible_pool_is_its_least_violating_antibodies(aia, rng):
    alg = aia()
    F = rng.random((20, 3)) + 0.5
    violation = rng.random(20) + 0.1
    violation[[4, 11]] = 0.01
    mem = alg._update_memory(empty_group(), make_group(F, violation))
    assert len(mem) == 2
    np.testing.assert_allclose(mem.violation(), 0.01)


def test_memory_screening_on_the_real_problem(aia):
    alg = aia(population=40)
    alg.start()
    mem = alg.memory
    assert len(mem) >= 1 and len(mem) <= alg.params.memory_limit
    S = search_objectives(mem.F)
    if mem.violation().max() == 0:
        assert len(nondominated(S)) == len(mem)
    # the memory is a subset of the group and keeps the group's best of each objective among
    # its feasible members
    group_rows = {b.tobytes() for b in alg.group.bits}
    assert all(b.tobytes() in group_rows for b in mem.bits)
    feas = alg.group.violation() == 0
    if feas.any():
        assert np.all(mem.violation() == 0)
        for k in range(3):
            assert mem.F[:, k].min() == alg.group.F[feas, k].min()


def test_memory_limit_truncates_but_keeps_the_extremes(aia, rng):
    alg = aia(screening_threshold=0.0, memory_limit=10)
    t = 10 + 50 * rng.random(200)
    F = np.column_stack([t, 30000.0 / t, 10.0 ** rng.uniform(-4, -1, 200)])
    mem = alg._update_memory(empty_group(), make_group(F))
    assert len(mem) == 10
    for k in range(3):
        assert mem.F[:, k].min() == F[:, k].min()


# ---------------------------------------------------------------------------------------------
# step 5: the expected reproduction rate


def test_reproduction_rate_sums_to_one(rng):
    A = 1.0 / (1.0 + rng.integers(0, 6, 50))
    C = rng.integers(1, 51, 50) / 50
    for alpha in (0.0, 0.3, 0.7, 1.0):
        P = reproduction_rate(A, C, alpha)
        assert P.sum() == pytest.approx(1.0, abs=1e-12)
        assert np.all(P >= 0)


def test_reproduction_rate_grows_with_affinity_and_falls_with_concentration():
    A = np.array([1.0, 0.5, 1 / 3, 0.25])
    C = np.full(4, 0.5)
    P = reproduction_rate(A, C, 0.7)
    assert np.all(np.diff(P) < 0)                  # same concentration: higher affinity wins
    C = np.array([0.1, 0.2, 0.5, 1.0])
    P = reproduction_rate(np.ones(4), C, 0.7)
    assert np.all(np.diff(P) < 0)                  # same affinity: denser antibody loses


def test_reproduction_rate_alpha_limits():
    A = np.array([1.0, 0.5, 0.25])
    C = np.array([0.2, 0.4, 1.0])
    np.testing.assert_allclose(reproduction_rate(A, C, 1.0), A / A.sum())
    np.testing.assert_allclose(reproduction_rate(A, C, 0.0), (1 / C) / (1 / C).sum())
    np.testing.assert_allclose(reproduction_rate(A, C, 0.25),
                               0.25 * A / A.sum() + 0.75 * (1 / C) / (1 / C).sum())


# ---------------------------------------------------------------------------------------------
# step 6: crossover and elitist crossover


def blocks(B, bits):
    return B.reshape(len(B), -1, bits)


def test_crossover_children_take_whole_variables_from_their_parents(rng):
    bits, n_var, n = 8, 12, 30
    parents = random_bits(rng, n, n_var * bits)
    children = crossover(parents, parents[:0], 1.0, 0.0, bits, rng)
    P, C = blocks(parents, bits), blocks(children, bits)
    partner = np.roll(P, -1, axis=0)
    from_self = np.all(C == P, axis=2)
    from_partner = np.all(C == partner, axis=2)
    assert np.all(from_self | from_partner), "a variable mixes the bits of two parents"
    # with rate 1 about half of the variables come from the partner
    share = (from_partner & ~from_self).mean()
    assert 0.35 < share < 0.65


def test_crossover_rate_zero_gives_copies(rng):
    parents = random_bits(rng, 20, 10 * 16)
    memory = random_bits(rng, 5, 10 * 16)
    for elitist in (0.0, 1.0):
        np.testing.assert_array_equal(crossover(parents, memory, 0.0, elitist, 16, rng), parents)
    out = crossover(parents, memory, 0.0, 0.5, 16, rng)
    assert out is not parents


def test_elitist_crossover_takes_its_partner_from_memory(rng):
    bits, n_var = 8, 10
    parents = np.zeros((25, n_var * bits), dtype=np.uint8)
    parents[:, ::2] = 1                                          # every parent the same pattern
    memory = random_bits(rng, 4, n_var * bits)
    memory[:, 0] = 0                                             # unlike any parent
    children = crossover(parents, memory, 1.0, 1.0, bits, rng)
    P, C, M = blocks(parents, bits), blocks(children, bits), blocks(memory, bits)
    for i in range(len(C)):
        own = np.all(C[i] == P[i], axis=1)
        # one memory cell supplies every variable that is not the child's own
        assert any(np.all(own | np.all(C[i] == M[m], axis=1)) for m in range(len(M)))
    assert not np.array_equal(children, parents)
    # an empty memory falls back to the ordinary partner
    again = crossover(parents, parents[:0], 1.0, 1.0, bits, rng)
    np.testing.assert_array_equal(again, parents)   # all parents equal: children equal them


def test_crossover_does_not_modify_its_inputs(rng):
    parents = random_bits(rng, 10, 64)
    memory = random_bits(rng, 3, 64)
    p0, m0 = parents.copy(), memory.copy()
    crossover(parents, memory, 1.0, 0.5, 8, rng)
    np.testing.assert_array_equal(parents, p0)
    np.testing.assert_array_equal(memory, m0)


# ---------------------------------------------------------------------------------------------
# step 7: mutation


def test_mutation_rate_zero_is_the_identity(rng):
    B = random_bits(rng, 40, 36 * 16)
    np.testing.assert_array_equal(mutate(B, 0.0, 16, rng), B)


def test_mutation_flips_only_chosen_antibodies(rng):
    n, bits, length = 400, 16, 36 * 16
    B = random_bits(rng, n, length)
    twin = copy.deepcopy(rng)
    out = mutate(B, 0.3, bits, rng)
    assert out.dtype == np.uint8 and set(np.unique(out)) <= {0, 1}
    changed = np.any(out != B, axis=1)
    # the antibodies chosen are those of the first draw (one uniform number per antibody)
    chosen = twin.random(n) < 0.3
    assert not np.any(changed & ~chosen), "an antibody that was not chosen mutated"
    # about 30 % mutate; a mutating one flips about 1/bits of its bits (36 on average)
    assert 0.22 < changed.mean() < 0.38
    flips = (out != B)[changed].sum(axis=1)
    assert 28 < flips.mean() < 44
    # rate 1: every antibody mutates
    assert np.all(np.any(mutate(B, 1.0, bits, rng) != B, axis=1))


# ---------------------------------------------------------------------------------------------
# the stepper: state() / restore() round trip


def snapshot(alg):
    return (alg.generation, alg.evaluations, alg.group.bits.copy(), alg.group.F.copy(),
            alg.memory.bits.copy(), alg.memory.F.copy(), alg.memory.X.copy())


def assert_same(a, b):
    assert a[0] == b[0] and a[1] == b[1]
    for x, y in zip(a[2:], b[2:]):
        np.testing.assert_array_equal(x, y)


def test_state_restore_round_trip_gives_identical_generations(problem):
    params = ImmuneParameters(population=16)
    alg = ImmuneAlgorithm(problem, params, np.random.default_rng(11))
    alg.start()
    for _ in range(2):
        alg.step()
    from hexaplan.optimize import checkpoint

    # as a checkpoint stores it: arrays and JSON
    state = checkpoint.unpack(checkpoint.pack({"state": alg.state(), "history": []}))["state"]
    before = snapshot(alg)
    after = []
    for _ in range(3):
        alg.step()
        after.append(snapshot(alg))

    other = ImmuneAlgorithm(problem, params, np.random.default_rng(999))
    other.restore(state)
    assert_same(snapshot(other), before)       # the restored memory is the saved one
    for expected in after:
        other.step()
        assert_same(snapshot(other), expected)


def test_same_seed_same_generations(problem):
    params = ImmuneParameters(population=12)
    runs = []
    for _ in range(2):
        alg = ImmuneAlgorithm(problem, params, np.random.default_rng(4))
        alg.start()
        alg.step()
        alg.step()
        runs.append(snapshot(alg))
    assert_same(*runs)


def test_a_generation_keeps_the_population_and_counts_evaluations(problem):
    params = ImmuneParameters(population=14)
    alg = ImmuneAlgorithm(problem, params, np.random.default_rng(2))
    alg.start()
    for g in range(1, 4):
        alg.step()
        assert alg.generation == g
        assert len(alg.group) == 14
        assert alg.evaluations == 14 * (g + 1)
        X, ev = alg.front()
        assert len(X) == len(alg.memory) >= 1
        np.testing.assert_array_equal(X, decode_bits(alg.memory.bits, alg.lower, alg.upper, 16))
        if ev.feasible.any():
            assert ev.feasible.all()
            assert len(pareto.nondominated(search_objectives(ev.F))) == len(ev.F)


def test_a_clone_equal_to_a_scored_antibody_is_not_scored_again(problem):
    """Unchanged clones (and repeats within a generation) take the scores they already have:
    fewer rows go to the evaluator, and every antibody's scores are exactly those of scoring
    it afresh."""
    scored = []

    def evaluate(X):
        scored.append(len(X))
        return problem.evaluate(X)

    params = ImmuneParameters(population=40, mutation=0.05, crossover=0.3)
    alg = ImmuneAlgorithm(problem, params, np.random.default_rng(3), evaluate=evaluate)
    alg.start()
    for _ in range(4):
        alg.step()
    assert scored[0] == 40 and min(scored[1:]) < 40          # low rates: many unchanged clones
    assert alg.evaluations == 40 * 5                         # antibodies scored, cached or not
    fresh = problem.evaluate(alg.group.X)
    np.testing.assert_array_equal(alg.group.F, fresh.F)
    np.testing.assert_array_equal(alg.group.U, fresh.utilisation)
    np.testing.assert_array_equal(alg.group.E, fresh.energies)
    repeated = np.vstack([alg.group.bits[:3], alg.group.bits[:3]])
    before = len(scored)
    alg.group = alg.memory = None
    again = alg._evaluate(repeated)                          # no group: only in-batch repeats
    assert scored[before:] == [3]
    np.testing.assert_array_equal(again.F[:3], again.F[3:])


def test_epsilon_screen_boxes_every_objective():
    """Screening built its boxes from the first three columns: a fourth objective's trade-off
    (4.5 times less of it, in the same time/energy/jerk box) was dropped."""
    eps = 0.1
    t, e, j = box_centre(eps, 30), box_centre(eps, 66), box_centre(eps, -80)
    F = np.array([[t, e, j, 100.0],                           # best in time, energy, jerk
                  [t * 1.001, e * 1.001, j * 1.001, 22.0],     # the same box of those three
                  [t * 2.0, e * 2.0, j * 2.0, 5.0]])           # best in the fourth
    for log in ((False, False, True, False), (False, False, True, True)):
        S = search_objectives(F, log)
        np.testing.assert_array_equal(epsilon_screen(S[:, :3], eps, log=log[:3]), [0, 2])
        np.testing.assert_array_equal(epsilon_screen(S, eps, log=log), [0, 1, 2])
