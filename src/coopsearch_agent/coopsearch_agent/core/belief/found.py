"""Found targets (ERRATA 5): a Bayesian probability never reaches 1, so a target is declared
found when its map passes a threshold (thesis 0.9), at the map's arg-max cell (which may be
wrong: the simulator scores truly and falsely found apart).

One rule for both kinds of map:

* known number of targets: one map per target; a map still searched whose largest
  probability reaches the threshold is found at its arg-max cell, once;
* unknown number: one map per type over independent cells; a cell not yet declared whose
  largest class probability reaches the threshold holds "a target".
"""

from __future__ import annotations

import numpy as np

#: A map is declared found when its largest probability reaches this (thesis 0.9).
FOUND_THRESHOLD = 0.9


def _check_threshold(threshold) -> float:
    if not 0.0 < float(threshold) <= 1.0:
        raise ValueError(f'threshold must be in (0, 1], got {threshold!r}')
    return float(threshold)


def found_maps(probabilities, searching, threshold: float = FOUND_THRESHOLD):
    """Maps whose largest probability reached ``threshold``, found at their arg-max cell.

    Parameters
    ----------
    probabilities : (n_maps, H, W) array_like
    searching : (n_maps,) bool array_like
        Maps still on the search list.
    threshold : float
        In (0, 1].

    Returns
    -------
    list of (map_index, flat_cell, probability)
        In map order.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 3:
        raise ValueError(f'probabilities must have shape (n_maps, H, W), got {p.shape}')
    thr = _check_threshold(threshold)
    active = np.asarray(searching, dtype=bool)
    if active.shape != (p.shape[0],):
        raise ValueError(f'searching must have shape ({p.shape[0]},), got {active.shape}')
    flat = p.reshape(p.shape[0], -1)
    q = np.argmax(flat, axis=1)
    best = flat[np.arange(p.shape[0]), q]
    return [(int(k), int(q[k]), float(best[k])) for k in np.flatnonzero(active & (best >= thr))]


def found_cells(probabilities, declared, threshold: float = FOUND_THRESHOLD):
    """Cells not yet declared whose largest class probability reached ``threshold``.

    Parameters
    ----------
    probabilities : (n_types, H, W) array_like
    declared : (H * W,) bool array_like
        Cells already declared.
    threshold : float
        In (0, 1].

    Returns
    -------
    list of (flat_cell, probability)
        In ascending cell order.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 3:
        raise ValueError(f'probabilities must have shape (n_types, H, W), got {p.shape}')
    thr = _check_threshold(threshold)
    done = np.asarray(declared, dtype=bool)
    if done.shape != (p.shape[1] * p.shape[2],):
        raise ValueError(
            f'declared must have shape ({p.shape[1] * p.shape[2]},), got {done.shape}'
        )
    best = p.reshape(p.shape[0], -1).max(axis=0)
    return [(int(q), float(best[q])) for q in np.flatnonzero((best >= thr) & ~done)]
