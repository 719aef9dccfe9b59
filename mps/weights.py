"""Weight (kernel) functions of MPS, registry ``weight``.

Each takes distances ``r`` and the effective radius ``re`` (same units) and is
zero for ``r >= re``.
"""
from __future__ import annotations

import numpy as np


def koshizuka_1996(r: np.ndarray, re: float) -> np.ndarray:
    """``w = re / r - 1`` (Koshizuka & Oka 1996; thesis 2-5).  Singular at r -> 0:
    distances are floored at ``1e-3 re`` so that coincident particles stay finite."""
    w = np.maximum(r, 1e-3 * re)
    np.divide(re, w, out=w)
    w -= 1.0
    return np.maximum(w, 0.0, out=w)   # re / r - 1 <= 0 exactly where r >= re


def zhang_wan_2011(r: np.ndarray, re: float) -> np.ndarray:
    """``w = re / (0.85 r + 0.15 re) - 1`` (Zhang & Wan 2011, MLParticle-SJTU; thesis 2-6).
    Finite at r = 0, which damps the pressure noise of close pairs."""
    w = 0.85 * r
    w += 0.15 * re
    np.divide(re, w, out=w)
    w -= 1.0
    return np.maximum(w, 0.0, out=w)   # <= 0 exactly where r >= re: the same zeros as a mask


WEIGHTS = {
    "koshizuka-1996": koshizuka_1996,
    "zhang-wan-2011": zhang_wan_2011,
}
