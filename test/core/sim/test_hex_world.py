"""The chapter 5 world (coopsearch_sim.core.hex_world): targets, sensing, actions, fuel, refuel
countdown, collisions, the radio, the reference uncertainty (5-1), metrics and scoring.

Oracles are written here from the spec's rules: a neighbour is the cell whose centre lies one
spacing along the heading (60 h degrees counter-clockwise from east; odd rows shifted half a
cell east, rows sqrt(3)/2 apart), costs are the spec's (model A: F 1, L/R 0.5; model B: F 1,
LF/RF 1.5), and the collision rule is re-implemented on Python sets."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.hex.types import HexAction, HexActionKind, HexMode, HexShare
from coopsearch_agent.core.mission.schema import MissionError, parse_mission
from coopsearch_sim.core.hex_world import HexReason, HexWorld

F, L, R, STAY = HexActionKind.FORWARD, HexActionKind.LEFT, HexActionKind.RIGHT, HexActionKind.STAY
NORMAL, REFUEL = HexMode.NORMAL, HexMode.REFUEL
COSTS = {'A': {F: 1.0, L: 0.5, R: 0.5, STAY: 0.0}, 'B': {F: 1.0, L: 1.5, R: 1.5, STAY: 0.0}}
TURN = {F: 0, L: 1, R: -1}
#: "Within range" as the planner has it: a pair exactly R apart is in range, whatever the
#: rounding of its centres' distance (cells 20 and 30 of a 10-wide grid are 1 apart and their
#: float distance is above 1).
WITHIN = 1.0 + 1e-12

# ---- oracles and helpers ----------------------------------------------------------------------


def centre(width, cell):
    col, row = cell % width, cell // width
    return col + 0.5 * (row % 2), row * math.sqrt(3) / 2


def oracle_front(width, height, cell, heading):
    """The cell one centre spacing along ``heading``, -1 off the grid."""
    x, y = centre(width, cell)
    a = math.radians(60 * heading)
    tx, ty = x + math.cos(a), y + math.sin(a)
    for c in range(width * height):
        if math.dist(centre(width, c), (tx, ty)) < 1e-9:
            return c
    return -1


def mission(width=8, height=6, agents=3, seed=0, targets=None, **sections):
    raw = {
        'seed': seed,
        'steps': 10000,
        'grid': {'width': width, 'height': height},
        'targets': {'count': 2, 'region_size': 1, **(targets or {})},
        'agents': {'count': agents},
        'sensor': {'footprint': 1, 'gamma': 0.9, 'epsilon': 0.1},
        'belief': {'scenario': 1},
        'hex': {'enabled': True},
    }
    for key, value in sections.items():
        raw[key] = {**raw.get(key, {}), **value} if isinstance(value, dict) else value
    return parse_mission(raw)


def act(world, kinds, modes=None):
    """This step's actions: ``kinds[i]`` (None: nothing sent) in ``modes[i]`` (NORMAL)."""
    modes = modes or [NORMAL] * world.n_agents
    return [
        None if k is None else HexAction(i, world.step, k, modes[i]) for i, k in enumerate(kinds)
    ]


def turn_to(world, headings):
    """Rotate (L) every agent to ``headings[i]`` (None: leave it), others sending nothing."""
    for _ in range(6):
        kinds = [None if h is None or world.heading[i] == h else L for i, h in enumerate(headings)]
        if all(k is None for k in kinds):
            return
        world.apply(act(world, kinds))
    raise AssertionError('not turned')


def cells_of(width, *col_rows):
    return [[c, r] for c, r in col_rows], [r * width + c for c, r in col_rows]


# ---- truth ------------------------------------------------------------------------------------


def test_agents_start_at_their_bases_facing_the_grid_centre_with_full_fuel():
    m = mission(8, 6, hex={'fuel': 42.0})
    w = HexWorld(m)
    assert w.cell.tolist() == [0, 1, 2]  # the default bases (resolve)
    assert w.fuel.tolist() == [42.0] * 3
    mid = np.mean([centre(8, c) for c in range(48)], axis=0)
    for i in range(3):
        x, y = centre(8, int(w.cell[i]))
        to_centre = math.degrees(math.atan2(mid[1] - y, mid[0] - x))
        gap = abs((to_centre - 60 * int(w.heading[i]) + 180) % 360 - 180)
        assert gap <= 30 + 1e-9


def test_targets_are_distinct_free_non_base_cells_and_given_positions_are_kept():
    obstacles, blocked = cells_of(8, (4, 3), (5, 3))
    for seed in range(30):
        w = HexWorld(
            mission(
                seed=seed,
                targets={'count': 4, 'region_size': 1},
                hex={'structure': 'cells', 'obstacles': obstacles},
            )
        )
        t = w.targets.tolist()
        assert len(set(t)) == 4
        assert not set(t) & (set(blocked) | {0, 1, 2})
    given_cells, flat = cells_of(8, (7, 5), (3, 1))
    w = HexWorld(mission(targets={'count': 2, 'positions': given_cells}))
    assert sorted(w.targets.tolist()) == sorted(flat)


def test_random_targets_are_uniform_over_the_free_non_base_cells():
    """4 x 3 grid, bases 0..2: 9 candidate cells, 2 targets, each cell hit w.p. 2/9."""
    runs, hits = 450, np.zeros(12)
    for seed in range(runs):
        w = HexWorld(mission(4, 3, seed=seed, targets={'count': 2, 'region_size': 1}))
        hits[w.targets] += 1
    assert hits[:3].sum() == 0
    p = 2 / 9
    assert np.all(np.abs(hits[3:] - runs * p) < 5 * math.sqrt(runs * p * (1 - p)))


@pytest.mark.parametrize(
    'm, match',
    [
        pytest.param(
            dict(
                targets={'count': 1, 'positions': [[4, 3]]},
                hex={'structure': 'cells', 'obstacles': [[4, 3]]},
            ),
            r"targets.positions\[0\]: cell \[4, 3\] is an obstacle of hex.structure = 'cells'",
            id='target-on-obstacle',
        ),
        pytest.param(
            dict(width=3, height=2, targets={'count': 4, 'region_size': 1}),
            r'targets.count: must be in \[0, 3\] \(the free non-base cells\), got 4',
            id='too-many-targets',
        ),
    ],
)
def test_refused_truth_names_the_key(m, match):
    with pytest.raises(MissionError, match=match):
        HexWorld(mission(**m))


def test_a_search_mission_or_a_bad_rng_is_refused():
    with pytest.raises(ValueError, match='hex.enabled = true'):
        HexWorld(parse_mission({}))
    with pytest.raises(ValueError, match='rng must be a numpy.random.Generator'):
        HexWorld(mission(), rng=3)


# ---- sensing ----------------------------------------------------------------------------------


def test_sensor_rates_are_gamma_at_a_target_and_epsilon_elsewhere():
    """Agent 0 sits on a target (its base), agents 1 and 2 on empty cells; all rotate."""
    steps = 3000
    m = mission(seed=5, targets={'count': 1, 'positions': [[0, 0]]}, hex={'fuel': 1e6})
    w = HexWorld(m)
    got = np.zeros((steps, 3), dtype=int)
    for k in range(steps):
        obs = w.observe()
        got[k] = [r.outcome for _, r in obs]
        assert [r.cell for _, r in obs] == [0, 1, 2]
        w.apply(act(w, [L, L, L]))
    # binomial 4-sigma bounds: 3000 looks at the target, 6000 at empty cells
    assert abs(got[:, 0].mean() - 0.9) < 4 * math.sqrt(0.09 / steps)
    assert abs(got[:, 1:].mean() - 0.1) < 4 * math.sqrt(0.09 / (2 * steps))
    # one uniform draw per agent per step, agents in id order, on the [seed, 3] stream
    u = np.random.default_rng([5, 3]).random((steps, 3))
    np.testing.assert_array_equal(got, u < np.array([0.9, 0.1, 0.1]))


def test_readings_are_drawn_once_per_step_observed_or_not():
    a, b = HexWorld(mission(seed=2)), HexWorld(mission(seed=2))
    for k in range(20):
        first = a.observe()
        assert a.observe() == first  # a second look at the same step draws nothing
        if k % 2 == 0:
            assert b.observe() == first
        a.apply(act(a, [L, R, L]))
        b.apply(act(b, [L, R, L]))


def test_front_cell_and_obstacle_flag():
    obstacles, (blocked,) = cells_of(8, (0, 1))
    w = HexWorld(mission(hex={'structure': 'cells', 'obstacles': obstacles}))
    for h0 in range(6):
        turn_to(w, [h0, (h0 + 2) % 6, (h0 + 4) % 6])
        for st_, r in w.observe():
            want = oracle_front(8, 6, st_.cell, st_.heading)
            assert r.front_cell == want
            assert r.front_blocked == (want == -1 or want == blocked)


def test_the_obstacle_in_front_is_flagged():
    """From base (0, 0) facing north-east the cell in front is (0, 1)."""
    w = HexWorld(mission(hex={'structure': 'cells', 'obstacles': [[0, 1]]}))
    turn_to(w, [1, None, None])
    st0, r0 = w.observe()[0]
    assert st0.heading == 1 and (r0.front_cell, r0.front_blocked) == (8, True)


# ---- actions: one agent against a state-machine oracle ----------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    model=st.sampled_from(['A', 'B']),
    fuel=st.sampled_from([3.0, 6.0, 7.25, 20.0]),
    kinds=st.lists(st.sampled_from([F, F, L, R, STAY]), min_size=1, max_size=40),
)
def test_one_agent_moves_rotates_and_pays_exactly(model, fuel, kinds):
    obstacles, blocked = cells_of(6, (2, 2), (3, 3))
    w = HexWorld(
        mission(
            6,
            5,
            1,
            targets={'count': 1, 'region_size': 1},
            hex={
                'action_model': model,
                'fuel_estimate': 'exact',  # the default 'visited' needs model A
                'fuel': fuel,
                'structure': 'cells',
                'obstacles': obstacles,
                'refuelling': False,
            },
        )
    )
    cell, heading, left = int(w.cell[0]), int(w.heading[0]), fuel
    for kind in kinds:
        (out,) = w.apply(act(w, [kind]))
        if kind is STAY:
            want = HexReason.STAY_NOT_ALLOWED
        else:
            h2 = (heading + TURN[kind]) % 6
            moves = kind is F or model == 'B'
            c2 = oracle_front(6, 5, cell, h2) if moves else cell
            if c2 == -1:
                want = HexReason.OFF_GRID
            elif c2 in blocked:
                want = HexReason.OBSTACLE
            elif COSTS[model][kind] > left:
                want = HexReason.NO_FUEL
            else:
                want = HexReason.ACCEPTED
                cell, heading, left = c2, h2, left - COSTS[model][kind]
        assert out.reason is want
        assert (out.cell, out.heading, out.fuel) == (cell, heading, left)
        assert w.fuel[0] >= 0.0
    assert w.metrics().min_fuel == left


def test_fuel_out_is_refused_and_counted_and_fuel_stays_non_negative():
    w = HexWorld(mission(hex={'fuel': 1.25, 'refuelling': False}))
    outs = [w.apply(act(w, [L, None, None]))[0] for _ in range(3)]
    assert [o.reason for o in outs] == [HexReason.ACCEPTED] * 2 + [HexReason.NO_FUEL]
    assert [o.fuel for o in outs] == [0.75, 0.25, 0.25]
    assert w.metrics().fuel_outs == 1 and w.metrics().min_fuel == 0.25


def test_fuel_is_exact_in_model_a_and_b():
    for model, want in (('A', 150 - 1 - 0.5 - 0.5), ('B', 150 - 1 - 1.5 - 1.5)):
        w = HexWorld(mission(10, 10, 1, hex={'action_model': model, 'fuel_estimate': 'exact'}))
        for kind in (F, L, R):
            (out,) = w.apply(act(w, [kind]))
            assert out.accepted
        assert w.fuel[0] == want


# ---- collisions -------------------------------------------------------------------------------


def collision_world(*col_rows):
    bases, _ = cells_of(8, *col_rows)
    return HexWorld(mission(8, 6, len(bases), hex={'bases': bases, 'fuel': 100.0}))


@pytest.mark.parametrize(
    'bases, headings, kinds, refused, cells',
    [
        pytest.param([(2, 2), (4, 2)], [0, 3], [F, F], {0, 1}, [(2, 2), (4, 2)], id='same-cell'),
        pytest.param([(2, 2), (3, 2)], [0, 3], [F, L], {0}, [(2, 2), (3, 2)], id='occupied'),
        pytest.param([(2, 2), (3, 2)], [0, 3], [F, F], {0, 1}, [(2, 2), (3, 2)], id='swap'),
        pytest.param(
            [(1, 2), (2, 2), (3, 2)],
            [0, 0, 0],
            [F, F, None],
            {0, 1},
            [(1, 2), (2, 2), (3, 2)],
            id='chain',
        ),
        pytest.param([(1, 2), (2, 2)], [0, 0], [F, F], set(), [(2, 2), (3, 2)], id='follow'),
        pytest.param(
            [(2, 2), (3, 2), (2, 3)],
            [0, 2, 4],
            [F, F, F],
            set(),
            [(3, 2), (2, 3), (2, 2)],
            id='three-cycle',
        ),
    ],
)
def test_collisions(bases, headings, kinds, refused, cells):
    w = collision_world(*bases)
    turn_to(w, headings)
    before = w.metrics().collision
    fuel = w.fuel.copy()
    out = w.apply(act(w, kinds))
    assert {o.agent for o in out if o.reason is HexReason.COLLISION} == refused
    assert [(int(c) % 8, int(c) // 8) for c in w.cell] == cells
    assert w.metrics().collision - before == len(refused)
    for i in refused:  # a refused move changes nothing, not even the fuel
        assert w.fuel[i] == fuel[i] and w.heading[i] == headings[i]


def oracle_refused(start, want):
    """The documented rule on sets: refuse every mover sharing its cell after the moves or
    swapping with another mover; refused agents stay; repeat until nothing changes."""
    final = dict(start)
    moving = {i for i, t in want.items() if t is not None}
    for i in moving:
        final[i] = want[i]
    refused = set()
    while True:
        new = set()
        for i in moving - refused:
            shared = any(j != i and final[j] == final[i] for j in final)
            swap = any(
                j != i and want[j] == start[i] and want[i] == start[j] for j in moving - refused
            )
            if shared or swap:
                new.add(i)
        if not new:
            return refused
        refused |= new
        for i in new:
            final[i] = start[i]


@settings(max_examples=40, deadline=None)
@given(
    plan=st.lists(
        st.lists(st.sampled_from([F, F, F, L, R, None]), min_size=5, max_size=5),
        min_size=1,
        max_size=15,
    )
)
def test_collision_rule_matches_the_set_oracle_and_keeps_cells_distinct(plan):
    w = collision_world((1, 1), (2, 1), (3, 1), (2, 2), (3, 2))
    for kinds in plan:
        start = {i: int(c) for i, c in enumerate(w.cell)}
        want = {
            i: (
                oracle_front(8, 6, start[i], int(w.heading[i]))
                if k is F and oracle_front(8, 6, start[i], int(w.heading[i])) != -1
                else None
            )
            for i, k in enumerate(kinds)
        }
        out = w.apply(act(w, kinds))
        assert {o.agent for o in out if o.reason is HexReason.COLLISION} == oracle_refused(
            start, want
        )
        assert len(set(w.cell.tolist())) == 5
        for o in out:
            if o.reason is HexReason.ACCEPTED and want[o.agent] is not None:
                assert o.cell == want[o.agent]
            elif want[o.agent] is not None:
                assert o.cell == start[o.agent]


# ---- refuelling -------------------------------------------------------------------------------


def test_refuel_countdown_only_stay_then_fuel_restored():
    w = HexWorld(mission(hex={'fuel': 10.0, 'refuel_steps': 3}))
    # agent 0 leaves its base (0, 0) north-east to (0, 1), turns to face south-west, comes back
    turn_to(w, [1, None, None])
    start = float(w.fuel[0])
    w.apply(act(w, [F, None, None]))
    for _ in range(3):
        w.apply(act(w, [L, None, None]))
    assert (int(w.cell[0]), int(w.heading[0])) == (8, 4)
    (out, *_) = w.apply(act(w, [F, None, None], [REFUEL, NORMAL, NORMAL]))
    assert out.accepted and out.cell == 0 and out.refuel_left == 3
    assert w.fuel[0] == start - 1 - 1.5 - 1
    low = float(w.fuel[0])
    assert w.metrics().refuel_entries == 1
    for k in range(3):
        (out, *_) = w.apply(act(w, [F, None, None], [REFUEL, NORMAL, NORMAL]))
        assert out.reason is HexReason.REFUELLING and out.cell == 0  # only STAY
        assert out.refuel_left == 2 - k
        assert out.fuel == (10.0 if k == 2 else low)
    m = w.metrics()
    assert (m.refuels, m.refuel_entries, m.refuel_left[0]) == (1, 1, 0)
    (out, *_) = w.apply(act(w, [STAY, None, None]))
    assert out.reason is HexReason.STAY_NOT_ALLOWED  # refuelled: STAY is over


def test_stay_at_the_base_in_refuel_mode_starts_refuelling_and_stay_is_accepted_then():
    w = HexWorld(mission(hex={'fuel': 10.0, 'refuel_steps': 2}))
    w.apply(act(w, [L, None, None]))
    (out, *_) = w.apply(act(w, [STAY, None, None], [REFUEL, NORMAL, NORMAL]))
    assert out.accepted and out.refuel_left == 2
    outs = [w.apply(act(w, [STAY, None, None]))[0] for _ in range(2)]
    assert [o.reason for o in outs] == [HexReason.ACCEPTED] * 2
    assert outs[-1].fuel == 10.0 and outs[-1].refuel_left == 0


def test_no_refuel_without_refuelling_or_away_from_the_base():
    w = HexWorld(mission(hex={'fuel': 10.0, 'refuelling': False}))
    (out, *_) = w.apply(act(w, [L, None, None], [REFUEL, NORMAL, NORMAL]))
    assert out.refuel_left == 0
    (out, *_) = w.apply(act(w, [STAY, None, None], [REFUEL, NORMAL, NORMAL]))
    assert out.reason is HexReason.STAY_NOT_ALLOWED
    w = HexWorld(mission(hex={'fuel': 10.0}))
    turn_to(w, [1, None, None])
    out, out1, _ = w.apply(act(w, [F, STAY, None], [REFUEL, NORMAL, NORMAL]))
    assert out.cell == 8 and out.refuel_left == 0  # REFUEL mode, but not at its base
    assert out1.reason is HexReason.STAY_NOT_ALLOWED and out1.fuel == 10.0  # and free


# ---- refused actions --------------------------------------------------------------------------


@pytest.mark.parametrize(
    'make, reason',
    [
        pytest.param(lambda w: None, HexReason.NO_ACTION, id='missing'),
        pytest.param(lambda w: HexAction(1, w.step, F, NORMAL), HexReason.WRONG_AGENT, id='agent'),
        pytest.param(lambda w: HexAction(0, w.step - 1, F, NORMAL), HexReason.STALE, id='stale'),
        pytest.param(
            lambda w: HexAction(0, w.step + 1, F, NORMAL), HexReason.WRONG_STEP, id='future'
        ),
        pytest.param(lambda w: HexAction(0, w.step, 7, NORMAL), HexReason.INVALID, id='kind'),
        pytest.param(lambda w: HexAction(0, w.step, F, 9), HexReason.INVALID, id='mode'),
    ],
)
def test_refused_actions_leave_the_agent_alone(make, reason):
    w = HexWorld(mission(hex={'fuel': 10.0}))
    w.apply(act(w, [L, L, L]))
    before = (int(w.cell[0]), int(w.heading[0]), float(w.fuel[0]))
    refused = w.metrics().refused
    (out, *_) = w.apply([make(w), None, None])
    assert out.reason is reason and not out.accepted
    assert (out.cell, out.heading, out.fuel) == before
    assert w.metrics().refused == refused + 3


def test_apply_needs_one_entry_per_agent_and_a_running_mission():
    w = HexWorld(mission(steps=1))
    with pytest.raises(ValueError, match=r'actions must have one entry per agent \(3\), got 2'):
        w.apply([None, None])
    w.apply([None] * 3)
    assert w.done
    with pytest.raises(RuntimeError, match='the mission is over'):
        w.apply([None] * 3)


# ---- the radio --------------------------------------------------------------------------------


def share(i, step):
    return HexShare(i, step, 0, 0, 0.0, NORMAL, (), ())


def test_range_filter_is_euclidean_between_centres_and_inclusive():
    bases, _ = cells_of(8, (0, 0), (1, 0), (6, 0))
    w = HexWorld(mission(hex={'bases': bases, 'comm_range': 1.0}))
    inbox = w.route([share(i, 0) for i in range(3)])
    assert inbox == [[share(1, 0)], [share(0, 0)], []]
    m = w.metrics()
    assert (m.shares_sent, m.shares_lost) == (6, 4)


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_a_share_of_step_k_is_in_the_inbox_of_step_k_plus_delay(delay):
    w = HexWorld(mission(comms={'delay': delay}))
    got = []
    for k in range(6):
        inbox = w.route([share(0, k)] if k == 1 else [])
        got.append([len(box) for box in inbox])
        w.apply([None] * 3)
    for k in range(6):
        assert got[k] == ([0, 1, 1] if k == 1 + delay else [0, 0, 0])


def test_range_is_judged_at_send_time():
    bases, _ = cells_of(8, (3, 0), (4, 0))
    w = HexWorld(mission(agents=2, hex={'bases': bases, 'comm_range': 1.5}, comms={'delay': 2}))
    turn_to(w, [3, 0])  # back to back: west and east
    w.route([share(0, w.step)])  # in range now
    sent_at = w.step
    for _ in range(2):
        w.apply(act(w, [F, F]))  # 3 cells apart, out of range, before delivery
    assert w.step == sent_at + 2
    inbox = w.route([share(0, w.step)])
    assert inbox[1] == [share(0, sent_at)]  # delivered; the new share is out of range
    for _ in range(2):
        w.apply(act(w, [None, None]))
        inbox = w.route([])
    assert inbox == [[], []]


def test_drops_are_the_radio_stream_draws_per_share_and_receiver():
    n, drop = 1500, 0.3
    w = HexWorld(mission(agents=2, seed=4, comms={'drop': drop}))
    got = np.zeros((n, 2), bool)  # got[k, s]: the share of sender s at step k arrived
    for k in range(n):
        inbox = w.route([share(0, k), share(1, k)])
        got[k, 0], got[k, 1] = bool(inbox[1]), bool(inbox[0])
        w.apply([None, None])
    draws = np.random.default_rng([4, 4]).random((n, 2))  # senders in id order
    np.testing.assert_array_equal(got, draws >= drop)
    lost = 1 - got.mean()
    assert abs(lost - drop) < 4 * math.sqrt(drop * (1 - drop) / (2 * n))


def test_refused_shares_and_one_route_per_step():
    w = HexWorld(mission())
    inbox = w.route([share(0, 1), share(7, 0), share(2, 0), share(2, 0)])
    assert inbox == [[share(2, 0)], [share(2, 0)], []]
    assert w.metrics().shares_refused == 3
    with pytest.raises(RuntimeError, match='route: already called at step 0'):
        w.route([])


# ---- reference uncertainty, metrics, scoring ----------------------------------------------------


def test_reference_zeta_is_the_closed_form_and_u_the_recurrence():
    m = mission(
        hex={'zeta0': 2.0, 'mu': 0.5, 'eta': 1.01, 'structure': 'cells', 'obstacles': [[5, 3]]}
    )
    w = HexWorld(m)
    rng = np.random.default_rng(9)
    visits = np.zeros(48)
    u_prev = w.metrics().uncertainty
    assert u_prev == 2.0 * 47
    for t in range(1, 81):
        here = set(w.cell.tolist())
        zeta_before = w.zeta.copy()
        w.apply(act(w, [HexActionKind(k) for k in rng.choice([F, F, L, R], size=3)]))
        for c in here:
            visits[c] += 1
        np.testing.assert_allclose(w.zeta, 2.0 * 0.5**visits * 1.01 ** (t - visits), rtol=1e-12)
        free = np.ones(48, bool)
        free[3 * 8 + 5] = False
        u = w.metrics().uncertainty
        want = 1.01 * u_prev - (1.01 - 0.5) * sum(zeta_before[c] for c in here)
        assert math.isclose(u, want, rel_tol=1e-12)
        assert math.isclose(u, w.zeta[free].sum(), rel_tol=1e-12)
        u_prev = u


def oracle_components(points, r):
    n, seen, parts = len(points), set(), 0
    for s in range(n):
        if s in seen:
            continue
        parts += 1
        todo = [s]
        seen.add(s)
        while todo:
            a = todo.pop()
            for b in range(n):
                if b not in seen and (r == 0 or math.dist(points[a], points[b]) <= r * WITHIN):
                    seen.add(b)
                    todo.append(b)
    return parts


@settings(max_examples=40, deadline=None)
@given(
    cells=st.lists(st.integers(0, 79), min_size=2, max_size=5, unique=True),
    comm_range=st.sampled_from([0.0, 1.0, 2.0, 3.5]),
)
def test_connectivity_and_range_violations(cells, comm_range):
    bases = [[c % 10, c // 10] for c in cells]
    w = HexWorld(mission(10, 8, len(cells), hex={'bases': bases, 'comm_range': comm_range}))
    m = w.metrics()
    pts = [centre(10, c) for c in cells]
    far = sum(
        1
        for i in range(len(pts))
        for j in range(i)
        if comm_range and math.dist(pts[i], pts[j]) > comm_range * WITHIN
    )
    assert m.range_violations == far
    assert m.connected == (oracle_components(pts, comm_range) == 1)


def test_score_counts_agent_0_and_the_union():
    positions, (a, b) = cells_of(8, (5, 5), (6, 2))
    w = HexWorld(mission(targets={'count': 2, 'positions': positions}))
    s = w.score([{a, 9, 10}, {b, 10}, {11}])
    assert s == (1, 2, 2, 3)
    with pytest.raises(ValueError, match='one set per agent'):
        w.score([{a}])
    with pytest.raises(ValueError, match=r'declared_by_agent\[1\]: cells must be in \[0, 47\]'):
        w.score([set(), {48}, set()])


# ---- determinism ------------------------------------------------------------------------------


def run(world, steps=40):
    """A policy reacting to the readings (forward unless blocked or a positive, else left)."""
    log = []
    for _ in range(steps):
        obs = world.observe()
        inbox = world.route([share(i, world.step) for i in range(world.n_agents)])
        kinds = [L if (r.front_blocked or r.outcome) else F for _, r in obs]
        out = world.apply(act(world, kinds))
        log.append((obs, inbox, out, world.metrics(), world.zeta.tolist()))
    return log


def test_same_seed_same_run_other_seed_other_run():
    m = mission(
        10,
        8,
        seed=11,
        hex={'structure': 'scattered', 'comm_range': 3.0},
        comms={'drop': 0.2, 'delay': 1},
    )
    a, b = run(HexWorld(m)), run(HexWorld(m))
    assert a == b
    c = run(
        HexWorld(
            mission(
                10,
                8,
                seed=12,
                hex={'structure': 'scattered', 'comm_range': 3.0},
                comms={'drop': 0.2, 'delay': 1},
            )
        )
    )
    assert a != c
    g1, g2 = (run(HexWorld(m, rng=np.random.default_rng(5))) for _ in range(2))
    assert g1 == g2


def test_a_pair_exactly_the_range_apart_is_in_range_for_the_world_and_its_radio():
    """Cells 160 and 242 of a 20 x 20 grid are exactly 4 centre spacings apart; their centres'
    float distance comes out a few ulps above 4. The planner counts them within R = 4
    (RANGE_RTOL), and so must the world's links, its range metric and its channel."""
    from coopsearch_sim.core.channel import Channel

    w = HexWorld(mission(20, 20, agents=2, hex={'enabled': True, 'comm_range': 4.0}))
    xy = w._centres[[160, 242]]
    d = float(np.hypot(*(xy[0] - xy[1])))
    assert d > 4.0 and math.isclose(d, 4.0, rel_tol=1e-12)  # the premise
    w.cell = np.array([160, 242])
    assert w.links()[0, 1] and w.metrics().range_violations == 0
    ch = Channel(2, 0, 0.0, 4.0, np.random.default_rng(0))
    ch.send(0, 0, 'x', {0: tuple(xy[0]), 1: tuple(xy[1])})
    assert ch.deliver(1) == {1: ['x']}
