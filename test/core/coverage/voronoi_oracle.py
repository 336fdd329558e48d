"""Brute-force oracles of the discrete Voronoi (plain loops, the tie rule written out), shared
by the tests of the general and the grid paths."""

import numpy as np

from coopsearch_agent.core.coverage import voronoi as V


def brute_owner(points, centres):
    """Owner by a plain double loop: the first agent within TIE_RTOL of the nearest."""
    out = []
    for q in centres:
        d2 = [(q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]) for p in points]
        m = min(d2)
        out.append(next(j for j, d in enumerate(d2) if d <= m + V.TIE_RTOL * m))
    return np.array(out, dtype=np.int64)


def brute_moments(points, centres, phi, area, owner):
    """M, C and H as plain sums over cells for a given assignment (C = p where M = 0)."""
    n = len(points)
    mass = np.zeros(n)
    first = np.zeros((n, 2))
    cost = 0.0
    for c, i in enumerate(owner):
        w = phi[c] * area
        mass[i] += w
        first[i] += w * centres[c]
        cost += 0.5 * float(np.sum((centres[c] - points[i]) ** 2)) * w
    cent = np.array([first[i] / mass[i] if mass[i] > 0 else points[i] for i in range(n)])
    return mass, cent, cost


def grid(rows, cols, h=1.0):
    r, c = np.divmod(np.arange(rows * cols), cols)
    return np.stack([(c + 0.5) * h, (r + 0.5) * h], axis=1)
