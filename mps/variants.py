"""Every MPS variant the suite supports, by the name a case file uses.

Names follow the paper that introduced the model.  A case file's ``[mps]``
section picks one name per registry; :func:`slosh.case.load_case` checks the
names against these dictionaries and lists the valid ones in its error.
"""
from __future__ import annotations

from .operators import GRADIENTS
from .pressure import PPE_SOURCES, PRESSURE_SOLVERS
from .surface import FREE_SURFACE
from .walls import WALL_PRESSURE
from .weights import WEIGHTS

REGISTRIES = {
    "weight": WEIGHTS,
    "gradient": GRADIENTS,
    "free_surface": FREE_SURFACE,
    "ppe_source": PPE_SOURCES,
    "wall_pressure": WALL_PRESSURE,
}

DEFAULTS = {  # MLParticle-SJTU's choices (Zhang & Wan; thesis chapter 2)
    "weight": "zhang-wan-2011",
    "gradient": "tanaka-masunaga-2010",
    "free_surface": "combined",
    "ppe_source": "mixed",
    "wall_pressure": "koshizuka-1996",
}

__all__ = ["REGISTRIES", "DEFAULTS", "PRESSURE_SOLVERS"]
