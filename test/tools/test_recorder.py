"""The recorder node's topic selection: the ``topics`` parameter (``name`` and
``name:pkg/msg/Type``) and the ``config`` YAML file, each checked against what the bag holds
(topics, types, counts, payloads) read back with rosbags; and every malformed entry refused with a
``ValueError`` that names it."""

import pathlib

import pytest
import yaml
from testing_utils import Ros, wait_for

rclpy = pytest.importorskip('rclpy')

from rclpy.parameter import Parameter  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from std_msgs.msg import Int32, String  # noqa: E402

from coopsearch_tools.recorder_node import RecorderNode, load_config, parse_topic  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def ros(ros_domain):
    with Ros(ros_domain) as r:
        yield r


def _recorder(ros, bag, **params):
    overrides = [Parameter('output', value=str(bag))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(RecorderNode(context=ros.context, parameter_overrides=overrides))


def _publish(ros, recorder, pub, msgs, topic):
    """Publish ``msgs`` once the recorder listens; wait until it holds them all."""
    wait_for(lambda: pub.get_subscription_count() >= 1, 20, ros.spin, f'{topic} subscribed')
    for m in msgs:
        pub.publish(m)
    wait_for(
        lambda: recorder.bag.counts.get(topic, 0) >= len(msgs), 20, ros.spin, f'{topic} recorded'
    )


def _read(bag):
    """``{topic: (type, [messages])}`` as rosbags reads the bag (types from the bag itself)."""
    out = {}
    with AnyReader([bag]) as reader:
        for c in reader.connections:
            out[c.topic] = (c.msgtype, [])
        for c, _, data in reader.messages():
            out[c.topic][1].append(reader.deserialize(data, c.msgtype))
    return out


@pytest.mark.node
def test_topics_parameter_with_and_without_a_type(ros, tmp_path):
    peer = ros.node('peer')
    typed = peer.create_publisher(String, '/typed', 100)
    plain = peer.create_publisher(Int32, '/plain', 100)
    ignored = peer.create_publisher(String, '/ignored', 100)
    rec = _recorder(ros, tmp_path / 'bag', topics=['/typed:std_msgs/msg/String', '/plain'])
    _publish(ros, rec, typed, [String(data=f's{k}') for k in range(7)], '/typed')
    _publish(ros, rec, plain, [Int32(data=k) for k in range(4)], '/plain')
    ignored.publish(String(data='not asked for'))
    rec.close()
    bag = _read(tmp_path / 'bag')
    assert sorted(bag) == ['/plain', '/typed']  # the name alone, without ':type'
    assert bag['/typed'][0] == 'std_msgs/msg/String'
    assert [m.data for m in bag['/typed'][1]] == [f's{k}' for k in range(7)]
    assert bag['/plain'][0] == 'std_msgs/msg/Int32'  # discovered from the publisher
    assert [int(m.data) for m in bag['/plain'][1]] == [0, 1, 2, 3]


@pytest.mark.node
def test_config_file_selects_the_topics(ros, tmp_path):
    config = tmp_path / 'record.yaml'
    config.write_text(
        yaml.safe_dump(
            {
                'topics': [
                    '/a',
                    {'name': '/b', 'type': 'std_msgs/msg/Int32'},
                    '/c:std_msgs/msg/String',
                ]
            }
        )
    )
    peer = ros.node('peer')
    pubs = {
        '/a': peer.create_publisher(String, '/a', 100),
        '/b': peer.create_publisher(Int32, '/b', 100),
        '/c': peer.create_publisher(String, '/c', 100),
        '/d': peer.create_publisher(String, '/d', 100),
    }
    rec = _recorder(ros, tmp_path / 'bag', config=str(config))
    _publish(ros, rec, pubs['/a'], [String(data='a')] * 3, '/a')
    _publish(ros, rec, pubs['/b'], [Int32(data=k) for k in range(5)], '/b')
    _publish(ros, rec, pubs['/c'], [String(data='c')], '/c')
    pubs['/d'].publish(String(data='not in the file'))
    rec.close()
    bag = _read(tmp_path / 'bag')
    assert {t: (typ, len(m)) for t, (typ, m) in bag.items()} == {
        '/a': ('std_msgs/msg/String', 3),
        '/b': ('std_msgs/msg/Int32', 5),
        '/c': ('std_msgs/msg/String', 1),
    }
    assert [int(m.data) for m in bag['/b'][1]] == [0, 1, 2, 3, 4]


def test_shipped_config_parses():
    entries = load_config(ROOT / 'src' / 'coopsearch_tools' / 'config' / 'record.yaml')
    assert entries[:3] == [('/mission/status', None), ('/mission/targets', None), ('/clock', None)]
    assert ('/agent_1/state', 'coopsearch_msgs/msg/AgentState') in entries


@pytest.mark.parametrize(
    'item,match',
    [
        pytest.param(
            'chatter',
            r"topics: topic name must be absolute \(/name\), got 'chatter'",
            id='relative',
        ),
        pytest.param('/', r"must be absolute \(/name\), got '/'", id='root'),
        pytest.param('/x:', r"topics: type of /x must be pkg/msg/Type, got ''", id='empty-type'),
        pytest.param('/x:std_msgs/String', r"got 'std_msgs/String'", id='no-msg'),
        pytest.param('/x:std_msgs/msg/string', r"got 'std_msgs/msg/string'", id='lower-case'),
        pytest.param('/x:a/msg/B:C', r"got 'a/msg/B:C'", id='two-colons'),
    ],
)
def test_bad_topic_entries_are_refused(item, match):
    with pytest.raises(ValueError, match=match):
        parse_topic(item)


def test_good_topic_entries_parse():
    assert parse_topic('/agent_1/state') == ('/agent_1/state', None)
    assert parse_topic('/s:coopsearch_msgs/msg/AgentState') == (
        '/s',
        'coopsearch_msgs/msg/AgentState',
    )


@pytest.mark.parametrize(
    'content,match',
    [
        pytest.param('', r"must hold a non-empty list 'topics', got None", id='empty-file'),
        pytest.param('topics: /a\n', r"list 'topics', got \{'topics': '/a'\}", id='not-a-list'),
        pytest.param('topics: []\n', r"non-empty list 'topics'", id='empty-list'),
        pytest.param('- /a\n', r"list 'topics', got \['/a'\]", id='bare-list'),
        pytest.param(
            'topics: [{type: std_msgs/msg/String}]\n',
            r"topics\[0\]: keys must be name and \(optionally\) type, got \['type'\]",
            id='no-name',
        ),
        pytest.param('topics: [{name: /a, qos: x}]\n', r"got \['name', 'qos'\]", id='extra-key'),
        pytest.param(
            'topics: [/a, 3]\n',
            r"topics\[1\]: must be a topic name or \{name, type\}",
            id='number',
        ),
        pytest.param(
            'topics: [{name: /a, type: bad}]\n',
            r"topics\[0\]: type of /a must be pkg/msg/Type, got 'bad'",
            id='bad-type',
        ),
        pytest.param('topics: [a]\n', r"topics\[0\]: topic name must be absolute", id='relative'),
    ],
)
def test_bad_config_files_are_refused(tmp_path, content, match):
    path = tmp_path / 'record.yaml'
    path.write_text(content)
    with pytest.raises(ValueError, match=r'config: .*record\.yaml.*' + match):
        load_config(path)


@pytest.mark.node
@pytest.mark.parametrize(
    'params,match',
    [
        pytest.param(
            {'topics': ['/x:no_such_pkg/msg/Thing']},
            r'topics: type no_such_pkg/msg/Thing of /x is not installed',
            id='not-installed',
        ),
        pytest.param({'topics': ['']}, r'nothing to record', id='nothing'),
        pytest.param(
            {'topics': ['relative']}, r'topics: topic name must be absolute', id='relative'
        ),
    ],
)
def test_bad_parameters_refuse_to_start_and_write_no_bag(ros, tmp_path, params, match):
    with pytest.raises(ValueError, match=match):
        _recorder(ros, tmp_path / 'bag', **params)
    assert not (tmp_path / 'bag').exists()
