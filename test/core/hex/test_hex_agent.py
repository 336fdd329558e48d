"""One chapter 5 agent (core/hex/agent.py, spec 2.4): sensing, fusing the team's shares, the
ageing (5-1) with late shares, sticky finds, the modes (NORMAL, REFUEL, REFUELLING), the
teammates' cells, the team's agreement on the partition, and the mission it accepts.

Expected values come from the rules, not from the code: posteriors from (2-1), uncertainty from
the closed form ``zeta0 mu^v eta^(t-v)``, neighbours from the cell-centre geometry of
``hex_oracle``, and the way home from the exact reverse Dijkstra (``fuel.home_costs``, checked
against its own oracle in test_hex_fuel.py)."""

import math

import numpy as np
import pytest
from core.hex import hex_oracle as O
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.hex import fuel as hex_fuel
from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.hex.graph import action_model
from coopsearch_agent.core.hex.grid import state
from coopsearch_agent.core.hex.types import (
    HexActionKind,
    HexMode,
    HexReading,
    HexShare,
    HexState,
)
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core.hex_world import HexWorld

F, L, R, STAY = HexActionKind.FORWARD, HexActionKind.LEFT, HexActionKind.RIGHT, HexActionKind.STAY
NORMAL, REFUEL, REFUELLING = HexMode.NORMAL, HexMode.REFUEL, HexMode.REFUELLING
GAMMA, EPS = 0.9, 0.1
FUEL = 150.0


def mission(width=8, height=6, agents=2, comms=None, seed=0, steps=200, **hexkw):
    raw = {
        'seed': seed,
        'steps': steps,
        'grid': {'width': width, 'height': height},
        'targets': {'count': 1, 'region_size': 1},
        'agents': {'count': agents},
        'sensor': {'footprint': 1, 'gamma': GAMMA, 'epsilon': EPS},
        'belief': {'scenario': 1},
        'comms': comms or {},
        'hex': {'enabled': True, 'fuel': FUEL, **hexkw},
    }
    return resolve(parse_mission(raw))


def cores(m):
    p = hex_params(m)
    return [HexAgentCore(p, i) for i in range(p.n_agents)]


def posterior(prior, outcomes):
    """(2-1), one reading at a time."""
    p = prior
    for o in outcomes:
        hit, miss = (GAMMA, EPS) if o else (1 - GAMMA, 1 - EPS)
        p = hit * p / (hit * p + miss * (1 - p))
    return p


def sense(
    core, step, cell, heading, outcome=0, fuel=FUEL, refuel_left=0, front_blocked=False, nb=None
):
    """Sense with the front cell from the geometry oracle (``nb``: its neighbour table)."""
    front = nb[(cell, heading)] if nb is not None else -1
    front = -1 if front is None else front
    a = core.agent
    return core.sense(
        HexState(a, step, cell, heading, fuel, refuel_left),
        HexReading(a, step, cell, outcome, front, front_blocked),
    )


def share(sender, step, cell, heading=0, readings=(), obstacles=(), mode=NORMAL, fuel=FUEL):
    return HexShare(sender, step, cell, heading, fuel, mode, tuple(readings), tuple(obstacles))


def replay_cells(width, height, cell, heading, plan, model='A'):
    """The cells a plan enters, by the oracle's geometry (None: off the grid)."""
    nb = O.neighbour_table(width, height)
    out = []
    for a in plan:
        _, turn, moves, _ = O.ACTIONS[model][a]
        heading = (heading + turn) % 6
        if moves:
            cell = nb[(cell, heading)]
        out.append(cell)
    return out


# ----------------------------------------------------------------------------- 1. sense


def test_sense_fuses_the_own_cell_and_shares_a_wall_in_front_once():
    core = cores(mission(agents=1))[0]
    nb = O.neighbour_table(8, 6)
    cell, heading = 19, 0
    front = nb[(cell, heading)]
    out = sense(core, 0, cell, heading, outcome=1, front_blocked=True, nb=nb)
    p = core.prob.probabilities()
    assert p[cell] == pytest.approx(posterior(0.5, [1]), rel=1e-12)
    assert_array_equal(np.delete(p, cell), 0.5)
    assert np.flatnonzero(core.blocked).tolist() == [front]
    assert out == share(0, 0, cell, heading, readings=[(cell, 1)], obstacles=[front])
    # the same wall seen again is not news; a miss brings the cell back to net 0
    out = sense(core, 1, cell, heading, outcome=0, front_blocked=True, nb=nb)
    assert out.obstacles == () and out.readings == ((cell, 0),)
    assert core.prob.probabilities()[cell] == pytest.approx(0.5, rel=1e-12)
    # a free cell in front and the grid's edge in front are not obstacles
    sense(core, 2, cell, 1, front_blocked=False, nb=nb)
    out = sense(core, 3, 0, 3, front_blocked=True, nb=nb)  # cell 0 facing west: off the grid
    assert out.obstacles == () and np.flatnonzero(core.blocked).tolist() == [front]


def test_sense_refuses_a_reading_of_another_cell_or_step():
    core = cores(mission(agents=1))[0]
    with pytest.raises(ValueError, match='does not match the state'):
        core.sense(HexState(0, 0, 5, 0, FUEL, 0), HexReading(0, 0, 6, 0, -1, False))
    with pytest.raises(ValueError, match='does not match the state'):
        core.sense(HexState(0, 1, 5, 0, FUEL, 0), HexReading(0, 0, 5, 0, -1, False))
    with pytest.raises(RuntimeError, match='before sense'):
        core.decide([])


# ----------------------------------------------------------------------------- 2. fuse


def test_decide_fuses_the_teammates_readings_and_obstacles_and_places_them():
    a0 = cores(mission(agents=3))[0]
    sense(a0, 0, 9, 0, outcome=1)
    inbox = [
        share(1, 0, 13, readings=[(13, 1)], obstacles=[30, 31]),
        share(2, 0, 41, readings=[(41, 0)], obstacles=[31]),
        share(0, 0, 20, readings=[(20, 1)], obstacles=[44]),  # its own echo: ignored
    ]
    d = a0.decide(inbox)
    p = a0.prob.probabilities()
    assert p[9] == pytest.approx(posterior(0.5, [1]), rel=1e-12)
    assert p[13] == pytest.approx(posterior(0.5, [1]), rel=1e-12)
    assert p[41] == pytest.approx(posterior(0.5, [0]), rel=1e-12)
    assert p[20] == 0.5 and not a0.blocked[44]
    assert np.flatnonzero(a0.blocked).tolist() == [30, 31] and d.known_obstacles == 2
    # the teammates are generators of the partition: each owns its own cell; walls are nobody's
    assert (d.region[9], d.region[13], d.region[41]) == (0, 1, 2)
    assert d.region[30] == d.region[31] == -1


# ----------------------------------------------------------------------------- 3. ageing


def test_ageing_reduces_a_cell_once_however_many_agents_stand_on_it():
    m = mission(agents=4)
    a0 = cores(m)[0]
    mu, eta = m.hex.mu, m.hex.eta
    sense(a0, 0, 9, 0)
    # teammates 1 and 2 report one cell, teammate 3 reports agent 0's own cell (stale views
    # can say so; the world never puts two agents in one cell)
    a0.decide([share(1, 0, 20), share(2, 0, 20), share(3, 0, 9)])
    want = np.full(48, eta)
    want[[9, 20]] = mu
    assert_allclose(a0.zeta, want, rtol=1e-15)


def _tracks(steps):
    """Agent 0 sweeps row 1 east and back; agent 1 walks row 4, then row 1 behind agent 0
    (cells agent 0 visited earlier); agent 2 paces two cells of row 3.  Never a shared cell."""
    a0 = [8 + (k % 14 if k % 14 < 7 else 13 - k % 14) for k in range(steps)]
    a1 = [32 + k % 8 if k < 10 else 8 + (k - 10) % 8 for k in range(steps)]
    a2 = [26 + k % 2 for k in range(steps)]
    for k in range(steps):
        assert len({a0[k], a1[k], a2[k]}) == 3, k
    return a0, a1, a2


@pytest.mark.parametrize('delay', [1, 2, 3])
def test_late_shares_correct_the_ageing_to_the_closed_form(delay):
    """Teammates' visits learned ``delay`` steps late end up counted exactly as if they had
    been heard on time: at every step the delayed agent's map is ``zeta0 mu^v eta^(t-v)``
    with ``v`` its own visits and the teammates' visits it has heard of; at the last step
    it equals an agent that heard the same shares on time."""
    steps = 24
    tracks = _tracks(steps)
    m_late = mission(width=8, height=6, agents=3, comms={'delay': delay})
    m_now = mission(width=8, height=6, agents=3)
    late, now = cores(m_late)[0], cores(m_now)[0]
    zeta0, mu, eta = m_late.hex.zeta0, m_late.hex.mu, m_late.hex.eta
    last_heard = steps - 1 - delay
    shares = {k: [share(i, k, tracks[i][k]) for i in (1, 2)] for k in range(steps)}
    differed = False
    for k in range(steps):
        for core in (late, now):
            sense(core, k, tracks[0][k], 0)
        late.decide(shares.get(k - delay, []))
        now.decide(shares[k] if k <= last_heard else [])
        visits = np.zeros(48, dtype=np.int64)
        for j in range(k + 1):
            cells = {tracks[0][j]} | ({tracks[1][j], tracks[2][j]} if j <= k - delay else set())
            visits[list(cells)] += 1
        assert_allclose(late.zeta, zeta0 * mu**visits * eta ** (k + 1 - visits), rtol=1e-12)
        differed |= not np.allclose(late.zeta, now.zeta, rtol=1e-9)
    assert differed  # the delay mattered on the way
    assert_allclose(late.zeta, now.zeta, rtol=1e-12)


def test_a_late_visit_already_counted_is_not_counted_again():
    m = mission(agents=3, comms={'delay': 1})
    a0 = cores(m)[0]
    mu, eta = m.hex.mu, m.hex.eta
    sense(a0, 0, 9, 0)
    a0.decide([])
    sense(a0, 1, 10, 0)
    # both teammates claim cell 20 at step 0 (late)
    a0.decide([share(1, 0, 20), share(2, 0, 20)])
    want = np.full(48, eta * eta)
    want[9] = mu * eta  # visited at step 0 by itself
    want[10] = eta * mu  # visited at step 1 by itself
    want[20] = mu * eta  # the late visit of step 0, once
    assert_allclose(a0.zeta, want, rtol=1e-15)
    sense(a0, 2, 11, 0)
    a0.decide([share(1, 1, 9), share(2, 1, 10)])  # 10 was its own at step 1: no change there
    want = want * eta
    want[11] = want[11] / eta * mu
    want[9] *= mu / eta
    assert_allclose(a0.zeta, want, rtol=1e-15)


# ----------------------------------------------------------------------------- 4. finds


def test_found_cells_are_sticky_and_reported_once():
    a0, _ = cores(mission(agents=2))
    sense(a0, 0, 9, 0, outcome=1)
    d = a0.decide([share(1, 0, 30, readings=[(30, 1)])])
    assert d.newly_found == () and d.found == ()  # net +1 is exactly 0.9: not above it (E47)
    sense(a0, 1, 9, 0, outcome=1)
    d = a0.decide([share(1, 1, 30, readings=[(30, 1)])])
    assert d.newly_found == (9, 30) and d.found == (9, 30)
    p_found = a0.prob.probabilities()[[9, 30]]
    assert np.all(p_found > 0.9)
    for k in (2, 3):  # contradicting readings of a found cell change nothing
        sense(a0, k, 9, 0, outcome=0)
        d = a0.decide([share(1, k, 30, readings=[(30, 0), (9, 1)])])
        assert d.newly_found == () and d.found == (9, 30)
    assert_array_equal(a0.prob.probabilities()[[9, 30]], p_found)


# ----------------------------------------------------------------------------- 5. modes


def test_refuelling_stays_then_goes_back_to_normal():
    a0 = cores(mission(agents=1))[0]
    for k, left in enumerate((3, 2, 1)):
        sense(a0, k, 0, 0, fuel=1.0, refuel_left=left)
        d = a0.decide([])
        assert (d.action.action, d.action.mode, d.plan) == (STAY, REFUELLING, (int(STAY),))
    sense(a0, 3, 0, 0, fuel=FUEL, refuel_left=0)
    d = a0.decide([])
    assert d.action.mode == NORMAL and d.action.action != STAY


def _fuel_run(structure, obstacles=()):
    """One agent on a 10 x 8 grid with 16 units of fuel, driven by the hex world."""
    m = mission(
        width=10,
        height=8,
        agents=1,
        steps=60,
        fuel=16.0,
        structure=structure,
        obstacles=[list(c) for c in obstacles],
        bases=[[1, 1]],
    )
    world = HexWorld(m)
    (core,) = cores(m)
    costs = action_model('A').cost
    log = []
    while not world.done:
        ((state, reading),) = world.observe()
        core.sense(state, reading)
        d = core.decide([])
        home = hex_fuel.home_costs(world.grid, core.blocked.copy(), core.base)
        log.append((state, d, home))
        world.apply([d.action])
    return m, world, costs, log


@pytest.mark.parametrize(
    'structure,obstacles',
    [
        pytest.param('open', (), id='open'),
        pytest.param('cells', ((3, 3), (4, 3), (4, 4), (3, 5), (2, 2)), id='walls'),
    ],
)
def test_refuel_starts_when_no_plan_is_fuel_feasible_and_follows_a_shortest_way_home(
    structure, obstacles
):
    m, world, costs, log = _fuel_run(structure, obstacles)
    mu_f, t_ref, horizon = m.hex.mu_f, m.hex.refuel_steps, m.planner.T
    modes = [d.action.mode for _, d, _ in log]
    entries = [k for k in range(1, len(log)) if modes[k] == REFUEL and modes[k - 1] == NORMAL]
    assert len(entries) >= 2, modes  # 60 steps on 16 units: several trips home
    for k in entries:
        state, _, home = log[k]
        s0 = state.cell * 6 + state.heading
        # NORMAL gave up: even turning in place for T steps (the cheapest plan) breaks the rule
        # mu_f d(s') + t_ref <= fuel after the action on some step
        for turn in (1, 2):
            s, left, ok = s0, state.fuel, True
            for _ in range(horizon):
                s = (s // 6) * 6 + (s % 6 + (1 if turn == 1 else -1)) % 6
                left -= 0.5
                ok &= mu_f * home[s] + t_ref <= left
            assert not ok
        # ... and from there every REFUEL action is one step of a shortest way home
        j, spent, base = k, 0.0, core_base(m)
        while log[j][0].cell != base:
            state, d, home = log[j]
            assert modes[j] == REFUEL
            nxt = log[j + 1][0]
            s, s2 = state.cell * 6 + state.heading, nxt.cell * 6 + nxt.heading
            assert costs[int(d.action.action)] + home[s2] == home[s], (j, d.reason)
            spent += costs[int(d.action.action)]
            j += 1
        if structure == 'open':  # nothing new to find on the way: the cost known at the start
            assert spent == log[k][2][s0]
        assert log[j][0].fuel >= 0
        if modes[j] == REFUEL:  # REFUEL began at the base: one STAY starts the refuelling
            assert log[j][1].action.action == STAY
            j += 1
        if j + t_ref >= len(log):
            continue  # the mission ends while it refuels
        # refuelling at the base: STAY for refuel_steps steps, then NORMAL with full fuel
        for i in range(t_ref):
            assert (log[j + i][1].action.action, modes[j + i]) == (STAY, REFUELLING)
            assert log[j + i][0].refuel_left == t_ref - i
        assert modes[j + t_ref] == NORMAL and log[j + t_ref][0].fuel == 16.0
    assert world.metrics().fuel_outs == 0


def core_base(m):
    ((col, row),) = m.hex.bases
    return row * m.grid.width + col


# ----------------------------------------------------------------------------- 6. teammates


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_an_agent_never_plans_into_a_teammates_current_cell(data):
    w, h = 7, 6
    n = data.draw(st.integers(2, 4), label='agents')
    m = mission(width=w, height=h, agents=n, vor_w_e=data.draw(st.sampled_from([0.0, 1.0])))
    core = cores(m)[0]
    cells = data.draw(
        st.lists(st.integers(0, w * h - 1), min_size=n, max_size=n, unique=True), label='cells'
    )
    headings = data.draw(st.lists(st.integers(0, 5), min_size=n, max_size=n), label='headings')
    modes = data.draw(st.lists(st.sampled_from([NORMAL, REFUEL]), min_size=n, max_size=n))
    nb = O.neighbour_table(w, h)
    # a teammate right in front, often: the most tempting cell to enter
    if data.draw(st.booleans()) and nb[(cells[0], headings[0])] not in (None, *cells):
        cells[1] = nb[(cells[0], headings[0])]
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1), label='seed'))
    core.zeta = rng.random(w * h) * 10.0  # uncertainty that pulls anywhere
    sense(core, 0, cells[0], headings[0], nb=nb)
    d = core.decide([share(i, 0, cells[i], headings[i], mode=modes[i]) for i in range(1, n)])
    if d.action.action == STAY:
        return
    entered = replay_cells(w, h, cells[0], headings[0], d.plan)
    assert not set(entered) & set(cells[1:]), (entered, cells)


def test_a_teammate_heard_late_where_the_agent_now_stands_is_left_out():
    """With a delay a teammate's share can place it in the cell the agent has moved into since
    (it moved out in the same step): the partition needs distinct cells, and the stale
    position is not a teammate's current cell."""
    a0 = cores(mission(agents=3, comms={'delay': 1}))[0]
    sense(a0, 0, 9, 0)
    a0.decide([])
    sense(a0, 1, 10, 0)
    d = a0.decide([share(1, 0, 10, heading=3), share(2, 0, 30)])
    assert d.region[10] == 0 and d.region[30] == 2
    assert 1 not in set(d.region.tolist())
    # a teammate heard later than another in the same cell is the one that is there
    sense(a0, 2, 11, 0)
    d = a0.decide([share(1, 1, 30), share(2, 1, 40)])  # 1 now in 30, where 2 was at step 0
    assert (d.region[30], d.region[40]) == (1, 2)


def _agreement_run(comms):
    """Per step: do the two agents' partitions agree, and does agent 0's hold both agents?"""
    m = mission(
        width=12,
        height=10,
        agents=2,
        steps=30,
        comms=comms,
        structure='scattered',
        vor_w_e=1.0,
        bases=[[0, 0], [11, 9]],
    )
    world = HexWorld(m)
    agents = cores(m)
    same, both = [], []
    while not world.done:
        sh = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
        steps = [a.decide(inbox) for a, inbox in zip(agents, world.route(sh))]
        same.append(np.array_equal(steps[0].region, steps[1].region))
        both.append({0, 1} <= set(steps[0].region.tolist()))
        world.apply([s.action for s in steps])
    assert world.metrics().uncertainty < world.metrics().uncertainty_all  # walls were there
    return same, both


def test_two_agents_that_hear_each_other_every_step_agree_on_the_partition():
    same, both = _agreement_run({})
    assert all(same) and all(both)
    # the comparison can fail: with shares two steps late their views part
    same, _ = _agreement_run({'delay': 2})
    assert not all(same)


# ----------------------------------------------------------------------------- 6b. giving way


def _way_cells(m, core, state, base):
    """A teammate's way home (cells), by the oracle's shortest path on the core's map."""
    hexmap = O.Hex(m.grid.width, m.grid.height, core.blocked)
    return [s // 6 for s in O.home_path(hexmap, 'A', state, base)]


def _exit_turns(nb, cell, heading, keep_off):
    """Fewest 60-degree turns before a move from ``cell`` into a neighbour not in ``keep_off``."""
    turns = []
    for h in range(6):
        c = nb[(cell, h)]
        if c is not None and c not in keep_off:
            turns.append(min((h - heading) % 6, (heading - h) % 6))
    return min(turns)


@pytest.mark.parametrize('heading', range(6))
def test_a_normal_agent_on_a_refuelling_teammates_way_leaves_it_at_once(heading):
    """Agent 0 stands on teammate 1's way home with all the uncertainty in its own cell, so
    the DP alone would turn on the spot.  Giving way, it turns only as often as it must to
    face a cell off the way, moves there, and stays off the way."""
    # placed agents have no trail home: the ways over the known map ('exact')
    m = mission(width=8, height=6, agents=2, bases=[[0, 5], [3, 0]], fuel_estimate='exact')
    a0, _ = cores(m)
    nb = O.neighbour_table(8, 6)
    mate, base = 4 * 8 + 3, 3  # teammate 1 at (3, 4), base (3, 0): its way goes up column 3
    way = _way_cells(m, a0, mate * 6 + 2, base)
    here = way[len(way) // 2]
    assert here not in (mate, base)
    zeta = np.zeros(48)
    zeta[here] = 1000.0  # staying is worth everything

    def decide(mode):
        a0.zeta = zeta.copy()
        sense(a0, 0, here, heading, nb=nb)
        return a0.decide([share(1, 0, mate, heading=2, mode=mode)])

    stay = decide(NORMAL)  # a normal teammate: the agent keeps turning in its cell
    assert set(replay_cells(8, 6, here, heading, stay.plan)) == {here}
    d = decide(REFUEL)
    cells = replay_cells(8, 6, here, heading, d.plan)
    m_exit = _exit_turns(nb, here, heading, set(way) | {mate})
    assert cells[:m_exit] == [here] * m_exit  # the turns it needs, no more
    assert cells[m_exit] != here and not set(cells[m_exit:]) & set(way), (cells, way)
    assert d.action.mode == NORMAL and d.reason == 'dp'


def _placed_world(m, cells, headings, fuel):
    """The mission's world with the agents moved to hand-picked cells, headings and fuel."""
    world = HexWorld(m)
    world.cell[:] = cells
    world.heading[:] = headings
    world.fuel[:] = fuel
    return world


def _run_world(world, agents, steps):
    """Run the lockstep loop; per step every agent's (cell, mode)."""
    log = []
    for _ in range(steps):
        sh = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
        decided = [a.decide(inbox) for a, inbox in zip(agents, world.route(sh))]
        log.append([(int(world.cell[i]), d.action.mode) for i, d in enumerate(decided)])
        world.apply([d.action for d in decided])
    return log


@pytest.mark.parametrize('ties', ['lowest_id', 'highest_id'])
def test_two_refuelling_agents_on_each_others_base_both_get_home(ties):
    """Adjacent bases, each agent on the other's, both out of fuel for any plan (REFUEL at
    once): each way home is the other's cell and the world refuses swaps, so without giving
    way both turn until the fuel is gone.  The lower-ranked one steps aside."""
    m = mission(
        width=8,
        height=6,
        agents=2,
        steps=30,
        bases=[[2, 0], [3, 0]],
        ties=ties,
        fuel_estimate='exact',  # placed agents: no trail home
    )
    agents = cores(m)
    world = _placed_world(m, [3, 2], [3, 0], 6.5)  # facing each other; 6.5: no plan is feasible
    log = _run_world(world, agents, 30)
    assert [mode for _, mode in log[0]] == [REFUEL, REFUEL]
    for i, base in enumerate((2, 3)):
        home = [k for k, row in enumerate(log) if row[i] == (base, REFUELLING)]
        assert home, [row[i] for row in log]  # it got home and refuelled
    last = world.metrics()
    assert (last.fuel_outs, last.collision, last.refused) == (0, 0, 0)
    # the higher-ranked agent got home first; the other stepped off the row of bases
    first = 0 if ties == 'lowest_id' else 1
    arrive = [next(k for k, row in enumerate(log) if row[i][0] == (2, 3)[i]) for i in (0, 1)]
    assert arrive[first] < arrive[1 - first]
    assert any(row[1 - first][0] >= 8 for row in log[: arrive[1 - first]])


def test_a_refuelling_agent_boxed_in_by_normal_agents_gets_home():
    """Agent 2 (REFUEL) two cells from its base; normal agents stand on the middle cell of its
    way and on the base itself, each with all its uncertainty in its own cell (so the DP alone
    keeps them there), and a third beside it.  They give way; it gets home."""
    bases = [[0, 5], [7, 5], [2, 0], [7, 0]]
    # placed agents have no trail home: the ways over the known map ('exact')
    m = mission(width=8, height=6, agents=4, steps=25, bases=bases, fuel_estimate='exact')
    agents = cores(m)
    start = 2 * 8 + 2  # (2, 2)
    way = _way_cells(m, agents[2], start * 6 + 2, 2)
    middle = [c for c in way if c not in (start, 2)]
    nb = O.neighbour_table(8, 6)
    beside = next(nb[(start, h)] for h in range(6) if nb[(start, h)] not in (None, *way))
    cells = [middle[0], 2, start, beside]
    for a, c in zip(agents, cells):
        z = np.zeros(48)
        z[c] = 1000.0
        a.zeta = z
    world = _placed_world(m, cells, [0, 0, 2, 0], [FUEL, FUEL, 9.0, FUEL])
    log = _run_world(world, agents, 25)
    assert log[0][2][1] == REFUEL
    assert any(row[2] == (2, REFUELLING) for row in log), [row[2] for row in log]
    last = world.metrics()
    assert (last.fuel_outs, last.collision, last.refused) == (0, 0, 0)


# ----------------------------------------------------------------------------- 6b. visited


UNSEEN_W, UNSEEN_H, UNSEEN_BASE = 9, 7, 4  # base (4, 0)
UNSEEN_WALL = [[c, 2] for c in range(8)]  # row 2 walled but for its last cell
UNSEEN_START = 4 * 9 + 4  # (4, 4): straight home is 4 moves, but through the wall


def _unseen_wall_run(fuel_estimate, fuel, refuel):
    """One agent below a wall it has never faced; it got there by the true shortest way (its
    trail, the oracle's), through the wall's gap.  ``refuel``: already on its way home."""
    m = mission(
        width=UNSEEN_W,
        height=UNSEEN_H,
        agents=1,
        steps=60,
        structure='cells',
        obstacles=UNSEEN_WALL,
        bases=[[UNSEEN_BASE, 0]],
        fuel_estimate=fuel_estimate,
    )
    (core,) = cores(m)
    true = np.zeros(UNSEEN_W * UNSEEN_H, dtype=bool)
    true[[r * UNSEEN_W + c for c, r in UNSEEN_WALL]] = True
    s0 = state(UNSEEN_START, 1)
    trail = O.home_path(O.Hex(UNSEEN_W, UNSEEN_H, true), 'A', s0, UNSEEN_BASE)
    core.visited[[s // 6 for s in trail]] = True
    if refuel:
        core.mode = REFUEL
    world = _placed_world(m, [UNSEEN_START], [1], fuel)
    log = _run_world(world, [core], 40)
    return world.metrics().fuel_outs, [row[0] for row in log]


@pytest.mark.parametrize('refuel', [True, False], ids=['on-the-way', 'fuel-rule'])
def test_a_wall_never_seen_strands_the_exact_estimate_not_the_visited_one(refuel):
    """d~ on the known map (no wall seen) is 5.5 against 12 on the true map; over the visited
    cells it is the trail's 12.  With fuel for the trail (``refuel``: just above 12, already
    going home; else the fuel rule's 1.2 x 12 + 5 and a little to explore), the visited way home
    gets the agent to its base; the exact one runs into the wall, learns it one cell at a time
    and runs out of fuel."""
    true = np.zeros(UNSEEN_W * UNSEEN_H, dtype=bool)
    true[[r * UNSEEN_W + c for c, r in UNSEEN_WALL]] = True
    s0 = state(UNSEEN_START, 1)
    on_true = O.home_costs(O.Hex(UNSEEN_W, UNSEEN_H, true), 'A', UNSEEN_BASE)[s0]
    on_known = O.home_costs(O.Hex(UNSEEN_W, UNSEEN_H, np.zeros_like(true)), 'A', UNSEEN_BASE)[s0]
    assert (on_known, on_true) == (5.5, 12.0)
    fuel = on_true + 1.0 if refuel else 1.2 * on_true + 5.0 + 4.0
    outs, visited_log = _unseen_wall_run('visited', fuel, refuel)
    assert outs == 0 and (UNSEEN_BASE, REFUELLING) in visited_log, visited_log
    outs, exact_log = _unseen_wall_run('exact', fuel, refuel)
    assert outs > 0 and all(cell != UNSEEN_BASE for cell, _ in exact_log), exact_log


def test_the_visited_cells_are_the_bases_the_trail_and_the_teammates_cells():
    m = mission(
        width=8, height=6, agents=3, bases=[[0, 0], [7, 0], [0, 5]], fuel_estimate='visited'
    )
    a0, _, _ = cores(m)
    assert np.flatnonzero(a0.visited).tolist() == [0, 7, 40]
    sense(a0, 0, 0, 0)
    a0.decide([share(1, 0, 15), share(2, 0, 40)])
    sense(a0, 1, 1, 0)
    a0.decide([share(1, 1, 22)])
    assert np.flatnonzero(a0.visited).tolist() == [0, 1, 7, 15, 22, 40]


def test_with_visited_an_agent_at_its_base_has_d_zero_and_its_way_home_is_its_trail():
    """At the base every heading costs 0; one cell out over its own trail, the way back is the
    trail (the cost of a wall-free row), and a free cell off the trail has no cost at all."""
    m = mission(width=8, height=6, agents=1, bases=[[0, 0]], fuel_estimate='visited')
    (a0,) = cores(m)
    sense(a0, 0, 0, 0)
    a0.decide([])
    assert np.all(a0._home[0:6] == 0.0)
    sense(a0, 1, 1, 0)  # heading 0 east along row 0, so heading 3 faces the base
    a0.decide([])
    assert a0._home[state(1, 3)] == 1.0 and a0._home[state(1, 0)] == 2.5
    assert np.all(np.isinf(a0._home[state(2, 0) : state(2, 5) + 1]))


# ----------------------------------------------------------------------------- 7. parameters


def test_hex_params_reads_the_mission():
    m = mission(width=9, height=7, agents=3, comms={'delay': 2}, bases=[[0, 0], [4, 3], [8, 6]])
    p = hex_params(m)
    assert (p.grid.width, p.grid.height, p.n_agents) == (9, 7, 3)
    assert p.bases == (0, 3 * 9 + 4, 6 * 9 + 8) and p.visit_memory == 3
    assert (p.gamma, p.epsilon, p.fuel, p.horizon) == (GAMMA, EPS, FUEL, m.planner.T)


def test_hex_params_refuses_an_unresolved_or_non_hex_mission():
    with pytest.raises(ValueError, match='hex.enabled is false'):
        hex_params(
            resolve(
                parse_mission(
                    {
                        'grid': {'width': 16, 'height': 16},
                        'targets': {'count': 1, 'region_size': 4},
                    }
                )
            )
        )
    raw = parse_mission(
        {
            'grid': {'width': 8, 'height': 6},
            'targets': {'count': 1, 'region_size': 1},
            'agents': {'count': 2},
            'sensor': {'footprint': 1},
            'belief': {'scenario': 1},
            'hex': {'enabled': True},
        }
    )
    with pytest.raises(ValueError, match='resolve the mission first'):
        hex_params(raw)
    assert hex_params(resolve(raw)).bases == (0, 1)


@pytest.mark.parametrize(
    'constraint, ties, later',
    [
        pytest.param('all', 'lowest_id', max, id='all-lowest_id'),
        pytest.param('all', 'highest_id', min, id='all-highest_id'),
        pytest.param('all_printed', 'lowest_id', None, id='all_printed'),
        pytest.param('any', 'lowest_id', None, id='any'),
    ],
)
def test_of_each_pair_the_agent_later_in_tie_order_keeps_the_range_margin(constraint, ties, later):
    """'all': of every pair exactly one agent keeps one move (a centre spacing) inside R
    towards the other, the one the tie rule ranks later (the one-margin-per-pair rule of the
    planner's "Range margins"); the printed rule and the relay keep none."""
    m = mission(width=9, height=7, agents=4, comm_range=5.0, comm_constraint=constraint, ties=ties)
    team = cores(m)
    for a in team:
        mates = [j for j in range(4) if j != a.agent]
        got = dict(zip(mates, a.range_margins(mates)))
        for j in mates:
            want = 0.0 if later is None else (1.0 if later(a.agent, j) == a.agent else 0.0)
            assert got[j] == want, (a.agent, j)
    if later is not None:  # exactly one side of each pair
        for i in range(4):
            for j in range(i + 1, 4):
                assert team[i].range_margins([j])[0] + team[j].range_margins([i])[0] == 1.0


def test_the_mission_names_the_range_rules():
    with pytest.raises(ValueError, match=r"hex.comm_constraint: must be one of \['none', 'all', "
                       r"'all_printed', 'any'\], got 'printed'"):  # fmt: skip
        mission(comm_range=5.0, comm_constraint='printed')
    assert hex_params(mission(comm_range=5.0, comm_constraint='all_printed')).comm_constraint == (
        'all_printed'
    )


@pytest.mark.parametrize('agent', [-1, 2, 5])
def test_the_agent_index_must_be_in_the_team(agent):
    with pytest.raises(ValueError, match=r'agent must be in \[0, 1\]'):
        HexAgentCore(hex_params(mission(agents=2)), agent)


def test_the_kind_of_every_decision_is_an_action():
    """A short team run: every decision names this step and a valid action and mode."""
    m = mission(width=8, height=6, agents=3, steps=25, fuel=14.0)
    world, agents = HexWorld(m), cores(m)
    while not world.done:
        k = world.step
        sh = [a.sense(s, r) for a, (s, r) in zip(agents, world.observe())]
        steps = [a.decide(inbox) for a, inbox in zip(agents, world.route(sh))]
        for i, d in enumerate(steps):
            assert (d.action.agent, d.action.step) == (i, k)
            assert d.plan[0] == int(d.action.action)
            assert math.isfinite(d.value) and d.total_uncertainty == pytest.approx(
                float(agents[i].zeta.sum()), rel=1e-12
            )
        world.apply([d.action for d in steps])
    assert world.metrics().refused == 0
