"""Operator properties on a lattice (interior particles), reference values by hand."""
import numpy as np
import pytest

from mps import operators as ops
from mps.lattice import lattice_offsets, reference_values
from mps.neighbours import make_pairs
from mps.weights import WEIGHTS
from scipy.spatial import cKDTree

L0 = 0.01


def lattice(n=21, dim=2):
    axes = [np.arange(n) * L0] * dim
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)


def pairs_on(pos, weight, re_s, re_l):
    p = cKDTree(pos).query_pairs(re_l * L0, output_type="ndarray")
    return make_pairs(p[:, 0], p[:, 1], pos, weight, re_s * L0, re_l * L0)


def lattice_setup(weight_name):
    """The 2D test lattice, its pairs and reference values at the standard radii (2.1, 4.01)."""
    pos = lattice()
    w = WEIGHTS[weight_name]
    return pos, pairs_on(pos, w, 2.1, 4.01), reference_values(w, 2, L0, 2.1, 4.01)


def interior(pos, margin):
    lo, hi = pos.min(axis=0) + margin, pos.max(axis=0) - margin
    return np.all((pos >= lo) & (pos <= hi), axis=1)


def test_n0_by_hand_koshizuka_2d():
    # 2D square lattice within 2.1 l0: 4 neighbours at l0, 4 at sqrt(2) l0, 4 at 2 l0;
    # w = re/r - 1 with re = 2.1 l0.  Tolerance: float round-off only.
    hand = 4 * ((2.1 - 1) + (2.1 / np.sqrt(2) - 1) + (2.1 / 2 - 1))
    ref = reference_values(WEIGHTS["koshizuka-1996"], 2, L0, 2.1, 4.01)
    assert ref.n0 == pytest.approx(hand, rel=1e-12)


def test_n0_by_hand_zhang_wan_2d():
    w = lambda r: 2.1 / (0.85 * r + 0.15 * 2.1) - 1  # noqa: E731
    hand = 4 * (w(1.0) + w(np.sqrt(2)) + w(2.0))
    ref = reference_values(WEIGHTS["zhang-wan-2011"], 2, L0, 2.1, 4.01)
    assert ref.n0 == pytest.approx(hand, rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_lambda_by_hand(dim):
    # lambda = sum w r^2 / sum w over the shells of the lattice within 4.01 l0, enumerated by hand
    k = np.arange(-4, 5)
    grid = np.stack(np.meshgrid(*[k] * dim, indexing="ij"), -1).reshape(-1, dim) * L0
    r = np.linalg.norm(grid, axis=1)
    keep = (r > 0) & (r < 4.01 * L0)
    w = 4.01 * L0 / r[keep] - 1
    hand = (w * r[keep] ** 2).sum() / w.sum()
    ref = reference_values(WEIGHTS["koshizuka-1996"], dim, L0, 2.1, 4.01)
    assert ref.lam == pytest.approx(hand, rel=1e-12)
    assert len(lattice_offsets(dim, 2.1)) == (12 if dim == 2 else 32)


@pytest.mark.parametrize("weight", sorted(WEIGHTS))
@pytest.mark.parametrize("gradient", sorted(ops.GRADIENTS))
def test_gradient_exact_for_linear_fields(weight, gradient):
    pos, pairs, ref = lattice_setup(weight)
    a = np.array([3.0, -2.0])
    field = 100.0 + pos @ a
    grad = ops.GRADIENTS[gradient](pairs, field, ref.n0, len(pos))
    inner = interior(pos, 2.2 * L0)
    # exact on a full lattice up to round-off (the sums are symmetric): 1e-9 relative
    np.testing.assert_allclose(grad[inner], np.broadcast_to(a, grad[inner].shape), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("weight", sorted(WEIGHTS))
def test_laplacian_exact_for_quadratics(weight):
    pos, pairs, ref = lattice_setup(weight)
    field = 5 * pos[:, 0] ** 2 + 2 * pos[:, 1] ** 2 + 3 * pos[:, 0]
    lap = ops.laplacian(pairs, field, ref.n0_laplacian, ref.lam, len(pos))
    inner = interior(pos, 4.1 * L0)
    # the MPS Laplacian is exact for |r|^2-type quadratics on the lattice it was normalised on
    np.testing.assert_allclose(lap[inner], 2 * (5 + 2), rtol=1e-9)


def test_laplacian_by_component_is_the_whole_array_form():
    """ops.laplacian works one component at a time to keep its temporaries small; the
    products and sums are those of the whole-array form, in the same order, so the
    result must be the same bit for bit, for a vector field with a pair mask."""
    pos, pairs, ref = lattice_setup("zhang-wan-2011")
    rng = np.random.default_rng(7)
    u = rng.standard_normal((len(pos), 2))
    mask = rng.random(len(pairs.i)) > 0.3
    w = pairs.w_lap * mask
    term = (ops.rows(u, pairs.j) - ops.rows(u, pairs.i)) * w[:, None]
    whole = 2 * 2 / (ref.lam * ref.n0_laplacian) * (ops.scatter(pairs.i, term, len(pos))
                                                     - ops.scatter(pairs.j, term, len(pos)))
    np.testing.assert_array_equal(ops.laplacian(pairs, u, ref.n0_laplacian, ref.lam, len(pos), mask, 2), whole)


@pytest.mark.parametrize("weight", sorted(WEIGHTS))
def test_divergence_and_number_density(weight):
    pos, pairs, ref = lattice_setup(weight)
    u = np.column_stack([2 * pos[:, 0], -0.5 * pos[:, 1]])
    div = ops.divergence(pairs, u, ref.n0, len(pos))
    n = ops.number_density(pairs, len(pos))
    inner = interior(pos, 2.2 * L0)
    np.testing.assert_allclose(div[inner], 1.5, rtol=1e-9)
    np.testing.assert_allclose(n[inner], ref.n0, rtol=1e-12)


def test_asymmetry_zero_inside_and_f0_on_flat_surface():
    pos, pairs, ref = lattice_setup("zhang-wan-2011")
    f = ops.asymmetry(pairs, ref.n0, len(pos))
    inner = interior(pos, 2.2 * L0)
    assert np.abs(f[inner]).max() < 1e-12
    top = (pos[:, 1] == pos[:, 1].max()) & (np.abs(pos[:, 0] - pos[:, 0].mean()) < 5 * L0)
    # the flat free surface of the lattice has exactly |F0|, pointing up (outwards)
    np.testing.assert_allclose(np.linalg.norm(f[top], axis=1), ref.f0, rtol=1e-12)
    assert np.all(f[top][:, 1] > 0)


@pytest.mark.parametrize("gradient", sorted(ops.GRADIENTS))
def test_surface_row_gets_half_the_hydrostatic_gradient_until_corrected(gradient):
    """A hydrostatic field zero on the top row (the free surface's Dirichlet P = 0):
    every gradient model gives the top row exactly half of the vertical gradient,
    because the rows below hold half of the kernel's sum of d_y^2 / r^2 w and the
    row's own pairs (d_y = 0) none of it; the factor does not depend on the spacing,
    so neither does the surface particles' net 0.5 g downward (the free-sloshing
    period of the uncorrected defaults does not converge: tests/test_mps_physics.py).
    The corrective matrix of Khayyer & Gotoh makes it exact."""
    pos, pairs, ref = lattice_setup("zhang-wan-2011")
    a = np.array([0.0, -9810.0])
    field = pos @ a - (pos @ a).min()
    grad = ops.GRADIENTS[gradient](pairs, field, ref.n0, len(pos))
    corrected = np.einsum("nij,nj->ni", ops.correction_matrix(pairs, ref.n0, len(pos)), grad)
    top = (pos[:, 1] == pos[:, 1].max()) & (np.abs(pos[:, 0] - pos[:, 0].mean()) < 5 * L0)
    # the half is exact by the lattice's symmetry: 1e-9 relative is round-off
    np.testing.assert_allclose(grad[top][:, 1], 0.5 * a[1], rtol=1e-9)
    np.testing.assert_allclose(corrected[top], np.broadcast_to(a, corrected[top].shape), rtol=1e-9, atol=1e-6)


def test_shifting_moves_a_surface_particle_along_the_surface():
    from mps.shifting import shift_lind_2012
    pos = lattice()
    top = pos[:, 1] == pos[:, 1].max()
    k = int(np.flatnonzero(top & (np.abs(pos[:, 0] - pos[:, 0].mean()) < 0.5 * L0))[0])
    pos[k, 0] += 0.3 * L0                      # crowds its right-hand neighbour on the surface
    w = WEIGHTS["zhang-wan-2011"]
    pairs, ref = pairs_on(pos, w, 2.1, 4.01), reference_values(w, 2, L0, 2.1, 4.01)
    shift = shift_lind_2012(pairs, top, ref.n0, L0, 0.2, len(pos), len(pos))
    normal = ops.asymmetry(pairs, ref.n0, len(pos))[k]
    normal /= np.linalg.norm(normal)
    # Lind et al. (2012): at the surface only the tangential part of the shift is kept,
    # and it must move the particle back towards its empty site (a shift projected on
    # its own direction would be zero: the bug this test guards against)
    assert abs(shift[k] @ normal) < 1e-12 * L0
    assert shift[k, 0] < -0.01 * L0, f"shift {shift[k] / L0} l0"
    # an undisturbed surface particle far from the disturbance is not moved
    far = int(np.flatnonzero(top)[2])
    assert np.linalg.norm(shift[far]) < 1e-12 * L0


def test_closed_form_2d_correction_equals_eigh():
    # random symmetric 2x2 matrices: well conditioned, near singular (floored), equal
    # eigenvalues (the lattice's identity), and one negative eigenvalue
    rng = np.random.default_rng(1)
    m = rng.standard_normal((500, 2, 2)) * 0.6
    c = np.einsum("nij,nkj->nik", m, m)
    c[:5] = np.eye(2)
    c[5:10] = np.eye(2) * 0.1
    c[10] = [[0.5, 0.7], [0.7, 0.5]]
    expected = ops.floored_inverse_eigh(c)
    got = ops._floored_inverse_2d(c[:, 0, 0], c[:, 0, 1], c[:, 1, 1])
    # both are the same formula; 1e-9 of the largest entry (at most 1 / MIN_EIGENVALUE)
    # covers the round-off of eigh against the closed form near equal eigenvalues
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 / ops.MIN_EIGENVALUE)


def test_correction_matrix_is_identity_inside_a_3d_lattice():
    pos = lattice(n=9, dim=3)
    w = WEIGHTS["zhang-wan-2011"]
    pairs, ref = pairs_on(pos, w, 2.1, 4.01), reference_values(w, 3, L0, 2.1, 4.01)
    inv = ops.correction_matrix(pairs, ref.n0, len(pos))
    inner = interior(pos, 2.2 * L0)
    # n0 is the lattice's own sum, so C = I exactly inside (1e-12: round-off)
    np.testing.assert_allclose(inv[inner], np.broadcast_to(np.eye(3), inv[inner].shape), atol=1e-12)


def _listed_pairs_hold_every_pair_within(nl, points, walls, radius):
    from scipy.spatial import cKDTree  # noqa: PLC0415
    listed = set(zip(nl.i.tolist(), nl.j.tolist()))
    truth = cKDTree(points).query_pairs(radius)
    cross = cKDTree(points).sparse_distance_matrix(cKDTree(walls), radius, output_type="ndarray")
    truth |= {(int(a), int(b) + len(points)) for a, b in zip(cross["i"], cross["j"])}
    return truth <= listed


def test_verlet_skin_widens_in_fast_flow_and_keeps_every_pair():
    """The skin grows while lists serve two steps or fewer, returns to the case's on slow
    motion and at invalidate(), and the list always holds every pair within the radius."""
    from mps.neighbours import NeighbourList
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 20, size=(400, 2))
    walls = np.column_stack([np.linspace(0, 20, 40), np.full(40, -0.5)])
    nl = NeighbourList(len(points), radius=4.01, skin=0.3, rigid_tank=walls)

    def check(p):
        nl.update(p)
        assert _listed_pairs_hold_every_pair_within(nl, p, walls, 4.01)

    # each step moves one particle by 0.2 in x: at skin 0.3 a list serves two steps (0.2
    # relative to its neighbours, below the skin; 0.4 is not), so the skin widens (0.45:
    # then lists serve three)
    for k in range(4):
        points[0, 0] += 0.2
        check(points)
    assert nl.skin == pytest.approx(0.45)          # widened once, capped at 1.5 x 0.3
    for k in range(14):                            # slow: the list serves on
        points[1, 0] += 0.02
        check(points)
    assert nl.served == 16 and nl.skin == pytest.approx(0.45)
    points[0, 0] += 0.3                            # 0.5 from its place at the search
    check(points)
    assert nl.served == 1 and nl.skin == pytest.approx(0.3)
    for k in range(3):
        points[0, 0] += 0.2
        check(points)
    assert nl.skin > 0.3
    nl.invalidate()
    assert nl.skin == 0.3


def test_verlet_list_goes_skinless_while_lists_serve_one_step():
    """Two lists in a row at the widest skin (0.45) that serve one step each send the
    search to lists without a skin (every pair within the radius, nothing more), one
    per step for SKINLESS_BUILDS builds; then the widest skin is tried again and one more
    single-step list returns to skinless lists, while a list that serves on keeps its
    skin.  Every list holds every pair within the radius, and a skinless one no pair
    beyond it."""
    from mps.neighbours import NeighbourList
    rng = np.random.default_rng(4)
    points = rng.uniform(0, 20, size=(400, 2))
    walls = np.column_stack([np.linspace(0, 20, 40), np.full(40, -0.5)])
    nl = NeighbourList(len(points), radius=4.01, skin=0.3, rigid_tank=walls)
    everything = np.vstack([points, walls])

    def fast_step():
        points[0, 0] += 0.5                        # past any skin, relative to all
        nl.update(points)
        assert _listed_pairs_hold_every_pair_within(nl, points, walls, 4.01)
        return nl.skin

    skins = [fast_step() for _ in range(4)]
    # the first list; 0.3 served one step -> 0.45; 0.45 served one -> still 0.45 (one of
    # two); the second single-step list at 0.45 -> skinless
    assert skins[:4] == pytest.approx([0.3, 0.45, 0.45, 0.0])
    builds = nl.builds
    skins += [fast_step() for _ in range(NeighbourList.SKINLESS_BUILDS)]
    assert nl.builds == builds + NeighbourList.SKINLESS_BUILDS   # a search every step
    assert skins[3:3 + NeighbourList.SKINLESS_BUILDS] == [0.0] * NeighbourList.SKINLESS_BUILDS
    assert nl.skinless_builds == NeighbourList.SKINLESS_BUILDS
    assert skins[3 + NeighbourList.SKINLESS_BUILDS] == pytest.approx(0.45)   # tried again
    fast_step()
    assert nl.skin == 0.0                          # one single-step list sends it back
    d = np.linalg.norm(everything[nl.j] - everything[nl.i], axis=1)
    assert d.max() <= 4.01                         # skinless: nothing beyond the radius
    for _ in range(NeighbourList.SKINLESS_BUILDS):
        fast_step()
    assert nl.skin == pytest.approx(0.45)
    for _ in range(3):                             # slow now: the widest list serves on
        points[1, 0] += 0.02
        nl.update(points)
    assert nl.served == 4 and nl.skin == pytest.approx(0.45)
    nl.invalidate()
    assert nl.skin == 0.3


@pytest.mark.parametrize("dim", [2, 3])
def test_prefetched_lists_are_taken_only_where_they_hold_every_pair(dim):
    """mps.neighbour_prefetch: a search started at predicted positions (the thread) is
    taken when the list in use no longer holds and the prefetched one does at the actual
    positions; where a few particles are off their prediction by more than half its
    skin, it is completed with their pairs (NeighbourList._repair) and serves that step;
    where more than REPAIR_LIMIT are, it is refused and the list searched again.  Every
    list in use holds every pair within the radius, the prefetched lists equal a search
    at their predicted positions, array for array, and a repaired one is that search
    with the strays' pairs added, still sorted."""
    from mps.neighbours import NeighbourList
    rng = np.random.default_rng(5)
    points = rng.uniform(0, 20, size=(400, dim))
    walls = np.column_stack([np.linspace(0, 20, 40), np.full(40, -0.5)] + [np.full(40, 10.0)] * (dim - 2))
    nl = NeighbourList(len(points), radius=4.01, skin=0.3, rigid_tank=walls, prefetch=True)
    nl.update(points)
    velocity = rng.normal(0, 0.4, size=points.shape)   # 0.4 a step: past any skin
    stray = int(np.argmin(np.linalg.norm(points - 10.0, axis=1)))   # amid the others
    taken = []
    for step in range(12):
        predicted = points + velocity
        assert nl.prefetch(predicted)       # the list in use will not serve there
        skin = nl._pending[2]
        # lists that serve one step: the thin skin
        assert skin == NeighbourList.PREFETCH_SKIN * 0.3 and nl.served == 1
        # the actual step differs from the prediction by a little (a pressure
        # correction, below the prefetch's half skin), except at steps 4 and 9, where
        # one particle (near the middle) is off by ten times the prefetch's skin
        points = predicted + rng.uniform(-0.2, 0.2, size=points.shape) * skin   # |.| < 0.35 skin
        if step in (4, 9):
            points[stray] -= 10 * skin
        if step == 6:   # every particle off (a step of another length): a search
            points += 2 * skin
        before, repaired = nl.prefetched, nl.repaired
        nl.update(points)
        taken.append("repaired" if nl.repaired > repaired else nl.prefetched > before)
        assert _listed_pairs_hold_every_pair_within(nl, points, walls, 4.01), step
        if taken[-1] is True:
            i, j, n_head = nl._search(predicted, skin)
            assert np.array_equal(nl.i, i) and np.array_equal(nl.j, j) and nl.n_head == n_head
            assert nl.list_skin == skin and np.array_equal(nl.reference, predicted)
        elif taken[-1] == "repaired":
            i, j, n_head = nl._search(predicted, skin)
            listed = set(zip(nl.i.tolist(), nl.j.tolist()))
            assert set(zip(i.tolist(), j.tolist())) < listed        # the search, and more
            assert all(stray in pair for pair in listed - set(zip(i.tolist(), j.tolist())))
            key = nl.i.astype(np.int64) * 10_000 + nl.j
            assert (np.diff(key) > 0).all() and nl.n_head == len(nl.i)
            assert nl.reference is None and nl.served == 1   # it serves this step alone
    assert taken == ["repaired" if k in (4, 9) else k != 6 for k in range(12)], taken
    assert nl.prefetches == 12 and nl.builds == 1 + 12 and nl.repaired == 2
    # a list expected to serve at the predicted positions starts no search
    assert not nl.prefetch(points + 1e-3 * skin)
    # a list in use that has served more steps: the skin a search would take now (0.45,
    # widened after the refused predictions' single-step lists); where the search has
    # gone skinless, the thin skin still (a prediction's error needs one)
    nl.served = 3
    assert nl.prefetch(points + velocity) and nl._pending[2] == nl.skin == pytest.approx(0.45)
    nl.skin = 0.0
    assert nl.prefetch(points + velocity) and nl._pending[2] == NeighbourList.PREFETCH_SKIN * 0.3
    # invalidate() drops a pending search: the next update searches afresh
    assert nl.prefetch(points + velocity)
    nl.invalidate()
    nl.update(points + velocity)
    assert nl.prefetched == 11 and nl.list_skin == 0.3
    # without prefetch (or without a skin) nothing is started
    assert not NeighbourList(len(points), 4.01, 0.3, walls).prefetch(points)
    assert not NeighbourList(len(points), 4.01, 0.0, walls, prefetch=True).prefetch(points)


@pytest.mark.parametrize("dim", [2, 3])
def test_list_is_completed_for_particles_moved_after_the_search(dim):
    """NeighbourList.complete: particles moved after the list was taken (the collision
    model's kicks) get every pair now within the radius that the list lacks, with
    fluid and walls, the list staying sorted with the dummies' pairs last; where the
    displacements since the search stay within the skin nothing is examined or added."""
    from mps.neighbours import NeighbourList
    rng = np.random.default_rng(8)
    fluid = rng.uniform(0, 10, size=(300, dim))
    rigid = np.column_stack([np.tile(np.linspace(0, 10, 30), 3), np.repeat([-0.5, -1.5, -2.5], 30)]
                            + [np.full(90, 5.0)] * (dim - 2))
    n_active = 300 + 30
    nl = NeighbourList(300, radius=2.0, skin=0.1, rigid_tank=rigid, tail_from=n_active)
    nl.update(fluid)
    # a kick of 0.04 to every particle: within the skin, nothing to add
    kicked = fluid + 0.04 / np.sqrt(dim)
    assert not nl.complete(kicked, np.arange(300)) and nl.completed == 0
    # three particles thrown by 0.6, one of them down among the walls: pairs now within
    # the radius that the list (0.1 skin) lacks
    moved = np.array([5, 77, 140])
    kicked = fluid.copy()
    kicked[moved] += rng.normal(size=(3, dim)) * 0.6
    kicked[140, :2] = [5.0, 0.2]
    everything = np.vstack([kicked, rigid])
    truth = {(int(a), int(b)) for a, b in cKDTree(everything).query_pairs(2.0) if a < 300 and b >= 0}
    before = set(zip(nl.i.tolist(), nl.j.tolist()))
    assert not truth <= before                        # the kicks brought pairs in
    assert nl.complete(kicked, moved) and nl.completed == 1
    after = set(zip(nl.i.tolist(), nl.j.tolist()))
    assert truth <= after and before < after
    assert all(a in moved or b in moved for a, b in after - before)
    h = nl.n_head
    assert (nl.j[:h] < n_active).all() and (nl.j[h:] >= n_active).all()
    for part in (slice(0, h), slice(h, None)):
        assert (np.diff(nl.i[part].astype(np.int64) * 10_000 + nl.j[part]) > 0).all()
    assert not nl.complete(kicked, moved)             # nothing left to add


@pytest.mark.parametrize("dim", [2, 3])
def test_verlet_list_keeps_every_pair_and_serves_coherent_motion_longer(dim, monkeypatch):
    """The list is kept while no particle has moved by the skin and no two particles
    now within the radius have moved by the skin relative to each other
    (NeighbourList._relative_shift_below_skin); the plain test (no particle moved by
    half the skin) is the fallback.  Under motions as a whole, random, sheared and
    smooth, every pair within the radius is listed at every step, with fewer searches
    than the plain test makes (fixed skin)."""
    from mps.neighbours import NeighbourList
    builds = {}
    for relative in (True, False):
        if not relative:
            monkeypatch.setattr(NeighbourList, "_relative_shift_below_skin", lambda self, p, s, skin: False)
        rng = np.random.default_rng(1)
        points = rng.uniform(0, 8, size=(300, dim))
        walls = rng.uniform(0, 8, size=(40, dim))
        walls[:, 0] = -0.5
        nl = NeighbourList(len(points), radius=2.0, skin=0.6, rigid_tank=walls)
        nl.GROW = 1.0       # a fixed skin, so that the two tests' searches compare
        for step in range(160):
            mode = step // 40
            if mode == 0:
                points += np.eye(dim)[0] * 0.1                       # as a whole
            elif mode == 1:
                points += rng.normal(0, 0.05, size=points.shape)     # random
            elif mode == 2:
                points[points[:, 0] > 4] += 0.06                     # sheared
            else:
                points += 0.1 * np.sin(points[:, ::-1])              # a smooth field
            nl.update(points)
            assert _listed_pairs_hold_every_pair_within(nl, points, walls, 2.0), (relative, step)
        builds[relative] = nl.builds
    assert builds[True] < 0.85 * builds[False], builds


@pytest.mark.parametrize("re_lap", [4.01, 2.1])
@pytest.mark.parametrize("chunk", [1 << 18, 7])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("weight", sorted(WEIGHTS))
def test_pair_lists_equal_the_full_pairs_and_their_small_subset(dim, weight, chunk, re_lap, monkeypatch):
    """The step's pair_lists (no offsets beyond the small radius) gives exactly the arrays
    of make_pairs followed by small_subset, on a disordered cloud with a coincident pair,
    in one block of pairs and in many, with a Laplacian radius above the small one and
    equal to it (where the Laplacian weights are placed from the small subset's)."""
    import mps.neighbours  # noqa: PLC0415
    from mps.neighbours import pair_lists, small_subset
    monkeypatch.setattr(mps.neighbours, "PAIR_CHUNK", chunk)
    rng = np.random.default_rng(7)
    pos = lattice(12 if dim == 2 else 7, dim) + rng.normal(0, 0.15 * L0, size=(12**2 if dim == 2 else 7**3, dim))
    pos[1] = pos[0]   # distance 0: the floored r2
    p = cKDTree(pos).query_pairs(4.31 * L0, output_type="ndarray")
    i, j = p[:, 0].astype(np.intp), p[:, 1].astype(np.intp)
    w = WEIGHTS[weight]
    full = make_pairs(i, j, pos, w, 2.1 * L0, re_lap * L0)
    lap, small = pair_lists(i, j, pos, w, 2.1 * L0, re_lap * L0)
    expected = small_subset(full)
    assert lap.dx is None and lap.r is None
    np.testing.assert_array_equal(lap.w_lap, full.w_lap)
    assert len(small.i) == np.count_nonzero(full.w_small) > 0
    for name in ("i", "j", "dx", "r2", "r", "w_small"):
        np.testing.assert_array_equal(getattr(small, name), getattr(expected, name), err_msg=name)
    assert small.w_lap is None   # the Laplacians run over the whole list


@pytest.mark.parametrize("shift", [1e-4, 0.6], ids=["inside", "across"])
@pytest.mark.parametrize("dim", [2, 3])
def test_moved_pairs_equal_pair_lists_after_a_few_particles_move(dim, shift):
    """moved_pairs (after the collision model moves a few particles) gives exactly
    pair_lists' arrays at the new positions: in place where no touched pair crosses the
    small radius (a move of 1e-4 l0), and through pair_lists where one does
    (a move of 0.6 l0); the untouched pairs and the list's indices stay as they were."""
    from mps.neighbours import moved_pairs, pair_lists  # noqa: PLC0415
    rng = np.random.default_rng(11)
    pos = lattice(12 if dim == 2 else 7, dim) + rng.normal(0, 0.15 * L0, size=(12**2 if dim == 2 else 7**3, dim))
    p = cKDTree(pos).query_pairs(4.31 * L0, output_type="ndarray")
    i, j = p[:, 0].astype(np.intp), p[:, 1].astype(np.intp)
    w = WEIGHTS["zhang-wan-2011"]
    lap, small = pair_lists(i, j, pos, w, 2.1 * L0, 4.01 * L0)
    moved = np.array([3, 40, 41])
    pos = pos.copy()
    direction = rng.normal(size=(len(moved), dim))
    pos[moved] += shift * L0 * direction / np.linalg.norm(direction, axis=1, keepdims=True)
    expected_lap, expected = pair_lists(i, j, pos, w, 2.1 * L0, 4.01 * L0)
    crossed = len(expected.i) != len(small.i) or not np.array_equal(expected.index, small.index)
    assert crossed == (shift > 0.1)
    lap, small = moved_pairs(lap, small, pos, w, 2.1 * L0, 4.01 * L0, moved)
    np.testing.assert_array_equal(lap.w_lap, expected_lap.w_lap)
    for name in ("i", "j", "dx", "r2", "r", "w_small", "index"):
        np.testing.assert_array_equal(getattr(small, name), getattr(expected, name), err_msg=name)


def test_neighbour_list_puts_pairs_with_dummies_last():
    """tail_from: the pairs whose second particle is a dummy follow all the others, each
    part sorted by (i, j), and together they are the plain list's pairs."""
    from mps.neighbours import NeighbourList
    rng = np.random.default_rng(5)
    fluid = rng.uniform(0, 10, size=(300, 2))
    rigid = np.column_stack([np.tile(np.linspace(0, 10, 30), 3), np.repeat([-0.5, -1.5, -2.5], 30)])
    n_active = 300 + 30   # the first rigid row are the walls, the other two dummies
    plain = NeighbourList(300, radius=3.0, skin=0.3, rigid_tank=rigid)
    split = NeighbourList(300, radius=3.0, skin=0.3, rigid_tank=rigid, tail_from=n_active)
    plain.update(fluid)
    split.update(fluid)
    h = split.n_head
    assert 0 < h < len(split.i)
    assert (split.j[:h] < n_active).all() and (split.j[h:] >= n_active).all()
    for part in (slice(0, h), slice(h, None)):
        key = split.i[part] * 10_000 + split.j[part]
        assert (np.diff(key) > 0).all()
    assert sorted(zip(split.i.tolist(), split.j.tolist())) == list(zip(plain.i.tolist(), plain.j.tolist()))


@pytest.mark.parametrize("dim", [2, 3])
def test_row_helpers_are_numpys_broadcasts_bit_for_bit(dim):
    """row_scaled, row_norm, row_squares and column_min/max compute what NumPy's broadcast and
    reduction forms they replace compute, the same bits (the step's results depend on
    it: docs/performance.md), with signed zeros, ties and huge/tiny values."""
    rng = np.random.default_rng(11)
    a = rng.normal(size=(1001, dim)) * np.exp(rng.uniform(-30, 30, size=(1001, 1)))
    a[3] = 0.0
    a[4] = -0.0
    over = np.abs(rng.normal(size=1001)) + 1e-3
    times = rng.normal(size=1001)
    np.testing.assert_array_equal(ops.row_scaled(a, over=over, times=times), a / over[:, None] * times[:, None])
    np.testing.assert_array_equal(ops.row_scaled(a, over=over), a / over[:, None])
    np.testing.assert_array_equal(ops.row_scaled(a, times=times), times[:, None] * a)
    np.testing.assert_array_equal(ops.row_norm(a), np.linalg.norm(a, axis=1))
    np.testing.assert_array_equal(ops.row_squares(a), np.einsum("nd,nd->n", a, a))
    np.testing.assert_array_equal(ops.column_min(a), a.min(axis=0))
    np.testing.assert_array_equal(ops.column_max(a), a.max(axis=0))
    cells = rng.integers(0, 50, size=(1001, dim))
    np.testing.assert_array_equal(ops.column_max(cells), cells.max(axis=0))
    assert ops.column_max(cells).dtype == cells.dtype


@pytest.mark.parametrize("kind", ["none", "surge", "roll"])
def test_tank_maps_are_the_matrix_forms_bit_for_bit(kind):
    """TankMotion's maps, written a column at a time (and without the product for an
    untilted tank), give the bits of pivot + d + (p - pivot) R^T, pivot + (p - pivot -
    d) R and v + omega x (p - pivot - d), at a time with the tank moved (and tilted)."""
    from slosh.case import load_case
    overrides = {"none": ["motion.kind=none"], "surge": ["motion.kind=surge", "motion.amplitude=0.05"],
                 "roll": ["motion.kind=roll", "motion.amplitude=0.1"]}[kind]
    from slosh.motion import TankMotion
    motion = TankMotion(load_case("spheric10-roof", overrides))
    p = np.random.default_rng(5).uniform(-0.1, 1.0, size=(500, 2))
    t = 0.37
    R, d, v, omega = motion.frame(t)
    assert (kind == "roll") != bool(np.array_equal(R, np.eye(2)))
    assert (kind == "surge") == bool(d.any())
    np.testing.assert_array_equal(motion.to_inertial(p, t), motion.pivot + d + (p - motion.pivot) @ R.T)
    np.testing.assert_array_equal(motion.to_tank(p, t), motion.pivot + (p - motion.pivot - d) @ R)
    rel = p - motion.pivot - d
    np.testing.assert_array_equal(motion.velocity(p, t), v + omega * np.column_stack([-rel[:, 1], rel[:, 0]]))
