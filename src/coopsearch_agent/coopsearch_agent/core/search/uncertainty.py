"""Uncertainty maps of the uncertainty-reduction objective (thesis 3.3.1): Dempster's rule.

A look at a cell with reduction rate ``mu`` multiplies its uncertainty by ``mu`` (3-7);
``m`` looks compose to ``mu ** m`` (3-8).  Maps follow :mod:`coopsearch_agent.core.grid`.
"""

from __future__ import annotations

import numpy as np


def dempster_update(zeta, visits, mu: float) -> np.ndarray:
    """Uncertainty after looks with reduction rate ``mu``: ``zeta * mu ** visits`` (3-7, 3-8).

    Parameters
    ----------
    zeta : array_like
        Non-negative uncertainties (a map ``(H, W)`` or the cells of a footprint ``(N,)``).
    visits : int or array_like of int
        Looks at each cell (0 = not visited), broadcast against ``zeta``.
    mu : float
        Uncertainty reduction rate in (0, 1].  ``mu = 1`` is a sensor that learns nothing.

    Returns
    -------
    float64 ndarray of ``zeta``'s shape
    """
    z = np.asarray(zeta, dtype=np.float64)
    if not np.all(np.isfinite(z)) or (z.size and z.min() < 0.0):
        raise ValueError('zeta must be finite and non-negative')
    v = np.asarray(visits)
    if v.dtype.kind not in 'iu' or (v.size and v.min() < 0):
        raise ValueError(f'visits must be non-negative integers, got {visits!r}')
    try:
        v = np.broadcast_to(v, z.shape)
    except ValueError:
        raise ValueError(f'visits of shape {v.shape} do not fit zeta of shape {z.shape}') from None
    if not 0.0 < float(mu) <= 1.0:
        raise ValueError(f'mu must be in (0, 1], got {mu!r}')
    return z * float(mu) ** v
