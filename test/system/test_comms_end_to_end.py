"""The communication settings end to end: comms.drop, comms.range_m and
planner.delay_compensation: estimated change what the team hears exactly as specified, in the
in-process runner and (the same bytes) in the distributed launch."""

import numpy as np
import pytest
from system_helpers import run_cli, write_mission
from testing_utils import next_domain

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_tools.outputs import steps_csv_text
from coopsearch_tools.runner import run_mission

pytestmark = pytest.mark.system

BASE = dict(steps=15, planner={'T': 3, 'cooperation': 'geometric'})


def _raw(tmp_path, name, **over):
    import yaml

    path = write_mission(tmp_path / f'{name}.yaml', **{**BASE, **over})
    return yaml.safe_load(path.read_text()), path


def _steps(raw) -> str:
    result = run_mission(parse_mission(raw))
    return steps_csv_text(result.records, result.mission.agents.count)


def test_lost_shares_are_exactly_those_the_channel_drew(tmp_path):
    """With comms.drop, each agent holds exactly the shares the channel delivered to it (the
    latest per teammate), and the loss changes the mission."""
    raw, _ = _raw(tmp_path, 'drop', comms={'drop': 0.5})
    delivered = {}
    counts = {'delivered': 0}

    def observe(sim, agents):
        counts['sent'], counts['dropped'] = sim.channel.sent, sim.channel.dropped
        for receiver, shares in sim.inbox.items():
            counts['delivered'] += len(shares)
            for s in shares:
                delivered.setdefault(receiver, {})[s.agent_id] = s.step
        # what each agent holds after deciding at the previous step
        for i, core in agents.items():
            held = {j: s.step for j, s in core.teammates.items()}
            assert held == observe.before.get(i, {}), (i, held, observe.before.get(i))
        observe.before = {i: dict(v) for i, v in delivered.items()}

    observe.before = {}
    run_mission(parse_mission(raw), observer=observe)
    # every send is a delivery or a loss (shares still queued at the end: comms.delay = 0)
    assert 0 < counts['dropped'] < counts['sent']
    assert counts['delivered'] == counts['sent'] - counts['dropped']
    lossless, _ = _raw(tmp_path, 'lossless')
    assert _steps(raw) != _steps(lossless)


def test_out_of_range_teammates_are_not_heard(tmp_path):
    """With a range no pair of agents ever closes, geometric cooperation has nobody to discount
    and nobody's readings: the mission equals one without cooperation, and differs from a team
    that hears everything."""
    deaf_geo, _ = _raw(tmp_path, 'deaf-geo', comms={'range_m': 0.1})
    deaf_none, _ = _raw(
        tmp_path, 'deaf-none', comms={'range_m': 0.1}, planner={'T': 3, 'cooperation': 'none'}
    )
    hearing, _ = _raw(tmp_path, 'hearing')
    result = run_mission(parse_mission(deaf_geo))
    xs = np.array([r.x_m for r in result.records])
    ys = np.array([r.y_m for r in result.records])
    gaps = np.hypot(xs[:, :, None] - xs[:, None, :], ys[:, :, None] - ys[:, None, :])
    assert gaps[:, ~np.eye(xs.shape[1], dtype=bool)].min() > 0.1  # the premise: never in range
    assert all(not core.teammates for core in result.agents.values())
    assert _steps(deaf_geo) == _steps(deaf_none)
    assert _steps(deaf_geo) != _steps(hearing)


def test_estimated_delay_compensation_equals_known_at_a_constant_delay(tmp_path):
    """The estimator (ours) converges on the first message when the delay is constant, so the
    estimated compensation plans exactly as the known one; without compensation it differs
    (seed 2: in this small mission the compensation changes a decision in some seeds only, and
    since the virtual-target conditioning the default seed is not one of them)."""
    runs = {
        mode: _steps(
            _raw(
                tmp_path,
                mode,
                seed=2,
                comms={'delay': 2},
                planner={'T': 3, 'cooperation': 'geometric', 'delay_compensation': mode},
            )[0]
        )
        for mode in ('estimated', 'known', 'none')
    }
    assert runs['estimated'] == runs['known']
    assert runs['estimated'] != runs['none']
    # and the estimate itself is the channel's delay for every pair that heard each other
    raw, _ = _raw(
        tmp_path,
        'estimate',
        comms={'delay': 2},
        planner={'T': 3, 'cooperation': 'geometric', 'delay_compensation': 'estimated'},
    )
    result = run_mission(parse_mission(raw))
    estimates = {
        (i, j): e.delay
        for i, core in result.agents.items()
        for j, e in core.delay_estimates.items()
    }
    assert len(estimates) == 6 and set(estimates.values()) == {2}


@pytest.mark.parametrize(
    'over',
    [
        pytest.param({'comms': {'drop': 0.5}}, id='drop'),
        pytest.param({'comms': {'range_m': 6.0}}, id='range'),
        pytest.param(
            {
                'comms': {'delay': 2},
                'planner': {'T': 3, 'cooperation': 'geometric', 'delay_compensation': 'estimated'},
            },
            id='estimated-delay',
        ),
    ],
)
def test_launch_matches_run(tmp_path, over):
    _, mission = _raw(tmp_path, 'm', **over)
    a = run_cli(['launch', str(mission), '--out', str(tmp_path / 'l')], next_domain())
    b = run_cli(['run', str(mission), '--out', str(tmp_path / 'r')], next_domain())
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert (tmp_path / 'l' / 'steps.csv').read_bytes() == (
        tmp_path / 'r' / 'steps.csv'
    ).read_bytes()
