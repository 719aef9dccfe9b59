"""Every MPS variant the suite supports, by the name a case file uses.

Names follow the paper that introduced the model.  A case file's ``[mps]``
section picks one name per registry; :func:`slosh.case.load_case` checks the
names against these dictionaries and lists the valid ones in its error.
"""
from __future__ import annotations

from .consistent import PRESSURE_EQUATIONS
from .operators import GRADIENTS
from .pressure import PPE_SOURCES, PRESSURE_SOLVERS
from .shifting import SHIFTING
from .surface import FREE_SURFACE
from .walls import WALL_PRESSURE
from .weights import WEIGHTS

REGISTRIES = {
    "weight": WEIGHTS,
    "gradient": GRADIENTS,
    "free_surface": FREE_SURFACE,
    "ppe_source": PPE_SOURCES,
    "wall_pressure": WALL_PRESSURE,
    "shifting": SHIFTING,
    "pressure_equation": PRESSURE_EQUATIONS,
}

DEFAULTS = {  # MLParticle-SJTU's choices (Zhang & Wan; thesis chapter 2)
    "weight": "zhang-wan-2011",
    "gradient": "tanaka-masunaga-2010",
    "free_surface": "combined",
    "ppe_source": "mixed",
    "wall_pressure": "koshizuka-1996",
    "shifting": "none",
    "pressure_equation": "koshizuka-1996",
}

# Named schemes: ``[mps] scheme = NAME`` sets these keys unless the case sets them itself.
SCHEMES = {
    # the thesis's / MLParticle-SJTU's scheme, DEFAULTS above
    "mlparticle-sjtu": {},
    # The suite's stabilised scheme, each part a published model (see the modules):
    # Koshizuka's (P_j - P_min) gradient times the Khayyer-Gotoh correction matrix
    # (exact for linear pressure at the free surface, where Tanaka's form gives half
    # the hydrostatic force), Lind's shifting against the square lattice's shear
    # instability, and the neighbour-count surface test of Tanaka & Masunaga against
    # compressed particles in thin sheets, at Courant number 0.2 (method.md: 0.1-0.2).
    # Measured against mlparticle-sjtu at 20 particles over the depth (2026-12-14):
    # free-sloshing period -1.0 % against -12 %, decay time 15 s against 1.2 s;
    # still-tank max speed 0.18 against 0.87 sqrt(g h); on spheric10-lateral-water
    # (tabulated motion, 10 mm, 7.6 s, adaptive step) stabilised completes and
    # mlparticle-sjtu diverges at 6.16 s.  Courant 0.2 against 0.1: 7,377 steps against
    # 11,865 for those 6 s (dt is capped at dt_max = 1 ms), 104 s against 141 s of wall
    # time, and the checks changed little (still tank 0.18 against 0.21, sloshing
    # period -1.0 % against -1.3 %, dam-break front 18 % against 20 %); mlparticle-sjtu
    # keeps 0.1: at 0.2 its still tank reached 4.7 sqrt(g h).
    "stabilised": {
        "gradient": "koshizuka-1998",
        "gradient_correction": True,
        "shifting": "lind-2012",
        "shifting_coefficient": 0.2,
        "free_surface": "combined-count",
        "courant": 0.2,
    },
    # The suite's hydrostatically consistent scheme (mps.consistent): the pressure
    # equation whose solution in a tank at rest is rho g (top - y) exactly, the corrected
    # gradient in its plain (P_j - P_i) form, which is exact for that line (Koshizuka's
    # P_min form adds a repulsion where the kernel is truncated, and the tank is no
    # longer at rest: 0.49 sqrt(g h)), Lind's shifting, the count surface test at 0.75
    # (0.85 and 0.8 diverged in free sloshing), a small density term (0.003: 0.01 let
    # the still tank reach 0.025 sqrt(g h)).  Measured 2026-12-22 at 20 particles over
    # the depth (one run each), the density term acting both ways where the kernel is
    # whole (mps.consistent, item 4): still tank 0.0132 sqrt(g h), bottom pressure
    # -2.74 %, sloshing period -1.5 % (-2.3 % after an assembly change that moved the
    # pressures by 2e-9: the fit's round-off spread; 2026-12-21, compression only:
    # 0.0121, -1.6 %, -1.7 %).
    # Fluid pairs collide at 0.7 l0 (Koshizuka's model; the others' 0.5): with 0.5 the
    # scheme diverged on spheric10-lateral-water at 10 mm at 1.76 s, an interior
    # particle falling onto a neighbour the surface test called free surface (P = 0),
    # which the plain gradient pulls it towards; with 0.7 it completes the 7.6 s at 8,
    # 10 and 11.5 mm (2026-12-22, one run each; 0.8 completes too but moves the
    # dam-break front), and the still tank, dam break and sloshing checks (density term
    # on compression only, as it then was) read the
    # same to every printed digit (no pair comes that near).  README: "Why a still tank moves".
    "consistent": {
        "gradient": "naive",
        "gradient_correction": True,
        "shifting": "lind-2012",
        "shifting_coefficient": 0.2,
        "free_surface": "combined-count",
        "beta_count": 0.75,
        "courant": 0.2,
        "wall_pressure": "adami-2012",
        "pressure_equation": "first-order-consistent",
        "pressure_solver": "amg-bicgstab",
        "gamma": 0.003,
        "collision_distance": 0.7,
    },
}



def required_settings(key: str, name: str) -> dict:
    """The other ``[mps]`` settings that variant ``key = name`` needs, each the first of
    its allowed values (``slosh.case`` refuses the others): ``pressure_equation =
    first-order-consistent`` needs the extrapolated walls and a non-symmetric solver."""
    variant = REGISTRIES[key].get(name)   # an unknown name: the case loader refuses it
    return {k: allowed[0] for k, allowed in getattr(variant, "requires", {}).items()}


__all__ = ["REGISTRIES", "DEFAULTS", "PRESSURE_SOLVERS", "SCHEMES", "required_settings"]
