"""Brute-force oracles for the chapter 5 planner (core/hex/planner.py), written independently.

Plain Python over ints and floats, one sequence at a time, readable rather than fast; no
production function is called.  Shared with the production code are only the spec decisions
it names: the tolerances ``TIE_RTOL`` and ``RANGE_RTOL``, ``NO_ACTION`` and the enums.

* :func:`enumerate_plans` -- the DP (5-7)* as the recursion over actions F, L, R: every feasible
  sequence of ``T`` actions with its value ``J = sum_k lam^k (-w_e zeta_plan + w_c g_c)``;
* :func:`decide` -- the decision ladder of the planner's docstring (NORMAL / REFUEL / none);
* :func:`refuel_choice` -- (5-8)-(5-11): ``min c_o + home[s']`` over the single actions;
* giving way (a region without the agent's own cell: it stands on a teammate's way home): the
  turns in its own cell before the first move are allowed, the plan must leave, and only the
  plans that leave at the earliest action compete; REFUEL takes the earliest way out, then the
  least ``c_o`` to the exit plus ``home`` from there (:func:`give_way_choice`);
* the range rule (:func:`in_range`): the teammates' current cells within ``R`` of the agent's
  own cell, and within ``R - margin`` (per teammate) of any other cell;
* :func:`home_costs` -- cost from every state to a base cell, by Bellman-Ford relaxation;
* :func:`cells_within` -- cells reachable in at most ``r`` actions (a limited region).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from coopsearch_agent.core.hex.planner import NO_ACTION, RANGE_RTOL, TIE_RTOL, DecisionReason
from coopsearch_agent.core.hex.types import HexMode

SQRT3_2 = math.sqrt(3.0) / 2.0


def centre(cell: int, width: int) -> tuple[float, float]:
    """Centre of an odd-r cell: odd rows shifted half a cell east, rows sqrt(3)/2 apart."""
    col, row = cell % width, cell // width
    return col + 0.5 * (row % 2), row * SQRT3_2


@dataclass
class Problem:
    """Everything one decision sees, as plain lists (cells flat, states 6 c + h)."""

    width: int
    succ: list  # succ[state][action] -> state or -1
    s0: int
    costs: list  # c_o of actions 0, 1, 2
    fuel: float
    region: list  # bool per cell
    zeta: list
    gc: list
    w_e: float
    w_c: float
    lam: float
    mu: float
    horizon: int
    teammates: list  # cells
    comm_range: float
    comm_constraint: str
    home: list | None  # per state, or None (no fuel rule)
    mu_f: float
    t_ref: float
    forbidden: list  # more cells never to enter
    range_margins: list = ()  # per teammate [cells]; empty: all 0


def in_range(pb: Problem, cell: int) -> bool:
    if pb.comm_constraint == 'none' or not pb.teammates or math.isinf(pb.comm_range):
        return True
    x, y = centre(cell, pb.width)
    margins = list(pb.range_margins) or [0.0] * len(pb.teammates)
    near = []
    for mate, margin in zip(pb.teammates, margins):
        mx, my = centre(mate, pb.width)
        limit = pb.comm_range * (1.0 + RANGE_RTOL)
        if cell != pb.s0 // 6:  # staying keeps R itself, a new cell keeps the margin inside it
            limit -= margin
        near.append(math.hypot(x - mx, y - my) <= limit)
    return all(near) if pb.comm_constraint == 'all' else any(near)


def gives_way(pb: Problem) -> bool:
    return not pb.region[pb.s0 // 6]


def may_enter(pb: Problem, state: int, use_region: bool, use_range: bool, moved=True) -> bool:
    """The constraints of one entered state, apart from fuel (``moved``: the plan has left the
    agent's cell before or with this state)."""
    if state == -1:
        return False
    cell = state // 6
    if cell in pb.teammates or cell in pb.forbidden:
        return False
    turning_to_leave = not moved and cell == pb.s0 // 6
    if use_region and not pb.region[cell] and not turning_to_leave:
        return False
    return not (use_range and not in_range(pb, cell))


def enumerate_plans(pb: Problem, use_region=True, use_range=True, use_fuel=True) -> list:
    """Every feasible sequence, in the order F < L < R with the first action first.

    Returns
    -------
    list of (actions, states, J, scale)
        ``scale`` is the sum of the stage terms' absolute values (the tie tolerance's unit).
    """
    found = []
    here = pb.s0 // 6
    # giving way, the plan is long enough to face any neighbour (3 turns) and move
    horizon = max(pb.horizon, 4) if gives_way(pb) else pb.horizon

    def recurse(state, k, fuel, visits, actions, states, value, scale):
        if k == horizon:
            found.append((tuple(actions), tuple(states), value, scale))
            return
        for a in (0, 1, 2):
            nxt = pb.succ[state][a]
            moved = any(s // 6 != here for s in states) or (nxt != -1 and nxt // 6 != here)
            if not may_enter(pb, nxt, use_region, use_range, moved):
                continue
            fuel_after = fuel - pb.costs[a]
            if use_fuel and pb.home is not None:
                if not pb.mu_f * pb.home[nxt] + pb.t_ref <= fuel_after:
                    continue
            cell = nxt // 6
            seen = visits.get(cell, 0)  # earlier visits of this cell on this plan
            z = pb.zeta[cell] * pb.mu**seen  # in-plan zeta before this visit's reduction
            weight = pb.lam ** (k + 1)  # the (k+1)-th action enters this state
            stage = weight * (-pb.w_e * z + pb.w_c * pb.gc[cell])
            size = weight * (pb.w_e * z + pb.w_c * abs(pb.gc[cell]))
            recurse(
                nxt,
                k + 1,
                fuel_after,
                {**visits, cell: seen + 1},
                actions + [a],
                states + [nxt],
                value + stage,
                scale + size,
            )

    recurse(pb.s0, 0, pb.fuel, {}, [], [], 0.0, 0.0)
    if use_region and gives_way(pb):  # the plan must leave the cell
        found = [p for p in found if first_move(pb, p[1]) < horizon]
    return found


def first_move(pb: Problem, states) -> int:
    """Index of the first state outside the agent's cell (``len(states)`` if none)."""
    here = pb.s0 // 6
    return next((k for k, s in enumerate(states) if s // 6 != here), len(states))


def earliest(pb: Problem, plans: list, pool: list) -> list:
    """Giving way: the plans that leave at the earliest action of any plan in ``pool``."""
    if not pool:
        return plans
    m = min(first_move(pb, p[1]) for p in pool)
    return [p for p in plans if first_move(pb, p[1]) == m]


def choose(plans: list):
    """The first plan (in enumeration order) within the tie tolerance of the best value."""
    best = min(p[2] for p in plans)
    tol = TIE_RTOL * max(p[3] for p in plans)
    for p in plans:
        if p[2] <= best + tol:
            return p
    raise AssertionError('unreachable')


def give_way_choice(pb: Problem):
    """REFUEL giving way: every way out (turns in the cell, then the move into the region,
    at most 4 actions), the earliest first, then the least cost to the exit plus ``home``."""
    here = pb.s0 // 6

    def outs(state, actions, cost, use_range):
        if len(actions) == 4:
            return
        for a in (0, 1, 2):
            nxt = pb.succ[state][a]
            if nxt == -1 or (nxt // 6) in pb.teammates or (nxt // 6) in pb.forbidden:
                continue
            if use_range and not in_range(pb, nxt // 6):
                continue
            if nxt // 6 == here:
                yield from outs(nxt, actions + [a], cost + pb.costs[a], use_range)
            elif pb.region[nxt // 6] and math.isfinite(pb.home[nxt]):
                yield (len(actions), cost + pb.costs[a] + pb.home[nxt], actions + [a], nxt)

    for use_range, reason in (
        (True, DecisionReason.REFUEL),
        (False, DecisionReason.REFUEL_RANGE_RELAXED),
    ):
        found = list(outs(pb.s0, [], 0.0, use_range))  # in the order F < L < R, first first
        if found:
            m = min(f[0] for f in found)
            found = [f for f in found if f[0] == m]
            best = min(f[1] for f in found)
            _, value, actions, _ = next(f for f in found if f[1] == best)
            a = actions[0]
            return dict(
                action=a,
                mode=HexMode.REFUEL,
                value=value,
                states=(pb.succ[pb.s0][a],),
                actions=(a,),
                n_feasible=len(found),
                reason=reason,
            )
    return None


def refuel_choice(pb: Problem) -> dict:
    if gives_way(pb):
        d = give_way_choice(pb)
        if d is not None:
            return d
    # the actions that bring the agent strictly closer to home compete alone when one of them
    # stays in the region
    allowed = []
    for a in (0, 1, 2):
        nxt = pb.succ[pb.s0][a]
        if may_enter(pb, nxt, False, False) and math.isfinite(pb.costs[a] + pb.home[nxt]):
            allowed.append(a)
    closer = [a for a in allowed if pb.home[pb.succ[pb.s0][a]] < pb.home[pb.s0]]
    if any(pb.region[pb.succ[pb.s0][a] // 6] for a in closer):
        allowed = closer
    rungs = (
        (True, True, DecisionReason.REFUEL),
        (True, False, DecisionReason.REFUEL_RANGE_RELAXED),
        (False, False, DecisionReason.REFUEL_REGION_RELAXED),
    )
    for use_region, use_range, reason in rungs[2:] if gives_way(pb) else rungs:
        candidates = []
        for a in allowed:
            nxt = pb.succ[pb.s0][a]
            if may_enter(pb, nxt, use_region, use_range):
                cost = pb.costs[a] + pb.home[nxt]
                if math.isfinite(cost):
                    candidates.append((cost, a, nxt))
        if candidates:
            best = min(c[0] for c in candidates)
            cost, a, nxt = next(c for c in candidates if c[0] == best)
            return dict(
                action=a,
                mode=HexMode.REFUEL,
                value=cost,
                states=(nxt,),
                actions=(a,),
                n_feasible=len(candidates),
                reason=reason,
            )
    return no_action(HexMode.REFUEL)


def no_action(mode) -> dict:
    return dict(
        action=NO_ACTION,
        mode=mode,
        value=math.inf,
        states=(),
        actions=(),
        n_feasible=0,
        reason=DecisionReason.BOXED_IN,
    )


def decide(pb: Problem) -> dict:
    """The planner's decision ladder, one rung at a time."""
    rungs = (
        (True, True, DecisionReason.DP),
        (True, False, DecisionReason.DP_RANGE_RELAXED),
        (False, False, DecisionReason.DP_REGION_RELAXED),
    )
    for use_region, use_range, reason in rungs:
        plans = enumerate_plans(pb, use_region, use_range, use_fuel=True)
        unfuelled = enumerate_plans(pb, use_region, use_range, use_fuel=False)
        if use_region and gives_way(pb):
            plans = earliest(pb, plans, unfuelled)
        if plans:
            actions, states, value, _ = choose(plans)
            return dict(
                action=actions[0],
                mode=HexMode.NORMAL,
                value=value,
                states=states,
                actions=actions,
                n_feasible=len(plans),
                reason=reason,
            )
        if pb.home is not None and unfuelled:
            return refuel_choice(pb)
    return no_action(HexMode.NORMAL)


def home_costs(succ, costs, base_cell: int) -> list:
    """Cost from every state to any heading of ``base_cell`` (Bellman-Ford; inf: unreachable)."""
    home = [math.inf] * len(succ)
    for h in range(6):
        home[6 * base_cell + h] = 0.0
    changed = True
    while changed:
        changed = False
        for s, row in enumerate(succ):
            for a, nxt in enumerate(row):
                if nxt != -1 and costs[a] + home[nxt] < home[s]:
                    home[s] = costs[a] + home[nxt]
                    changed = True
    return home


def cells_within(succ, s0: int, r: int) -> set:
    """Cells of the states reachable from ``s0`` in at most ``r`` actions (any heading)."""
    frontier, seen = {s0}, {s0}
    for _ in range(r):
        frontier = {n for s in frontier for n in succ[s] if n != -1} - seen
        seen |= frontier
    return {s // 6 for s in seen}
