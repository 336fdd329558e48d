"""The ground truth of a mission and the scoring of the agents' found declarations.

True target cells are drawn from their own seeded stream (uniform in each uncertainty
region, or given); :class:`Scoreboard` counts truly and falsely found targets apart
(ERRATA 5).  Only the simulator and the tools that rebuild results import this.
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core.belief.priors import target_types
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.types import Found


def truth_labels(mission: Mission, truth_cells) -> np.ndarray:
    """Ground-truth label map ``(H, W)`` int: 0 = no target, k = a target of type k."""
    labels = np.zeros(mission.grid.height * mission.grid.width, dtype=np.int64)
    for q, k in zip(truth_cells, target_types(mission)):
        labels[int(q)] = k
    return labels.reshape(mission.grid.height, mission.grid.width)


def draw_truth(mission: Mission, rng: np.random.Generator) -> np.ndarray:
    """True target cells, ``(count,)`` flat indices: given, or uniform in each region."""
    w = mission.grid.width
    t = mission.targets
    if t.positions:
        return np.array([int(r) * w + int(c) for c, r in t.positions], dtype=np.int64)
    cells = []
    for c0, r0, nc, nr in t.regions:
        cells.append((r0 + int(rng.integers(0, nr))) * w + c0 + int(rng.integers(0, nc)))
    return np.array(cells, dtype=np.int64)


class Scoreboard:
    """Scores the agents' found declarations against the truth (ERRATA 5: truly and falsely
    found are counted apart).

    With a known number of targets a declaration names a target map; the first declaration
    of each target counts, truly if it names the target's cell.  With an unknown number it
    names a cell: it finds a not-yet-found target there, else it is a false find (once per
    cell).  Declarations of one step are scored in (agent, target, cell) order.
    """

    def __init__(self, truth_cells, known_number: bool):
        self.truth = [int(q) for q in truth_cells]
        self.known_number = known_number
        self.declared: dict[int, tuple] = {}  # target_id -> (Found, truly found)
        self.false_cells: dict[int, Found] = {}  # unknown number: declarations at empty cells

    def declare(self, found) -> None:
        for f in sorted(found, key=lambda f: (f.agent_id, f.target_id, f.cell)):
            if f.target_id == 0:
                hits = [
                    t + 1
                    for t, q in enumerate(self.truth)
                    if q == int(f.cell) and t + 1 not in self.declared
                ]
                if hits:
                    self.declared[hits[0]] = (f, True)
                else:
                    self.false_cells.setdefault(int(f.cell), f)
            elif 1 <= f.target_id <= len(self.truth) and f.target_id not in self.declared:
                self.declared[f.target_id] = (f, int(f.cell) == self.truth[f.target_id - 1])

    @property
    def found_true(self) -> int:
        return sum(1 for _, ok in self.declared.values() if ok)

    @property
    def found_false(self) -> int:
        return len(self.declared) - self.found_true + len(self.false_cells)

    @property
    def complete(self) -> bool:
        """Every target declared (known number) or truly found (unknown number)."""
        if self.known_number:
            return len(self.declared) == len(self.truth)
        return self.found_true == len(self.truth)

    def as_list(self) -> list:
        """Every scored declaration, JSON-ready, targets first."""
        out = [
            {
                'target_id': t,
                'cell': int(f.cell),
                'step': int(f.step),
                'agent_id': int(f.agent_id),
                'true': ok,
            }
            for t, (f, ok) in sorted(self.declared.items())
        ]
        out += [
            {
                'target_id': 0,
                'cell': q,
                'step': int(f.step),
                'agent_id': int(f.agent_id),
                'true': False,
            }
            for q, f in sorted(self.false_cells.items())
        ]
        return out
