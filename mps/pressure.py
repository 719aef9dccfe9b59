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
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from slosh.errors import NumericalFailure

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
def assemble(pi, pj, w, unknown, diag_extra, coefficient, size):
    """CSR matrix of ``coefficient * (sum_j w_ij) P_i - coefficient * sum_{j unknown} w_ij P_j``.

    ``pi, pj, w``: half pairs (each once) between non-dummy particles; ``unknown``:
    boolean mask over particles; ``size``: particle count.  Returns the matrix on the
    unknowns and the unknowns' particle indices.
    """
    index = np.full(size, -1, dtype=np.int64)
    rows = np.flatnonzero(unknown)
    index[rows] = np.arange(rows.size)
    diag = np.bincount(pi, w, minlength=size) + np.bincount(pj, w, minlength=size)
    a, b = index[pi], index[pj]
    both = (a >= 0) & (b >= 0)
    a, b, wb = a[both], b[both], -coefficient * w[both]
    n = rows.size
    r = np.concatenate([a, b, np.arange(n)])
    c = np.concatenate([b, a, np.arange(n)])
    v = np.concatenate([wb, wb, coefficient * diag[rows] + diag_extra])
    matrix = sp.csr_matrix((v, (r, c)), shape=(n, n))
    return matrix, rows


# ------------------------------------------------------------------ solvers
@dataclass
class SolveInfo:
    iterations: int
    residual: float
    setup_s: float
    solve_s: float


def _cg(matrix, rhs, x0, preconditioner, tol, maxiter):
    """Preconditioned CG returning (x, iterations, relative residual)."""
    count = [0]

    def cb(_):
        count[0] += 1

    x, info = spla.cg(matrix, rhs, x0=x0, rtol=tol, atol=0.0, maxiter=maxiter, M=preconditioner, callback=cb)
    bnorm = np.linalg.norm(rhs) or 1.0
    res = float(np.linalg.norm(rhs - matrix @ x) / bnorm)
    return x, count[0], res, info


def solve_amg_cg(matrix, rhs, x0, tol, maxiter):
    """CG preconditioned by one V-cycle of smoothed-aggregation AMG (pyamg), warm-started."""
    import pyamg  # noqa: PLC0415
    t0 = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(matrix, symmetry="symmetric", max_coarse=500)
    t1 = time.perf_counter()
    x, it, res, info = _cg(matrix, rhs, x0, ml.aspreconditioner(cycle="V"), tol, maxiter)
    return x, it, res, info, t1 - t0, time.perf_counter() - t1


def solve_ic_cg(matrix, rhs, x0, tol, maxiter):
    """CG with a Jacobi (diagonal) preconditioner, warm-started."""
    t0 = time.perf_counter()
    d = matrix.diagonal()
    prec = spla.LinearOperator(matrix.shape, matvec=lambda v: v / d)
    t1 = time.perf_counter()
    x, it, res, info = _cg(matrix, rhs, x0, prec, tol, maxiter)
    return x, it, res, info, t1 - t0, time.perf_counter() - t1


def solve_direct(matrix, rhs, x0, tol, maxiter):
    """Sparse LU (SuperLU) direct solve."""
    t0 = time.perf_counter()
    lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A")
    t1 = time.perf_counter()
    x = lu.solve(rhs)
    bnorm = np.linalg.norm(rhs) or 1.0
    res = float(np.linalg.norm(rhs - matrix @ x) / bnorm)
    return x, 1, res, 0, t1 - t0, time.perf_counter() - t1


PRESSURE_SOLVERS = {
    "amg-cg": solve_amg_cg,
    "jacobi-cg": solve_ic_cg,
    "direct": solve_direct,
}


def solve(name, matrix, rhs, x0, tol, maxiter, time_now, step) -> tuple[np.ndarray, SolveInfo]:
    """Solve ``A x = rhs`` with the named solver; a failure to converge is fatal."""
    x, it, res, info, setup, solve_time = PRESSURE_SOLVERS[name](matrix, rhs, x0, tol, maxiter)
    if not np.all(np.isfinite(x)) or (info != 0 and res > 1e3 * tol):
        raise NumericalFailure(f"pressure solve ({name}) did not converge: {it} iterations, "
                               f"relative residual {res:.3g} > tolerance {tol:g} ({matrix.shape[0]} unknowns)",
                               time_now, step)
    return x, SolveInfo(it, res, setup, solve_time)
