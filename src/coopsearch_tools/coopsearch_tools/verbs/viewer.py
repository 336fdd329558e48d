"""``coopsearch viewer MISSION --out DIR``: write the RViz2 and Foxglove views of a mission's
team (:mod:`coopsearch_tools.viewer_config`) as ``DIR/team.rviz`` and
``DIR/foxglove_layout.json``."""

from __future__ import annotations

import pathlib

HELP = "write RViz2 and Foxglove views of a mission's team (any chapter)"


def add_arguments(parser) -> None:
    parser.add_argument('mission', type=pathlib.Path, help='mission YAML')
    parser.add_argument(
        '--out', type=pathlib.Path, required=True, help='folder for team.rviz and the layout'
    )


def main(args) -> int:
    from coopsearch_agent.mission_io import load_mission
    from coopsearch_tools import viewer_config

    mission = load_mission(args.mission)  # a bad file raises MissionError: the CLI reports it
    args.out.mkdir(parents=True, exist_ok=True)
    rviz, layout = args.out / 'team.rviz', args.out / 'foxglove_layout.json'
    rviz.write_text(viewer_config.rviz_text(mission))
    layout.write_text(viewer_config.foxglove_text(mission))
    shown = len(viewer_config.team_topics(mission))
    print(
        f'viewer: {rviz} and {layout} (chapter {viewer_config.chapter(mission)}, '
        f'{shown} topics): rviz2 -d {rviz}'
    )
    return 0
