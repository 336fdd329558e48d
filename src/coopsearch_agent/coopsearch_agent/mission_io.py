"""Load and save mission files (YAML) around the ROS-free schema in core.mission."""

from __future__ import annotations

import pathlib

import yaml

from coopsearch_agent.core.mission.schema import Mission, MissionError, parse_mission, to_dict


def load_mission(path) -> Mission:
    """Read and validate a mission file; :class:`MissionError` names the bad key."""
    path = pathlib.Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise MissionError(f'cannot read mission file {path}: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise MissionError(f'{path}: not valid YAML: {exc}') from exc
    if raw is None:
        raw = {}
    try:
        return parse_mission(raw)
    except MissionError as exc:
        raise MissionError(f'{path}: {exc}') from exc


def dump_mission(mission: Mission) -> str:
    return yaml.safe_dump(to_dict(mission), sort_keys=False, default_flow_style=None)


def save_mission(mission: Mission, path) -> None:
    pathlib.Path(path).write_text(dump_mission(mission))
