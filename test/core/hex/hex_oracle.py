"""Readable oracles of the chapter 5 hex digraph (spec 2.1, 2.7, Appendix A3), in plain Python.

Nothing here calls the production code it checks: neighbours come from the geometry of the
cell centres (the neighbour along heading ``h`` is the cell whose centre is one spacing away at
``60 h`` degrees), the step function is Appendix A3's (extended to model B), distances are a
textbook heap Dijkstra over (cell, heading) or an enumeration of every action sequence with
``itertools.product``, and partitions are per-agent Dijkstras compared cell by cell.

States are flat ``6 * cell + heading`` and cells ``row * width + col`` (odd-r rows: odd rows are
shifted half a cell east), as in the production code, so results compare index by index.
"""

import heapq
import itertools
import math
from collections import deque

import numpy as np

INF = math.inf
SQRT3_2 = math.sqrt(3.0) / 2.0

#: name, heading change, moves?, cost c_o (spec 2.1).
ACTIONS = {
    'A': (('F', 0, True, 1.0), ('L', +1, False, 0.5), ('R', -1, False, 0.5)),
    'B': (('F', 0, True, 1.0), ('LF', +1, True, 1.5), ('RF', -1, True, 1.5)),
}


def centre(width, cell):
    """Centre ``(x, y)`` of a cell in centre spacings (odd-r: odd rows shifted east by 1/2)."""
    row, col = divmod(cell, width)
    return col + 0.5 * (row % 2), row * SQRT3_2


def neighbour_table(width, height):
    """``{(cell, heading): cell or None}``: the cell whose centre is at ``centre + e(60 h)``."""
    by_position = {}
    for cell in range(width * height):
        x, y = centre(width, cell)
        by_position[(round(2 * x), round(y / SQRT3_2))] = cell
    table = {}
    for cell in range(width * height):
        x, y = centre(width, cell)
        for h in range(6):
            a = math.radians(60 * h)
            key = (round(2 * (x + math.cos(a))), round((y + math.sin(a)) / SQRT3_2))
            table[(cell, h)] = by_position.get(key)
    return table


class Hex:
    """One map: its size, free cells and neighbour table."""

    def __init__(self, width, height, blocked):
        self.width, self.height = width, height
        self.n_cells = width * height
        self.blocked = [bool(b) for b in np.asarray(blocked).reshape(-1)]
        self.nb = neighbour_table(width, height)

    def step(self, state, action, model):
        """Appendix A3's step: ``(next state, c_o)``, or ``(None, None)`` if infeasible."""
        cell, h = divmod(state, 6)
        if self.blocked[cell]:
            return None, None
        _name, dh, moves, cost = action
        h2 = (h + dh) % 6
        if not moves:
            return cell * 6 + h2, cost
        nxt = self.nb[(cell, h2)]
        if nxt is None or self.blocked[nxt]:
            return None, None
        return nxt * 6 + h2, cost

    def edges(self, model, zeta=None, w_e=0.0, w_f=1.0):
        """Every edge ``(s, t, cost)`` with the (5-12) cost, actions in the order F, L, R."""
        out = []
        for s in range(6 * self.n_cells):
            for action in ACTIONS[model]:
                t, c_o = self.step(s, action, model)
                if t is None:
                    continue
                z = 0.0 if zeta is None else (zeta[s // 6] + zeta[t // 6]) / 2.0
                out.append((s, t, w_e * z + w_f * c_o))
        return out


def heap_dijkstra(edges, n_states, sources):
    """Textbook Dijkstra with a binary heap from a set of source states (cost 0 each)."""
    adj = [[] for _ in range(n_states)]
    for s, t, c in edges:
        adj[s].append((t, c))
    dist = [INF] * n_states
    heap = []
    for s in sources:
        dist[s] = 0.0
        heap.append((0.0, s))
    heapq.heapify(heap)
    while heap:
        d, s = heapq.heappop(heap)
        if d > dist[s]:
            continue
        for t, c in adj[s]:
            if d + c < dist[t]:
                dist[t] = d + c
                heapq.heappush(heap, (d + c, t))
    return dist


def brute_force(hexmap, model, source, max_len):
    """Least ``sum c_o`` to every state over every action sequence of at most ``max_len``
    actions (an infeasible action ends the sequence), by ``itertools.product``."""
    best = {source: 0.0}
    for n in range(1, max_len + 1):
        for seq in itertools.product(ACTIONS[model], repeat=n):
            s, total = source, 0.0
            for action in seq:
                s, c = hexmap.step(s, action, model)
                if s is None:
                    break
                total += c
            else:
                if total < best.get(s, INF):
                    best[s] = total
    return best


def cell_min(dist):
    """``d(q) = min_h C((q, h))`` from a per-state list."""
    return [min(dist[6 * q : 6 * q + 6]) for q in range(len(dist) // 6)]


def within_actions(hexmap, model, source, r):
    """Cells reachable from ``source`` in at most ``r`` actions (breadth-first search)."""
    depth = {source: 0}
    queue = deque([source])
    while queue:
        s = queue.popleft()
        if depth[s] == r:
            continue
        for action in ACTIONS[model]:
            t, _ = hexmap.step(s, action, model)
            if t is not None and t not in depth:
                depth[t] = depth[s] + 1
                queue.append(t)
    return {s // 6 for s in depth}


def home_costs(hexmap, model, base):
    """Cost from every state to the base cell (any heading): Dijkstra on reversed edges."""
    reverse = [(t, s, c) for s, t, c in hexmap.edges(model)]
    return heap_dijkstra(reverse, 6 * hexmap.n_cells, [6 * base + h for h in range(6)])


def home_path(hexmap, model, state, base):
    """A shortest way home, the first of F, L, R on a shortest path at every state."""
    costs = home_costs(hexmap, model, base)
    path = [state]
    while path[-1] // 6 != base:
        s = path[-1]
        for action in ACTIONS[model]:
            t, c = hexmap.step(s, action, model)
            if t is not None and abs(costs[t] + c - costs[s]) < 1e-9:
                path.append(t)
                break
        else:
            raise AssertionError('no shortest-path action')
    return path


def partition(
    hexmap,
    model,
    agents,
    zeta=None,
    w_e=0.0,
    w_f=1.0,
    ties='lowest_id',
    region_actions=0,
    refuelling=None,
    refuel_cost=1e6,
    home=None,
):
    """Owner, cost and limited owner of every cell, by one Dijkstra per agent.

    The rule, written out: an agent's own cell is its own; otherwise the agents of least
    ``d_i(q)`` (exact float equality) tie and the lowest (or highest) index wins; nobody owns
    a cell no agent reaches.  A refuelling agent's edges cost 0 along its way home and
    ``refuel_cost`` elsewhere (L1902).
    """
    n_states = 6 * hexmap.n_cells
    edges = hexmap.edges(model, zeta, w_e, w_f)
    d = []
    for i, s in enumerate(agents):
        if refuelling is not None and refuelling[i]:
            costs = home_costs(hexmap, model, home[i])
            path = home_path(hexmap, model, s, home[i]) if costs[s] < INF else [s]
            on_path = set(zip(path, path[1:]))
            own = [(a, b, 0.0 if (a, b) in on_path else refuel_cost) for a, b, _ in edges]
            d.append(cell_min(heap_dijkstra(own, n_states, [s])))
        else:
            d.append(cell_min(heap_dijkstra(edges, n_states, [s])))
    order = range(len(agents)) if ties == 'lowest_id' else range(len(agents) - 1, -1, -1)
    owner, cost = [], []
    for q in range(hexmap.n_cells):
        m = min(d[i][q] for i in range(len(agents)))
        if m == INF:
            owner.append(-1)
            cost.append(INF)
            continue
        owner.append(next(i for i in order if d[i][q] == m))
        cost.append(m)
    for i, s in enumerate(agents):
        owner[s // 6], cost[s // 6] = i, 0.0
    limited = list(owner)
    if region_actions:
        near = [within_actions(hexmap, model, s, region_actions) for s in agents]
        limited = [o if o >= 0 and q in near[o] else -1 for q, o in enumerate(owner)]
    return np.array(owner), np.array(cost), np.array(limited), d
