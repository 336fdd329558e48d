"""What a mission draws from its seed before anything runs: the targets' uncertainty regions
(disjoint, Remark 2 of thesis 2.2.1.2) and the agents' start poses."""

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
    """Fill in what the mission draws from its seed: regions and start poses.

    Target positions are ground truth and stay with the simulator.  The copy is validated like
    a parsed mission, so regions come back as :class:`Region` and poses as ``(x, y, heading)``.
    """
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
