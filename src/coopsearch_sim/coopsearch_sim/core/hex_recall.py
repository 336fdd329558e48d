"""Recall (``/mission/recall``) of a chapter 5 team: every agent flies back to its base (beyond
the thesis, which has no recall).

"Home" is the agent's base cell (``hex.bases``, where it started and refuels).  On a recall the
simulator stops asking the agents and takes, for each agent not yet home, the first action of a
shortest way home, the REFUEL mode's machinery of the agents' own planner
(:func:`coopsearch_agent.core.hex.fuel.home_costs`, the reverse Dijkstra of ``sum c_o`` over the
(cell, heading) digraph to the base's six states, and
:func:`~coopsearch_agent.core.hex.fuel.home_path`'s rule, the first action in the order F, L,
R that stays on a shortest path), on the **true** obstacle map (the simulator knows it; an
agent's map may still miss walls).  The world applies the actions as it applies the agents'
(:meth:`coopsearch_sim.core.hex_world.HexWorld.return_step`): fuel is spent, a move without the
fuel for it is refused (the agent is stranded where it is), and the collision rules hold.
Actions go in mode ``REFUEL`` (on the way home), so an agent reaching its base with
``hex.refuelling`` on starts refuelling there, as it would at the end of its own REFUEL.

* **Landing.**  An agent on its base has landed: it stays there for the rest of the recall
  (still refuelling if it was).
* **Collisions.**  The agents choose in id order, each one's way home avoiding every
  teammate's current cell and the cells the agents before it move into at this step; so no
  two agents want the same cell or each other's, nobody moves into an occupied cell, and the
  world refuses no move for a collision.  An agent with no such way takes the first action
  of its way home around the landed agents only, if that action enters no occupied or taken
  cell (a turn on the spot, or a move into a free cell), and otherwise waits a step (its way
  is blocked by a teammate that moves on).
* **End.**  The recall ends (``RECALLED``) when every agent has landed, or after
  :func:`hex_recall_limit` steps: twice the longest way home in actions (each action costs at
  least the cheapest ``c_o``) plus six steps (a turn-around) per agent for the waits.  Agents
  still away (two that wait for each other in a corridor one cell wide, one whose fuel ran
  out) are named by :meth:`HexWorld.away`.

Nothing here reads a clock or draws a random number: the flight home is a function of the
poses and fuel at the recall.
"""

from __future__ import annotations

import math

import numpy as np

from coopsearch_agent.core.hex.fuel import home_costs, home_path
from coopsearch_agent.core.hex.graph import action_model, hex_graph
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, check_mask
from coopsearch_agent.core.hex.types import HexActionKind

#: Steps of waiting allowed per agent by :func:`hex_recall_limit`: a full turn-around (six
#: headings), the longest a collision holds one agent behind another on a shortest way.
WAIT_STEPS_PER_AGENT = N_HEADINGS


def _check_team(grid: HexGrid, blocked, cells, headings, bases, *flags) -> tuple:
    blocked = check_mask(blocked, grid, 'blocked')
    c = np.atleast_1d(np.asarray(cells, dtype=np.int64))
    n = c.shape
    out = [c]
    for a, name, hi in ((headings, 'headings', N_HEADINGS), (bases, 'bases', grid.n_cells)):
        v = np.atleast_1d(np.asarray(a, dtype=np.int64))
        if v.shape != n or np.any(v < 0) or np.any(v >= hi):
            raise ValueError(f'{name} must be a {n} array of integers in [0, {hi}), got {a!r}')
        out.append(v)
    if np.any(c < 0) or np.any(c >= grid.n_cells) or np.any(blocked[c]):
        raise ValueError(f'cells must be free cells in [0, {grid.n_cells}), got {cells!r}')
    if np.any(blocked[out[2]]):
        raise ValueError(f'bases must be free cells, got {bases!r}')
    for a, name in zip(flags, ('landed',)):
        v = np.atleast_1d(np.asarray(a))
        if v.dtype != bool or v.shape != n:
            raise ValueError(f'{name} must be a {n} bool array, got {a!r}')
        out.append(v)
    return blocked, out


def hex_recall_limit(grid: HexGrid, blocked, cells, headings, bases, model: str = 'A') -> int:
    """The most steps a recall from these poses lasts (module docstring); an int >= 1."""
    blocked, (c, h, b) = _check_team(grid, blocked, cells, headings, bases)
    graph = hex_graph(grid, blocked, model)
    cheapest = min(action_model(model).cost)
    longest = 0
    for i in range(len(c)):
        cost = home_costs(grid, None, int(b[i]), model, graph=graph)[c[i] * N_HEADINGS + h[i]]
        if math.isfinite(cost):  # always: an agent came from its base over free cells
            longest = max(longest, math.ceil(cost / cheapest))
    return max(1, 2 * longest + WAIT_STEPS_PER_AGENT * len(c))


def home_actions(grid: HexGrid, blocked, cells, headings, bases, landed, model: str = 'A'):
    """Every agent's next action home (module docstring), in id order.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool
        The true obstacles.
    cells, headings, bases : (n,) array_like of int
        The agents' cells and headings, and their bases.
    landed : (n,) array_like of bool
        Agents on their base for good (they take no action).
    model : {'A', 'B'}

    Returns
    -------
    list of HexActionKind or None
        None for a landed agent, one on its base, and one that waits.
    """
    blocked, (c, h, b, down) = _check_team(grid, blocked, cells, headings, bases, landed)
    am = action_model(model)
    nb = grid.neighbours()
    taken = np.zeros(grid.n_cells, dtype=bool)  # cells entered by the agents before
    out = []
    for i in range(len(c)):
        if down[i] or c[i] == b[i]:
            out.append(None)
            continue
        mates = np.zeros(grid.n_cells, dtype=bool)
        mates[c[np.arange(len(c)) != i]] = True
        action = None
        for avoid in (mates | taken, c[down]):  # around everybody, else the landed only
            mask = blocked.copy()
            mask[avoid] = True
            mask[b[i]] = mask[c[i]] = False  # its own base and cell stay on its way
            action = _first_action(grid, mask, int(c[i]), int(h[i]), int(b[i]), model)
            if action is not None:
                break
        if action is not None:
            h2 = (h[i] + am.turn[action]) % N_HEADINGS
            to = int(nb[c[i], h2]) if am.moves[action] else int(c[i])
            if to != c[i] and (mates[to] or taken[to]):
                action = None  # the way is through a teammate: wait
            else:
                taken[to] = True
        out.append(action)
    return out


def _first_action(grid: HexGrid, mask, cell: int, heading: int, base: int, model: str):
    graph = hex_graph(grid, mask, model)
    costs = home_costs(grid, None, base, model, graph=graph)
    s = cell * N_HEADINGS + heading
    if not math.isfinite(costs[s]):
        return None
    path = home_path(grid, None, s, base, model, graph=graph, costs=costs)
    a = int(np.flatnonzero(graph.succ[s] == path[1])[0])  # F, L, R: the first on the path
    return HexActionKind(a)
