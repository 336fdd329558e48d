"""README's topic table against the code: every topic of every shipped mission is listed with
the profile its publisher offers (``topics``) and the one our subscriptions ask for
(``topics.subscribed_with``), and the profile table states each profile's policies as
``qos.py`` defines them.  And every endpoint of our nodes is created through ``qos.publisher``
or ``qos.subscription`` (so that it takes parameter overrides)."""

import pathlib
import re

import pytest

pytest.importorskip('rclpy')

from coopsearch_agent import qos, topics  # noqa: E402
from coopsearch_agent.mission_io import load_mission  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
#: Nodes that create endpoints without overrides, and why: they take each publisher's QoS.
NO_OVERRIDES = {
    'coopsearch_tools/coopsearch_tools/recorder_node.py': 'subscribes with what is offered',
    'coopsearch_tools/coopsearch_tools/replay.py': "publishes with the bag's offered QoS",
}


def _section(text: str, title: str) -> str:
    start = text.index(f'### {title}\n')
    end = text.find('\n### ', start + 1)
    return text[start : end if end > 0 else None]


def _rows(section: str, first_header: str) -> list:
    """The body rows of the markdown table whose first header cell is ``first_header``."""
    lines = section.splitlines()
    head = next(k for k, line in enumerate(lines) if line.startswith(f'| {first_header} |'))
    rows = []
    for line in lines[head + 2 :]:
        if not line.startswith('|'):
            break
        rows.append([c.strip() for c in line.strip().strip('|').split('|')])
    return rows


@pytest.fixture(scope='module')
def section():
    return _section((ROOT / 'README.md').read_text(), 'Topic graph')


def _generic(name: str) -> str:
    return re.sub(r'^/agent_\d+/', '/agent_i/', name)


def _every_topic() -> dict:
    out = {}
    for path in sorted((ROOT / 'missions').glob('*.yaml')):
        for name, spec in topics.topics_of(load_mission(path)).items():
            out[_generic(name)] = spec
    return out


def test_every_mission_topic_is_in_the_table_with_both_profiles(section):
    rows = {r[0].strip('`'): r for r in _rows(section, 'topic')}
    every = _every_topic()
    assert len(every) >= 30  # every chapter's missions are shipped
    for name, (typ, pub) in every.items():
        assert name in rows, f'{name} is not in README.md'
        row = rows[name]
        assert row[1] == f'`{typ.replace("/msg/", "/")}`', name
        assert row[4] == f'`{pub.upper()}`', (name, row[4])
        key = topics.SUBSCRIBED_WITH.get(topics.relative_name(name))
        assert row[5] == ('—' if key is None else f'`{key.upper()}`'), (name, row[5])
    assert set(rows) == set(every), set(rows) ^ set(every)  # and nothing else


def test_the_profile_table_states_the_profiles_of_qos_py(section):
    rows = {r[0]: r[1:4] for r in _rows(section, 'profile')}
    want = {f'`{name.upper()}`': p for name, p in qos.PROFILES.items()}
    want['`STEP_IN`'] = qos.STEP_IN
    want['`SENSOR` (lockstep)'] = qos.sensor('lockstep')
    want['`SENSOR` (realtime)'] = qos.sensor('realtime')
    assert set(rows) == set(want)
    for name, p in want.items():
        policies = [p.reliability.name.lower(), p.durability.name.lower(), str(p.depth)]
        assert rows[name] == policies, name
    # every name a topic uses is a profile of the table
    used = {f'`{p.upper()}`' for _, p in _every_topic().values()}
    used |= {f'`{p.upper()}`' for p in topics.SUBSCRIBED_WITH.values()}
    assert used <= {n.split(' ')[0] for n in rows}


def test_subscribed_with_names_profiles_that_exist():
    for name in topics.SUBSCRIBED_WITH:
        for mode in ('lockstep', 'realtime'):
            assert topics.subscribed_with(name, mode) in qos.SUBSCRIPTION_PROFILES, name
    assert topics.subscribed_with('/agent_3/sim/reading', 'realtime') == 'sensor_realtime'
    assert topics.subscribed_with('/agent_3/plan') is None
    assert topics.relative_name('/agent_12/hex/inbox') == 'hex/inbox'
    assert topics.relative_name('/mission/status') == '/mission/status'


@pytest.mark.parametrize(
    'args,match',
    [
        pytest.param(('steps',), "mode must be 'lockstep' or 'realtime', got 'steps'", id='mode'),
        pytest.param(
            ('lockstep', 'sometimes'),
            "reliability must be '', 'reliable' or 'best_effort', got 'sometimes'",
            id='reliability',
        ),
    ],
)
def test_sensor_validates_its_arguments(args, match):
    with pytest.raises(ValueError, match=match):
        qos.sensor(*args)


def test_sensor_reliability_follows_the_mode_unless_chosen():
    from rclpy.qos import ReliabilityPolicy as R

    assert qos.sensor('lockstep').reliability == R.RELIABLE
    assert qos.sensor('realtime').reliability == R.BEST_EFFORT
    assert qos.sensor('lockstep', 'best_effort').reliability == R.BEST_EFFORT
    assert qos.sensor('realtime', 'reliable').reliability == R.RELIABLE
    assert qos.sensor('lockstep') is not qos.SENSOR_LOCKSTEP  # a copy: rclpy writes into it


def test_every_endpoint_of_our_nodes_takes_overrides():
    direct = re.compile(r'\.create_(publisher|subscription)\(')
    found = {}
    for path in sorted(SRC.glob('*/*/**/*.py')):
        rel = path.relative_to(SRC).as_posix()
        if rel == 'coopsearch_agent/coopsearch_agent/qos.py':
            continue
        if direct.search(path.read_text()):
            found[rel] = True
    assert set(found) == set(NO_OVERRIDES), sorted(set(found) ^ set(NO_OVERRIDES))
