"""Linear forced and free sloshing of any 2D tank section by superposition of its
finite-element modes: baffles (thin plates and thick blocks) and chamfers, where
:mod:`reference.linear` has the closed form of the rectangle.

Tank frame as in :mod:`reference.linear`: ``x`` from the left wall, ``y`` up, still
depth ``h``, mean free surface ``Sigma`` (``y = h`` where no plate covers it).  The
tank surges ``s(t)``, heaves ``z(t)`` and rolls ``theta(t)`` counter-clockwise about
the pivot ``p``.  The absolute potential is split as

    Phi = s' x + z' y + theta' Psi + phi,

with ``Psi`` the Stokes-Joukowski potential of the section about ``p`` (normal
derivative ``(e_z x (r - p)) . n`` on the walls, both faces of every plate and on
``Sigma``; :func:`reference.modes._rotation_potential`) and ``phi`` the sloshing
potential, ``d phi / dn = 0`` on every wall, expanded in the section's modes ``phi_n``
(:func:`reference.modes.modal_basis`: ``d phi_n / dy = lambda_n phi_n`` on ``Sigma``,
``int_Sigma phi_n phi_m = delta_nm``, ``omega_n^2 = g lambda_n``).  With
``eta = sum_n e_n(t) phi_n`` on ``Sigma``, the kinematic condition ``eta_t = phi_y``
and the linearised dynamic condition

    phi_t + g eta + (s'' + g theta) x + theta'' Psi = C(t)   on Sigma

(Bernoulli in the inertial frame, the point's height ``z + y + theta (x - x_p)``)
project onto the modes as

    e_n'' + 2 zeta omega_n e_n' + omega_n^2 e_n = -lambda_n [X_n (s'' + g theta) + R_n theta''],
    X_n = int_Sigma x phi_n,   R_n = int_Sigma Psi phi_n,

the rectangle's equation with its cosine coefficients replaced by the modes'
(``reference.linear``'s integrator is used as it is).  The constant follows from the
liquid's volume, ``int_Sigma eta = 0``, and the linear gauge pressure everywhere is

    p = rho [(g + z'') (h - y) - (s'' + g theta)(x - x_bar) - theta'' (Psi - Psi_bar)
             - sum_n (e_n'' / lambda_n) phi_n(x, y)],

``x_bar`` and ``Psi_bar`` the means over ``Sigma``; on ``Sigma`` it is ``rho g eta``
once the modes beyond the ``n_modes`` kept are added quasi-statically (the
mode-acceleration correction of ``reference.linear``: ``-(1/g) [(s'' + g theta) r_X +
theta'' r_R]`` in ``eta``, ``r_X = x - x_bar - sum X_n phi_n`` and ``r_R`` likewise;
their potential's rate is of higher order and leaves the pressure alone).  The force
and moment on the tank are ``p n`` over every wetted wall and plate face of the
section (the liquid side's outward normal, per metre of width times
``tank.width``), about the pivot, turned into the inertial frame as the rectangle's
are.  On a rectangle the two models agree (``tests/test_reference_section.py``).
"""
from __future__ import annotations

import logging

import numpy as np

from slosh.errors import CaseError

from .linear import LinearTank

log = logging.getLogger(__name__)

DEFAULT_MODES = 60      # half the default mesh's free-surface unknowns of a 0.5 m tank; more adds its inaccurate top modes (tests)
NUDGE = 1e-9            # of the tank length: probes on a wall are evaluated this far inside the liquid


class SectionTank(LinearTank):
    """Modal model of one 2D case on its finite-element modes; the interface of
    :class:`reference.linear.LinearTank` (``solve``, ``eta``, ``pressure``, ``forces``)."""

    def __init__(self, case, n_modes: int = DEFAULT_MODES, damping: float = 0.0, resolution: int | None = None):
        from skfem import FacetBasis, LinearForm, asm  # noqa: PLC0415
        from reference.modes import _rotation_potential, modal_basis  # noqa: PLC0415
        self._take(case, n_modes, damping)
        if case.dimension != 2:
            raise CaseError("tank.dimension", case.dimension, "the finite-element linear response covers 2D "
                            "sections (baffles, chamfers); for a baffled or chamfered 3D tank run its 2D variant "
                            "(--set tank.dimension=2)")
        pivot = np.asarray(case.pivot, dtype=float)
        self.yp = pivot[1]
        fem = modal_basis(case.tank, self.h, n_modes, resolution=resolution)
        self.fem, basis, M = fem, fem.basis, fem.M
        self.phi, self.lam = fem.vec, fem.lam
        X, Y = basis.doflocs
        ones = np.ones(basis.N)
        self.surface_length = float(ones @ (M @ ones))
        self.x_bar = float(ones @ (M @ X)) / self.surface_length
        self.psi = _rotation_potential(basis, fem.mesh, "roll", pivot, fem.K)
        self.psi_bar = float(ones @ (M @ self.psi)) / self.surface_length
        S = self.phi.T @ (M @ X)                  # X_n = int_Sigma x phi_n
        R = self.phi.T @ (M @ self.psi)           # R_n = int_Sigma Psi phi_n
        self.axes = [dict(name="x", length=case.tank.length, disp="surge", rot="roll", sign=1.0, pivot=pivot[0],
                          lam=self.lam, omega=np.sqrt(self.g * self.lam), S=S, R=R)]
        self.fields = {"one": ones, "depth": self.h - Y, "x": X - self.x_bar, "psi": self.psi - self.psi_bar}
        # wall integrals: b @ f = int_walls f n_x, int f n_y, int f ((x - x_p) n_y - (y - y_p) n_x) for any field f
        mesh = fem.mesh
        walls = np.setdiff1d(mesh.boundary_facets(), fem.fs)
        fb = FacetBasis(mesh, basis.elem, facets=walls)
        forms = (lambda v, w: v * w.n[0], lambda v, w: v * w.n[1],
                 lambda v, w: v * ((w.x[0] - pivot[0]) * w.n[1] - (w.x[1] - pivot[1]) * w.n[0]))
        self.wall = np.stack([asm(LinearForm(f), fb) for f in forms])     # (3, N)
        covered = ~self._surface_points(np.array([g.x for g in case.gauges], dtype=float))
        if covered.any():
            k = int(np.flatnonzero(covered)[0])
            raise CaseError(f"gauges[{k}].x", case.gauges[k].x, "no free surface there (a plate covers the still "
                            "surface): the linear reference measures a gauge's elevation on the free surface")

    # ------------------------------------------------------------------ initial state
    def initial_amplitudes(self) -> np.ndarray:
        """The modes' shares of the case's initial surface, ``int_Sigma eta_0 phi_n``."""
        from mps.particles import initial_surface  # noqa: PLC0415
        eta0 = initial_surface(self.case, self.fem.basis.doflocs[0])
        return self.phi.T @ (self.fem.M @ eta0)

    # ------------------------------------------------------------------ evaluation
    def _probe_matrix(self, points: np.ndarray, what: str, names) -> object:
        """Sparse matrix giving every field's value at ``points`` (2, P): each point
        inside the liquid or on its boundary, nudged off a wall into the liquid."""
        from scipy.sparse import vstack  # noqa: PLC0415
        basis, delta = self.fem.basis, NUDGE * self.case.tank.length
        rows = []
        for k, (x, y) in enumerate(points.T):
            for dx, dy in ((0, 0), (delta, 0), (-delta, 0), (0, delta), (0, -delta),
                           (delta, delta), (-delta, delta), (delta, -delta), (-delta, -delta)):
                try:
                    rows.append(basis.probes(np.array([[x + dx], [y + dy]])))
                    break
                except ValueError:
                    continue
            else:
                raise CaseError(f"{what}[{k}]", names[k], f"({x:g}, {y:g}) m is not in the liquid's still "
                                "section: the linear reference evaluates points in or on the still liquid")
        return vstack(rows).tocsr()

    def _surface_points(self, x: np.ndarray) -> np.ndarray:
        """Whether there is free surface at each ``x`` (a plate may cover it)."""
        mesh, fs = self.fem.mesh, self.fem.fs
        xs = mesh.p[0, mesh.facets[:, fs]]
        lo, hi = xs.min(axis=0), xs.max(axis=0)
        tol = NUDGE * self.case.tank.length
        return np.array([bool(np.any((lo - tol <= v) & (v <= hi + tol))) for v in x])

    def eta(self, sol, x: np.ndarray, z: np.ndarray | None = None, names=None) -> np.ndarray:
        """Free-surface elevation ``(len(times), len(x))``: the modal sum plus the
        quasi-static remainder of the modes beyond ``n_modes`` (module docstring); NaN
        where no free surface is (under a plate)."""
        x = np.asarray(x, dtype=float)
        has = self._surface_points(x)
        out = np.full((len(sol["x"]["a"]), len(x)), np.nan)
        if not has.any():
            return out
        names = names if names is not None else [f"{v:g}" for v in x]
        pts = np.vstack([x[has], np.full(int(has.sum()), self.h)])
        P = self._probe_matrix(pts, "gauges", [n for n, h in zip(names, has) if h])
        ax, s = self.axes[0], sol["x"]
        modes = (P @ self.phi).T                                           # (n_modes, points)
        r_x = P @ self.fields["x"] - ax["S"] @ modes
        r_r = P @ self.fields["psi"] - ax["R"] @ modes
        out[:, has] = s["a"] @ modes - ((s["sdd"] + self.g * s["theta"])[:, None] * r_x[None, :]
                                        + s["thdd"][:, None] * r_r[None, :]) / self.g
        return out

    def pressure(self, sol, x: np.ndarray, y: np.ndarray, z: np.ndarray | None = None, names=None) -> np.ndarray:
        """Linear gauge pressure (Pa) ``(len(times), len(x))``; 0 where dry, above the
        linear surface at the point's ``x`` (where a plate covers the surface: above the
        still level).  Above ``y = h`` the pressure is continued to first order: the
        fields at ``(x, h)`` and the hydrostatic term at ``y``."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        names = list(names) if names is not None else [f"({a:g}, {b:g})" for a, b in zip(x, y)]
        has = self._surface_points(x)
        eta = self.eta(sol, x, names=names)
        level = np.where(has[None, :], self.h + np.nan_to_num(eta, nan=0.0), self.h)
        wet = y[None, :] <= level
        ev = (y <= self.h) | has
        p = np.zeros_like(level)
        if ev.any():
            P = self._probe_matrix(np.vstack([x[ev], np.minimum(y[ev], self.h)]), "probes",
                                   [n for n, e in zip(names, ev) if e])
            p[:, ev] = self._pressure_of(sol, lambda f: P @ f, depth=self.h - y[ev])
        return np.where(wet, p, 0.0)

    def _pressure_of(self, sol, apply, depth=None) -> np.ndarray:
        """The linear pressure's time series after ``apply`` (a linear map of a field:
        its values at points, or its wall integrals); ``depth``: ``h - y`` after it, when
        not the field's own (points above the still level)."""
        s, acc = sol["x"], sol["acc"]
        f = {k: apply(v) for k, v in self.fields.items()}
        if depth is not None:
            f["depth"] = np.asarray(depth, dtype=float)
        modal = apply(self.phi / self.lam[None, :])                       # (..., n_modes)
        return self.rho * ((self.g + acc["heave"])[:, None] * f["depth"][None, :]
                           - (s["sdd"] + self.g * s["theta"])[:, None] * f["x"][None, :]
                           - s["thdd"][:, None] * f["psi"][None, :]
                           - s["add"] @ modal.T)

    def forces(self, sol, times: np.ndarray, n_points: int | None = None) -> np.ndarray:
        """Force and moment of the liquid on the tank, the columns of ``forces.csv``:
        ``p n`` over every wetted wall and plate face (finite-element quadrature of the
        section's boundary below ``y = h``), about the pivot, times ``tank.width``, in the
        inertial frame."""
        loads = self._pressure_of(sol, lambda f: self.wall @ f) * self.case.tank.width    # (T, 3)
        return self._to_inertial(times, loads[:, :2], loads[:, 2:])
