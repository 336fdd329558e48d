"""What a mission draws from its seed before anything runs: the targets' uncertainty regions
(disjoint, Remark 2 of thesis 2.2.1.2) and the agents' start poses.

A chapter 5 (``hex.enabled``) mission draws neither: its agents start at their bases, and the
default bases (O5-2: ``agents.count`` adjacent cells in one corner, the first row's columns
``0 .. n - 1``) are filled in here, the one place that rule lives, so that the resolved mission
records them and the simulator's truth reads them from it."""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core.mission.schema import Mission, MissionError, replace
from coopsearch_agent.core.region import Region

#: Attempts at placing one more random region before giving up.
REGION_TRIES = 1000


def _disjoint_regions(
    width: int, height: int, size: int, count: int, rng: np.random.Generator
) -> tuple:
    """``count`` random square regions that do not overlap (Remark 2 of thesis 2.2.1.2)."""
    regions = []
    for _ in range(count):
        for _ in range(REGION_TRIES):
            c0, r0 = (
                int(rng.integers(0, width - size + 1)),
                int(rng.integers(0, height - size + 1)),
            )
            new = Region(c0, r0, size, size)
            if not any(new.overlaps(other) for other in regions):
                regions.append(new)
                break
        else:
            raise MissionError(
                f'targets.region_size: cannot place {count} disjoint {size}x{size} regions in the '
                f'{width}x{height} grid; use fewer or smaller regions'
            )
    return tuple(regions)


def resolve(m: Mission) -> Mission:
    """Fill in what the mission draws from its seed: regions and start poses (for a chapter 5
    mission: only the default bases, see :func:`_resolve_hex`).

    Target positions are ground truth and stay with the simulator.  The copy is validated like
    a parsed mission, so regions come back as :class:`Region` and poses as ``(x, y, heading)``.
    """
    if m.hex.enabled:
        return _resolve_hex(m)
    g, t, a = m.grid, m.targets, m.agents
    rng = np.random.default_rng([m.seed, 1])
    regions = t.regions
    if not regions:
        regions = _disjoint_regions(g.width, g.height, t.region_size, t.count, rng)
    start = a.start
    if not start:
        # spread along the south edge, heading north (index n/4)
        xs = (np.arange(a.count) + 0.5) * g.width / a.count
        start = tuple((float(x), 0.5, a.n_headings // 4) for x in xs)
    return replace(m, targets={'regions': regions}, agents={'start': start})


def _resolve_hex(m: Mission) -> Mission:
    """A chapter 5 mission: the default bases, ``(col, row) = (i, 0)`` for agent ``i``."""
    bases = m.hex.bases or tuple((i, 0) for i in range(m.agents.count))
    return replace(m, hex={'bases': bases})
