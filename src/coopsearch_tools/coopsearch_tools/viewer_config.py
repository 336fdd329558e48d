"""RViz2 and Foxglove views of a mission's team, generated from the mission file:
``coopsearch viewer MISSION --out DIR``.

One view shows the whole team of any chapter under the fixed frame ``map`` (every coopsearch
message is stamped in it, so no TF is needed):

=========  ==================================================================================
chapter    displays
=========  ==================================================================================
2-3        each search agent's map (``belief_grid``: agent 1's shown, the others listed, since
           they lie on top of each other), plan (``plan``) and ``markers``; the true targets
4          the search team's as above, and each service agent's ``coverage/markers``
5          each hex agent's ``hex/regions``; the obstacles and bases; the true targets
6          each agent's ``vorsearch/markers`` (cell, sensing and safety discs, centroid)
=========  ==================================================================================

The Foxglove layout has the same topics in a 3D panel, a plot of the mission's headline
metric (targets found, the coverage cost, the uncertainty or the error) and the raw
``/mission/status``.  Every topic named is taken from the mission's own topic table
(:func:`coopsearch_agent.topics.topics_of`, the one the recorder records), with its type and
durability: a latched topic is subscribed transient-local, so a late viewer (or the end of a
bag) still shows the last state.  ``config/team.rviz`` and ``config/foxglove_layout.json`` are
this module's output for ``missions/demo.yaml`` (a test keeps them equal).

The views are plain YAML and JSON: writing them needs no running ROS graph.
"""

from __future__ import annotations

import json
import math

import yaml

from coopsearch_agent import topics
from coopsearch_agent.conversions import FRAME
from coopsearch_agent.core.hex.grid import ROW_HEIGHT

#: Header of every generated RViz file (the mission's name and chapter follow).
RVIZ_HEADER = (
    '# RViz2 (Jazzy) view of the team of mission "{name}" ({chapter}), written by\n'
    '# `coopsearch viewer`: rviz2 -d <this file>.  Fixed frame `map`; latched topics (maps,\n'
    '# markers, the truth) are subscribed transient-local, so a late RViz still shows the\n'
    '# last state.  Regenerate it for another team size rather than editing it.\n'
)
#: Agent colours as RViz ``r; g; b`` and Foxglove ``#rrggbbaa`` (matplotlib's tab10, as the
#: markers' AGENT_COLOURS).
TAB10 = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
#: Display class by message type.
RVIZ_CLASS = {
    'nav_msgs/msg/OccupancyGrid': 'rviz_default_plugins/Map',
    'nav_msgs/msg/Path': 'rviz_default_plugins/Path',
    'visualization_msgs/msg/MarkerArray': 'rviz_default_plugins/MarkerArray',
    'geometry_msgs/msg/PoseArray': 'rviz_default_plugins/PoseArray',
}


def chapter(mission) -> str:
    """``'2-3'``, ``'4'``, ``'5'`` or ``'6'``: which chapter's team ``mission`` runs."""
    if mission.hex.enabled:
        return '5'
    if mission.vorsearch.enabled:
        return '6'
    if mission.coverage.service_count:
        return '4'
    return '2-3'


def extent_m(mission) -> tuple[float, float]:
    """The mission's area [m] along x and y (the camera's and the grid's size)."""
    if mission.vorsearch.enabled:
        return float(mission.vorsearch.width_m), float(mission.vorsearch.height_m)
    g = mission.grid
    if mission.hex.enabled:  # odd-r offset rows: half a cell wider, rows ROW_HEIGHT apart
        return (g.width + 0.5) * g.resolution_m, ((g.height - 1) * ROW_HEIGHT + 1) * g.resolution_m
    return g.width * g.resolution_m, g.height * g.resolution_m


def _colour(agent_id: int) -> tuple:
    return TAB10[(agent_id - 1) % len(TAB10)]


def team_topics(mission) -> list[tuple[str, str, str, int | None]]:
    """``[(topic, type, label, agent id or None), ...]``: what the view shows, in drawing
    order (maps first, then plans, markers, the truth)."""
    table = topics.topics_of(mission)
    n = mission.agents.count
    out = []

    def add(name: str, label: str, agent: int | None = None) -> None:
        if name not in table:  # a table without it is a bug here, not the user's
            raise KeyError(f'{name} is not a topic of mission "{mission.name}"')
        out.append((name, table[name][0], label, agent))

    ch = chapter(mission)
    if ch in ('2-3', '4'):
        for i in range(1, n + 1):
            add(f'{topics.agent_ns(i)}/{topics.BELIEF_GRID}', f'agent_{i} map (search value)', i)
        for i in range(1, n + 1):
            add(f'{topics.agent_ns(i)}/{topics.PLAN}', f'agent_{i} plan', i)
        for i in range(1, n + 1):
            add(f'{topics.agent_ns(i)}/{topics.MARKERS}', f'agent_{i} markers', i)
    if ch == '4':
        for j in range(n + 1, n + 1 + mission.coverage.service_count):
            name = f'{topics.agent_ns(j)}/{topics.COVERAGE_MARKERS}'
            add(name, f'agent_{j} coverage (service)', j)
    if ch == '5':
        add(topics.HEX_OBSTACLES, 'obstacles and bases (ground truth)')
        for i in range(1, n + 1):
            add(f'{topics.agent_ns(i)}/{topics.HEX_REGIONS}', f'agent_{i} region', i)
    if ch == '6':
        for i in range(1, n + 1):
            add(f'{topics.agent_ns(i)}/{topics.VORSEARCH_MARKERS}', f'agent_{i} cell', i)
    if topics.TARGETS in table:
        add(topics.TARGETS, 'true targets (ground truth)')
    return out


def _durability(mission, name: str) -> str:
    latched = topics.topics_of(mission)[name][1] == 'latched'
    return 'Transient Local' if latched else 'Volatile'


def _rviz_display(mission, name: str, typ: str, label: str, agent, first_map: bool) -> dict:
    cls = RVIZ_CLASS[typ]
    topic = {
        'Depth': 1 if _durability(mission, name) == 'Transient Local' else 5,
        'Durability Policy': _durability(mission, name),
        'History Policy': 'Keep Last',
        'Reliability Policy': 'Reliable',
        'Value': name,
    }
    d = {'Class': cls, 'Enabled': True, 'Name': label, 'Topic': topic, 'Value': True}
    if cls == 'rviz_default_plugins/Map':
        d.update({'Alpha': 0.7, 'Color Scheme': 'map', 'Draw Behind': True})
        d['Enabled'] = d['Value'] = first_map
        d['Use Timestamp'] = False
    elif cls == 'rviz_default_plugins/Path':
        r, g, b = _colour(agent)
        d.update({'Alpha': 1, 'Buffer Length': 1, 'Color': f'{r}; {g}; {b}'})
        d.update({'Line Style': 'Lines', 'Line Width': 0.03, 'Pose Style': 'None'})
    elif cls == 'rviz_default_plugins/MarkerArray':
        d['Namespaces'] = {}
    else:  # the targets' PoseArray
        scale = mission.grid.resolution_m * 1.5
        d.update({'Alpha': 1, 'Arrow Length': scale, 'Color': '255; 255; 255'})
        d['Shape'] = 'Arrow (Flat)'
    return d


def rviz_config(mission) -> dict:
    """The RViz2 configuration (a YAML mapping) of ``mission``'s team."""
    w, h = extent_m(mission)
    step = 10 ** math.floor(math.log10(max(w, h) / 4)) if max(w, h) > 0 else 1.0
    displays = [
        {
            'Alpha': 0.5,
            'Cell Size': step,
            'Class': 'rviz_default_plugins/Grid',
            'Color': '160; 160; 164',
            'Enabled': True,
            'Line Style': {'Line Width': 0.01 * step, 'Value': 'Lines'},
            'Name': 'Grid',
            'Normal Cell Count': 0,
            'Offset': {'X': w / 2, 'Y': h / 2, 'Z': 0},
            'Plane': 'XY',
            'Plane Cell Count': max(1, math.ceil(max(w, h) / step)),
            'Reference Frame': '<Fixed Frame>',
            'Value': True,
        }
    ]
    maps = 0
    for name, typ, label, agent in team_topics(mission):
        is_map = typ == 'nav_msgs/msg/OccupancyGrid'
        displays.append(_rviz_display(mission, name, typ, label, agent, is_map and maps == 0))
        maps += is_map
    view = {
        'Angle': 0,
        'Class': 'rviz_default_plugins/TopDownOrtho',
        'Invert Z Axis': False,
        'Name': 'Current View',
        'Near Clip Distance': 0.01,
        'Scale': round(700 / max(w, h), 6),  # pixels per metre: the area fills the view
        'Target Frame': '<Fixed Frame>',
        'Value': 'TopDownOrtho (rviz_default_plugins)',
        'X': w / 2,
        'Y': h / 2,
    }
    return {
        'Panels': [
            {'Class': 'rviz_common/Displays', 'Name': 'Displays', 'Tree Height': 700},
            {'Class': 'rviz_common/Views', 'Name': 'Views', 'Expanded': ['/Current View1']},
        ],
        'Visualization Manager': {
            'Class': '',
            'Displays': displays,
            'Enabled': True,
            'Global Options': {
                'Background Color': '48; 48; 48',
                'Fixed Frame': FRAME,
                'Frame Rate': 30,
            },
            'Name': 'root',
            'Tools': [
                {'Class': 'rviz_default_plugins/Interact', 'Hide Inactive Objects': True},
                {'Class': 'rviz_default_plugins/MoveCamera'},
                {'Class': 'rviz_default_plugins/Select'},
                {'Class': 'rviz_default_plugins/Measure', 'Line color': '128; 128; 0'},
            ],
            'Value': True,
            'Views': {'Current': view, 'Saved': None},
        },
        'Window Geometry': {'Height': 900, 'Width': 1400, 'Hide Right Dock': True},
    }


def rviz_text(mission) -> str:
    """:func:`rviz_config` as the text of a ``.rviz`` file, with its header."""
    head = RVIZ_HEADER.format(name=mission.name, chapter=f'chapter {chapter(mission)}')
    return head + yaml.safe_dump(rviz_config(mission), sort_keys=False, width=99)


#: The plotted metric per chapter: (panel title, [(message path, label), ...]).
PLOTS = {
    '2-3': (
        'targets found (simulator)',
        [
            (f'{topics.STATUS}.found_true', 'truly found'),
            (f'{topics.STATUS}.found_false', 'falsely found'),
        ],
    ),
    '4': (
        'coverage cost H (4-3), exact density',
        [(f'{topics.METRICS_COVERAGE}.cost_exact', 'H')],
    ),
    '5': (
        'uncertainty U(t) (5-1) and targets found',
        [
            (f'{topics.METRICS_HEX}.uncertainty', 'U'),
            (f'{topics.METRICS_HEX}.found_true', 'found'),
        ],
    ),
    '6': ('error E / E0', [(f'{topics.METRICS_VORSEARCH}.error_fraction', 'E / E0')]),
}


def foxglove_layout(mission) -> dict:
    """The Foxglove layout (a JSON object) of ``mission``'s team."""
    w, h = extent_m(mission)
    shown = {}
    maps = 0
    for name, typ, _label, agent in team_topics(mission):
        if typ == 'nav_msgs/msg/OccupancyGrid':
            shown[name] = {'visible': maps == 0, 'colorMode': 'map', 'alpha': 0.8}
            shown[name]['frameLocked'] = True
            maps += 1
        elif typ == 'nav_msgs/msg/Path':
            r, g, b = _colour(agent)
            c = f'#{r:02x}{g:02x}{b:02x}ff'
            shown[name] = {'visible': True, 'lineWidth': 0.15, 'gradient': [c, c]}
        elif typ == 'geometry_msgs/msg/PoseArray':
            s = mission.grid.resolution_m
            shown[name] = {
                'visible': True,
                'type': 'arrow',
                'arrowScale': [1.5 * s, 0.3 * s, 0.3 * s],
            }
            shown[name]['gradient'] = ['#ffffffff', '#ffffffff']
        else:
            shown[name] = {'visible': True}
    title, paths = PLOTS[chapter(mission)]
    team = {
        'cameraState': {
            'perspective': False,
            'distance': 1.5 * max(w, h),
            'phi': 0,
            'thetaOffset': 90,
            'targetOffset': [w / 2, h / 2, 0],
            'target': [0, 0, 0],
            'targetOrientation': [0, 0, 0, 1],
            'fovy': 45,
            'near': 0.01 * max(w, h),
            'far': 100 * max(w, h),
        },
        'followMode': 'follow-none',
        'followTf': FRAME,
        'scene': {'enableStats': False, 'backgroundColor': '#303030'},
        'transforms': {},
        'topics': shown,
        'layers': {
            'grid': {
                'visible': True,
                'layerId': 'foxglove.Grid',
                'frameId': FRAME,
                'size': max(w, h),
                'divisions': 10,
                'lineWidth': 1,
                'color': '#a0a0a480',
                'position': [w / 2, h / 2, 0],
                'rotation': [0, 0, 0],
                'order': 1,
            }
        },
        'imageMode': {},
    }
    plot = {
        'title': title,
        'paths': [
            {'value': v, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label}
            for v, label in paths
        ],
        'showXAxisLabels': True,
        'showYAxisLabels': True,
        'showLegend': True,
        'legendDisplay': 'floating',
        'isSynced': True,
        'xAxisVal': 'timestamp',
    }
    raw = {'topicPath': topics.STATUS, 'diffEnabled': False, 'expansion': 'auto'}
    return {
        'configById': {'3D!team': team, 'Plot!metric': plot, 'RawMessages!status': raw},
        'globalVariables': {},
        'userNodes': {},
        'playbackConfig': {'speed': 1},
        'layout': {
            'first': '3D!team',
            'second': {
                'first': 'Plot!metric',
                'second': 'RawMessages!status',
                'direction': 'column',
                'splitPercentage': 50,
            },
            'direction': 'row',
            'splitPercentage': 70,
        },
    }


def foxglove_text(mission) -> str:
    """:func:`foxglove_layout` as JSON text."""
    return json.dumps(foxglove_layout(mission), indent=2) + '\n'
