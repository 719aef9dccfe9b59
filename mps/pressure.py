"""The pressure Poisson equation: source terms (registry ``ppe_source``), assembly and solvers.

The matrix is the MPS Laplacian model (2-15) over the unknowns (fluid and wall
particles that are not free-surface particles), with Dirichlet ``P = 0`` at
surface particles and dummy particles left out:

    2D/(lambda n0) sum_j w_ij (P_j - P_i) - (rho kappa / dt^2) P_i = rhs_i

assembled as the symmetric positive definite ``A P = -rhs`` (``kappa`` is the
optional weak compressibility of Ikeda et al. 2001, 0 by default).
"""
from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from slosh.errors import NumericalFailure

try:   # SciPy's sparse kernels, for _product (private: without them, ``@``)
    from scipy.sparse import _sparsetools
except ImportError:   # pragma: no cover
    _sparsetools = None

# index arrays are gathered and checked piecewise in pair_lists' blocks of pairs
from .neighbours import PAIR_CHUNK

log = logging.getLogger(__name__)


# ------------------------------------------------------------------ source terms
def source_koshizuka_1996(n_star, div_u, rho, dt, n0, gamma) -> np.ndarray:
    """``-rho/dt^2 (n* - n0)/n0`` (2-20): the original, with strong pressure noise."""
    return -rho / dt**2 * (n_star - n0) / n0


def source_mixed(n_star, div_u, rho, dt, n0, gamma) -> np.ndarray:
    """``(1-gamma) rho/dt <div u*> - gamma rho/dt^2 (n* - n0)/n0`` (2-21; Tanaka &
    Masunaga 2010, Zhang & Wan): velocity divergence plus a little density error."""
    return (1 - gamma) * rho / dt * div_u - gamma * rho / dt**2 * (n_star - n0) / n0


PPE_SOURCES = {
    "koshizuka-1996": source_koshizuka_1996,
    "mixed": source_mixed,
}
NEEDS_DIVERGENCE = {"mixed"}


# ------------------------------------------------------------------ assembly
def _segments(*arrays):
    """Half-pair arrays given whole or as tuples of segments (views of the neighbour
    list and the constant wall-wall pairs, which are not copied into one array)."""
    return tuple(a if isinstance(a, tuple) else (a,) for a in arrays)


class CsrPattern:
    """The CSR structure of the strict half ``U`` of a symmetric ``n x n`` matrix
    ``A = D + U + U^T``: one entry per half pair ``(pi, pj)`` (row ``pi``, column
    ``pj``), the diagonal kept apart (:class:`SymmetricMatrix`).

    Built once per neighbour list (the Verlet list keeps its pairs for several
    steps), then :meth:`matrix` fills it at every step.  The neighbour list's pairs
    come sorted by ``i`` then ``j`` and the wall-wall pairs after them (rows of wall
    particles, which follow the fluid's), so the pairs are already in CSR order and
    their values are ``U``'s values as they stand: no map from pairs to entries is
    kept (the full matrix's, int64 for both mirrors and the diagonal, held 37 MB on the
    0.75 mm dam break).  Pairs in another order get one (``order``).  Duplicate pairs
    are not allowed.  ``pi`` and ``pj`` may be tuples of segments; the values passed to
    :meth:`matrix` are then segmented alike."""

    def __init__(self, pi, pj, n: int):
        pi, pj = _segments(pi, pj)
        m = sum(len(a) for a in pi)
        counts = np.zeros(n, dtype=np.int64)
        for a in pi:
            counts += np.bincount(a, minlength=n)[:n]
        indptr = np.zeros(n + 1, dtype=np.int32 if m < 2**31 - 1 else np.int64)
        np.cumsum(counts, out=indptr[1:])
        indices = np.empty(m, dtype=indptr.dtype)
        start = 0
        for b in pj:
            indices[start:start + len(b)] = b
            start += len(b)
        self.order = None if _in_csr_order(pi, pj, n) else self._sort(pi, pj, n, indices)
        self.indices, self.indptr = indices, indptr
        self.n, self.m = n, m
        self.key = None

    @staticmethod
    def _sort(pi, pj, n, indices):
        key = np.concatenate([a.astype(np.int64) * n + b for a, b in zip(pi, pj)])
        order = np.argsort(key, kind="stable")
        indices[:] = indices[order]
        return order

    def gather(self, source: np.ndarray) -> np.ndarray:
        """``U``'s CSR values from the ``m`` half pairs' values (in pair order)."""
        return source if self.order is None else np.take(source, self.order)

    def matrix(self, offdiag, diag: np.ndarray, compactable: bool = True) -> "SymmetricMatrix":
        """``offdiag``: the half pairs' values (an array, or a tuple of segments)."""
        parts = _segments(offdiag)[0]
        values = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return SymmetricMatrix(self.upper(self.gather(values), compactable), diag)

    def upper(self, values: np.ndarray, compactable: bool = True) -> sp.csr_matrix:
        """``U`` with the CSR ``values`` (:meth:`gather`).  ``compactable``: it gets its
        own index arrays, so that the caller may compact it in place
        (``eliminate_zeros``); otherwise it shares the pattern's and must not be modified."""
        if compactable:
            return sp.csr_matrix((values, self.indices.copy(), self.indptr.copy()), shape=(self.n, self.n))
        return sp.csr_matrix((values, self.indices, self.indptr), shape=(self.n, self.n))


def _in_csr_order(pi, pj, n: int) -> bool:
    """Whether the pairs, segment after segment, are sorted by row then column with no
    repeats (then their values are already ``U``'s CSR values).  Checked in blocks of
    ``PAIR_CHUNK`` pairs, each with the last pair of the one before: the keys
    ``i n + j`` of a whole neighbour list (int64, with their differences) took 48 MB on
    the 0.75 mm dam break, at the pattern's build."""
    last = -1
    for a, b in zip(pi, pj):
        for start in range(0, len(a), PAIR_CHUNK):
            key = a[start:start + PAIR_CHUNK].astype(np.int64)
            key *= n
            key += b[start:start + PAIR_CHUNK]
            if key[0] <= last or (len(key) > 1 and not (np.diff(key) > 0).all()):
                return False
            last = int(key[-1])
    return True


class SymmetricMatrix(spla.LinearOperator):
    """``A = D + U + U^T`` from its strict half ``U`` (CSR, one entry per pair) and its
    diagonal ``D``: half the pressure matrix's entries and index arrays.  ``A @ x`` is
    ``U x + U^T x + D x`` (``U^T`` a CSC view of ``U``, no copy), what CG and the
    benchmark's sparse product use; :meth:`tocsr` gives the full matrix (the direct
    solver, and the multigrid build at ``mps.preconditioner_drop = 0``; otherwise the
    build sparsifies the half, :func:`sparsified_half`).  Measured on the 0.75 mm dam break's matrix (79,000
    rows, 3.7 million entries): 2.29 ms per product against 1.99 ms for the full CSR
    (one process)."""

    def __init__(self, upper: sp.csr_matrix, diag: np.ndarray):
        self.upper, self.lower, self.diag = upper, upper.T, diag
        super().__init__(dtype=np.float64, shape=upper.shape)

    @property
    def nnz(self) -> int:
        """Entries of the full matrix (both halves and the non-zero diagonal)."""
        return 2 * self.upper.nnz + int(np.count_nonzero(self.diag))

    def diagonal(self) -> np.ndarray:
        return self.diag

    def _matvec(self, x):
        x = np.ravel(x)
        y = self.upper @ x
        y += self.lower @ x
        y += self.diag * x
        return y

    def _rmatvec(self, x):
        return self._matvec(x)

    def _matmat(self, x):
        y = self.upper @ x
        y += self.lower @ x
        y += self.diag[:, None] * x
        return y

    def _adjoint(self):
        return self

    def tocsr(self) -> sp.csr_matrix:
        """The full matrix, CSR with sorted indices."""
        full = (self.upper + self.lower + sp.diags_array(self.diag)).tocsr()
        full.sort_indices()
        return full


def assemble_pattern(pattern: CsrPattern, pi, pj, w, unknown, diag_extra, coefficient):
    """The matrix of ``coefficient * (sum_j w_ij) P_i - coefficient * sum_{j unknown} w_ij P_j``
    over the ``pattern.n`` candidates (the possible unknowns), filled into ``pattern``:
    a :class:`SymmetricMatrix`.

    ``pi, pj, w``: half pairs (each once) between particles that enter the Laplacian,
    the pairs the pattern was built from (arrays, or tuples of segments); ``unknown``:
    boolean mask.  Rows of
    candidates that are not unknowns (surface particles, Dirichlet ``P = 0``) are
    identity rows with no coupling, so that the matrix keeps one size and a multigrid
    hierarchy can be reused between steps.  Explicit zeros are removed.
    """
    n = pattern.n
    pi, pj, w = _segments(pi, pj, w)
    diag = np.zeros(n)
    # the off-diagonal values, segment by segment, in one buffer (no per-segment arrays
    # and no concatenation)
    source = np.empty(pattern.m)
    start = 0
    for a, b, v in zip(pi, pj, w):
        diag += np.bincount(a, v, minlength=n)[:n]
        diag += np.bincount(b, v, minlength=n)[:n]
        # elementwise, so in blocks: the neighbour list's int32 indices gather as fast
        # as int64 ones there, and numpy converts them to a copy for a whole-array gather
        for k in range(0, len(v), PAIR_CHUNK):
            both = unknown[a[k:k + PAIR_CHUNK]]
            both &= unknown[b[k:k + PAIR_CHUNK]]
            values = source[start + k:start + min(k + PAIR_CHUNK, len(v))]
            np.multiply(v[k:k + PAIR_CHUNK], both, out=values)
            values *= -coefficient
        start += len(v)
    known = ~unknown[:n]
    diag = np.where(known, coefficient * np.median(diag[~known]) if (~known).any() else 1.0,
                    coefficient * diag + diag_extra)
    upper = pattern.upper(pattern.gather(source))
    del source
    upper.eliminate_zeros()
    matrix = SymmetricMatrix(upper, diag)
    # which rows are unknowns (the rest are identity rows): AmgCg follows its changes
    matrix.unknown = unknown[:n]
    return matrix


def _kept_edges(i, j, unknown: np.ndarray, n: int, labels):
    """``near``'s pairs ``(i, j)`` between two unknowns below ``n``, as int32 arrays
    (or their ``labels``), gathered in blocks of ``PAIR_CHUNK`` pairs."""
    rows, cols = [], []
    for a in range(0, len(i), PAIR_CHUNK):
        ii, jj = i[a:a + PAIR_CHUNK], j[a:a + PAIR_CHUNK]
        keep = (ii < n) & (jj < n)
        ii, jj = ii[keep], jj[keep]
        keep = unknown[ii] & unknown[jj]
        if labels is None:
            rows.append(ii[keep].astype(np.int32))
            cols.append(jj[keep].astype(np.int32))
        else:
            rows.append(np.take(labels, ii[keep]))
            cols.append(np.take(labels, jj[keep]))
    if not rows:
        return np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32)
    ii = np.concatenate(rows)
    del rows
    return ii, np.concatenate(cols)


def _near_components(near, unknown: np.ndarray, n: int):
    """The weak components of the graph of ``near``'s pairs between two unknowns
    (indices beyond ``n`` left out), segment by segment: each segment's edges join the
    components found so far (their labels), so the segments are never concatenated.
    A segment sorted by its first index, the first (the neighbour list's), gives its
    CSR graph directly; any other goes through SciPy's COO conversion.  The edges are
    gathered in blocks of ``PAIR_CHUNK`` pairs as int32: on the 0.75 mm dam break this
    search's memory above its input fell from 28.3 to 12.5 MB (tracemalloc)."""
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415
    labels, count = None, n
    for i, j in zip(*_segments(*near)):
        ii, jj = _kept_edges(i, j, unknown, n, labels)
        if labels is None and (len(ii) < 2 or bool((ii[1:] >= ii[:-1]).all())):
            indptr = np.zeros(count + 1, dtype=np.int32)
            np.cumsum(np.bincount(ii, minlength=count), out=indptr[1:])
            del ii
            graph = sp.csr_matrix((np.ones(len(jj)), jj, indptr), shape=(count, count))
        else:
            graph = sp.csr_matrix((np.ones(len(ii)), (ii, jj)), shape=(count, count))
            del ii
        del jj
        count, found = connected_components(graph, directed=True, connection="weak")
        del graph
        labels = found if labels is None else np.take(found, labels)
    if labels is None:
        return n, np.arange(n)
    return count, labels


def unanchored(matrix, unknown: np.ndarray, near=None) -> np.ndarray:
    """Unknowns in connected components of the matrix graph that touch no Dirichlet
    (surface) particle: their block is singular.  A row touches one when its
    diagonal exceeds the sum of its off-diagonal magnitudes (row sum > 0).

    ``near``: optional index arrays ``(i, j)`` of pairs whose matrix entry is non-zero
    whenever both are unknowns (the small-radius pairs, the wall-wall pairs), each an
    array or a tuple of segments: a subset of the graph's edges.  The components of that sparser graph are found first; each
    lies inside one of the matrix's, so when every one of them that holds an unknown
    holds an anchored row, no component of the matrix's is a pocket, and the search
    over the whole matrix (its cost grows with its non-zeros) is skipped.  Otherwise
    the matrix's own components decide.  Pairs with an index beyond the matrix (the
    dummies) are left out.

    Measured 2026-12-21 (one run each, stepping the solver, the call and the pairs'
    concatenation timed): 4.28 against 2.51 ms a step on spheric10-roof at 5 mm (40
    steps), 26.8 against 16.1 ms on the 0.75 mm dam break (10 steps); the search over
    the whole matrix was never needed there, nor in 2,500 steps of the 3 mm dam break
    or 4,000 of spheric10-lateral-water at 11.5 mm (both ``stabilised``)."""
    from scipy.sparse.csgraph import connected_components  # noqa: PLC0415
    n = matrix.shape[0]
    diag = matrix.diagonal()
    rowsum = matrix @ np.ones(n)
    anchored_rows = ~unknown | (rowsum > 1e-9 * np.abs(diag))
    if near is not None:
        n_sub, sub = _near_components(near, unknown, n)
        held = np.zeros(n_sub, dtype=bool)
        held[sub[anchored_rows]] = True
        if held[sub].all():
            return np.zeros(n, dtype=bool)
    # the matrix is symmetric, so its strongly connected components are the undirected
    # ones, and Pearce's algorithm needs no transposed copy (measured: 5.5 against
    # 8.9 ms on the 1.5 mm dam break's matrix, the same partition)
    if isinstance(matrix, SymmetricMatrix):
        # one entry per pair: the weak components of U's directed graph are A's components
        n_comp, labels = connected_components(matrix.upper, directed=True, connection="weak")
    else:
        n_comp, labels = connected_components(matrix, directed=True, connection="strong")
    anchored = np.zeros(n_comp, dtype=bool)
    anchored[labels[anchored_rows]] = True
    return unknown & ~anchored[labels]


# ------------------------------------------------------------------ solvers
@dataclass
class SolveInfo:
    iterations: int
    residual: float
    setup_s: float
    solve_s: float
    rebuilt: bool = False


def _krylov(method, matrix, rhs, x0, preconditioner, tol, maxiter):
    """SciPy's preconditioned ``method`` (cg, bicgstab); returns (x, iterations, relative
    residual, scipy info)."""
    count = [0]

    def cb(_):
        count[0] += 1

    x, info = method(matrix, rhs, x0=x0, rtol=tol, atol=0.0, maxiter=maxiter, M=preconditioner, callback=cb)
    bnorm = np.linalg.norm(rhs) or 1.0
    return x, count[0], float(np.linalg.norm(rhs - matrix @ x) / bnorm), info


def _product(matrix, x: np.ndarray) -> np.ndarray:
    """``matrix @ x`` for a CSR or CSC ``matrix`` and a 1-D float64 ``x``, by SciPy's own
    kernel called directly: the result SciPy's ``@`` gives, bit for bit (its
    ``_matmul_vector`` fills a zeroed vector with the same kernel; tested), without
    the dispatch around it (shape and dtype checks, the index dtype: about 3-10 us a
    call, of the 6-7 products of each V-cycle and CG iteration).  Anything else goes
    through ``@``."""
    if _sparsetools is None or getattr(matrix, "format", None) not in ("csr", "csc") \
            or matrix.dtype != np.float64 or x.dtype != np.float64 or x.ndim != 1 or matrix.ndim != 2:
        return matrix @ x
    n, m = matrix.shape
    y = np.zeros(n)
    kernel = _sparsetools.csr_matvec if matrix.format == "csr" else _sparsetools.csc_matvec
    kernel(n, m, matrix.indptr, matrix.indices, matrix.data, x, y)
    return y


def _pcg(matrix, rhs, x0, preconditioner, tol, maxiter):
    """Preconditioned CG, the arithmetic of SciPy's ``cg`` (its Python loop, SciPy 1.12
    and later) operation for operation, so the same iterates bit for bit (tested), called with what it needs
    directly: the matrix's product (:func:`_product` for CSR) and the preconditioner's
    function (``apply``, a :func:`cycle_operator`'s V-cycle) in place of SciPy's
    LinearOperator wrappers and make_system.  Returns (x, iterations, relative
    residual, info: 0 converged, else ``maxiter``)."""
    b = np.asarray(rhs, dtype=np.float64)
    if b.ndim != 1 or getattr(preconditioner, "apply", None) is None:
        return _krylov(spla.cg, matrix, rhs, x0, preconditioner, tol, maxiter)
    matvec = (lambda v: _product(matrix, v)) if getattr(matrix, "format", None) == "csr" else matrix.matvec
    psolve = preconditioner.apply
    bnorm = float(np.linalg.norm(b))
    if bnorm == 0:
        return b.copy(), 0, 0.0, 0
    atol = tol * bnorm
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=np.float64).ravel()
    r = b - matvec(x) if x.any() else b.copy()
    rho_prev, p = None, None
    info, count = maxiter, 0
    for iteration in range(maxiter):
        if np.linalg.norm(r) < atol:
            info = 0
            break
        z = psolve(r)
        rho = np.dot(r, z)
        if iteration > 0:
            p *= rho / rho_prev
            p += z
        else:
            p = np.empty_like(r)
            p[:] = z[:]
        q = matvec(p)
        alpha = rho / np.dot(p, q)
        x += alpha * p
        r -= alpha * q
        rho_prev = rho
        count += 1
    return x, count, float(np.linalg.norm(b - matvec(x)) / bnorm), info


def _cg(matrix, rhs, x0, preconditioner, tol, maxiter):
    """Preconditioned CG (:func:`_pcg`)."""
    return _pcg(matrix, rhs, x0, preconditioner, tol, maxiter)


def _bicgstab(matrix, rhs, x0, preconditioner, tol, maxiter):
    """Preconditioned BiCGSTAB (:func:`_krylov`)."""
    return _krylov(spla.bicgstab, matrix, rhs, x0, preconditioner, tol, maxiter)


def _row_blocks(indptr, chunk: int):
    """Consecutive row ranges ``(r0, r1)`` of about ``chunk`` non-zeros each (at least
    one row each)."""
    n = len(indptr) - 1
    cuts = np.searchsorted(indptr, np.arange(chunk, int(indptr[-1]), chunk, dtype=np.int64))
    cuts = np.unique(np.concatenate([[0], cuts, [n]]))
    return list(zip(cuts[:-1].tolist(), cuts[1:].tolist()))


def _row_entries(indptr, rows: np.ndarray) -> tuple:
    """The stored entries of the CSR rows ``rows`` (any rows, in their order): their
    positions, row after row, and each row's count."""
    start = indptr[rows]
    counts = indptr[rows + 1] - start
    return np.repeat(start - np.cumsum(counts) + counts, counts) + np.arange(int(counts.sum())), counts


def _block_rows(indptr, r0: int, r1: int) -> np.ndarray:
    """The row of each stored entry of rows ``r0:r1`` of a CSR matrix (int32)."""
    return np.repeat(np.arange(r0, r1, dtype=np.int32), np.diff(indptr[r0:r1 + 1]))


def sparsified(matrix, drop: float):
    """``matrix`` with its weak couplings removed and added to the diagonal.

    A coupling is weak when ``|a_ij| < drop sqrt(m_i m_j)``, ``m_i`` the largest
    off-diagonal magnitude of row ``i`` (so the criterion is symmetric and does not
    depend on the dimension or the number of neighbours).  Lumping the removed values
    into the diagonal keeps the row sums, and so the action on constants; a row that
    would keep no coupling is left whole.  The MPS Laplacian couples a particle to
    every neighbour within ``re`` (about 50 in 2D and 300 in 3D at 4.01 l0), with
    weights that fall to zero at ``re``: this weak outer ring costs most of a V-cycle
    and does little for it.

    Worked in blocks of whole rows of about ``SPARSIFY_CHUNK`` non-zeros, so that no
    temporary is as long as the matrix (one byte per non-zero, the kept mask, is);
    the same operations in the same order whatever the block (tested).  Measured on
    the 0.75 mm dam break's matrix (3.7 million non-zeros, 79,000 rows): 63 MB of
    transient memory above the 18 MB result when the row indices, magnitudes and
    masks were matrix-long arrays."""
    if drop <= 0:
        return matrix
    n = matrix.shape[0]
    indptr, cols, data = matrix.indptr, matrix.indices, matrix.data
    blocks = _row_blocks(indptr, SPARSIFY_CHUNK)

    def block(r0, r1, magnitudes=True):
        a, b = int(indptr[r0]), int(indptr[r1])
        rows = _block_rows(indptr, r0, r1)
        diagonal = rows == cols[a:b]
        magnitude = None
        if magnitudes:
            magnitude = np.abs(data[a:b])
            magnitude[diagonal] = 0.0
        return a, b, rows, diagonal, magnitude

    # every row holds its diagonal, so no row is empty
    row_max = np.empty(n)
    for r0, r1 in blocks:
        a, _, _, _, magnitude = block(r0, r1)
        row_max[r0:r1] = np.maximum.reduceat(magnitude, indptr[r0:r1] - a)
    keep = np.empty(len(data), dtype=bool)
    extra = np.zeros(n)
    for r0, r1 in blocks:
        a, b, rows, diagonal, magnitude = block(r0, r1)
        t = np.take(row_max, rows)
        t *= np.take(row_max, cols[a:b])
        np.sqrt(t, out=t)
        t *= drop
        weak = magnitude < t
        weak &= ~diagonal
        # a row that would keep no coupling is left whole
        strong = np.add.reduceat((~weak & ~diagonal).view(np.int8), indptr[r0:r1] - a, dtype=np.int64)
        if (strong == 0).any():
            weak &= np.take(strong > 0, rows - r0)
        extra[r0:r1] = np.bincount(rows[weak] - r0, data[a:b][weak], minlength=r1 - r0)
        np.logical_not(weak, out=keep[a:b])
    new_indptr = np.zeros(n + 1, dtype=indptr.dtype)
    np.cumsum(np.add.reduceat(keep.view(np.int8), indptr[:-1], dtype=np.int64), out=new_indptr[1:])
    values = np.empty(int(new_indptr[-1]))
    new_cols = np.empty(int(new_indptr[-1]), dtype=cols.dtype)
    for r0, r1 in blocks:
        a, b, _, diagonal, _ = block(r0, r1, magnitudes=False)
        k = keep[a:b]
        o0, o1 = int(new_indptr[r0]), int(new_indptr[r1])
        v = data[a:b][k]
        # one diagonal entry per row, in row order, and it is always kept
        v[diagonal[k]] += extra[r0:r1]
        values[o0:o1] = v
        new_cols[o0:o1] = cols[a:b][k]
    return sp.csr_matrix((values, new_cols, new_indptr), shape=matrix.shape)


SPARSIFY_CHUNK = 1 << 18


def _segment_starts(indptr, r0, r1, a):
    """The rows r0:r1 that hold entries (from r0), their first entries' offsets from a,
    and every row's count of entries."""
    counts = np.diff(indptr[r0:r1 + 1])
    held = np.flatnonzero(counts)
    return held, (indptr[r0:r1][held] - a), counts


def sparsified_half(matrix: "SymmetricMatrix", drop: float) -> sp.csr_matrix:
    """:func:`sparsified` of the full matrix that ``matrix`` stands for, computed from
    its half without forming the full matrix (which, built for it, set the step's peak
    memory: 305 MB resident at the 0.75 mm dam break's first build, against 251 MB
    before it).  The same couplings are kept and the same rows are left whole; the
    diagonal's lumped sum is added in another order, so it agrees to round-off
    (tested).  Worked in blocks of ``SPARSIFY_CHUNK`` entries of the half.

    The result's CSR arrays are written in place, each full row as its kept mirrors
    (the lower triangle, transposed by SciPy's counting sort), its diagonal and its
    kept upper entries, so the row's columns come out ascending: no COO triplets, no
    concatenated copy of them, no conversion and no sort.  Measured 2026-12-21 on live
    matrices (one process, the result bit for bit the triplets' one): above the call's
    input, 59.1 against 33.2 MB on the 0.75 mm dam break (a 19.3 MB result), 9.8
    against 8.5 MB on spheric10-roof at 5 mm.  A call, once per hierarchy build, takes
    1-7 % longer: 105.1-108.1 against 106.7-109.2 ms at 0.75 mm, 10.8-11.0 against
    11.6-11.7 and 18.0-18.3 against 18.5-19.2 ms at 5 mm (best and median of 5 calls, two
    runs; 7-14 % before the two masks became one where no row is left whole).

    Each half row's largest magnitude is a reduction over its contiguous entries, the
    strong couplings are counted per half row and per column in the same pass as the
    weak mask, and with no row left whole those counts are the kept counts and the
    weak entries' rows a repeat of the rows by their weak counts: the row of every
    entry of the half (a gather, twice, and an index array as long as the half) is
    formed only where a row is left whole.  The same result bit for bit
    (2026-12-25: the previous code against this one on every third system of 60 steps
    of spheric10-roof at 5 mm, the 3 mm dam break and spheric10-lateral-water at 10 mm,
    and two of thesis-surge 3D at 15 mm, at drops 0.1, 0.25, 0.5 and 0.9; script).  A
    call on the 0.75 mm dam break's first matrix (1.8 million entries of the half;
    best of 5, two rounds, one process) 64.3 and 64.4 against 71.7 and 83.8 ms, its
    traced peak above its input 31.9 against 31.7 MB."""
    if drop <= 0:
        return matrix.tocsr()
    upper, n = matrix.upper, matrix.shape[0]
    indptr, cols, data = upper.indptr, upper.indices, upper.data
    blocks = _row_blocks(indptr, SPARSIFY_CHUNK) if upper.nnz else []

    # the largest off-diagonal magnitude of every full row: its half-row (a contiguous
    # segment: a reduction per row) and its column (scattered)
    row_max = np.zeros(n)
    for r0, r1 in blocks:
        a, b = int(indptr[r0]), int(indptr[r1])
        magnitude = np.abs(data[a:b])
        held, starts, _ = _segment_starts(indptr, r0, r1, a)
        if len(held):
            rows = held + r0
            row_max[rows] = np.maximum(row_max[rows], np.maximum.reduceat(magnitude, starts))
        np.maximum.at(row_max, cols[a:b], magnitude)
        del magnitude
    weak = np.empty(upper.nnz, dtype=bool)
    # each full row's strong couplings: those of its half-row and those of its mirrors
    row_strong = np.zeros(n, dtype=np.int32)
    col_strong = np.zeros(n, dtype=np.int32)
    row_weak = np.zeros(n, dtype=np.int32)
    for r0, r1 in blocks:
        a, b = int(indptr[r0]), int(indptr[r1])
        held, starts, counts = _segment_starts(indptr, r0, r1, a)
        t = np.repeat(row_max[r0:r1], counts)
        t *= np.take(row_max, cols[a:b])
        np.sqrt(t, out=t)
        t *= drop
        w = weak[a:b]
        np.less(np.abs(data[a:b]), t, out=w)
        del t
        if len(held):
            row_weak[held + r0] = np.add.reduceat(w.view(np.int8), starts, dtype=np.int64)
        row_strong[r0:r1] = counts - row_weak[r0:r1]
        col_strong += np.bincount(cols[a:b][~w], minlength=n)
    # a row that would keep no coupling is left whole (its mirror entries may still go)
    whole = (row_strong + col_strong) == 0

    # a_ij is kept in row i unless weak or row i is left whole, its mirror a_ji in row j
    # likewise; with no row left whole (the usual case) the two masks are one
    any_whole = bool(whole.any())

    def kept(a, b, rows):
        """Entries a:b of the half kept in the full rows ``rows`` (their rows, for the
        upper entries; their columns, for the mirrors)."""
        mask = ~weak[a:b]
        return mask | np.take(whole, rows) if any_whole else mask

    # counts: each full row's kept upper entries and kept mirrors, and each half row's
    # kept mirrors (the rows of the mirrors' source, transposed below).  Each block's
    # work is a function, so that no block's temporaries outlive it
    extra = np.zeros(n)
    if any_whole:
        upper_count = np.zeros(n, dtype=np.int64)
        lower_count = np.zeros(n, dtype=np.int64)
        source_count = np.zeros(n, dtype=np.int64)
    else:
        # no row left whole: an entry is kept in its row and its mirror in its column
        # exactly when it is strong, so the strong counts are the kept counts
        upper_count, lower_count, source_count = row_strong, col_strong, row_strong

    def count(r0, r1):
        a, b = int(indptr[r0]), int(indptr[r1])
        c, v = cols[a:b], data[a:b]
        if any_whole:
            rows = _block_rows(indptr, r0, r1)
            in_row = kept(a, b, rows)
            in_col = kept(a, b, c)
            out = ~in_row
            extra[:] += np.bincount(rows[out], v[out], minlength=n)
            out = ~in_col
            extra[:] += np.bincount(c[out], v[out], minlength=n)
            upper_count[r0:r1] = np.bincount(rows[in_row] - r0, minlength=r1 - r0)
            source_count[r0:r1] = np.bincount(rows[in_col] - r0, minlength=r1 - r0)
            lower_count[:] += np.bincount(c[in_col], minlength=n)
        else:
            # the weak entries in their order: each row's, rows ascending
            out = weak[a:b]
            dropped = v[out]
            extra[r0:r1] += np.bincount(np.repeat(np.arange(r1 - r0, dtype=np.int32), row_weak[r0:r1]), dropped,
                                          minlength=r1 - r0)
            extra[:] += np.bincount(c[out], dropped, minlength=n)

    for r0, r1 in blocks:
        count(r0, r1)
    del row_weak
    # the lower triangle: the kept mirrors as a CSR of the half's rows, transposed by
    # SciPy's counting sort (which leaves each row's columns ascending)
    source_indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(source_count, out=source_indptr[1:])
    del source_count
    # the mirrors' positions in the half (int32, where values would take 8 bytes) travel
    # through the transpose; their values are gathered when the rows are written
    position = np.int32 if upper.nnz < 2**31 else np.int64
    source_cols = np.empty(int(source_indptr[-1]), dtype=np.int32)
    source_at = np.empty(int(source_indptr[-1]), dtype=position)

    def mirrors(r0, r1):
        a, b = int(indptr[r0]), int(indptr[r1])
        c = cols[a:b]
        in_col = kept(a, b, c)
        o0, o1 = int(source_indptr[r0]), int(source_indptr[r1])
        source_cols[o0:o1] = c[in_col]
        source_at[o0:o1] = np.flatnonzero(in_col) + a

    for r0, r1 in blocks:
        mirrors(r0, r1)
    lower = sp.csr_matrix((source_at, source_cols, source_indptr), shape=(n, n)).T.tocsr()
    del source_cols, source_at, source_indptr
    # full rows: [lower entries, diagonal, upper entries], columns ascending
    counts = lower_count + 1 + upper_count
    out_indptr = np.zeros(n + 1, dtype=np.int32 if int(counts.sum()) < 2**31 - 1 else np.int64)
    np.cumsum(counts, out=out_indptr[1:])
    del counts
    out_cols = np.empty(int(out_indptr[-1]), dtype=out_indptr.dtype)
    out_vals = np.empty(int(out_indptr[-1]))
    diagonal_at = out_indptr[:-1] + lower_count
    shift = out_indptr[:-1] - lower.indptr[:-1]

    def place_lower(r0, r1):
        a, b = int(lower.indptr[r0]), int(lower.indptr[r1])
        at = np.arange(a, b) + np.repeat(shift[r0:r1], np.diff(lower.indptr[r0:r1 + 1]))
        out_cols[at] = lower.indices[a:b]
        out_vals[at] = np.take(data, lower.data[a:b])

    # in smaller blocks: this runs beside the lower triangle and the result, where the
    # function's memory peaks
    for r0, r1 in (_row_blocks(lower.indptr, SPARSIFY_CHUNK >> 2) if lower.nnz else []):
        place_lower(r0, r1)
    del lower, shift
    out_cols[diagonal_at] = np.arange(n)
    out_vals[diagonal_at] = matrix.diag + extra

    def place_upper(r0, r1):
        a, b = int(indptr[r0]), int(indptr[r1])
        c = cols[a:b]
        k = np.flatnonzero(kept(a, b, _block_rows(indptr, r0, r1)) if any_whole else ~weak[a:b])
        first = np.zeros(r1 - r0, dtype=np.int64)
        np.cumsum(upper_count[r0:r1 - 1], out=first[1:])
        # the kept entries' rows ascend, upper_count[r] of row r
        at = np.repeat(diagonal_at[r0:r1] + 1 - first, upper_count[r0:r1]) + np.arange(len(k))
        out_cols[at] = c[k]
        out_vals[at] = data[a:b][k]

    for r0, r1 in blocks:
        place_upper(r0, r1)
    return sp.csr_matrix((out_vals, out_cols, out_indptr), shape=(n, n))


def v_cycle(ml, b: np.ndarray) -> np.ndarray:
    """One V-cycle of the pyamg hierarchy ``ml`` from a zero guess: exactly what
    ``ml.aspreconditioner(cycle="V")`` applies (the same smoothers, transfers and
    coarse solve, in the same order: bit-identical, tested), without the residual norms
    ``ml.solve`` computes before and after the cycle (two products with the finest
    matrix per application, one of them with the zero vector).  Measured on the 0.75 mm
    dam break (8 steps, profiled): 446 sparse products, about 56 a step, most of them
    those norms.

    A level split into its triangles (:func:`split_levels`) is smoothed by pyamg's
    Gauss-Seidel kernel on each triangle with its diagonal: the forward sweep from the
    zero guess reads only ``D + L`` (the upper entries meet zeros), the residual after
    it is ``b - A x = -U x = D x - (D + U) x``, and the backward sweep is a
    Gauss-Seidel sweep of ``D + U`` on ``b - L x``.  The same cycle to round-off.  A
    level refreshed from a half-stored system (:meth:`AmgCg._refresh`) holds ``D + L``,
    ``U`` and the whole matrix instead: its residual is ``-U x`` and its backward sweep
    the whole matrix's on ``b``, the same cycle to round-off again.
    """
    levels = ml.levels
    b = np.asarray(b, dtype=np.float64)   # pyamg's smoothers need the matrices' dtype
    if len(levels) == 1:
        return ml.coarse_solver(levels[0].A, b)
    x = np.zeros_like(b)
    _descend(ml, 0, x, b)
    return x


def cycle_operator(ml) -> spla.LinearOperator:
    """:func:`v_cycle` of the hierarchy ``ml`` (split or whole) as an operator; its
    ``apply`` is the cycle itself, for :func:`_pcg` (a 1-D float64 vector)."""
    n = ml.levels[0].R.shape[1] if len(ml.levels) > 1 else ml.levels[0].A.shape[0]
    operator = spla.LinearOperator((n, n), matvec=lambda b: v_cycle(ml, np.ravel(b)), dtype=np.float64)
    operator.apply = lambda b: v_cycle(ml, b)
    return operator


def _coarse_solve(ml, b: np.ndarray) -> np.ndarray:
    """The coarsest level's solve: pyamg's ``pinv`` solver's product with its pseudo-
    inverse (``np.dot``, as its wrapper does: the same result bit for bit) where the
    wrapper has formed it, without the wrapper's checks (66 us a call in a profile of
    the dam break's second, of a product of a few microseconds); else the wrapper."""
    inverse = getattr(ml.coarse_solver, "P", None)
    if isinstance(inverse, np.ndarray) and inverse.ndim == 2 and inverse.shape[1] == len(b):
        return np.dot(inverse, b)
    return ml.coarse_solver(ml.levels[-1].A, b)


def _descend(ml, lvl: int, x: np.ndarray, b: np.ndarray) -> None:
    level = ml.levels[lvl]
    lower = getattr(level, "lower", None)
    whole = getattr(level, "whole", None)
    if lower is None:
        A = level.A
        level.presmoother(A, x, b)
        residual = b - A @ x
    else:
        n = len(x)
        level.sweep(lower.indptr, lower.indices, lower.data, x, b, 0, n, 1)
        if whole is None:
            upper, diag = level.upper, level.diag
            residual = diag * x
            residual -= _product(upper, x)
        else:
            # a refreshed level (AmgCg._refresh): (D + L) x = b after the sweep, so
            # b - A x = -U x, the strict half's product
            residual = _product(level.strict, x)
            np.negative(residual, out=residual)
    coarse_b = _product(level.R, residual)
    if lvl == len(ml.levels) - 2:
        coarse_x = _coarse_solve(ml, coarse_b)
    else:
        coarse_x = np.zeros_like(coarse_b)
        _descend(ml, lvl + 1, coarse_x, coarse_b)
    x += _product(level.P if lower is None else level.interpolation, coarse_x)
    if lower is None:
        level.postsmoother(A, x, b)
    elif whole is None:
        rhs = diag * x
        rhs += b
        rhs -= _product(lower, x)
        level.sweep(upper.indptr, upper.indices, upper.data, x, rhs, n - 1, -1, -1)
    else:
        # the backward sweep of the whole matrix on b: the same update as D + U's on
        # b - L x, in one pass over each row (to round-off)
        level.sweep(whole.indptr, whole.indices, whole.data, x, b, n - 1, -1, -1)


def csr_levels(ml) -> None:
    """Give the hierarchy's coarse matrices and transfers CSR storage in place.

    pyamg's smoothed aggregation leaves them as BSR arrays of 1 x 1 blocks, whose
    Gauss-Seidel sweeps and products cost about 14 times as much per non-zero as the
    CSR kernels.  Measured (2026-12-15, one V-cycle on the hierarchy of a captured
    system, best of 5 x 100, one process): spheric10-roof 2D 5 mm (13,348 / 516 / 25
    rows) 0.987 against 0.768 ms, the 1.5 mm dam break (20,475 / 780 / 38 rows) 1.334
    against 1.070 ms.  The result differs from pyamg's cycle by round-off: pyamg's
    BSR sweep subtracts each block's product from ``b_i`` in turn, its CSR sweep sums
    the products and subtracts the sum once (amg_core's relaxation.h)."""
    for level in ml.levels:
        for name in ("A", "P", "R"):
            m = getattr(level, name, None)
            if m is not None and m.format == "bsr" and m.blocksize == (1, 1):
                setattr(level, name, sp.csr_matrix(m.tocsr()))


def split_levels(ml) -> None:
    """Replace the matrix ``A`` of each level but the coarsest by its triangles with the
    diagonal, ``lower`` = D + L (each row's columns ascending) and ``upper`` = D + U
    (descending), and ``diag``: the same entries, held once (the diagonal twice), for
    :func:`v_cycle`.  Only for a hierarchy of CSR levels (:func:`csr_levels`) smoothed
    by :attr:`AmgCg.SMOOTHERS`, one forward Gauss-Seidel sweep before the coarse
    correction and one backward sweep after it, which :func:`v_cycle` then applies
    with pyamg's kernel (``amg_core.gauss_seidel``) directly; the interpolation ``P``
    is dropped for ``R^T``.  :func:`level_matrix` gives a level's ``A`` back.

    Each triangle's order puts last the entry whose unknown the sweep has just updated
    (in ``upper``'s backward sweep, the column next to the diagonal): read first, it
    stalls the sweep on the store before it.  Measured 2026-12-21 (spheric10-roof 2D at
    5 mm, one captured system, finest level 13,348 rows and 264,410 entries, best of 7
    x 200, one process): a forward sweep of the whole matrix 0.257 ms, of ``lower``
    0.135; a backward sweep of the whole matrix 0.236 ms, of ``upper`` 0.136 with the
    columns descending and 0.251 with them ascending."""
    from pyamg import amg_core  # noqa: PLC0415
    for level in ml.levels[:-1]:
        # the interpolation is R^T, a CSC view of the restriction: P need not be held
        # (as fast: 36.6 against 36.5 us at 5 mm's finest level; 2.9 MB at the 0.75 mm
        # dam break, released before the triangles are formed)
        level.P = None
        level.interpolation = level.R.T
        level.lower, level.upper, level.diag = triangles(level.A)
        level.A = None
        level.sweep = amg_core.gauss_seidel


def _owner(array: np.ndarray) -> np.ndarray:
    """The array that owns ``array``'s memory, where ``array`` is a whole view of it."""
    while isinstance(array.base, np.ndarray) and array.base.shape == array.shape \
            and array.base.dtype == array.dtype and array.base.ctypes.data == array.ctypes.data:
        array = array.base
    return array


def level_matrix(level) -> sp.csr_matrix:
    """A hierarchy level's matrix, also after :func:`split_levels` and a refresh."""
    if getattr(level, "lower", None) is None:
        return level.A
    if getattr(level, "whole", None) is not None:
        return level.whole
    full = (level.lower + level.upper - sp.diags_array(level.diag)).tocsr()
    full.sort_indices()
    return full


def triangles(matrix: sp.csr_matrix):
    """``(D + L, D + U, diag)`` of a CSR matrix whose every row holds its diagonal, as
    CSR arrays: ``D + L`` with each row's columns ascending, ``D + U`` descending (see
    :func:`split_levels`).  ``D + L`` takes over the matrix's own arrays, compacted in
    place and shrunk (NumPy's ``resize``), so the matrix must not be used afterwards;
    where the arrays are also held elsewhere, ``D + L`` gets new arrays and the matrix
    is left as it was.  Worked in blocks of whole rows of about ``SPARSIFY_CHUNK``
    entries, so the two triangles never stand beside a whole copy of the matrix
    (measured 2026-12-21 on the 0.75 mm dam break: a step's traced peak 164.9 MB with
    fresh arrays for both)."""
    matrix.sort_indices()
    n = matrix.shape[0]
    # the arrays that own the memory (SciPy's constructor may hand the matrix views)
    indptr, cols, data = matrix.indptr, _owner(matrix.indices), _owner(matrix.data)
    matrix.indices = matrix.data = None
    # small blocks: this runs beside the whole hierarchy, where the build's memory peaks
    blocks = _row_blocks(indptr, SPARSIFY_CHUNK >> 3) if len(cols) else []

    # each row's diagonal: its position gives the row's count of entries at or left of it
    # (the columns ascend), the rest and the diagonal go right
    lower_count = np.zeros(n, dtype=np.int64)
    diag = np.zeros(n, dtype=data.dtype)
    for r0, r1 in blocks:
        a, b = int(indptr[r0]), int(indptr[r1])
        on = np.flatnonzero(cols[a:b] == _block_rows(indptr, r0, r1))
        if len(on) != r1 - r0:
            matrix.indices, matrix.data = cols, data
            raise ValueError("triangles: every row needs its diagonal entry, once")
        lower_count[r0:r1] = on + (a + 1) - indptr[r0:r1]
        diag[r0:r1] = data[a:b][on]
    upper_count = np.diff(indptr) - lower_count + 1
    lower_indptr = np.zeros(n + 1, dtype=indptr.dtype)
    np.cumsum(lower_count, out=lower_indptr[1:])
    upper_indptr = np.zeros(n + 1, dtype=indptr.dtype)
    np.cumsum(upper_count, out=upper_indptr[1:])
    # D + U gathered: its m-th place in row r (from upper_indptr[r]) takes the row's
    # entry m from its end, indptr[r + 1] - 1 - m
    upper_cols = np.empty(int(upper_indptr[-1]), dtype=cols.dtype)
    upper_vals = np.empty(int(upper_indptr[-1]), dtype=data.dtype)
    for r0, r1 in blocks:
        o0, o1 = int(upper_indptr[r0]), int(upper_indptr[r1])
        source = np.repeat(indptr[r0 + 1:r1 + 1] + upper_indptr[r0:r1] - 1, upper_count[r0:r1])
        source -= np.arange(o0, o1)
        upper_cols[o0:o1], upper_vals[o0:o1] = cols[source], data[source]
    upper = sp.csr_matrix((upper_vals, upper_cols, upper_indptr), shape=matrix.shape)
    source = None
    # D + L in place where the matrix's arrays are its own alone (held by nothing but
    # these names: the test NumPy's resize makes), else in new arrays
    in_place = cols.base is None and data.base is None and sys.getrefcount(cols) == sys.getrefcount(data) == 2
    if in_place:
        lower_cols, lower_vals = cols, data
    else:
        matrix.indices, matrix.data = cols, data     # left as they were, for their holders
        lower_cols = np.empty(int(lower_indptr[-1]), dtype=cols.dtype)
        lower_vals = np.empty(int(lower_indptr[-1]), dtype=data.dtype)
    # each row's first entries, gathered; in place, each block's part moves to
    # lower_indptr[r0] <= indptr[r0], never past the next block's start
    # (lower_indptr[r1] <= indptr[r1]), and is taken before it is written
    for r0, r1 in blocks:
        o0, o1 = int(lower_indptr[r0]), int(lower_indptr[r1])
        source = np.repeat(indptr[r0:r1] - lower_indptr[r0:r1], lower_count[r0:r1])
        source += np.arange(o0, o1)
        lower_cols[o0:o1], lower_vals[o0:o1] = cols[source], data[source]
    del source
    if in_place:
        size = int(lower_indptr[-1])
        del cols, data
        try:
            lower_cols.resize(size)
            lower_vals.resize(size)
        except ValueError:      # a tracer or debugger holds the frame's names
            lower_cols, lower_vals = lower_cols[:size].copy(), lower_vals[:size].copy()
    lower = sp.csr_matrix((lower_vals, lower_cols, lower_indptr), shape=matrix.shape)
    return lower, upper, diag


def half_lower(upper: sp.csr_matrix, diag: np.ndarray) -> sp.csr_matrix:
    """``D + L`` of the matrix ``D + U + U^T`` held as its strict half ``U`` (CSR) and its
    diagonal (:class:`SymmetricMatrix`), without forming the whole: ``U^T``'s rows
    (SciPy's transpose to CSR leaves them ascending), each followed by its diagonal
    entry.  The same arrays as :func:`triangles`' first of the whole matrix, but for
    explicit zeros it may keep, which a Gauss-Seidel sweep adds as nothing (tested).
    Measured 2026-12-24 on a system of the developed 1 m dam break at ``re_laplacian``
    2.1 (21,604 rows, 13 entries a row; script, one process): see
    :meth:`AmgCg._refresh`."""
    lower = upper.T.tocsr()
    n = lower.shape[0]
    indptr, cols, vals = lower.indptr, lower.indices, lower.data
    count = np.diff(indptr)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(count + 1, out=ptr[1:])
    size = int(indptr[-1])
    dst = np.repeat(ptr[:-1] - indptr[:-1], count) + np.arange(size)   # entry p of row r: ptr[r] + p - indptr[r]
    out_cols = np.empty(int(ptr[-1]), dtype=cols.dtype)
    out_vals = np.empty(int(ptr[-1]), dtype=np.float64)
    out_cols[dst], out_vals[dst] = cols[:size], vals[:size]
    out_cols[ptr[1:] - 1], out_vals[ptr[1:] - 1] = np.arange(n, dtype=cols.dtype), diag
    return sp.csr_matrix((out_vals, out_cols, ptr.astype(indptr.dtype)), shape=(n, n))


def spectral_radius_scaled(matrix: sp.csr_matrix, diag: np.ndarray, steps: int = 30) -> float:
    """The largest eigenvalue of ``D^-1 S`` (``matrix`` S symmetric, ``diag`` D its
    positive diagonal), from ``steps`` Lanczos steps on the symmetric ``D^-1/2 S
    D^-1/2``, which has the same eigenvalues: three vectors, and no scaled copy of S.
    The start vector comes from NumPy's global generator, as pyamg's does (the caller
    seeds it).  pyamg's ``approximate_spectral_radius`` runs restarted Arnoldi on a
    scaled copy (it cannot know the copy is similar to a symmetric matrix) and keeps
    its Krylov basis twice over.  Both return the largest Ritz value: measured
    (2026-12-21, the sparsified matrices of spheric10-roof 2D at 5 mm, the 1.5 mm dam
    break and thesis-surge 3D at 15 mm) 30 steps agree with pyamg to 4e-5 to 2e-4 and
    with ARPACK to 5e-5 (tested to 1e-3), in 7 against 14-21 ms at 5 mm; 15 steps fell
    3.7 % short in 2D."""
    n = matrix.shape[0]
    scale = 1.0 / np.sqrt(diag)
    v = np.random.rand(n)
    v /= np.linalg.norm(v)
    previous = np.zeros(n)
    alphas, betas = [], []
    beta = 0.0
    for _ in range(min(steps, n)):
        w = scale * (matrix @ (scale * v))
        alpha = float(w @ v)
        w -= alpha * v
        w -= beta * previous
        alphas.append(alpha)
        beta = float(np.linalg.norm(w))
        if beta <= 1e-12 * abs(alpha):
            break
        betas.append(beta)
        previous, v = v, w / beta
    k = len(alphas)
    tridiagonal = np.diag(alphas) + np.diag(betas[:k - 1], 1) + np.diag(betas[:k - 1], -1)
    return float(np.abs(np.linalg.eigvalsh(tridiagonal)).max())


def smoothed_prolongator(matrix: sp.csr_matrix, tentative: sp.csr_matrix, omega: float = 4.0 / 3.0,
                         rho: float | None = None) -> sp.csr_matrix:
    """``P = (I - omega/rho D^-1 S) T``: pyamg's Jacobi prolongation smoother (degree
    1, diagonal weighting, no filter) for a CSR ``matrix`` S, computed as ``T - c
    (S T)`` with the row scaling ``c = omega / (rho D)`` applied to the product, so that
    no scaled copy of S is formed (pyamg forms two).  ``rho``, the spectral radius of
    ``D^-1 S``, is estimated (:func:`spectral_radius_scaled`) unless given."""
    diag = matrix.diagonal()
    if rho is None:
        rho = spectral_radius_scaled(matrix, diag)
    product = (matrix @ tentative).tocsr()
    product.data *= np.repeat(omega / (rho * diag), np.diff(product.indptr))
    return (tentative - product).tocsr()


class AmgCg:
    """CG preconditioned by a smoothed-aggregation AMG V-cycle (pyamg's, its finest
    level built by :meth:`_hierarchy`), warm-started.

    The hierarchy is built from :func:`sparsified` (``drop``, the case's
    ``mps.preconditioner_drop``; 0 builds it from the matrix itself), while CG
    iterates on the full matrix, so the solution and its tolerance are those of the
    full system.  Measured (the same matrices solved by both, in one process, under
    load), setup and solve per step at drop 0 and 0.25: dambreak-koshizuka-oka 2D
    1.5 mm 77 and 51 ms (11.2 and 12.0 iterations), spheric10-roof 2D 5 mm 89 and
    59 ms (17.7 and 17.6), thesis-surge 3D 15 mm 592 and 254 ms (14.5 and 17.2);
    0.35 needs 16 / 27 iterations and is slower again.

    The hierarchy is reused for up to ``reuse`` steps (the matrix keeps its size and
    changes slowly), and whenever :meth:`invalidate` is called (checkpoints).  It is
    rebuilt earlier by the rent-or-buy rule: once the iterations that the reused
    hierarchy has cost beyond the first solve's (its base) add up to the price of a
    build, ``BUILD_IN_ITERATIONS``; such a rule pays at most twice what the best
    schedule would.  The price is counted in iterations, not seconds, so that the
    schedule, and so the results, do not depend on the machine's load.  A solve that
    does not converge with a reused hierarchy is continued with a new one.

    The finest level's spectral radius ``rho(D^-1 S)``, which weights the prolongation
    smoother, is estimated at the first build after :meth:`invalidate` and kept for the
    builds after it.  Measured 2026-12-21 at every build of whole runs (spheric10-roof
    2D at 5 mm, 300 steps, 40 builds; spheric10-lateral-water at 10 mm, ``stabilised``,
    1,500 steps, 194 builds; the 3 mm dam break, 600 steps, 82 builds) it stayed within
    1.231-1.271, and on captured systems a rho 10 % off either way left CG at 12
    iterations (13 once); the estimate took 7.6 of a 36.5 ms build at 5 mm, and 29 of
    137 ms on thesis-surge 3D at 15 mm.

    Measured before this rule (thesis-surge 3D at 10 mm, 14 steps from rest): 12
    iterations on a fresh hierarchy, 17 one step later, 19-23 for the next seven; the
    old rule (rebuild when the count doubled, the base then taken from that step's two
    solves together) waited for the age limit.  ``slosh bench mps thesis-surge
    --resolutions 0.01 --steps 10`` with ``mps.preconditioner_reuse`` 8, 1, 2 and 4:
    2,199, 1,979, 1,786 and 1,710 ms per step (20.6, 11.4, 14.0 and 16.9 iterations);
    in 2D (the 0.75 mm dam break) the count stays at 12 over the eight steps.

    Measured with the rule (2026-12-15, alternated with the old rule, one core each):
    ``slosh bench mps thesis-surge --resolutions 0.01 --steps 10`` 1,790 and 1,926 ms
    per step against 2,022 and 2,029 (17.9 against 20.6 iterations); at 5 mm 17.1-19.4
    s against 21.1-22.5 s (22.3 against 29.7 iterations, three and two runs); at 15 mm
    over 10 steps 388-411 ms in four runs against 357 and 367 (15.4 against 16.0
    iterations), but over ``--steps 40`` 360 and 337 against 353 and 358 ms (14.3
    against 14.9 iterations): a 10-step window is charged for a build whose savings
    mostly fall after it; spheric10-lateral-water at 8 mm
    (``stabilised``, 7.6 s, 4 realisations, the two commits side by side) 116-126 s a
    run against 118-134 s, 4.24 against 4.18 ms of solve per step, 15.0 against 15.6
    iterations, 1,750-1,850 builds against 1,490-1,570.  The 2D dam break's 30 steps
    from rest never reach the price (12.0 iterations either way).

    Between builds the finest smoother follows the rows that became known (free
    surface) or unknown since the build (:meth:`_follow_unknowns`,
    ``mps.preconditioner_follow``, on by default): a reused hierarchy's iterations grew
    with those rows, not with its age.

    The age limit ``reuse`` (8) matters from rest only (2026-12-15, one core each): the
    dam break's 48 steps from rest with ``mps.preconditioner_reuse`` 8, 16 and 32 took
    79.0-81.6, 76.0-76.2 and 67.1-73.6 ms per step at 1.5 mm and 367-398, 328-360 and
    319-347 ms at 0.75 mm (two alternated rounds, 11.9 and 12.0 iterations every time),
    but spheric10-lateral-water at 8 mm (``stabilised``, 7.6 s) took 116.7, 107.6 and
    118.5 s (9.75, 9.85 and 9.96 ms per step; 1,848, 1,584 and 1,641 builds): in a
    developed flow the rule, not the age, sets the builds, so raising the limit would
    flatter the benchmark from rest alone, and it stays at 8."""

    # a build of the hierarchy costs about as much as this many CG iterations: measured
    # 2026-12-14 (one captured system per case, median of 5 builds against 5 solves per
    # iteration, one process) 20.4 on spheric10-lateral-water 2D at 8 mm, 24.3 on the
    # 1.5 mm dam break, 20.3 at 0.75 mm, 23.9 on thesis-surge 3D at 15 mm (12.5 on the
    # 3 mm dam break, whose build is mostly fixed cost); again 2026-12-21, with the
    # spectral radius kept between builds and the cheaper V-cycle (best of 3 x 5 builds
    # against CG solves): 24.3 on spheric10-roof 2D at 5 mm, 22.0 on the 1.5 mm dam
    # break, 24.5 on spheric10-lateral-water at 8 mm, 17.7 on thesis-surge at 15 mm.  A
    # price of 12, from a first estimate, rebuilt too often in 2D
    # (spheric10-lateral-water 8 mm 127-153 s against 116-122 s without the rule)
    BUILD_IN_ITERATIONS = 24

    name = "amg-cg"
    krylov = staticmethod(_cg)

    def __init__(self, reuse: int = 8, drop: float = 0.25, refresh: bool = False, follow: bool = True):
        # split_levels' cycle is these smoothers' (v_cycle applies them itself)
        assert self.SMOOTHERS == {"presmoother": ("gauss_seidel", {"sweep": "forward"}),
                                  "postsmoother": ("gauss_seidel", {"sweep": "backward"})}
        self.reuse = reuse
        self.drop = drop
        self.refresh = refresh
        self.follow = follow
        self.rebase = False  # refresh: the next reused solve sets the base (see __call__)
        self.refreshes = 0
        self.ml = None
        self.age = 0
        self.base_iterations = 0
        self.excess = 0     # iterations beyond the base since the last build
        self.rebuilds = 0
        self.rho = None     # the finest level's spectral radius, kept until invalidate()
        self.fine_unknown = None   # the unknown rows the finest level's smoother stands for
        self.followed = 0   # rows whose change of kind the finest smoother followed (_follow_unknowns)

    @classmethod
    def from_config(cls, cfg) -> "AmgCg":
        return cls(reuse=cfg.preconditioner_reuse, drop=cfg.preconditioner_drop,
                   refresh=cfg.preconditioner_refresh, follow=cfg.preconditioner_follow)

    def invalidate(self) -> None:
        self.ml = None
        self.rho = None
        self.fine_unknown = None

    def _build(self, matrix):
        # the spectral-radius estimates start from random vectors (numpy's global
        # generator, here and in pyamg): seed it for the build so that runs are
        # reproducible bit for bit
        saved = np.random.get_state()
        np.random.seed(20120101)
        # the old hierarchy goes before the new one is built (it held 27 MB on the 0.75 mm
        # dam break, at the step's peak of memory)
        self.ml = None
        try:
            # from the half matrix: the full one is never formed
            fine = sparsified_half(matrix, self.drop) if isinstance(matrix, SymmetricMatrix) \
                else sparsified(matrix, self.drop)
            if fine is matrix:
                # drop 0 on a whole matrix: the hierarchy takes its arrays over (split_levels)
                fine = matrix.copy()
            # the finest level's strength of connection is the matrix itself (on the 0.75
            # mm dam break's matrix, against pyamg's measure, the build's peak 62 -> 44 MB
            # above its input, 181/187 -> 175/167 ms)
            self.ml = self._hierarchy(fine)
            del fine
            csr_levels(self.ml)
            split_levels(self.ml)
            unknown = getattr(matrix, "unknown", None)
            self.fine_unknown = unknown.copy() if self.follow and unknown is not None and len(self.ml.levels) > 1 \
                and getattr(self.ml.levels[0], "lower", None) is not None else None
        finally:
            np.random.set_state(saved)
        self.age = 0
        self.rebuilds += 1

    # one forward Gauss-Seidel sweep before and one backward sweep after the coarse
    # correction: a symmetric V-cycle (as CG needs) at half the cost of pyamg's default
    # symmetric sweeps; measured fewer SpMV-equivalents per step here
    SMOOTHERS = {"presmoother": ("gauss_seidel", {"sweep": "forward"}),
                 "postsmoother": ("gauss_seidel", {"sweep": "backward"})}
    MAX_COARSE = 500

    def _hierarchy(self, fine: sp.csr_matrix):
        """pyamg's smoothed aggregation of ``fine`` (symmetric, ``max_coarse`` 500,
        the :attr:`SMOOTHERS`), its finest level built here and the coarser ones by
        pyamg, so that the finest level's prolongation smoother forms no scaled copies
        of the matrix (:func:`smoothed_prolongator`).  The finest level is pyamg's own
        otherwise: standard aggregation of the matrix itself as the strength of
        connection (pyamg's 'symmetric' measure at its default theta = 0 keeps every
        entry, and its standard aggregation reads only the pattern: the same
        aggregates, without the scaled copy; tested), the constant candidate improved
        by four symmetric block Gauss-Seidel sweeps, the tentative prolongator fitted
        to it, the Galerkin product ``P^T A P``.  The coarser levels keep pyamg's
        'symmetric' strength at theta = 0.

        Measured 2026-12-21 against the hierarchy pyamg builds whole (the same strength
        and smoothers), on one captured system of the 0.75 mm dam break (78,975 rows,
        one process): the same level sizes and non-zeros (78,975 / 3,084 / 138 rows,
        transfers of 240,727 and 9,509 entries), V-cycles of 4.7-5.7 against 4.6-5.6 ms,
        13 CG iterations with either, and builds of 192 and 230 against 275 and 290 ms.
        The prolongation smoothing's traced memory above its input fell from 39.5 to
        7.6 MB (the scaled copies and pyamg's Krylov basis); over 13 steps the run's
        traced peak fell from 192.7 to 186.9 MB, where :func:`sparsified_half` now sets
        it, and the resident peak moved within its noise (269.7-279.8 MB in four runs of
        ``slosh bench mps`` at 0.75 mm, 277.6-279.6 MB in six before).  ``slosh bench
        mps`` alternated with the previous commit (one core each, the machine noisy):
        the setup per step 4.2 and 4.8 against 5.2 and 5.2 ms on spheric10-roof at 5 mm, 48.3 against 57.4 ms on thesis-surge 3D
        at 10 mm (one run each); the same iterations (16.02 against 16.06, 17.90 both)."""
        import pyamg  # noqa: PLC0415
        from pyamg.aggregation import fit_candidates, standard_aggregation  # noqa: PLC0415
        from pyamg.multilevel import MultilevelSolver  # noqa: PLC0415
        from pyamg.relaxation.smoothing import change_smoothers  # noqa: PLC0415
        from pyamg.relaxation.utils import relaxation_as_linear_operator  # noqa: PLC0415
        n = fine.shape[0]
        fine.symmetry = "symmetric"
        if n <= self.MAX_COARSE:
            levels = [MultilevelSolver.Level()]
            levels[0].A, levels[0].B = fine, np.ones((n, 1))
        else:
            aggregates = standard_aggregation(fine)[0]
            relax = relaxation_as_linear_operator(("block_gauss_seidel", {"sweep": "symmetric", "iterations": 4}),
                                                  fine, np.zeros((n, 1)))
            candidates = relax @ np.ones((n, 1))
            tentative, coarse_candidates = fit_candidates(aggregates, candidates)
            del aggregates
            if self.rho is None:
                self.rho = spectral_radius_scaled(fine, fine.diagonal())
            P = smoothed_prolongator(fine, tentative.tocsr(), rho=self.rho)
            del tentative
            R = P.T.tocsr()
            # handed to pyamg in BSR of 1 x 1 blocks, the format its own Galerkin product
            # gives: its 'symmetric' strength at theta = 0 then keeps every entry of the
            # pattern (its CSR path drops some).  Sorted first: the standard aggregation
            # visits each row's neighbours in their stored order, and SciPy's product
            # leaves them in an order of its own (pyamg's BSR product in another)
            coarse = (R @ (fine @ P)).tocsr()
            coarse.sort_indices()
            coarse = sp.bsr_matrix(coarse, blocksize=(1, 1))
            first = MultilevelSolver.Level()
            first.A, first.B, first.P, first.R = fine, candidates, P, R
            rest = pyamg.smoothed_aggregation_solver(
                coarse, B=coarse_candidates, strength=("symmetric", {"theta": 0.0}), symmetry="symmetric",
                improve_candidates=None, max_coarse=self.MAX_COARSE, **self.SMOOTHERS)
            levels = [first, *rest.levels]
        ml = MultilevelSolver(levels, coarse_solver="pinv")
        change_smoothers(ml, **self.SMOOTHERS)
        return ml

    def preconditioner(self) -> spla.LinearOperator:
        """The hierarchy's V-cycle as an operator (:func:`cycle_operator`)."""
        return cycle_operator(self.ml)

    def _hierarchy_matrix(self, matrix):
        """The matrix the hierarchy is built from and its finest level refreshed with: the
        system's own."""
        return matrix

    def _refresh(self, matrix):
        """``mps.preconditioner_refresh``: the finest level of a reused hierarchy sweeps
        the triangles of the matrix being solved, the whole matrix, not the sparsified
        one the hierarchy was built from; the transfers and the coarse levels stay as
        built.  The V-cycle stays symmetric (a forward sweep and a backward sweep of one
        matrix around a fixed coarse correction, the Galerkin one of the matrix it was
        built from), so CG still applies.  Measured
        2026-12-24 on nine consecutive systems of the developed 1 m dam break
        (``re_laplacian`` 2.1, rows of 13 entries; 21,604 unknowns; script, one
        process): 14-15 CG iterations with a hierarchy built from the system itself, 45-56
        with one built a step earlier, 19-23 with that one refreshed, and 19-24 with a
        hierarchy up to nine steps old refreshed: the stale part of an aged hierarchy
        is its finest smoother, not its aggregates or coarse operators.  A build took
        46-50 ms, a refresh 8-11 ms, a CG iteration about 1.7 ms.  At the thesis's 4.01
        l0 it pays too (the 1 m dam break's second with the dam-break settings 180.2
        against 211.8 s); on a small problem, whose builds are cheap, it does not
        (spheric10-lateral-water at 10 mm: 61.7 against 49.9 s): performance.md.

        A half-stored system (:class:`SymmetricMatrix`, the usual one) gives the level
        ``D + L`` (the forward sweep), the whole matrix in CSR, ``(D + L) + U`` (the
        backward sweep on ``b``, one pass over each row where ``D + U`` on ``b - L x``
        takes a product and a sweep), and ``U`` itself (the residual after the forward
        sweep, ``-U x``); no ``D + U`` is formed.  The whole matrix is returned for the
        Krylov method's products, where the half product reads each row twice (on one of
        those systems 0.23-0.30 against 0.45 ms a product; 1.2-1.3 ms to form it); else
        ``matrix`` itself.  In one process, interleaved with the triangles' cycle and the
        half product on the nine captured systems (2026-12-24, eight rounds), a refreshed
        solve took 0.84-0.93 of the time (median 0.873), the same 23.0 iterations."""
        level = self.ml.levels[0]
        if getattr(level, "lower", None) is None or len(self.ml.levels) == 1:
            return matrix
        level.lower = level.upper = level.diag = level.whole = level.strict = None
        self.refreshes += 1
        fine = self._hierarchy_matrix(matrix)
        if isinstance(fine, SymmetricMatrix):   # the system itself (_hierarchy_matrix)
            upper = fine.upper if fine.upper.has_sorted_indices else fine.upper.sorted_indices()
            level.lower = half_lower(upper, fine.diag)
            # no entry of D + L and U shares a place: the sum is the whole matrix, its
            # columns ascending (tested); the level sweeps it backward (_descend)
            level.whole, level.strict = level.lower + upper, upper
            return level.whole
        # triangles takes the matrix's arrays over: never the caller's own
        level.lower, level.upper, level.diag = triangles(sp.csr_matrix(fine, copy=True) if fine is matrix else fine)
        return matrix

    def _follow_unknowns(self, matrix) -> None:
        """The finest smoother of a reused hierarchy follows the rows that changed kind
        since it was built.  A row that became known (a particle now on the free surface,
        ``P = 0``) is an identity row of the system: its couplings in both triangles, its
        row and its column, are set to zero and its diagonal to the system's.  A row that
        became an unknown keeps no coupling (it had none, or they were set to zero) and
        takes the system's diagonal: a Jacobi row.  The transfers and the coarse levels
        stay as built; the cycle stays symmetric (the couplings go from both triangles),
        so CG still applies.  The work is the changed rows' entries and their mirrors'.

        Why: the reused hierarchy's iterations grow with the rows that became known since
        its build, not with its age (2026-12-25, spheric10-roof 2D at 5 mm from rest,
        script): 14 iterations at ages 1-5 while 0-8 rows changed, then 18, 24 with 8
        and 23 more; after the next build 18, 21, 24, 26 with 11, 20, 27 and 33, where a
        fresh hierarchy needed 13-14 and one with a fresh finest smoother but the old
        coarse levels 13-16.  Over 60 steps from rest 14.20 and 13.53 iterations (steps
        1-30, 31-60) against 16.80 and 15.33; docs/performance.md has the benchmark."""
        unknown = getattr(matrix, "unknown", None)
        if unknown is None or unknown.shape != self.fine_unknown.shape:
            return
        changed = np.flatnonzero(unknown != self.fine_unknown)
        if not len(changed):
            return
        level = self.ml.levels[0]
        now_known = changed[~unknown[changed]]
        triangles = (level.lower, level.upper)
        for tri, other in (triangles, triangles[::-1]):
            at, counts = _row_entries(tri.indptr, now_known)
            partners = tri.indices[at]
            rows = np.repeat(now_known, counts)
            off = partners != rows
            tri.data[at[off]] = 0.0
            # the mirrors (partner, k), in the other triangle's row of the partner
            partners, rows = partners[off], rows[off]
            look, counts = _row_entries(other.indptr, partners)
            other.data[look[other.indices[look] == np.repeat(rows, counts)]] = 0.0
        # every changed row takes the system's diagonal, in both triangles and the level's own
        new = (matrix.diag if isinstance(matrix, SymmetricMatrix) else matrix.diagonal())[changed]
        level.diag[changed] = new
        for tri in triangles:
            at, counts = _row_entries(tri.indptr, changed)
            on = tri.indices[at] == np.repeat(changed, counts)
            tri.data[at[on]] = np.repeat(new, counts)[on]
        self.fine_unknown[changed] = unknown[changed]
        self.followed += len(changed)

    def __call__(self, matrix, rhs, x0, tol, maxiter):
        t0 = time.perf_counter()
        rebuilt = self.ml is None or self.age >= self.reuse or self.excess >= self.BUILD_IN_ITERATIONS
        product = matrix   # the same matrix, perhaps stored for faster products (_refresh)
        if rebuilt:
            self._build(matrix)
        elif self.refresh:
            product = self._refresh(matrix)
        elif self.fine_unknown is not None:
            self._follow_unknowns(matrix)
        t1 = time.perf_counter()
        x, it, res, info = self.krylov(product, rhs, x0, self.preconditioner(), tol, maxiter)
        del product
        if rebuilt:
            # with refresh, a reused hierarchy's iterations jump at its first reuse and then
            # stay (the docstring of _refresh): a build buys back only what they grow
            # beyond that first reuse, so that solve is the base the rule counts from
            self.base_iterations, self.excess, self.rebase = it, 0, self.refresh
        elif self.rebase:
            self.base_iterations, self.rebase = it, False
        else:
            self.excess += max(it - self.base_iterations, 0)
            if info != 0:
                # no convergence with the reused hierarchy: go on from x with a new one
                # (its base, from this continued solve, is low: the rule errs towards
                # building early)
                t2 = time.perf_counter()
                self._build(matrix)
                t1 += time.perf_counter() - t2
                x, it2, res, info = self.krylov(matrix, rhs, x, self.preconditioner(), tol, maxiter)
                it, rebuilt = it + it2, True
                self.base_iterations, self.excess, self.rebase = it2, 0, self.refresh
        self.age += 1
        return x, SolveInfo(it, res, t1 - t0, time.perf_counter() - t1, rebuilt), info


class AmgBicgstab(AmgCg):
    """BiCGSTAB preconditioned by the V-cycle of :class:`AmgCg`'s hierarchy, built from
    the matrix's symmetric part ``(A + A^T) / 2``: for the non-symmetric matrix of
    ``pressure_equation = first-order-consistent`` (:mod:`mps.consistent`), whose
    asymmetry sits in the rows under the free surface and by the walls.  The same
    reuse rule and warm start as ``amg-cg``; on a symmetric matrix the same hierarchy
    as ``amg-cg``'s."""

    name = "amg-bicgstab"
    krylov = staticmethod(_bicgstab)

    def _hierarchy_matrix(self, matrix):
        """The system's symmetric part, for the build and the refresh alike."""
        if isinstance(matrix, SymmetricMatrix):
            return matrix
        symmetric = ((matrix + matrix.T) * 0.5).tocsr()
        if getattr(matrix, "unknown", None) is not None:
            symmetric.unknown = matrix.unknown
        return symmetric

    def _build(self, matrix):
        super()._build(self._hierarchy_matrix(matrix))


class _NoSetupKept:
    """A solver that keeps nothing between solves: nothing to invalidate or rebuild."""

    rebuilds = 0

    @classmethod
    def from_config(cls, cfg):
        return cls()

    def invalidate(self) -> None:
        pass


class JacobiCg(_NoSetupKept):
    """CG with a Jacobi (diagonal) preconditioner, warm-started."""

    name = "jacobi-cg"

    def __call__(self, matrix, rhs, x0, tol, maxiter):
        t0 = time.perf_counter()
        d = matrix.diagonal()
        prec = spla.LinearOperator(matrix.shape, matvec=lambda v: v / d)
        x, it, res, info = _cg(matrix, rhs, x0, prec, tol, maxiter)
        return x, SolveInfo(it, res, 0.0, time.perf_counter() - t0), info


class Direct(_NoSetupKept):
    """Sparse LU (SuperLU) direct solve."""

    name = "direct"

    def __call__(self, matrix, rhs, x0, tol, maxiter):
        t0 = time.perf_counter()
        full = matrix.tocsr() if isinstance(matrix, SymmetricMatrix) else matrix
        lu = spla.splu(full.tocsc(), permc_spec="MMD_AT_PLUS_A")
        t1 = time.perf_counter()
        x = lu.solve(rhs)
        res = float(np.linalg.norm(rhs - matrix @ x) / (np.linalg.norm(rhs) or 1.0))
        return x, SolveInfo(1, res, t1 - t0, time.perf_counter() - t1), 0


PRESSURE_SOLVERS = {
    "amg-cg": AmgCg,
    "amg-bicgstab": AmgBicgstab,
    "jacobi-cg": JacobiCg,
    "direct": Direct,
}


# callables that every solved matrix is handed to (mps.step.last_pressure_matrix)
MATRIX_OBSERVERS: list = []


def solve(solver, matrix, rhs, x0, tol, maxiter, time_now, step):
    """Solve ``A x = rhs``; a solve that does not converge is fatal (NumericalFailure)."""
    for observe in MATRIX_OBSERVERS:
        observe(matrix)
    x, info, flag = solver(matrix, rhs, x0, tol, maxiter)
    if not np.all(np.isfinite(x)) or (flag != 0 and info.residual > 1e3 * tol):
        raise NumericalFailure(f"pressure solve ({solver.name}) did not converge: {info.iterations} iterations, "
                               f"relative residual {info.residual:.3g} > tolerance {tol:g} ({matrix.shape[0]} unknowns)",
                               time_now, step)
    return x, info
