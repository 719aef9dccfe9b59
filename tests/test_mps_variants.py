"""Every registered variant runs 20 steps of a coarse dam break without failing."""
import numpy as np
import pytest

from mps.step import MpsSolver
from mps.variants import DEFAULTS, PRESSURE_SOLVERS, REGISTRIES, required_settings
from slosh.case import load_case

VARIANTS = [(key, name) for key, registry in REGISTRIES.items() for name in registry]


def coarse_dambreak(overrides):
    return load_case("dambreak-martin-moyce", ["mps.spacing=0.0057"] + overrides)


@pytest.mark.parametrize("key,name", VARIANTS, ids=[f"{k}={n}" for k, n in VARIANTS])
def test_variant_runs_20_steps(key, name):
    needs = [f"mps.{k}='{v}'" for k, v in required_settings(key, name).items()]
    solver = MpsSolver(coarse_dambreak([f"mps.{key}='{name}'", *needs]))
    for _ in range(20):
        stats = solver.step()
    nf = solver.n_fluid
    assert np.isfinite(solver.position[:nf]).all() and np.isfinite(solver.pressure).all()
    assert stats.unknowns > 0 and solver.pressure.max() > 0


@pytest.mark.parametrize("name", sorted(PRESSURE_SOLVERS))
def test_pressure_solvers_agree(name):
    """All linear solvers give the same pressure to solver tolerance (relative 1e-6 of max)."""
    reference = MpsSolver(coarse_dambreak(["mps.pressure_solver='direct'"]))
    other = MpsSolver(coarse_dambreak([f"mps.pressure_solver='{name}'"]))
    for _ in range(5):
        reference.step()
        other.step()
    scale = reference.pressure.max()
    np.testing.assert_allclose(other.pressure, reference.pressure, atol=1e-6 * scale)


def test_defaults_are_mlparticle_sjtu():
    assert DEFAULTS["weight"] == "zhang-wan-2011" and DEFAULTS["gradient"] == "tanaka-masunaga-2010"
    case = load_case("hydrostatic")
    assert all(getattr(case.mps, key) == value for key, value in DEFAULTS.items())


def _pressure_matrix():
    """The pressure matrix of the coarse dam break after 5 steps (walls and surface in it)."""
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        solver = MpsSolver(coarse_dambreak([]))
        for _ in range(5):
            solver.step()
    return kept["matrix"].tocsr()   # the full matrix (the solver keeps its half)


def test_sparsified_preconditioner_matrix_keeps_row_sums_and_symmetry():
    from mps.pressure import sparsified  # noqa: PLC0415
    a = _pressure_matrix()
    assert sparsified(a, 0.0) is a
    f = sparsified(a, 0.25)
    # fewer couplings (the weak outer ring of the 4.01 l0 Laplacian goes), every row keeps
    # at least one of its own, and the lumping keeps the row sums to round-off
    assert f.nnz < 0.6 * a.nnz
    ones = np.ones(a.shape[0])
    np.testing.assert_allclose(f @ ones, a @ ones, atol=1e-10 * abs(a.diagonal()).max())
    assert abs(f - f.T).max() <= 1e-12 * abs(a.diagonal()).max()
    coupled = np.diff(a.indptr) > 1
    assert (np.diff(f.indptr)[coupled] > 1).all()


def test_sparsified_in_chunks_equals_one_pass(monkeypatch):
    """The chunked weak-coupling test gives the same arrays whatever the chunk; a row whose
    every coupling is weak (here row 0: couplings of 1 to rows whose largest is 100) is
    kept whole, and the lumping goes into each row's own diagonal."""
    import scipy.sparse as sp  # noqa: PLC0415
    import mps.pressure as pressure  # noqa: PLC0415
    a = _pressure_matrix()
    monkeypatch.setattr(pressure, "SPARSIFY_CHUNK", 1 << 40)
    whole = pressure.sparsified(a, 0.25)
    monkeypatch.setattr(pressure, "SPARSIFY_CHUNK", 7)
    chunked = pressure.sparsified(a, 0.25)
    for name in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
    small = sp.csr_matrix(np.array([[2.0, -1.0, -1.0, 0.0],
                                    [-1.0, 201.0, -100.0, -100.0],
                                    [-1.0, -100.0, 201.0, -100.0],
                                    [0.0, -100.0, -100.0, 200.0]]))
    f = pressure.sparsified(small, 0.25)
    np.testing.assert_array_equal(f.toarray()[0], small.toarray()[0])        # kept whole
    np.testing.assert_array_equal(f.toarray()[1], [0.0, 200.0, -100.0, -100.0])  # 1 lumped


def test_sparsified_from_the_half_is_sparsified_of_the_full():
    """AmgCg sparsifies the half-stored matrix without forming the full one: the same
    couplings kept, the same rows left whole (the 4 x 4 example above, whose row 0 keeps
    its couplings to rows 1 and 2 while their mirrors go), the diagonal's lumped sums to
    round-off (added in another order)."""
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import SymmetricMatrix, sparsified, sparsified_half  # noqa: PLC0415
    small = sp.csr_matrix(np.array([[2.0, -1.0, -1.0, 0.0],
                                    [-1.0, 201.0, -100.0, -100.0],
                                    [-1.0, -100.0, 201.0, -100.0],
                                    [0.0, -100.0, -100.0, 200.0]]))
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        solver = MpsSolver(coarse_dambreak([]))
        for _ in range(5):
            solver.step()
    # and a matrix without couplings (a lone row in a block of its own)
    halves = [SymmetricMatrix(sp.triu(small, 1, format="csr"), small.diagonal()), kept["matrix"],
              SymmetricMatrix(sp.csr_matrix((3, 3)), np.array([1.0, 2.0, 3.0]))]
    for half in halves:
        full = half.tocsr()
        for drop in (0.0, 0.25):
            mine, theirs = sparsified_half(half, drop), sparsified(full, drop)
            np.testing.assert_array_equal(mine.indptr, theirs.indptr)
            np.testing.assert_array_equal(mine.indices, theirs.indices)
            np.testing.assert_allclose(mine.data, theirs.data, rtol=1e-14, atol=0)


@pytest.mark.parametrize("drop", ["0.0", "0.25"])
def test_preconditioner_drop_keeps_the_solution(drop):
    """The drop changes the preconditioner, not the system: pressures agree with the direct
    solve to the solver tolerance (relative 1e-6 of the maximum, as above)."""
    reference = MpsSolver(coarse_dambreak(["mps.pressure_solver='direct'"]))
    other = MpsSolver(coarse_dambreak([f"mps.preconditioner_drop={drop}"]))
    for _ in range(5):
        reference.step()
        other.step()
    np.testing.assert_allclose(other.pressure, reference.pressure, atol=1e-6 * reference.pressure.max())


@pytest.mark.parametrize("shuffled", [False, True])
def test_half_stored_matrix_is_the_full_laplacian_system(shuffled):
    """The pressure matrix is kept as its strict half U (one entry per pair) and its
    diagonal: the full matrix it stands for, and its products, must be those of the
    system assembled entry by entry (both mirrors of every pair, the diagonal), for pairs
    in the neighbour list's order (sorted, in two segments: the pattern keeps no map) and
    in any other (a map from pairs to entries)."""
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import CsrPattern, assemble_pattern  # noqa: PLC0415
    rng = np.random.default_rng(5)
    n = 40
    pairs = sorted({(int(a), int(b)) for a, b in rng.integers(0, n, (300, 2)) if a < b})
    pi, pj = (np.array(c, dtype=np.intp) for c in zip(*pairs))
    w = rng.uniform(0.1, 2.0, len(pi))
    if shuffled:
        order = rng.permutation(len(pi))
        pi, pj, w = pi[order], pj[order], w[order]
    unknown = rng.random(n) < 0.8
    cut = len(pi) // 2
    segments = (pi[:cut], pi[cut:]), (pj[:cut], pj[cut:]), (w[:cut], w[cut:])
    pattern = CsrPattern(segments[0], segments[1], n)
    assert (pattern.order is None) == (not shuffled)
    a = assemble_pattern(pattern, *segments, unknown, 1e-3, 2.0)
    both = unknown[pi] & unknown[pj]
    diag = np.bincount(pi, w, minlength=n) + np.bincount(pj, w, minlength=n)
    diag = np.where(unknown, 2.0 * diag + 1e-3, 2.0 * np.median(diag[unknown]))
    off = -2.0 * w * both
    reference = sp.coo_matrix((np.concatenate([off, off, diag]),
                               (np.concatenate([pi, pj, np.arange(n)]), np.concatenate([pj, pi, np.arange(n)]))),
                              shape=(n, n)).toarray()
    np.testing.assert_allclose(a.tocsr().toarray(), reference, rtol=1e-14, atol=0)   # sums in another order
    assert a.nnz == np.count_nonzero(reference)
    x = rng.standard_normal((n, 2))
    np.testing.assert_allclose(a @ x[:, 0], reference @ x[:, 0], rtol=1e-13)
    np.testing.assert_allclose(a @ x, reference @ x, rtol=1e-13)
    np.testing.assert_allclose(a.diagonal(), np.diag(reference), rtol=1e-14)


def test_unanchored_finds_pockets_without_a_surface_neighbour():
    from mps.pressure import CsrPattern, assemble_pattern, unanchored
    # particles 0-1-2 in a chain with 2 on the free surface; 3-4-5 a closed pocket; 6 alone
    pi = np.array([0, 1, 3, 4, 3])
    pj = np.array([1, 2, 4, 5, 5])
    w = np.ones(5)
    unknown = np.array([True, True, False, True, True, True, True])
    matrix = assemble_pattern(CsrPattern(pi, pj, 7), pi, pj, w, unknown, 0.0, 1.0)
    # the pocket's block (and the lone unknown's zero row) is singular: only those
    np.testing.assert_array_equal(unanchored(matrix, unknown), [False, False, False, True, True, True, True])
    # the same through the sparser graph of `near` pairs: the whole graph, or a part of
    # it whose component {0, 1} holds no anchored row (the search then falls back to
    # the matrix's own components)
    for near in [(pi, pj), (pi[[0, 2, 3, 4]], pj[[0, 2, 3, 4]])]:
        np.testing.assert_array_equal(unanchored(matrix, unknown, near=near),
                                      [False, False, False, True, True, True, True])
    # with compressibility (a positive diagonal term) every block is anchored
    matrix = assemble_pattern(CsrPattern(pi, pj, 7), pi, pj, w, unknown, 1e-3, 1.0)
    assert not unanchored(matrix, unknown).any()
    assert not unanchored(matrix, unknown, near=(pi[:1], pj[:1])).any()


def test_csr_order_check_across_blocks(monkeypatch):
    """_in_csr_order checks the pairs in blocks of PAIR_CHUNK, each against the last
    pair of the block before: with blocks of 4 pairs, an order that breaks (or repeats a
    pair) exactly at a block's edge, or between two segments, must still be caught."""
    import mps.pressure as pressure  # noqa: PLC0415
    monkeypatch.setattr(pressure, "PAIR_CHUNK", 4)
    i = np.array([0, 0, 1, 1, 2, 2, 2, 3, 4], dtype=np.int32)
    j = np.array([1, 3, 2, 4, 3, 5, 6, 4, 5], dtype=np.int32)
    assert pressure._in_csr_order((i,), (j,), 7)
    assert pressure._in_csr_order((i[:5], i[5:]), (j[:5], j[5:]), 7)
    for k in (3, 4, 5):      # swap pairs k and k + 1: the break at, before and after an edge
        order = np.arange(len(i))
        order[[k, k + 1]] = order[[k + 1, k]]
        assert not pressure._in_csr_order((i[order],), (j[order],), 7), k
    repeated = np.insert(np.arange(len(i)), 4, 3)     # pair 3 again, first in its block
    assert not pressure._in_csr_order((i[repeated],), (j[repeated],), 7)
    assert not pressure._in_csr_order((i[4:], i[:4]), (j[4:], j[:4]), 7)


def test_blocked_assembly_and_pocket_search_do_not_depend_on_the_block(monkeypatch):
    """The assembly's unknown mask and the pocket search's edges are gathered in blocks
    of PAIR_CHUNK pairs (2^16: the coarse cases fit in one).  With blocks of 31 pairs,
    many edges inside every segment, a step's matrix must be the same bit for bit and
    the pocket search's answer the same."""
    import mps.pressure as pressure  # noqa: PLC0415
    import mps.step as step_module  # noqa: PLC0415
    results = {}
    for chunk in (pressure.PAIR_CHUNK, 31):
        monkeypatch.setattr(pressure, "PAIR_CHUNK", chunk)
        seen = {}
        solver = MpsSolver(coarse_dambreak([]))
        original = solver.walls.graph_pairs

        def keep(small, original=original, seen=seen):
            seen["near"] = original(small)
            return seen["near"]

        solver.walls.graph_pairs = keep
        with step_module.last_pressure_matrix() as kept:
            for _ in range(3):
                solver.step()
        a = kept["matrix"]
        unknown = ~solver.surface[:a.shape[0]]
        # a made-up unknown set with pockets: every third candidate a surface particle
        sparse_unknown = unknown & (np.arange(a.shape[0]) % 3 != 0)
        (i, _), (j, _) = seen["near"]          # the small-radius segment
        results[chunk] = (a.upper.copy(), a.diag.copy(), solver.pressure.copy(),
                          pressure._kept_edges(i, j, sparse_unknown, a.shape[0], None),
                          pressure._near_components(seen["near"], sparse_unknown, a.shape[0])[1])
    (u1, d1, p1, e1, l1), (u2, d2, p2, e2, l2) = results.values()
    assert len(i) > 30 * 31, len(i)
    for name in ("data", "indices", "indptr"):
        np.testing.assert_array_equal(getattr(u1, name), getattr(u2, name))
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(p1, p2)
    for x, y in zip(e1, e2):                  # the same edges, in the same order
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(l1, l2)


def test_near_components_join_segments_through_their_labels():
    """The pocket search's sparser graph is taken segment by segment, each segment's
    edges joining the components of the ones before (sorted segments as CSR directly,
    others through COO): the chain 0-1 | 1-2 across two segments is one component, 3
    (no edge) and 4 (an edge to a non-unknown, 5) are alone, and a pair with an index
    beyond the matrix (a dummy) is left out."""
    from mps.pressure import _near_components  # noqa: PLC0415
    unknown = np.array([True, True, True, True, True, False])
    near = ((np.array([0, 4, 5]), np.array([2, 1])), (np.array([1, 5, 9]), np.array([1, 2])))
    count, labels = _near_components(near, unknown, 6)
    assert labels[0] == labels[1] == labels[2]
    assert len({labels[0], labels[3], labels[4], labels[5]}) == 4 and count == 4
    # an unsorted first segment gives the same components
    count2, labels2 = _near_components(((np.array([4, 0, 5]), np.array([2, 1])),
                                        (np.array([5, 1, 9]), np.array([1, 2]))), unknown, 6)
    assert count2 == count and all((labels2 == labels2[k]).tolist() == (labels == labels[k]).tolist()
                                   for k in range(6))


def test_unanchored_through_a_sparser_graph_falls_back_where_it_must():
    """A chain 0-1-2-3 with 3 on the surface is anchored through 2; given only the
    pair 0-1, the sparser graph's component {0, 1} holds no anchored row, so the
    matrix's own components must decide: no pocket.  And on a solver's matrix, with the
    pairs the solver passes (small-radius and wall-wall pairs, dummies among them),
    the answer is the plain search's."""
    from mps.pressure import CsrPattern, assemble_pattern, unanchored
    from mps.step import last_pressure_matrix
    pi, pj = np.array([0, 1, 2]), np.array([1, 2, 3])
    unknown = np.array([True, True, True, False])
    matrix = assemble_pattern(CsrPattern(pi, pj, 4), pi, pj, np.ones(3), unknown, 0.0, 1.0)
    assert not unanchored(matrix, unknown, near=(pi[:1], pj[:1])).any()
    solver = MpsSolver(coarse_dambreak([]))
    seen = {}
    original = solver.walls.graph_pairs

    def keep(small):
        seen["near"] = original(small)
        return seen["near"]

    solver.walls.graph_pairs = keep
    with last_pressure_matrix() as kept:
        for _ in range(3):
            solver.step()
    a = kept["matrix"]
    n = a.shape[0]
    unknown = ~solver.surface[:n]    # the last step's unknowns
    # dummies are in the pairs and must be left out
    assert max(part.max() for part in seen["near"][1]) >= n
    np.testing.assert_array_equal(unanchored(a, unknown, near=seen["near"]), unanchored(a, unknown))


def test_particles_behind_a_wall_face_are_mirrored_back():
    """mps.wall_reflection: a fluid particle put 0.3 l0 behind the left wall face and one
    inside a bottom baffle are mirrored across the nearest face (not a face on the tank's
    walls), their velocity into the solid reversed and scaled by the restitution; a
    particle in the liquid is left alone; wall_reflection = false leaves all three."""
    import tomllib  # noqa: PLC0415
    from slosh.case import CASES_DIR, case_from_dict  # noqa: PLC0415
    data = tomllib.loads((CASES_DIR / "spheric10-roof.toml").read_text())
    data["tank"]["baffles"] = [{"orientation": "bottom", "position": 0.3, "size": 0.15}]
    data["mps"] = {"spacing": 0.01}
    data["motion"] = {"kind": "none"}   # walls at rest: the relative velocity is the velocity
    for reflect in (True, False):
        data["mps"]["wall_reflection"] = reflect
        s = MpsSolver(case_from_dict(data))
        l0, e = s.l0, s.cfg.collision_restitution
        (x0, y0), (x1, y1) = s.solid_boxes[0]
        k_wall, k_baffle, k_free = 0, 1, s.n_fluid // 2
        tank = s.fluid_tank_frame()
        tank[k_wall] = [-0.3 * l0, 0.05]
        tank[k_baffle] = [x0 + 0.2 * l0, 0.5 * y1]     # nearest face: the plate's left one
        s.position[:s.n_fluid] = s.motion.to_inertial(tank, s.t)
        s.velocity[[k_wall, k_baffle, k_free]] = [[-1.0, 0.5], [2.0, 0.0], [0.3, 0.1]]
        before = s.position[k_free].copy()
        n = s._reflect_off_walls(s.t) if reflect else 0
        after = s.fluid_tank_frame()
        if not reflect:
            assert s.cfg.wall_reflection is False
            continue
        assert n == 2 and s.wall_reflections == 2
        np.testing.assert_allclose(after[k_wall], [0.3 * l0, 0.05], atol=1e-12)
        np.testing.assert_allclose(after[k_baffle], [x0 - 0.2 * l0, 0.5 * y1], atol=1e-12)
        np.testing.assert_allclose(s.velocity[k_wall], [e * 1.0, 0.5], atol=1e-12)
        np.testing.assert_allclose(s.velocity[k_baffle], [-e * 2.0, 0.0], atol=1e-12)
        np.testing.assert_array_equal(s.position[k_free], before)


def test_particle_inside_a_3d_obstacle_is_mirrored_across_its_nearest_face():
    """An obstacle box in 3D (tank.obstacles): a fluid particle put inside it, nearest
    its face across the width (z), is mirrored across that face, its velocity into the
    box reversed and scaled by the restitution; the box's floor face (on the tank's own
    bottom) is never the one chosen."""
    from slosh.case import case_from_dict  # noqa: PLC0415
    data = {"tank": {"length": 0.4, "height": 0.2, "width": 0.2, "dimension": 3,
                     "obstacles": [{"x": [0.2, 0.28], "y": [0.0, 0.08], "z": [0.06, 0.14]}]},
            "liquid": {"depth": 0.1}, "motion": {"kind": "none"}, "run": {"duration": 0.01},
            "mps": {"spacing": 0.01}}
    s = MpsSolver(case_from_dict(data))
    low, high = s.solid_boxes[0]
    np.testing.assert_allclose([low, high], [[0.2, 0.0, 0.06], [0.28, 0.08, 0.14]], atol=1e-12)
    # no fluid particle starts inside the box
    assert not s._in_box(s.fluid_tank_frame(), low, high).any()
    l0, e = s.l0, s.cfg.collision_restitution
    tank = s.fluid_tank_frame()
    k = 0
    tank[k] = [0.24, 0.01, low[2] + 0.2 * l0]     # 0.01 m above the floor, 0.002 m from the z = 0.06 face
    s.position[:s.n_fluid] = s.motion.to_inertial(tank, s.t)
    s.velocity[k] = [0.0, 0.0, 1.5]
    assert s._reflect_off_walls(s.t) == 1
    np.testing.assert_allclose(s.fluid_tank_frame()[k], [0.24, 0.01, low[2] - 0.2 * l0], atol=1e-12)
    np.testing.assert_allclose(s.velocity[k], [0.0, 0.0, -e * 1.5], atol=1e-12)


@pytest.mark.parametrize("drop", [0.0, 0.25])
def test_amg_hierarchy_is_pyamgs_smoothed_aggregation(drop):
    """AmgCg builds the finest level itself (the matrix as its own strength of
    connection, the prolongation smoother without scaled copies of the matrix, its own
    spectral-radius estimate) and hands the coarser ones to pyamg: the finest level must
    be pyamg's own smoothed aggregation of the same matrix.  The aggregates, and so the
    transfers' patterns, must be the same and the candidates bit for bit; the transfers'
    values differ by the two spectral-radius estimates (measured 5e-5 apart on this kind
    of matrix) and round-off, so 1e-3 relative is 20 times that, while a different
    aggregate, candidate or smoother weight moves entries by their own size.  The
    coarser levels are aggregated from the Galerkin matrix with its indices sorted
    (pyamg's product leaves them in another order, and the greedy aggregation follows
    it), so they are held to the level count and to the cycle's worth: CG with either
    hierarchy takes as many iterations, give or take one."""
    import scipy.sparse as sp  # noqa: PLC0415
    import pyamg  # noqa: PLC0415
    from mps.pressure import AmgCg, _cg, csr_levels, level_matrix, sparsified_half  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:   # 20,475 unknowns
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.0015"])).step()
    a = kept["matrix"]
    solver = AmgCg(drop=drop)
    solver._build(a)
    np.random.seed(20120101)
    ref = pyamg.smoothed_aggregation_solver(sparsified_half(a, drop), symmetry="symmetric",
                                            max_coarse=AmgCg.MAX_COARSE, **AmgCg.SMOOTHERS)
    csr_levels(ref)
    # three levels at drop 0.25 (20,475 / 780 / 38 rows), two at 0 (its bigger aggregates)
    assert len(solver.ml.levels) == len(ref.levels) == (3 if drop else 2)
    # the levels are split into their triangles (split_levels), the coarsest kept whole
    for level in solver.ml.levels[:-1]:
        assert level.A is None and level.P is None and level.R.format == "csr"
        assert level.lower.format == level.upper.format == "csr"
    assert solver.ml.levels[-1].A.format == "csr"

    def same(mine, theirs, exact=False):
        mine, theirs = sp.csr_matrix(mine), sp.csr_matrix(theirs)
        for m in (mine, theirs):
            m.sort_indices()
        np.testing.assert_array_equal(mine.indptr, theirs.indptr)
        np.testing.assert_array_equal(mine.indices, theirs.indices)
        if exact:
            np.testing.assert_array_equal(mine.data, theirs.data)
        else:
            np.testing.assert_allclose(mine.data, theirs.data, rtol=1e-3, atol=1e-3 * np.abs(theirs.data).max())

    mine, theirs = solver.ml.levels[0], ref.levels[0]
    same(level_matrix(mine), theirs.A, exact=True)
    np.testing.assert_array_equal(mine.B, theirs.B)
    same(mine.R.T, theirs.P)
    same(mine.R, theirs.R)
    same(level_matrix(solver.ml.levels[1]), ref.levels[1].A)
    b = np.random.default_rng(5).standard_normal(a.shape[0])
    its = [_cg(a, b, None, m, 1e-8, 200)[1] for m in (solver.preconditioner(), ref.aspreconditioner(cycle="V"))]
    assert abs(its[0] - its[1]) <= 1, its


def test_csr_levels_change_the_cycle_by_round_off_only():
    """csr_levels gives pyamg's BSR (1 x 1 blocks) coarse matrices and transfers CSR
    storage: the same entries, and a V-cycle that differs by round-off only (pyamg's
    BSR sweep subtracts each product from b_i in turn, its CSR sweep subtracts their
    sum once): 1e-12 of the result's largest entry is some 10^4 units of round-off, and
    any change of a transfer or of a smoother moves it by far more than that."""
    import pyamg  # noqa: PLC0415
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import AmgCg, csr_levels, sparsified_half, v_cycle  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:   # three levels at max_coarse 500
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.0015"])).step()
    np.random.seed(20120101)
    ml = pyamg.smoothed_aggregation_solver(sparsified_half(kept["matrix"], 0.25), symmetry="symmetric",
                                           max_coarse=AmgCg.MAX_COARSE, **AmgCg.SMOOTHERS)
    assert len(ml.levels) == 3 and ml.levels[1].A.format == "bsr"
    before = [{name: sp.csr_matrix(getattr(level, name)) for name in ("A", "P", "R") if hasattr(level, name)}
              for level in ml.levels]
    b = np.random.default_rng(5).standard_normal(kept["matrix"].shape[0])
    native = v_cycle(ml, b)
    csr_levels(ml)
    for level, old in zip(ml.levels, before):
        for name, matrix in old.items():
            mine = getattr(level, name)
            assert mine.format == "csr"
            assert (abs(mine - matrix)).nnz == 0
    assert np.abs(v_cycle(ml, b) - native).max() < 1e-12 * np.abs(native).max()


def test_spectral_radius_estimate_is_pyamgs():
    """The Lanczos estimate of rho(D^-1 S) that the finest level's smoother uses agrees
    with pyamg's restarted Arnoldi on the scaled copy, and with ARPACK, to 1e-3
    (measured 4e-5 to 2e-4 on 2D and 3D pressure matrices; 15 Lanczos steps instead of
    30 fell 3.7 % short in 2D)."""
    import scipy.sparse.linalg as spla  # noqa: PLC0415
    from pyamg.util.linalg import approximate_spectral_radius  # noqa: PLC0415
    from pyamg.util.utils import get_diagonal, scale_rows  # noqa: PLC0415
    from mps.pressure import sparsified_half, spectral_radius_scaled  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.003"])).step()
    fine = sparsified_half(kept["matrix"], 0.25)
    np.random.seed(1)
    mine = spectral_radius_scaled(fine, fine.diagonal())
    np.random.seed(1)
    theirs = approximate_spectral_radius(scale_rows(fine, get_diagonal(fine, inv=True), copy=True))
    scale = 1 / np.sqrt(fine.diagonal())
    operator = spla.LinearOperator(fine.shape, matvec=lambda x: scale * (fine @ (scale * x)))
    arpack = spla.eigsh(operator, k=1, which="LA", tol=1e-8)[0][0]
    assert abs(mine / theirs - 1) < 1e-3 and abs(mine / arpack - 1) < 1e-3, (mine, theirs, arpack)


def _symmetric_test_matrix(n=400, seed=2):
    import scipy.sparse as sp  # noqa: PLC0415
    m = sp.random(n, n, 0.05, random_state=seed, format="csr")
    return (m + m.T + 10 * sp.eye(n)).tocsr()


def test_product_is_scipys_matmul_bit_for_bit():
    """_product (SciPy's kernel called directly) gives what ``@`` gives, bit for bit,
    for CSR and CSC matrices, and hands anything else to ``@``."""
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import _product  # noqa: PLC0415
    rng = np.random.default_rng(4)
    full = _symmetric_test_matrix()
    x = rng.normal(size=full.shape[0]) * np.exp(rng.uniform(-20, 20, size=full.shape[0]))
    for m in (full, full.tocsc(), sp.random(50, full.shape[0], 0.1, random_state=3, format="csr"),
              sp.random(full.shape[0], 60, 0.1, random_state=4, format="csc").T):
        np.testing.assert_array_equal(_product(m, x if m.shape[1] == len(x) else x[:m.shape[1]]),
                                      m @ (x if m.shape[1] == len(x) else x[:m.shape[1]]))
    # other formats and operands: ``@`` itself
    np.testing.assert_array_equal(_product(full.tocoo(), x), full.tocoo() @ x)
    np.testing.assert_array_equal(_product(full, np.ones((full.shape[0], 2))), full @ np.ones((full.shape[0], 2)))


@pytest.mark.parametrize("x0", ["zero", "given", "none"])
def test_pcg_is_scipys_cg_bit_for_bit(x0):
    """_pcg (CG with the matrix's product and the V-cycle called directly) takes SciPy's
    cg's steps: the same iterate, iteration count, residual and flag bit for bit,
    converged, stopped at maxiter and with a zero right-hand side; on the whole CSR
    matrix and on the half-stored system."""
    import scipy  # noqa: PLC0415
    import scipy.sparse.linalg as spla  # noqa: PLC0415
    from mps.pressure import AmgCg, SymmetricMatrix, _krylov, _pcg  # noqa: PLC0415
    import scipy.sparse as sp  # noqa: PLC0415
    if tuple(int(p) for p in scipy.__version__.split(".")[:2]) < (1, 12):
        pytest.skip("SciPy before 1.12 runs cg in Fortran, in an arithmetic of its own")
    k = 30
    lap = sp.kronsum(sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(k, k)),
                     sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(k, k))).tocsr()
    lap = (lap + 0.01 * sp.eye(k * k)).tocsr()
    rng = np.random.default_rng(6)
    b = rng.normal(size=k * k)
    guess = {"zero": np.zeros_like(b), "given": rng.normal(size=k * k), "none": None}[x0]
    solver = AmgCg()
    solver._build(lap)
    half = SymmetricMatrix(sp.triu(lap, k=1).tocsr(), lap.diagonal())
    for matrix in (lap, half):
        for tol, maxiter, rhs in ((1e-10, 200, b), (1e-14, 3, b), (1e-8, 50, np.zeros_like(b))):
            mine = _pcg(matrix, rhs, guess, solver.preconditioner(), tol, maxiter)
            theirs = _krylov(spla.cg, matrix, rhs, guess, solver.preconditioner(), tol, maxiter)
            np.testing.assert_array_equal(mine[0], theirs[0])
            assert mine[1:] == theirs[1:], (mine[1:], theirs[1:])
    assert _pcg(lap, b, guess, solver.preconditioner(), 1e-14, 3)[3] == 3   # stopped at maxiter


@pytest.mark.parametrize("keep_a_view", [False, True])
def test_triangles_are_the_matrix_in_two_halves(monkeypatch, keep_a_view):
    """triangles: D + L with each row's columns ascending, D + U descending, the
    diagonal: the matrix's own entries, exactly, whatever the block size (blocks of 37
    entries here against 32,768 in the solver), whether the matrix's arrays are taken
    over in place or, held elsewhere too, left alone."""
    import scipy.sparse as sp  # noqa: PLC0415
    import mps.pressure as pressure  # noqa: PLC0415
    monkeypatch.setattr(pressure, "SPARSIFY_CHUNK", 37 << 3)
    full = _symmetric_test_matrix()
    matrix = full.copy()
    held = matrix.data[:5] if keep_a_view else None
    lower, upper, diag = pressure.triangles(matrix)
    if keep_a_view:                   # left as it was, for the view's holder
        assert abs(matrix - full).nnz == 0
    else:
        assert matrix.data is None    # the matrix gave its arrays away
    assert (abs(lower - sp.tril(full)).nnz, abs(upper - sp.triu(full)).nnz) == (0, 0)
    np.testing.assert_array_equal(diag, full.diagonal())
    for m, rising in ((lower, True), (upper, False)):
        for r in range(full.shape[0]):
            c = np.diff(m.indices[m.indptr[r]:m.indptr[r + 1]])
            assert (c > 0).all() if rising else (c < 0).all()
    # the diagonal closes each row of both: the entry the sweep has just updated comes last
    assert (lower.indices[lower.indptr[1:] - 1] == np.arange(full.shape[0])).all()
    assert (upper.indices[upper.indptr[1:] - 1] == np.arange(full.shape[0])).all()
    if held is not None:
        np.testing.assert_array_equal(held, full.data[:5])   # the view is untouched


def test_triangles_refuse_a_row_without_its_diagonal():
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import triangles  # noqa: PLC0415
    m = _symmetric_test_matrix().tolil()
    m[3, 3] = 0
    with pytest.raises(ValueError, match="diagonal"):
        triangles(sp.csr_matrix(m.tocsr()))  # the zero is not stored


@pytest.mark.parametrize("max_coarse", [500, 50])
def test_split_levels_change_the_cycle_by_round_off_only(max_coarse):
    """The V-cycle of a hierarchy split into triangles (the forward sweep on D + L, the
    residual as D x - (D + U) x, the backward sweep of D + U on b - L x, the
    interpolation by R^T) is the whole matrices' cycle to round-off: 1e-12 of the
    result's largest entry is some 10^4 units of it, while a wrong triangle, a sweep in
    the wrong direction or a lost diagonal moves the result by its own size.  CG takes
    the same iterations with either."""
    import copy  # noqa: PLC0415
    import pyamg  # noqa: PLC0415
    from mps.pressure import (AmgCg, _cg, csr_levels, cycle_operator, level_matrix, sparsified,  # noqa: PLC0415
                              split_levels, v_cycle)
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.003"])).step()
    a = kept["matrix"].tocsr()
    ml = pyamg.smoothed_aggregation_solver(sparsified(a, 0.25), symmetry="symmetric", max_coarse=max_coarse,
                                           **AmgCg.SMOOTHERS)
    csr_levels(ml)
    assert len(ml.levels) >= (3 if max_coarse == 50 else 2)
    whole = copy.deepcopy(ml)
    split_levels(ml)
    for mine, theirs in zip(ml.levels, whole.levels):
        assert abs(level_matrix(mine) - theirs.A).nnz == 0
    b = np.random.default_rng(3).standard_normal(a.shape[0])
    plain = v_cycle(whole, b)
    assert np.abs(v_cycle(ml, b) - plain).max() < 1e-12 * np.abs(plain).max()
    assert len({_cg(a, b, None, cycle_operator(m), 1e-8, 200)[1] for m in (whole, ml)}) == 1


def test_amg_leaves_the_callers_matrix_whole():
    """The hierarchy's finest level takes over its matrix's arrays (split_levels): with
    no sparsification (drop 0) of a whole CSR matrix it must take a copy, and the
    caller's matrix, which CG then iterates on, stays as it was."""
    from mps.pressure import AmgCg  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:   # 5,537 unknowns: two levels
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.003"])).step()
    a = kept["matrix"].tocsr()
    before = a.copy()
    b = np.random.default_rng(4).standard_normal(a.shape[0])
    x, info, flag = AmgCg(drop=0.0)(a, b, None, 1e-8, 200)
    assert flag == 0 and abs(a - before).nnz == 0
    assert np.linalg.norm(a @ x - b) < 1e-7 * np.linalg.norm(b)


def test_amg_keeps_the_spectral_radius_until_invalidated(monkeypatch):
    """The prolongation smoother's spectral radius is estimated at the first build and
    kept for the next ones (measured to stay within 1.231-1.271 over whole 2D runs), and
    estimated again after invalidate() (checkpoints), so that a resumed run builds as
    the uninterrupted one does."""
    import mps.pressure as pressure  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        MpsSolver(load_case("dambreak-koshizuka-oka", ["mps.spacing=0.003"])).step()
    calls = []
    estimate = pressure.spectral_radius_scaled
    monkeypatch.setattr(pressure, "spectral_radius_scaled", lambda m, d, *a: calls.append(1) or estimate(m, d, *a))
    solver = pressure.AmgCg()
    solver._build(kept["matrix"])
    rho = solver.rho
    solver._build(kept["matrix"])
    assert len(calls) == 1 and solver.rho == rho and 1.1 < rho < 1.4
    solver.invalidate()
    assert solver.rho is None
    solver._build(kept["matrix"])
    assert len(calls) == 2 and solver.rho == rho     # seeded: the same estimate


@pytest.mark.parametrize("spacing, max_coarse, levels", [(None, 500, 1), (0.003, 500, 2), (0.003, 50, 3)])
def test_v_cycle_is_pyamgs_preconditioner(spacing, max_coarse, levels):
    """mps.pressure.v_cycle applies pyamg's V-cycle without its residual norms: the result
    must be pyamg's own aspreconditioner's, bit for bit, with one, two and more levels."""
    import pyamg  # noqa: PLC0415
    from mps.pressure import AmgCg, sparsified, v_cycle  # noqa: PLC0415
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    if spacing is None:
        a = _pressure_matrix()   # 414 unknowns: one level
    else:
        with last_pressure_matrix() as kept:
            MpsSolver(load_case("dambreak-koshizuka-oka", [f"mps.spacing={spacing}"])).step()
        a = kept["matrix"].tocsr()
    ml = pyamg.smoothed_aggregation_solver(sparsified(a, 0.25), symmetry="symmetric", max_coarse=max_coarse,
                                           **AmgCg.SMOOTHERS)
    assert len(ml.levels) >= levels and (levels > 1 or len(ml.levels) == 1)
    b = np.random.default_rng(3).standard_normal(a.shape[0])
    np.testing.assert_array_equal(v_cycle(ml, b), ml.aspreconditioner(cycle="V") @ b)


def _scripted_amg(monkeypatch, counts, refresh=False):
    """An AmgCg whose CG returns the scripted (iterations, info) pairs and whose builds
    are recorded (by call number) instead of run."""
    import mps.pressure as pressure  # noqa: PLC0415
    script = iter(counts)
    builds, call = [], [0]

    def fake_cg(matrix, rhs, x0, preconditioner, tol, maxiter):
        iterations, info = next(script)
        return x0, iterations, 0.0, info

    def fake_build(self, matrix):
        builds.append(call[0])
        self.ml, self.age = object(), 0

    monkeypatch.setattr(pressure.AmgCg, "krylov", staticmethod(fake_cg))
    monkeypatch.setattr(pressure.AmgCg, "_build", fake_build)
    monkeypatch.setattr(pressure.AmgCg, "preconditioner", lambda self: None)
    monkeypatch.setattr(pressure.AmgCg, "_refresh", lambda self, matrix: refreshes.append(call[0]))
    refreshes = []
    solver = pressure.AmgCg(reuse=8, refresh=refresh)
    solver.refreshes_seen = refreshes

    def solve():
        result = solver(None, np.zeros(1), np.zeros(1), 1e-8, 500)
        call[0] += 1
        return result

    return solver, solve, builds


def test_amg_rebuild_follows_the_rent_or_buy_rule(monkeypatch):
    """The hierarchy is rebuilt once the iterations beyond its first solve's add up to
    BUILD_IN_ITERATIONS (24), and at the age limit (8 solves)."""
    counts = [(10, 0), (16, 0), (18, 0), (20, 0)] + [(10, 0)] * 9
    solver, solve, builds = _scripted_amg(monkeypatch, counts)
    assert solver.BUILD_IN_ITERATIONS == 24
    for _ in counts:
        solve()
    # call 0 builds (base 10); calls 1-3 cost 6 + 8 + 10 = 24 beyond it: call 4 builds;
    # calls 4-11 cost nothing beyond theirs: the age limit makes call 12 build
    assert builds == [0, 4, 12]


def test_amg_refresh_counts_from_the_first_reused_solve(monkeypatch):
    """mps.preconditioner_refresh: every reused solve refreshes the finest level, and
    the rent-or-buy rule counts the iterations beyond the first reused solve's, not the
    fresh one's (a refreshed hierarchy's count jumps at its first reuse and then stays:
    AmgCg._refresh), so a steady 20 against a fresh 10 never pays for a build and the
    age limit rebuilds; growth beyond the first reuse's 20 does."""
    counts = [(10, 0)] + [(20, 0)] * 7 + [(10, 0), (20, 0), (26, 0), (28, 0), (30, 0), (12, 0)]
    solver, solve, builds = _scripted_amg(monkeypatch, counts, refresh=True)
    for _ in counts:
        solve()
    # call 0 builds; 1-7 reuse (1 sets the base, 20); the age limit builds at 8; call 9
    # sets the base (20); 10-12 cost 6 + 8 + 10 = 24 beyond it: call 13 builds
    assert builds == [0, 8, 13]
    assert solver.refreshes_seen == [1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12]


def test_half_lower_is_the_whole_matrix_lower_triangle():
    """half_lower of (U, D) gives triangles' first array, D + L of D + U + U^T, exactly
    (the same entries in the same order), also with explicit zeros and unsorted rows
    in U (kept as stored zeros, which a Gauss-Seidel sweep adds as nothing: the forward
    sweeps are the same bit for bit)."""
    import scipy.sparse as sp  # noqa: PLC0415
    from pyamg import amg_core  # noqa: PLC0415
    from mps.pressure import SymmetricMatrix, half_lower, triangles  # noqa: PLC0415
    full = _symmetric_test_matrix()
    upper = sp.triu(full, k=1).tocsr()
    diag = full.diagonal()
    theirs = triangles(SymmetricMatrix(upper, diag).tocsr())[0]
    mine = half_lower(upper, diag)
    for key in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(mine, key), getattr(theirs, key))
    # an explicit zero and a shuffled row
    zeroed = upper.copy()
    zeroed.data[::7] = 0.0
    r = 5
    a, b = zeroed.indptr[r], zeroed.indptr[r + 1]
    zeroed.indices[a:b], zeroed.data[a:b] = zeroed.indices[a:b][::-1].copy(), zeroed.data[a:b][::-1].copy()
    zeroed.has_sorted_indices = False
    rhs = np.random.default_rng(3).normal(size=full.shape[0])
    results = []
    for lower in (half_lower(zeroed, diag), triangles(SymmetricMatrix(zeroed.sorted_indices(), diag).tocsr())[0]):
        x = np.zeros_like(rhs)
        amg_core.gauss_seidel(lower.indptr, lower.indices, lower.data, x, rhs, 0, len(x), 1)
        results.append(x)
    np.testing.assert_array_equal(*results)


def test_refresh_hands_cg_the_whole_matrix_of_the_half_stored_system():
    """A refreshed hierarchy hands CG the system as one CSR matrix, (D + L) + U: the
    entries of D + U + U^T exactly (SymmetricMatrix.tocsr's arrays), and the solve
    through it converges to the tolerance on the half-stored system itself."""
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import AmgCg, SymmetricMatrix  # noqa: PLC0415
    k = 40   # a 2D five-point Laplacian with Dirichlet rows, 1,600 unknowns: three levels
    lap = sp.kronsum(sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(k, k)),
                     sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(k, k))).tocsr()
    rng = np.random.default_rng(7)
    systems = []
    for _ in range(2):
        upper = sp.triu(lap, k=1).tocsr()
        upper.data *= 1 + 0.2 * rng.random(upper.nnz)   # the next step's weights
        diag = -(np.asarray((upper + upper.T).sum(axis=1)).ravel()) + 0.05
        systems.append(SymmetricMatrix(upper, diag))
    solver = AmgCg(refresh=True)
    b = rng.standard_normal(k * k)
    solver(systems[0], b, np.zeros_like(b), 1e-10, 500)
    assert len(solver.ml.levels) > 1
    product = solver._refresh(systems[1])
    whole = systems[1].tocsr()
    assert isinstance(product, sp.csr_matrix) and product.has_sorted_indices
    for key in ("indptr", "indices", "data"):
        np.testing.assert_array_equal(getattr(product, key), getattr(whole, key))
    # the refreshed level's cycle (residual -U x, the whole matrix's backward sweep) is
    # the triangles' cycle of the same matrix, to round-off (1e-12 of the largest entry)
    from mps.pressure import triangles, v_cycle  # noqa: PLC0415
    mine = v_cycle(solver.ml, b)
    level = solver.ml.levels[0]
    saved = level.lower, level.whole, level.strict
    level.lower, level.upper, level.diag = triangles(systems[1].tocsr())
    level.whole = level.strict = None
    theirs = v_cycle(solver.ml, b)
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12 * np.abs(theirs).max())
    assert not np.array_equal(mine, np.zeros_like(mine))
    level.lower, level.whole, level.strict = saved
    level.upper = level.diag = None
    x, info, flag = solver(systems[1], b, np.zeros_like(b), 1e-10, 500)
    assert flag == 0 and not info.rebuilt and solver.refreshes == 2
    # the residual on the half-stored system, against the tolerance asked for
    assert np.linalg.norm(b - systems[1] @ x) <= 1.01e-10 * np.linalg.norm(b)


def _roof_system():
    """A live pressure system of spheric10-roof 2D at 10 mm (three levels at max_coarse
    500) and the solver whose hierarchy was built from it."""
    from mps.step import last_pressure_matrix  # noqa: PLC0415
    with last_pressure_matrix() as kept:
        solver = MpsSolver(load_case("spheric10-roof", ["mps.spacing=0.01"]))
        for _ in range(3):
            solver.step()
    return kept["matrix"]


def _made_known(matrix, rows):
    """The half-stored system with ``rows`` turned into identity rows (their couplings
    gone from both halves, the diagonal of the other known rows), as assemble_pattern
    writes a particle that came onto the free surface."""
    import scipy.sparse as sp  # noqa: PLC0415
    from mps.pressure import SymmetricMatrix  # noqa: PLC0415
    upper = matrix.upper.tocoo()
    keep = ~(np.isin(upper.row, rows) | np.isin(upper.col, rows))
    new = sp.csr_matrix((upper.data[keep], (upper.row[keep], upper.col[keep])), shape=matrix.shape)
    diag = matrix.diag.copy()
    known_value = diag[~matrix.unknown][0] if (~matrix.unknown).any() else np.median(diag)
    diag[rows] = known_value
    out = SymmetricMatrix(new, diag)
    out.unknown = matrix.unknown.copy()
    out.unknown[rows] = False
    return out


def test_reused_hierarchy_follows_rows_that_became_known_and_unknown():
    """mps.preconditioner_follow: on reuse, the finest smoother of a hierarchy built
    from one system follows another whose rows K became known: rows and columns K lose
    their couplings in both triangles and take the system's diagonal, every other entry
    stays as built, the level's matrix stays symmetric, and so does the V-cycle (to
    round-off: 1e-12 of the products).  CG then needs fewer iterations than with the
    hierarchy left as built (measured here 20 against 31 with 60 of 3,526 rows made
    known; a follow that left the level as built would give equal counts).  Back to the
    first system, the rows K are unknowns with no coupling and the system's diagonal."""
    from mps.pressure import AmgCg, _pcg, level_matrix  # noqa: PLC0415
    first = _roof_system()
    n = first.shape[0]
    rng = np.random.default_rng(11)
    interior = np.flatnonzero(first.unknown & (np.diff(first.upper.indptr) > 0))
    rows = np.sort(rng.choice(interior, 60, replace=False))
    second = _made_known(first, rows)
    b = np.where(second.unknown, rng.standard_normal(n), 0.0)

    followed = AmgCg()
    followed(first, b, np.zeros(n), 1e-8, 500)
    assert len(followed.ml.levels) > 1
    built = level_matrix(followed.ml.levels[0]).tocsr().copy()
    stale = AmgCg(follow=False)
    stale(first, b, np.zeros(n), 1e-8, 500)
    x, info, flag = followed(second, b, np.zeros(n), 1e-8, 500)
    assert flag == 0 and not info.rebuilt and followed.followed == len(rows)
    now = level_matrix(followed.ml.levels[0]).tocsr()
    assert abs(now - now.T).max() == 0
    expected = built.tolil()
    for k in rows:
        expected[k, :] = 0.0
        expected[:, k] = 0.0
        expected[k, k] = second.diag[k]
    assert abs(now - expected.tocsr()).max() == 0
    np.testing.assert_array_equal(followed.ml.levels[0].diag, now.diagonal())
    # the cycle is symmetric
    u, v = rng.standard_normal(n), rng.standard_normal(n)
    cycle = followed.preconditioner().apply
    assert abs(u @ cycle(v) - v @ cycle(u)) < 1e-12 * (abs(u @ cycle(v)) + abs(v @ cycle(u)))
    _, stale_iterations, _, _ = _pcg(second, b, np.zeros(n), stale.preconditioner(), 1e-8, 500)
    assert info.iterations < stale_iterations, (info.iterations, stale_iterations)
    assert np.linalg.norm(b - second @ x) <= 1.01e-8 * np.linalg.norm(b)

    # back to the first system: rows K are unknowns again, Jacobi rows of its diagonal
    b1 = np.where(first.unknown, b, 0.0)
    x, info, flag = followed(first, b1, np.zeros(n), 1e-8, 500)
    assert flag == 0 and followed.followed == 2 * len(rows)
    back = level_matrix(followed.ml.levels[0]).tocsr()
    for k in rows[:5]:
        assert back[k].nnz == 1 or np.count_nonzero(back[k].toarray()) == 1
        assert back[k, k] == first.diag[k]
    assert np.linalg.norm(b1 - first @ x) <= 1.01e-8 * np.linalg.norm(b1)


def test_follow_lowers_the_iterations_from_rest():
    """Over the first 30 steps of spheric10-roof 2D at 5 mm, rows come onto and off the
    free surface (about 110 changes); the reused hierarchies that follow them need
    fewer CG iterations (measured 13.2 against 15.7 a step; 1 fewer at least)."""
    means = {}
    for follow in (False, True):
        solver = MpsSolver(load_case("spheric10-roof", ["mps.spacing=0.005",
                                                        f"mps.preconditioner_follow={str(follow).lower()}"]))
        means[follow] = np.mean([solver.step().iterations for _ in range(30)])
        assert (solver.solver_followed > 0) == follow
    assert means[True] < means[False] - 1.0, means


@pytest.mark.parametrize("scheme", ["mlparticle-sjtu", "consistent"])
def test_pressure_solve_starts_from_its_own_last_solution(scheme):
    """The solve's first guess is its last solution before the negative pressures were
    clamped (``MpsSolver.guess``), not the clamped pressure: in the first steps of
    spheric10-roof, whose roll starts impulsively (``theta0 sin(omega t)``, no ramp), a
    large part of the solution is negative (measured: the defaults 0.47 of the fluid
    particles below -1 kPa at 5 mm; the consistent equation 1,400 of 3,240 at 10 mm,
    down to -25 kPa), and the clamped pressure was then a guess little better than
    zero.  The fluid's pressure is that guess clamped, and the next solve is handed it
    (the consistent equation's too, spied on through its own module's ``solve``)."""
    import mps.consistent as consistent_module  # noqa: PLC0415
    import mps.step as step_module  # noqa: PLC0415
    solver = MpsSolver(load_case("spheric10-roof", ["mps.spacing=0.01", f"mps.scheme={scheme}"]))
    module = consistent_module if scheme == "consistent" else step_module
    guesses = []
    real = module.solve

    def spy(linear_solver, matrix, rhs, x0, *args):
        guesses.append(x0.copy())
        return real(linear_solver, matrix, rhs, x0, *args)

    module.solve = spy
    try:
        for _ in range(3):
            solver.step()
            nf = solver.n_fluid
            assert (solver.guess[:nf] < 0).any()
            np.testing.assert_array_equal(solver.pressure[:nf], np.maximum(solver.guess[:nf], 0.0))
        last = solver.guess.copy()
        solver.step()
    finally:
        module.solve = real
    assert len(guesses) == 4
    n = len(guesses[-1])
    given = guesses[-1]
    assert given.any()
    np.testing.assert_array_equal(given[given != 0], last[:n][given != 0])
    assert (given < 0).any()


def test_amg_reused_hierarchy_that_fails_is_replaced_in_the_same_solve(monkeypatch):
    solver, solve, builds = _scripted_amg(monkeypatch, [(10, 0), (500, 1), (4, 0)])
    solve()                                   # builds, 10 iterations
    _, info, flag = solve()                   # 500 without converging: a new hierarchy, 4 more
    assert builds == [0, 1] and info.rebuilt and info.iterations == 504 and flag == 0
    assert solver.base_iterations == 4 and solver.excess == 0


def test_count_asymmetry_keeps_the_count_test_to_one_sided_kernels():
    """``combined-count`` with ``count_asymmetry`` > 0 calls a particle with too few
    neighbours free surface only where its kernel is one-sided (|F| above that fraction
    of F0): two particles at n0 (combined calls both interior), 10 of the lattice's 12
    neighbours (below 0.85 x 12), one with |F| = 0.05 F0 (a disordered interior), one
    with 0.5 F0 (a thin sheet's edge).  With 0 (the default) both are surface."""
    from types import SimpleNamespace

    from mps.surface import combined_count
    ref = SimpleNamespace(n0=6.0, f0=2.0, count0=12)
    n = np.full(2, ref.n0)
    asym = np.array([[0.05 * ref.f0, 0.0], [0.0, 0.5 * ref.f0]])
    count = np.array([10, 10])
    is_wall = np.zeros(2, dtype=bool)
    params = load_case("hydrostatic", ["mps.scheme=stabilised"]).mps
    assert combined_count(n, n, asym, count, is_wall, params, ref).tolist() == [True, True]
    params = load_case("hydrostatic", ["mps.scheme=stabilised", "mps.count_asymmetry=0.2"]).mps
    assert combined_count(n, n, asym, count, is_wall, params, ref).tolist() == [False, True]
    # a full count is interior whatever its asymmetry below combined's threshold
    assert combined_count(n, n, asym, np.array([12, 12]), is_wall, params, ref).tolist() == [False, False]
