"""The PettingZoo environment (coopsearch_tools.env): PettingZoo's own API and seed tests, the
planner as a policy against `coopsearch run`, what actions, rewards and episode ends mean, and
what is refused."""

import json

import numpy as np
import pytest
import yaml

pytest.importorskip('pettingzoo')

from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

from coopsearch_agent.core.mission.schema import parse_mission  # noqa: E402
from coopsearch_agent.core.search.motion import motion_model  # noqa: E402
from coopsearch_tools import cli, env_example  # noqa: E402
from coopsearch_tools.env import SearchEnv  # noqa: E402

#: metrics.json fields that hold wall-clock times.
WALL_TIME_KEYS = ('wall_time_s', 'decision_time_mean_s', 'decision_time_max_s')


def demo(root, steps: int = 20, **over) -> dict:
    """missions/demo.yaml, shortened to ``steps``, with sections changed by ``over``."""
    raw = yaml.safe_load((root / 'missions' / 'demo.yaml').read_text())
    raw['steps'] = steps
    for key, value in over.items():
        raw[key] = {**raw.get(key, {}), **value} if isinstance(value, dict) else value
    return raw


def write(path, raw: dict):
    path.write_text(yaml.safe_dump(raw))
    return path


def run_random(env, seed: int, steps: int | None = None):
    """Uniform random actions (a seeded generator) until the end or ``steps`` steps: every
    (observations, rewards, terminations, truncations, infos) returned, reset's first."""
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    out = [(obs, None, None, None, infos)]
    while env.agents and (steps is None or len(out) <= steps):
        out.append(env.step({a: int(rng.integers(3)) for a in env.agents}))
    return out


# ---- PettingZoo's tests ------------------------------------------------------------------------


@pytest.mark.parametrize(
    'over',
    [
        pytest.param({}, id='demo'),
        pytest.param(
            {
                'belief': {
                    'objective': 'uncertainty',
                    'mu': 0.1,
                    'zeta_region': 0.1,
                    'zeta_outside': 0.01,
                }
            },
            id='uncertainty-objective',
        ),
    ],
)
def test_parallel_api_test_passes(root, over):
    env = SearchEnv(parse_mission(demo(root, steps=12, **over)))
    parallel_api_test(env, num_cycles=30)  # beyond the step cap: the episodes end
    assert env.agents == []


def test_parallel_seed_test_passes(root):
    mission = parse_mission(demo(root, steps=8))
    parallel_seed_test(lambda: SearchEnv(mission), num_cycles=10)


def test_every_observation_lies_in_its_space(root):
    raw = demo(root, steps=15, belief={'objective': 'uncertainty', 'mu': 0.1, 'zeta_region': 0.1})
    env = SearchEnv(parse_mission(raw))
    space = env.observation_space('agent_1')
    assert set(space.spaces) == {
        'position', 'heading', 'belief', 'uncertainty', 'teammates', 'step'
    }  # fmt: skip
    assert space.spaces['belief'].shape == (4, 40, 40)  # 3 targets and the virtual one
    assert space.spaces['teammates'].shape == (3, 5)
    steps = run_random(env, seed=4)
    assert len(steps) == 16  # reset and 15 steps: truncated at the cap
    for obs, *_ in steps:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o), (a, o['step'])


# ---- the planner as a policy reproduces `coopsearch run` ---------------------------------------


@pytest.mark.parametrize(
    'over,seed',
    [
        pytest.param({}, None, id='demo-geometric'),
        pytest.param(
            {'comms': {'delay': 2, 'drop': 0.3, 'range_m': 15.0}, 'planner': {'T': 3}},
            None,
            id='delay-drop-range',
        ),
        pytest.param({'planner': {'cooperation': 'intent'}}, None, id='intent'),
        pytest.param({}, 11, id='seed-from-reset'),
    ],
)
def test_the_planner_policy_writes_coopsearch_runs_steps_csv(root, tmp_path, over, seed):
    raw = demo(root, steps=25, **over)
    episode = write(tmp_path / 'episode.yaml', raw)
    argv = [str(episode), '--out', str(tmp_path / 'env')]
    if seed is not None:
        # the episode's seed comes from reset(seed=...); the run's from its file
        argv += ['--seed', str(seed)]
        raw = {**raw, 'seed': seed}
    ran = write(tmp_path / 'run.yaml', raw)
    assert cli.main(['run', str(ran), '--out', str(tmp_path / 'run')]) == 0
    assert env_example.main(argv) == 0
    a, b = tmp_path / 'run', tmp_path / 'env'
    assert (b / 'steps.csv').read_bytes() == (a / 'steps.csv').read_bytes()
    assert len((a / 'steps.csv').read_text().splitlines()) > 10
    ma, mb = (json.loads((d / 'metrics.json').read_text()) for d in (a, b))
    for k in WALL_TIME_KEYS:
        ma.pop(k), mb.pop(k)
    assert mb == ma


def test_the_example_prints_coopsearch_runs_line_for_each_planner(root, tmp_path, capsys):
    path = write(tmp_path / 'm.yaml', demo(root, steps=10))
    argv = [str(path), '--cooperation', 'none', 'geometric', '--out', str(tmp_path / 'o')]
    assert env_example.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('[none, planner] run: TIMED_OUT at step 10: ')
    assert lines[2].startswith('[geometric, planner] run: TIMED_OUT at step 10: ')
    assert 'targets found (' in lines[0] and lines[1].startswith('  return: agent_1 ')
    for mode in ('none', 'geometric'):
        config = yaml.safe_load((tmp_path / 'o' / mode / 'config.yaml').read_text())
        assert config['planner']['cooperation'] == mode


def test_the_example_refuses_a_mission_of_another_chapter(root, tmp_path, capsys):
    hex_mission = root / 'missions' / 'ch5_comm.yaml'
    assert env_example.main([str(hex_mission)]) == 2
    assert 'mission: must be a chapter 2-3 search mission' in capsys.readouterr().err


# ---- actions -----------------------------------------------------------------------------------


@pytest.mark.parametrize('action,turn', [(0, -1), (1, 0), (2, 1)])
def test_an_action_is_the_turn_the_agent_executes(root, action, turn):
    m = parse_mission(demo(root))
    env = SearchEnv(m)
    obs, _ = env.reset(seed=5)
    n, turn_steps = m.agents.n_headings, m.turn_steps
    speed_cells = m.agents.speed / m.grid.resolution_m
    for _ in range(3):
        before = obs
        obs, *_ = env.step(dict.fromkeys(env.agents, action))
        for a, o in obs.items():
            h1 = (before[a]['heading'] + turn * turn_steps) % n
            assert o['heading'] == h1
            angle = 2 * np.pi * h1 / n
            expected = before[a]['position'] + speed_cells * np.array(
                [np.cos(angle), np.sin(angle)]
            )
            if np.all((expected > 0) & (expected < [m.grid.width, m.grid.height])):
                np.testing.assert_allclose(o['position'], expected, atol=1e-12)


def test_an_agent_off_its_plan_tells_its_teammates_where_it_goes(root):
    # delay 0, no drop: every share arrives the next step
    env = SearchEnv(parse_mission(demo(root)))
    _, infos = env.reset(seed=2)
    for _ in range(4):
        actions = {a: (infos[a]['planner_action'] + 1) % 3 for a in env.agents}  # never the plan
        _, _, _, _, infos = env.step(actions)
        sim = env.sim
        for a, action in actions.items():
            i = int(a.split('_')[1])
            for j, core in env.cores.items():
                if j != i:
                    share = core.teammates[i]
                    assert share.plan == (action - 1,)
                    assert share.intent == ((sim.x[i], sim.y[i]),)  # where it really went


def test_the_teammates_observation_is_the_last_share_heard(root):
    env = SearchEnv(parse_mission(demo(root, comms={'delay': 1})))
    obs, infos = env.reset(seed=3)
    assert not obs['agent_1']['teammates'].any()  # nothing heard at step 0
    poses = []
    for _ in range(3):
        poses.append({a: (*o['position'], o['heading']) for a, o in obs.items()})
        obs, *_ = env.step({a: 1 for a in env.agents})
    # at step 3, with a delay of 1: the shares sent at step 1, two steps old
    for a, o in obs.items():
        mates = o['teammates']
        own = int(a.split('_')[1]) - 1
        assert not mates[own].any()
        for j in set(range(3)) - {own}:
            x, y, h = poses[1][f'agent_{j + 1}']
            np.testing.assert_array_equal(mates[j], [1.0, x, y, h, 2.0])


# ---- rewards -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    'over,seed,truly,falsely',
    [
        pytest.param({}, 3, 3, 0, id='demo-finds-all'),
        pytest.param(
            {
                'belief': {'threshold': 0.6},
                'sensor': {'gamma': 0.8, 'epsilon': 0.1},
            },
            4,
            1,
            1,
            id='noisy-sensor-a-false-find',
        ),
    ],
)
def test_found_rewards_are_the_true_finds_of_each_finder(root, over, seed, truly, falsely):
    env = SearchEnv(parse_mission(demo(root, steps=40, **over)), value_weight=0.0)
    result, returns = env_example.run_episode(env, env_example.planner_policy, seed=seed)
    last = result.records[-1]
    assert (last.found_true, last.found_false) == (truly, falsely)
    by_agent = {a: 0 for a in env.possible_agents}
    for f in result.found:  # the scoreboard's list: who declared what, truly or not
        by_agent[f'agent_{f["agent_id"]}'] += f['true']
    assert returns == by_agent and sum(returns.values()) == truly


def test_value_reward_is_the_belief_the_move_swept(root):
    m = parse_mission(demo(root))
    model = motion_model(m)
    env = SearchEnv(m, value_weight=0.5)
    rng = np.random.default_rng(8)
    obs, _ = env.reset(seed=8)
    checked = 0
    for _ in range(6):
        before = obs
        obs, rewards, _, _, infos = env.step({a: int(rng.integers(3)) for a in env.agents})
        if env.sim.score.declared:
            break  # from the first declaration on, a found target's map is no longer searched
        for a, o in obs.items():
            cells = model.swept_cells(*before[a]['position'], *o['position'])
            expected = before[a]['belief'].sum(axis=0).ravel()[cells].sum()
            assert expected > 0
            np.testing.assert_allclose(infos[a]['reward_value'], expected, rtol=1e-12)
            assert infos[a]['reward_found'] == 0
            assert rewards[a] == pytest.approx(0.5 * expected, rel=1e-12)
            checked += 1
    assert checked >= 9


# ---- episode ends ------------------------------------------------------------------------------


def test_finding_every_target_terminates_every_agent(root):
    env = SearchEnv(parse_mission(demo(root, steps=80)))
    obs, infos = env.reset(seed=3)
    ends = []
    while env.agents:
        obs, _, terminated, truncated, infos = env.step(env_example.planner_policy(obs, infos))
        ends.append((set(terminated.values()), set(truncated.values())))
    assert ends[-1] == ({True}, {False})
    assert all(e == ({False}, {False}) for e in ends[:-1])
    assert env.records[-1].state.name == 'FINISHED' and env.records[-1].step < 80


def test_the_step_cap_truncates_every_agent(root):
    env = SearchEnv(parse_mission(demo(root, steps=6)))
    steps = run_random(env, seed=1)
    assert len(steps) == 7
    for _, _, terminated, truncated, _ in steps[1:-1]:
        assert not any(terminated.values()) and not any(truncated.values())
    _, _, terminated, truncated, _ = steps[-1]
    assert terminated == dict.fromkeys(env.possible_agents, False)
    assert truncated == dict.fromkeys(env.possible_agents, True)
    assert env.agents == [] and env.records[-1].state.name == 'TIMED_OUT'
    with pytest.raises(RuntimeError, match='call reset'):
        env.step({})


# ---- seeds -------------------------------------------------------------------------------------


def test_reset_without_a_seed_runs_the_next_seed(root):
    m = parse_mission(demo(root, seed=3))
    a, b = SearchEnv(m), SearchEnv(m)
    first, _ = a.reset()  # never seeded: the mission's own seed
    same, _ = b.reset(seed=3)
    np.testing.assert_array_equal(first['agent_1']['belief'], same['agent_1']['belief'])
    a.reset(seed=20)
    nxt, _ = a.reset()
    seeded, _ = b.reset(seed=21)
    other, _ = SearchEnv(m).reset(seed=20)
    for agent in a.possible_agents:
        np.testing.assert_array_equal(nxt[agent]['position'], seeded[agent]['position'])
        np.testing.assert_array_equal(nxt[agent]['belief'], seeded[agent]['belief'])
    # another seed draws other regions: the priors differ
    assert not np.array_equal(nxt['agent_1']['belief'], other['agent_1']['belief'])
    assert a.sim.mission.seed == 21


# ---- what is refused ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    'make,error,match',
    [
        pytest.param(
            lambda root: SearchEnv(
                parse_mission(yaml.safe_load((root / 'missions' / 'ch5_comm.yaml').read_text()))
            ),
            ValueError,
            'mission: must be a chapter 2-3 search mission',
            id='hex-mission',
        ),
        pytest.param(
            lambda root: SearchEnv({'steps': 3}),
            ValueError,
            'mission: must be a Mission',
            id='not-a-mission',
        ),
        pytest.param(
            lambda root: SearchEnv(parse_mission(demo(root)), value_weight=-1),
            ValueError,
            r'value_weight: must be finite and >= 0, got -1.0',
            id='negative-weight',
        ),
        pytest.param(
            lambda root: SearchEnv(parse_mission(demo(root)), value_weight=float('nan')),
            ValueError,
            'value_weight: must be finite',
            id='nan-weight',
        ),
        pytest.param(
            lambda root: SearchEnv(parse_mission(demo(root))).step({}),
            RuntimeError,
            'no episode is running',
            id='step-before-reset',
        ),
    ],
)
def test_bad_construction_is_refused(root, make, error, match):
    with pytest.raises(error, match=match):
        make(root)


@pytest.mark.parametrize(
    'seed,match',
    [
        pytest.param(-1, r'seed: must be an integer in \[0, 4294967295\], got -1', id='negative'),
        pytest.param(2**32, 'seed: must be an integer in', id='too-big'),
        pytest.param(1.5, 'seed: must be an integer in', id='float'),
        pytest.param(True, 'seed: must be an integer in', id='bool'),
    ],
)
def test_a_bad_seed_is_refused(root, seed, match):
    with pytest.raises(ValueError, match=match):
        SearchEnv(parse_mission(demo(root))).reset(seed=seed)


@pytest.mark.parametrize(
    'actions,match',
    [
        pytest.param({'agent_1': 1, 'agent_2': 1}, r"no action for \['agent_3'\]", id='missing'),
        pytest.param(
            {'agent_1': 1, 'agent_2': 1, 'agent_3': 1, 'agent_4': 1},
            r"\['agent_4'\] are not live agents",
            id='unknown-agent',
        ),
        pytest.param(
            {'agent_1': 3, 'agent_2': 1, 'agent_3': 1},
            r"actions\['agent_1'\]: must be 0, 1 or 2 \(turn -1, 0, \+1\), got 3",
            id='too-big',
        ),
        pytest.param(
            {'agent_1': 1, 'agent_2': -1, 'agent_3': 1}, r"actions\['agent_2'\]", id='negative'
        ),
        pytest.param(
            {'agent_1': 1, 'agent_2': 1, 'agent_3': 1.0}, r"actions\['agent_3'\]", id='float'
        ),
        pytest.param(
            {'agent_1': 1, 'agent_2': True, 'agent_3': 1}, r"actions\['agent_2'\]", id='bool'
        ),
        pytest.param(
            {'agent_1': np.array([1]), 'agent_2': 1, 'agent_3': 1},
            r"actions\['agent_1'\]",
            id='array',
        ),
        pytest.param([1, 1, 1], 'actions: must be a dict', id='not-a-dict'),
    ],
)
def test_bad_actions_are_refused_and_change_nothing(root, actions, match):
    env = SearchEnv(parse_mission(demo(root)))
    env.reset(seed=1)
    env.step({a: 1 for a in env.agents})
    state = (env.sim.step, dict(env.sim.x), len(env.records), env.decisions)
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    assert (env.sim.step, dict(env.sim.x), len(env.records), env.decisions) == state
    # and the episode goes on; numpy integers are actions too
    env.step({'agent_1': np.int64(1), 'agent_2': np.array(0), 'agent_3': np.uint8(2)})
    assert env.sim.step == 2
