"""Linear forced sloshing in a rectangular tank by modal superposition.

Tank frame, ``x`` from the left wall, ``y`` up from the bottom, still depth ``h``,
``xi = x - L/2``.  The tank surges ``s(t)`` and rolls ``theta(t)`` counter-clockwise
about the pivot ``(x_p, y_p)`` exactly as :class:`slosh.motion.TankMotion` moves it
(in 3D also sway and pitch, the same problem across the width with ``theta = -pitch``).
The absolute potential is split (Faltinsen & Timokha, *Sloshing*, 2009, ch. 5) as

    Phi = s' x + theta' Psi + phi,
    phi = sum_n a_n'(t) cos(k_n x) cosh(k_n y) / (lambda_n cosh(k_n h)),
    eta = sum_n a_n(t) cos(k_n x),   k_n = n pi / L,  lambda_n = k_n tanh(k_n h),

with ``Psi`` the Stokes-Joukowski potential (``d Psi / dn = -(y - y_p) n_x + (x - x_p) n_y``
on the walls and the mean surface), which for the rectangle is

    Psi = xi (y - y_p) - (h - 2 y_p) xi + sum_{m odd} c_m sinh(mu_m xi) cos(mu_m y),
    mu_m = m pi / h,   c_m = 8 h / ((m pi)^2 mu_m cosh(mu_m L / 2)).

The linearised kinematic and dynamic conditions on ``y = h`` (gravity has the
component ``g theta`` along ``x`` in the rolled frame) project onto the modes as

    a_n'' + 2 zeta omega_n a_n' + omega_n^2 a_n = -lambda_n [S_n (s'' + g theta) + R_n theta''],
    S_n = (2/L) int x cos k_n x dx = -4 / (L k_n^2),
    R_n = (2/L) int Psi(x, h) cos k_n x dx = (2/L) [2 (h - y_p) / k_n^2 - 4 tanh(k_n h / 2) / k_n^3]

for odd ``n`` (zero for even ``n``), ``omega_n^2 = g lambda_n`` (Faltinsen 1978).
``zeta`` is an optional modal damping ratio, the same for every mode (linear damping
as in Faltinsen & Timokha 2009, sec. 6.3); it is recorded in ``run.json``.

Integration: with ``u_n = a_n + lambda_n (S_n s + R_n theta)`` the equation reads
``u'' + 2 zeta omega u' + omega^2 u = lambda [omega^2 (S s + R theta) + 2 zeta omega
(S s' + R theta') - g S theta]``, which needs positions and velocities only; ``u``
starts from rest (``u = u' = 0`` absorbs the impulsive start of ``x = A sin(omega t)``)
and is advanced exactly for forcing linear over each sub-step (matrix exponential).

Linear gauge pressure (Bernoulli, the constant fixed by ``p = 0`` on the surface):

    p = rho (g + z'') (h - y) - rho (g theta + s'') xi - rho theta'' [Psi(x, y) + (x_p - L/2)(h - y)]
        - rho sum_n a_n'' cos(k_n x) cosh(k_n y) / (lambda_n cosh(k_n h)),

``z`` the heave; ``p = rho g eta`` at ``y = h`` as it must.  A probe above the
linear surface ``h + eta`` is dry and reads 0; a gauge reads ``max(h + eta, 0)``.
"""
from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from slosh.errors import CaseError

log = logging.getLogger(__name__)

N_SERIES = 400          # odd terms of the Psi series (tail below 1e-7 h^2 at a wall)
DEFAULT_INTERVAL = 1e-3  # s, when the case asks for every step (probe_interval = 0)


class LinearTank:
    """Modal model of one rectangular case; :meth:`solve` gives the modal histories."""

    def __init__(self, case, n_modes: int = 100, damping: float = 0.0):
        from reference.mesh import liquid_section  # noqa: PLC0415
        self._take(case, n_modes, damping)
        if not liquid_section(case.tank, case.depth).rectangular:
            raise CaseError("tank.baffles/chamfers", "in the liquid", "the closed-form linear model covers "
                            "rectangular tanks (baffles above the liquid are fine); a 2D section with baffles or "
                            "chamfers takes its finite-element modes (model = 'finite-element', reference.section)")
        pivot = case.pivot
        self.axes = [dict(name="x", length=case.tank.length, disp="surge", rot="roll", sign=1.0, pivot=pivot[0])]
        if case.dimension == 3:
            self.axes.append(dict(name="z", length=case.tank.width, disp="sway", rot="pitch", sign=-1.0,
                                  pivot=pivot[2]))
        self.yp = pivot[1]
        n = np.arange(1, n_modes + 1)
        for ax in self.axes:
            L = ax["length"]
            k = n * math.pi / L
            lam = k * np.tanh(k * self.h)
            odd = n % 2 == 1
            ax.update(k=k, lam=lam, omega=np.sqrt(self.g * lam),
                      S=np.where(odd, -4.0 / (L * k ** 2), 0.0),
                      R=np.where(odd, 2.0 / L * (2 * (self.h - self.yp) / k ** 2 - 4 * np.tanh(k * self.h / 2) / k ** 3),
                                 0.0))

    def _take(self, case, n_modes: int, damping: float) -> None:
        """Refuse what no linear model takes (a dam break, a bad mode count or damping
        ratio) and keep the case's still depth, gravity and density."""
        if case.liquid.column is not None:
            raise CaseError("liquid.column", "dam break", "the linear reference needs a still-water level")
        if not (isinstance(n_modes, int) and n_modes >= 1):
            raise CaseError("n_modes", n_modes, "an integer >= 1")
        if not 0 <= damping < 1:
            raise CaseError("damping", damping, "a modal damping ratio in [0, 1)")
        self.case, self.damping, self.n_modes = case, float(damping), n_modes
        self.h, self.g, self.rho = case.depth, case.liquid.gravity, case.liquid.density

    # ------------------------------------------------------------------ initial state
    def initial_amplitudes(self) -> np.ndarray:
        """Cosine coefficients of the case's initial surface (along the length)."""
        a = np.zeros(self.n_modes)
        init, n = self.case.initial, np.arange(1, self.n_modes + 1)
        if init.surface == "cosine":
            a[0] = init.amplitude
        elif init.surface == "tilt":      # amplitude (1 - 2 x / L)
            a = np.where(n % 2 == 1, 8 * init.amplitude / (n * math.pi) ** 2, 0.0)
        return a

    # ------------------------------------------------------------------ time integration
    def solve(self, times: np.ndarray, substeps: int = 1, progress=None):
        """Modal amplitudes ``a``, ``a'``, ``a''`` (per axis: arrays ``(len(times), n)``)
        and the tank's heave acceleration and rotation/translation accelerations."""
        from scipy.linalg import expm  # noqa: PLC0415
        from slosh.motion import TankMotion  # noqa: PLC0415
        motion = TankMotion(self.case)
        dt = (times[1] - times[0]) / substeps if len(times) > 1 else 1.0
        grid = np.arange((len(times) - 1) * substeps + 1) * dt
        names = ("surge", "sway", "roll", "pitch", "heave")
        pos = {d: np.empty(grid.size) for d in names}
        vel = {d: np.empty(grid.size) for d in names}
        for i, t in enumerate(grid):
            p, v = motion.dof(float(t))
            for d in names:
                pos[d][i], vel[d][i] = p[d], v[d]
        acc = self._accelerations(motion, times)
        out = {"acc": acc}
        z = self.damping
        for ax in self.axes:
            lam, om, S, R, sg = ax["lam"], ax["omega"], ax["S"], ax["R"], ax["sign"]
            s, sd = pos[ax["disp"]], vel[ax["disp"]]
            th, thd = sg * pos[ax["rot"]], sg * vel[ax["rot"]]
            G = lam[None, :] * (om[None, :] ** 2 * (S[None] * s[:, None] + R[None] * th[:, None])
                                + 2 * z * om[None, :] * (S[None] * sd[:, None] + R[None] * thd[:, None])
                                - self.g * S[None] * th[:, None])
            E = np.array([expm(np.array([[0, 1, 0, 0], [-w * w, -2 * z * w, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0]]) * dt)
                          for w in om])
            a0 = (self.initial_amplitudes() if ax["name"] == "x" else np.zeros(self.n_modes)) - S * th[0]
            u = a0 + lam * (S * s[0] + R * th[0])
            v = np.zeros_like(u)
            U, V = np.empty((len(times), self.n_modes)), np.empty((len(times), self.n_modes))
            U[0], V[0] = u, v
            for i in range(1, grid.size):
                slope = (G[i] - G[i - 1]) / dt
                u, v = (E[:, 0, 0] * u + E[:, 0, 1] * v + E[:, 0, 2] * G[i - 1] + E[:, 0, 3] * slope,
                        E[:, 1, 0] * u + E[:, 1, 1] * v + E[:, 1, 2] * G[i - 1] + E[:, 1, 3] * slope)
                if i % substeps == 0:
                    U[i // substeps], V[i // substeps] = u, v
                    if progress is not None and (i // substeps) % 500 == 0:
                        progress(float(grid[i]), i, "linear")
            Gs = G[::substeps]
            ss, sds = s[::substeps][:, None], sd[::substeps][:, None]
            ths, thds = th[::substeps][:, None], thd[::substeps][:, None]
            sdd, thdd = acc[ax["disp"]][:, None], sg * acc[ax["rot"]][:, None]
            a = U - lam * (S * ss + R * ths)
            ad = V - lam * (S * sds + R * thds)
            add = (Gs - 2 * z * om * V - om ** 2 * U) - lam * (S * sdd + R * thdd)
            out[ax["name"]] = dict(a=a, ad=ad, add=add, theta=th[::substeps], thdd=thdd[:, 0], sdd=sdd[:, 0])
        return out

    @staticmethod
    def _accelerations(motion, times, delta: float = 1e-6) -> dict:
        """Tank accelerations by central differences of TankMotion's velocities
        (forward at t = 0: the motion starts there)."""
        acc = {d: np.empty(len(times)) for d in ("surge", "sway", "roll", "pitch", "heave")}
        for i, t in enumerate(times):
            lo = max(float(t) - delta, 0.0)
            _, v0 = motion.dof(lo)
            _, v1 = motion.dof(float(t) + delta)
            for d in acc:
                acc[d][i] = (v1[d] - v0[d]) / (float(t) + delta - lo)
        return acc

    # ------------------------------------------------------------------ fields
    def _psi(self, ax, xi: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Stokes-Joukowski potential of the rectangle at ``(xi, y)``, pivot height ``y_p``."""
        h, L = self.h, ax["length"]
        m = 2 * np.arange(N_SERIES)[:, None] + 1
        mu = m * math.pi / h
        ax_ = np.abs(xi)[None, :]
        # sinh(mu xi) / cosh(mu L/2), evaluated without overflow
        ratio = np.sign(xi)[None, :] * np.exp(mu * (ax_ - L / 2)) * (1 - np.exp(-2 * mu * ax_)) / (1 + np.exp(-mu * L))
        c = 8 * h / ((m * math.pi) ** 2 * mu)
        return xi * (y - self.yp) - (h - 2 * self.yp) * xi + np.sum(c * ratio * np.cos(mu * y[None, :]), axis=0)

    def eta(self, sol, x: np.ndarray, z: np.ndarray | None = None, names=None) -> np.ndarray:
        """Free-surface elevation ``(len(times), len(x))`` at tank-frame ``x`` (and ``z``;
        ``names``, the gauges', for the finite-element model's refusals: every ``x`` in the
        rectangle is on its surface):
        the modal sum plus the quasi-static response of the modes beyond ``n_modes``
        (mode-acceleration correction: ``-(1/g) [(s'' + g theta) r_S + theta'' r_R]``,
        ``r_S = xi - sum S_n cos k_n x`` and ``r_R = Psi(x, h) - sum R_n cos k_n x`` the
        truncation remainders), which makes ``p = rho g eta`` hold on ``y = h``."""
        out = 0.0
        for ax, coord in zip(self.axes, (x, z)):
            s = sol[ax["name"]]
            c = np.cos(np.outer(ax["k"], coord))
            xi = coord - ax["length"] / 2
            r_s = xi - ax["S"] @ c
            r_r = self._psi(ax, xi, np.full(len(coord), self.h)) - ax["R"] @ c
            out = out + s["a"] @ c - ((s["sdd"] + self.g * s["theta"])[:, None] * r_s[None, :]
                                      + s["thdd"][:, None] * r_r[None, :]) / self.g
        return out

    def pressure(self, sol, x: np.ndarray, y: np.ndarray, z: np.ndarray | None = None, names=None) -> np.ndarray:
        """Linear gauge pressure (Pa) ``(len(times), len(x))``; 0 where dry (``names`` as
        for :meth:`eta`)."""
        p = self._linear_pressure(sol, x, y, z)
        wet = y[None, :] <= self.h + self.eta(sol, x, z)
        return np.where(wet, p, 0.0)

    def forces(self, sol, times: np.ndarray, n_points: int | None = None) -> np.ndarray:
        """Force and moment of the liquid on the tank, the columns of ``forces.csv``
        (:func:`slosh.results.force_columns`): the linear pressure integrated over the
        mean wetted walls (``0 <= y <= h``, Gauss-Legendre, ``n_points`` per side; the
        pressure between ``h`` and ``h + eta`` is itself of first order, so its force is
        of second), ``p n`` with ``n`` out of the liquid, the moment about the pivot,
        both turned from the tank frame into the inertial one by the tank's rotation
        (the weight's tilt in the tank frame then cancels against the rotation to first
        order, as it must for a tilted tank at rest)."""
        case, h = self.case, self.h
        L, W, dim3 = case.tank.length, case.tank.width, case.dimension == 3
        n_points = n_points or (24 if dim3 else 64)
        u, w = np.polynomial.legendre.leggauss(n_points)
        u, w = 0.5 * (u + 1), 0.5 * w                         # on [0, 1]
        pivot = np.asarray(case.pivot, dtype=float)
        # faces: (points (N, D) in the tank frame, weights (N,) of area, outward normal)
        if not dim3:
            faces = [(np.column_stack([np.zeros(n_points), h * u]), h * w * W, (-1.0, 0.0)),
                     (np.column_stack([np.full(n_points, L), h * u]), h * w * W, (1.0, 0.0)),
                     (np.column_stack([L * u, np.zeros(n_points)]), L * w * W, (0.0, -1.0))]
        else:
            def grid(a, b):
                A, B = np.meshgrid(a * u, b * u, indexing="ij")
                return A.ravel(), B.ravel(), np.outer(a * w, b * w).ravel()
            yz, xz, xy = grid(h, W), grid(L, W), grid(L, h)
            zeros = np.zeros(n_points ** 2)
            faces = [(np.column_stack([zeros, yz[0], yz[1]]), yz[2], (-1.0, 0.0, 0.0)),
                     (np.column_stack([zeros + L, yz[0], yz[1]]), yz[2], (1.0, 0.0, 0.0)),
                     (np.column_stack([xz[0], zeros, xz[1]]), xz[2], (0.0, -1.0, 0.0)),
                     (np.column_stack([xy[0], xy[1], zeros]), xy[2], (0.0, 0.0, -1.0)),
                     (np.column_stack([xy[0], xy[1], zeros + W]), xy[2], (0.0, 0.0, 1.0))]
        D = 3 if dim3 else 2
        F = np.zeros((len(times), D))
        M = np.zeros((len(times), 3 if dim3 else 1))
        for pts, area, normal in faces:
            p = self._linear_pressure(sol, pts[:, 0], pts[:, 1], pts[:, 2] if dim3 else None)
            load = p @ area                                  # (T,): the face's force magnitude
            n = np.asarray(normal)
            F += load[:, None] * n[None, :]
            # moment of p n about the pivot: sum of (r - r_p) x n p dA
            rel = pts - pivot[None, :]
            if dim3:
                M += (p * area[None, :]) @ np.cross(rel, n[None, :])
            else:
                M[:, 0] += (p * area[None, :]) @ (rel[:, 0] * n[1] - rel[:, 1] * n[0])
        return self._to_inertial(times, F, M)

    def _to_inertial(self, times: np.ndarray, F: np.ndarray, M: np.ndarray) -> np.ndarray:
        """The columns of ``forces.csv`` from tank-frame force rows ``F`` and moment rows
        ``M`` at ``times``: both turned by the tank's rotation (a 2D moment, about the
        normal of the plane, is unchanged)."""
        from slosh.motion import TankMotion  # noqa: PLC0415
        F, M = F.copy(), M.copy()
        motion = TankMotion(self.case)
        for i, t in enumerate(times):
            R = motion.rotation(float(t))
            F[i] = R @ F[i]
            if M.shape[1] == 3:
                M[i] = R @ M[i]
        return np.column_stack([F, M])

    def _linear_pressure(self, sol, x: np.ndarray, y: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """The linear pressure of :meth:`pressure` everywhere, wet or not."""
        h, rho, g = self.h, self.rho, self.g
        p = rho * (g + sol["acc"]["heave"][:, None]) * (h - y)[None, :]
        for ax, coord in zip(self.axes, (x, z)):
            s = sol[ax["name"]]
            xi = coord - ax["length"] / 2
            k, lam = ax["k"][:, None], ax["lam"][:, None]
            # cosh(k y) / cosh(k h) without overflow
            depth_decay = np.exp(k * (y[None, :] - h)) * (1 + np.exp(-2 * k * y[None, :])) / (1 + np.exp(-2 * k * h))
            modal = s["add"] @ (np.cos(k * coord[None, :]) * depth_decay / lam)
            psi = self._psi(ax, xi, y) + (ax["pivot"] - ax["length"] / 2) * (h - y)
            p -= rho * ((g * s["theta"] + s["sdd"])[:, None] * xi[None, :] + s["thdd"][:, None] * psi[None, :] + modal)
        return p


# --------------------------------------------------------------------------- run_case
def run_case(case, out, resume: bool = False, progress=None, **options) -> dict:
    """Run the linear reference on ``case`` and write ``probes.csv``, ``gauges.csv``
    and ``run.json`` in ``out`` (the format of every method, :mod:`slosh.results`).

    A rectangular tank has the closed-form modes (:class:`LinearTank`); any other 2D
    section (baffles, chamfers) the finite-element modes of :mod:`reference.section`.

    Options: ``model`` (``auto``, ``closed-form`` or ``finite-element``: the latter also
    for a rectangle, the check of one against the other), ``n_modes`` (per direction; 100
    closed-form, 60 finite-element), ``damping`` (modal damping ratio, 0), ``substeps``
    (integration sub-steps per sample, chosen from the shortest motion period when
    omitted).  ``resume``: a complete run of the same case is kept.
    """
    from slosh.results import (FORCES, GAUGES, MANIFEST, PROBES, force_columns, versions,  # noqa: PLC0415
                               write_json, write_table)
    start = time.perf_counter()
    options = dict(options)
    if options.pop("n_processes", None) is not None:
        log.info("n_processes is ignored by the linear method (it runs in one process)")
    kind, n_modes = options.pop("model", "auto"), options.pop("n_modes", None)
    damping, substeps = options.pop("damping", 0.0), options.pop("substeps", None)
    if options:
        raise TypeError(f"run_case(method='linear') got unknown options {sorted(options)}; "
                        "allowed: model, n_modes, damping, substeps")
    if kind not in ("auto", "closed-form", "finite-element"):
        raise CaseError("model", kind, "allowed: auto, closed-form, finite-element")
    if kind == "auto":
        from reference.mesh import liquid_section  # noqa: PLC0415
        rectangular = case.liquid.column is not None or liquid_section(case.tank, case.depth).rectangular
        kind = "closed-form" if rectangular else "finite-element"
    out = Path(out)
    manifest_path = out / MANIFEST
    if resume and manifest_path.exists():
        old = json.loads(manifest_path.read_text())
        if old.get("status") == "complete" and old.get("case") == json.loads(json.dumps(case.to_dict())):
            log.info("%s: complete linear run of this case found; kept", out)
            return old
    if kind == "closed-form":
        n_modes = 100 if n_modes is None else n_modes
        model = LinearTank(case, n_modes=n_modes, damping=damping)
    else:
        from reference.section import DEFAULT_MODES, SectionTank  # noqa: PLC0415
        n_modes = DEFAULT_MODES if n_modes is None else n_modes
        model = SectionTank(case, n_modes=n_modes, damping=damping)
    interval = case.run.probe_interval or DEFAULT_INTERVAL
    times = np.arange(int(math.floor(case.run.duration / interval + 1e-9)) + 1) * interval
    if substeps is None:
        periods = [c.period for c in case.motion.components] or [case.motion.period or math.inf]
        substeps = max(1, math.ceil(interval / (min(periods) / 2000)))
    write_json(manifest_path, {"method": "linear", "status": "running", "case": case.to_dict()})
    sol = model.solve(times, substeps=substeps, progress=progress)
    dim3 = case.dimension == 3
    zc = case.tank.width / 2

    def zs(items):
        return np.array([i.z if i.z is not None else zc for i in items]) if dim3 else None
    eta_g = model.eta(sol, np.array([g.x for g in case.gauges], float), zs(case.gauges),
                      names=[g.name for g in case.gauges])
    probe_p = model.pressure(sol, np.array([p.x for p in case.probes], float),
                             np.array([p.y for p in case.probes], float), zs(case.probes),
                             names=[p.name for p in case.probes])
    write_table(out / PROBES, times, {p.name: probe_p[:, i] for i, p in enumerate(case.probes)})
    write_table(out / GAUGES, times, {g.name: np.maximum(case.depth + eta_g[:, i], 0.0)
                                     for i, g in enumerate(case.gauges)})
    loads = model.forces(sol, times)
    write_table(out / FORCES, times, dict(zip(force_columns(case.dimension), loads.T)))
    max_ratio = float(np.max(np.abs(eta_g))) / case.depth if eta_g.size else 0.0
    if max_ratio > 0.2:
        log.warning("linear response reaches |eta| = %.0f %% of the depth: beyond small-amplitude theory",
                    100 * max_ratio)
    if progress is not None:
        progress(case.run.duration, len(times), "linear")
    manifest = {
        "method": "linear", "status": "complete", "case": case.to_dict(), "versions": versions(),
        "wall_time_s": time.perf_counter() - start, "n_modes": n_modes, "damping": damping,
        "damping_model": "modal damping ratio zeta, equal for every mode (Faltinsen & Timokha 2009, sec. 6.3)",
        "model": ("linear potential flow, rectangular tank, closed-form modes superposed from rest (reference.linear)"
                  if kind == "closed-form" else
                  "linear potential flow, finite-element modes of the 2D section superposed from rest "
                  "(reference.section)"),
        "modes": kind,
        "sample_interval_s": interval, "substeps": substeps,
        "natural_periods_s": [float(2 * math.pi / w) for w in model.axes[0]["omega"][:5]],
        "max_abs_eta_over_depth": max_ratio,
        "outputs": {"probes": PROBES, "gauges": GAUGES, "forces": FORCES,
                    "force_method": ("linear pressure integrated over the mean wetted walls "
                                     + ("(Gauss-Legendre)" if kind == "closed-form" else
                                        "and plate faces (finite-element quadrature)")
                                     + ", turned into the inertial frame; pressure only (inviscid)")},
    }
    write_json(manifest_path, manifest)
    log.info("linear run of %s: %d samples in %.2f s", case.name, len(times), manifest["wall_time_s"])
    return manifest
