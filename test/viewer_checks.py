"""Checks of a mission's generated viewer configs (coopsearch_tools.viewer_config) against a
recorded bag of that mission: every topic an RViz display or a Foxglove panel names is in the
bag, with the type its display needs, subscribed with a durability the bag's publisher offers
(transient-local only where it was offered, and always for a latched topic)."""

import json

import yaml
from rosbags.highlevel import AnyReader

from coopsearch_agent import topics
from coopsearch_tools import viewer_config

#: RViz display class -> the message type its topic must carry (RViz's own rule)
RVIZ_TYPES = {
    'rviz_default_plugins/Map': 'nav_msgs/msg/OccupancyGrid',
    'rviz_default_plugins/Path': 'nav_msgs/msg/Path',
    'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
    'rviz_default_plugins/PoseArray': 'geometry_msgs/msg/PoseArray',
}


def rviz_topics(config: dict) -> list:
    """``[(display class, topic, durability), ...]`` of an RViz2 config."""
    out = []
    for d in config['Visualization Manager']['Displays']:
        if 'Topic' in d:
            out.append((d['Class'], d['Topic']['Value'], d['Topic'].get('Durability Policy')))
    return out


def foxglove_topics(layout: dict) -> set:
    """Every topic a Foxglove layout names: the 3D panels' topics, the plots' message paths
    (``/topic.field``) and the raw-message panels' topic paths."""
    out = set()
    for panel_id, panel in layout['configById'].items():
        kind = panel_id.split('!')[0]
        if kind == '3D':
            out |= set(panel['topics'])
        elif kind == 'Plot':
            out |= {p['value'].split('.')[0] for p in panel['paths']}
        elif kind == 'RawMessages':
            out.add(panel['topicPath'].split('.')[0])
        else:
            raise AssertionError(f'a panel these checks cannot read: {panel_id}')
    return out


def bag_topics(bag_dir) -> tuple[dict, dict]:
    """``({topic: type}, {topic: offered durability name})`` of a bag."""
    with AnyReader([bag_dir]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        durability = {
            c.topic: c.ext.offered_qos_profiles[0].durability.name for c in reader.connections
        }
    return types, durability


def view_problems(mission, bag_dir) -> list[str]:
    """What the generated views of ``mission`` name that its bag does not have right."""
    types, durability = bag_topics(bag_dir)
    table = topics.topics_of(mission)

    def latched(topic: str) -> bool:
        return table[topic][1] == 'latched'

    problems = []
    config = yaml.safe_load(viewer_config.rviz_text(mission))
    for cls, topic, durable in rviz_topics(config):
        if topic not in types:
            problems.append(f'rviz: {topic} is not in the bag')
            continue
        if types[topic] != RVIZ_TYPES[cls]:
            problems.append(f'rviz: {topic} is {types[topic]}, its display needs {cls}')
        offered = durability[topic]
        if durable == 'Transient Local' and offered != 'TRANSIENT_LOCAL':
            problems.append(f'rviz: {topic} subscribed transient-local, offered {offered}')
        # a latched topic subscribed volatile shows nothing until its next message
        if offered == 'TRANSIENT_LOCAL' and latched(topic) and durable != 'Transient Local':
            problems.append(f'rviz: latched {topic} subscribed {durable}')
    layout = json.loads(viewer_config.foxglove_text(mission))
    for topic in sorted(foxglove_topics(layout) - set(types)):
        problems.append(f'foxglove: {topic} is not in the bag')
    return problems
