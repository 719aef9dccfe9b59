"""MPS particle operators over half neighbour-pair arrays (thesis 2.2).

Every operator works on a :class:`~mps.neighbours.Pairs` object holding each
unordered pair once (``i < j``), the offsets ``dx = r_j - r_i``, distances and the
weights at both radii.  Sums over neighbours are scattered with ``np.bincount``
to both members of a pair, with the sign the operator's symmetry dictates.
"""
from __future__ import annotations

import numpy as np


def rows(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` along axis 0: for an (N, D) array ``np.take`` gathers rows
    several times faster than fancy indexing (measured 2.5 against 21 ms for 566,000
    pairs of a 2D lattice); for a 1-D array both take the same time."""
    return np.take(array, index, axis=0)


def rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product of two (M, D) arrays (a column sum: about three times
    faster than ``einsum("md,md->m")`` for D = 2 or 3)."""
    out = a[:, 0] * b[:, 0]
    for d in range(1, a.shape[1]):
        out += a[:, d] * b[:, d]
    return out


def row_scaled(a: np.ndarray, over: np.ndarray | None = None, times: np.ndarray | None = None) -> np.ndarray:
    """``a / over[:, None] * times[:, None]`` for an (M, D) array and (M,) factors
    (either may be None), one column at a time: the same operations in the same order,
    so the same result bit for bit (tested).  NumPy broadcasts an (M, 1) operand over
    rows of D = 2 or 3 elements with an inner loop per row: measured on the 131,905
    small pairs of the developed 1 m dam break (one process), ``dx / r2[:, None] *
    w[:, None]`` took 2.85 ms, this 0.29 ms."""
    out = np.empty(a.shape, dtype=np.result_type(a, *(f for f in (over, times) if f is not None)))
    for d in range(a.shape[1]):
        column = out[:, d]
        if over is not None:
            np.divide(a[:, d], over, out=column)
            if times is not None:
                column *= times
        elif times is not None:
            np.multiply(a[:, d], times, out=column)
        else:
            column[:] = a[:, d]
    return out


def add_to_rows(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a += v`` for an (M, D) array and a (D,) vector, in place, a column at a time
    (the same sums; ``a - v`` is ``add_to_rows(a, -v)``, to the bit): NumPy broadcasts
    the vector over rows of D elements with a loop per row (measured on 20,000 x 2, one
    process: 145 us for ``a - v`` against 6 us for a scalar).  Returns ``a``."""
    for d in range(a.shape[1]):
        a[:, d] += v[d]
    return a


def row_squares(a: np.ndarray) -> np.ndarray:
    """``einsum("nd,nd->n", a, a)``, the squared length of each row, bit for bit: in 2D
    as :func:`rowdot`'s column sum (two products summed: the same bits in either order;
    measured on 20,000 x 2, one process: 40 against 160 us), otherwise einsum itself
    (whose sum of three products runs in an order of its own)."""
    if a.ndim == 2 and a.shape[1] == 2:
        return rowdot(a, a)
    return np.einsum("nd,nd->n", a, a)


def row_norm(a: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(a, axis=1)`` of an (M, D) array, bit for bit (the same squares
    summed in the same order), several times faster: NumPy reduces rows of D = 2 or 3
    elements with a loop per row (measured on 25,000 rows of 2, one process: 914
    against 79 us)."""
    return np.sqrt(rowdot(a, a))


def column_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=0)`` of an (M, D) array, a column at a time (the reduction over
    rows of D elements took 1.3 ms on 20,000 x 2, a column's 25 us)."""
    return np.array([a[:, d].min() for d in range(a.shape[1])], dtype=a.dtype)


def column_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=0)``, as :func:`column_min`."""
    return np.array([a[:, d].max() for d in range(a.shape[1])], dtype=a.dtype)


def scatter(index: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    """``out[k] = sum(values[index == k])`` for 1-D or (M, D) values."""
    if values.ndim == 1:
        return np.bincount(index, values, minlength=size)
    return np.column_stack([np.bincount(index, values[:, d], minlength=size) for d in range(values.shape[1])])


def number_density(pairs, size: int, base: np.ndarray | None = None) -> np.ndarray:
    """``n_i = sum_j w(|r_ij|)`` at the small radius (2-7).  ``base`` adds the constant
    contribution of rigid wall-wall pairs."""
    n = scatter(pairs.i, pairs.w_small, size) + scatter(pairs.j, pairs.w_small, size)
    return n if base is None else n + base


def divergence(pairs, velocity: np.ndarray, n0: float, size: int) -> np.ndarray:
    """``<div u>_i = D/n0 sum (u_j - u_i).r_ij / |r_ij|^2 w_ij`` (2-14); symmetric in i, j."""
    du = rows(velocity, pairs.j)
    du -= rows(velocity, pairs.i)
    term = rowdot(du, pairs.dx) / pairs.r2 * pairs.w_small
    dim = pairs.dx.shape[1]
    return dim / n0 * (scatter(pairs.i, term, size) + scatter(pairs.j, term, size))


def laplacian(pairs, field: np.ndarray, n0_laplacian: float, lam: float, size: int, mask=None,
              dim: int | None = None) -> np.ndarray:
    """``<lap f>_i = 2D/(lambda n0) sum (f_j - f_i) w_ij`` (2-15), antisymmetric pair term.
    ``mask`` (per pair) leaves pairs out (e.g. dummy particles).

    One component of ``f`` at a time, so that the pair-length temporaries are two
    vectors, not (M, D) arrays: the same products and sums in the same order as the
    whole-array form, so the same result bit for bit (tested).  Measured on the first
    step of the 0.75 mm dam break (2.3 million pairs, the velocity, tracemalloc): 112
    against 37 MB above the call's input."""
    scale = 2 * (pairs.dx.shape[1] if dim is None else dim) / (lam * n0_laplacian)
    # native indices for the whole-array gathers and sums (the neighbour list's are int32)
    i, j = pairs.i.astype(np.intp, copy=False), pairs.j.astype(np.intp, copy=False)
    components = []
    for column in ([field] if field.ndim == 1 else field.T):
        column = np.ascontiguousarray(column)
        term = np.take(column, j)
        term -= np.take(column, i)
        term *= pairs.w_lap
        if mask is not None:
            np.multiply(term, mask, out=term)
        components.append(scale * (scatter(i, term, size) - scatter(j, term, size)))
        del term
    return components[0] if field.ndim == 1 else np.column_stack(components)


def asymmetry(pairs, n0: float, size: int) -> np.ndarray:
    """``F_i = D/n0 sum (r_i - r_j)/|r_ij| w_ij`` (2-18), the free-surface vector."""
    term = row_scaled(pairs.dx, over=pairs.r, times=pairs.w_small)
    dim = pairs.dx.shape[1]
    return dim / n0 * (scatter(pairs.j, term, size) - scatter(pairs.i, term, size))


# ------------------------------------------------------------------ gradient models, registry ``gradient``
def _unit_over_r(pairs) -> np.ndarray:
    """``r_ij w_ij / |r_ij|^2`` of every pair, computed once for a set of pairs (the
    gradient and the shifting of a step take the same pairs' offsets)."""
    if pairs.unit_over_r is None:
        pairs.unit_over_r = row_scaled(pairs.dx, over=pairs.r2, times=pairs.w_small)
    return pairs.unit_over_r


def gradient_naive(pairs, pressure: np.ndarray, n0: float, size: int) -> np.ndarray:
    """``D/n0 sum (P_j - P_i) r_ij/|r_ij|^2 w_ij`` (2-9).  Pairs can attract: unstable."""
    term = row_scaled(_unit_over_r(pairs), times=pressure[pairs.j] - pressure[pairs.i])
    dim = pairs.dx.shape[1]
    return dim / n0 * (scatter(pairs.i, term, size) + scatter(pairs.j, term, size))


def gradient_koshizuka_1998(pairs, pressure: np.ndarray, n0: float, size: int) -> np.ndarray:
    """``D/n0 sum (P_j - Pmin_i) r_ij/|r_ij|^2 w_ij`` (2-10), ``Pmin_i`` the minimum over
    i and its neighbours: always repulsive, not momentum conserving."""
    p_i, p_j = pressure[pairs.i], pressure[pairs.j]
    active = pairs.w_small > 0
    pmin = pressure.copy()
    if active.all():    # pair_lists' small subset: every pair
        np.minimum.at(pmin, pairs.i, p_j)
        np.minimum.at(pmin, pairs.j, p_i)
    else:
        np.minimum.at(pmin, pairs.i[active], p_j[active])
        np.minimum.at(pmin, pairs.j[active], p_i[active])
    e = _unit_over_r(pairs)
    a_i = p_j - pmin[pairs.i]   # i's term, along e
    a_j = p_i - pmin[pairs.j]   # j's term, along -e
    dim = pairs.dx.shape[1]
    # sum_i a_i e - sum_j a_j e: the same sums as scattering a_j (-e) (negation is exact)
    grad = np.column_stack([np.bincount(pairs.i, a_i * e[:, d], minlength=size)
                            - np.bincount(pairs.j, a_j * e[:, d], minlength=size) for d in range(dim)])
    return dim / n0 * grad


def gradient_tanaka_masunaga_2010(pairs, pressure: np.ndarray, n0: float, size: int) -> np.ndarray:
    """``D/n0 sum (P_j + P_i) r_ij/|r_ij|^2 w_ij`` (2-11): repulsive and momentum
    conserving (Tanaka & Masunaga 2010); MLParticle-SJTU's choice."""
    term = row_scaled(_unit_over_r(pairs), times=pressure[pairs.j] + pressure[pairs.i])
    dim = pairs.dx.shape[1]
    return dim / n0 * (scatter(pairs.i, term, size) - scatter(pairs.j, term, size))


def correction_matrix(pairs, n0: float, size: int, rows_needed: int | None = None) -> np.ndarray:
    """Inverse of ``C_i = D/n0 sum w_ij r_ij (x) r_ij / |r_ij|^2`` (Khayyer & Gotoh 2011,
    J. Comput. Phys. 230): multiplying a gradient by it makes the gradient exact for
    linear fields also where the kernel is truncated (free surface, walls).  Rows
    whose matrix is near singular are regularised: the eigenvalues of ``C`` (1 on the
    full lattice, about 0.5 across a flat free surface) are floored at
    ``MIN_EIGENVALUE``, so that the correction amplifies a gradient at most 1 /
    ``MIN_EIGENVALUE`` times (a splash particle with two neighbours in a line would
    otherwise have its gradient multiplied without bound: measured, a run diverging
    within 1 s of free sloshing).  Returns the first ``rows_needed`` rows (all by
    default).  In 2D the floored inverse has a closed form (:func:`_floored_inverse_2d`,
    measured 7 times faster than ``eigh`` on 24,000 particles); in 3D it is ``eigh``."""
    dim = pairs.dx.shape[1]
    rows_needed = size if rows_needed is None else rows_needed
    # the unique components of the symmetric outer product only (3 in 2D, 6 in 3D)
    upper = [(a, b) for a in range(dim) for b in range(a, dim)]
    e = row_scaled(pairs.dx, over=pairs.r)
    comp = {}
    for a, b in upper:
        term = e[:, a] * e[:, b] * pairs.w_small
        comp[a, b] = dim / n0 * (np.bincount(pairs.i, term, minlength=size)[:rows_needed]
                                 + np.bincount(pairs.j, term, minlength=size)[:rows_needed])
    if dim == 2:
        return _floored_inverse_2d(comp[0, 0], comp[0, 1], comp[1, 1])
    c = np.empty((rows_needed, dim, dim))
    for a, b in upper:
        c[:, a, b] = c[:, b, a] = comp[a, b]
    return floored_inverse_eigh(c)


def floored_inverse_eigh(c: np.ndarray) -> np.ndarray:
    """``V diag(1 / max(lambda, MIN_EIGENVALUE)) V^T`` of symmetric (N, D, D) matrices."""
    lam, vec = np.linalg.eigh(c)
    lam = np.maximum(lam, MIN_EIGENVALUE)
    return np.einsum("nik,nk,njk->nij", vec, 1.0 / lam, vec)


def _floored_inverse_2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`floored_inverse_eigh` of ``[[a, b], [b, c]]`` in closed form.  With the
    eigenvalues ``l1 >= l2`` and ``P1 = (C - l2 I) / (l1 - l2)`` the projector on the
    first eigenvector, the floored inverse is ``I / m2 + (1/m1 - 1/m2) P1`` (``mk`` the
    floored ``lk``); for equal eigenvalues ``C - l2 I`` vanishes and so does the term."""
    mean = 0.5 * (a + c)
    half = np.sqrt((0.5 * (a - c)) ** 2 + b * b)
    l1, l2 = mean + half, mean - half
    m1, m2 = np.maximum(l1, MIN_EIGENVALUE), np.maximum(l2, MIN_EIGENVALUE)
    split = half > 1e-12 * np.maximum(np.abs(mean), 1e-300)
    coef = np.where(split, (1.0 / m1 - 1.0 / m2) / np.where(split, 2.0 * half, 1.0), 0.0)
    out = np.empty((a.size, 2, 2))
    out[:, 0, 0] = 1.0 / m2 + coef * (a - l2)
    out[:, 1, 1] = 1.0 / m2 + coef * (c - l2)
    out[:, 0, 1] = out[:, 1, 0] = coef * b
    return out


MIN_EIGENVALUE = 0.2


GRADIENTS = {
    "naive": gradient_naive,
    "koshizuka-1998": gradient_koshizuka_1998,
    "tanaka-masunaga-2010": gradient_tanaka_masunaga_2010,
}
