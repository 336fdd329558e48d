"""What an experiment is: a base mission file, a few variants on top of it, seeded runs.

The base mission is a file of ``missions/`` (the thesis's setting, runnable on its own with
``coopsearch run``), optionally with a ``setting`` that changes a few keys for this experiment
(``steps`` for Table 3-1, the uncertainty objective for Figure 3-6).  A variant is a set of
overrides on top of the base (cooperation mode, delay, ...).  Overrides merge one level deep: a
section (``planner: {...}``) replaces only the keys it names, a top-level key (``steps``) is
replaced.  Run ``r`` of every variant uses seed ``first_seed + r``, so the variants of one
experiment meet the same regions and the same targets and their comparison is paired.
"""

from __future__ import annotations

import copy
import dataclasses
import pathlib
import types
from collections.abc import Mapping

import yaml

from coopsearch_agent.core.mission.schema import Mission, MissionError, parse_mission

#: What an experiment measures at the end of each run (the first column of its table).
METRICS = ('found', 'uncertainty')

#: ``missions/`` of the source tree: this file is
#: ``src/coopsearch_tools/coopsearch_tools/experiments/spec.py`` (a colcon --symlink-install
#: imports it through a symlink, which ``resolve`` follows back to the tree).
MISSIONS_DIR = pathlib.Path(__file__).resolve().parents[4] / 'missions'


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One experiment of the thesis.

    Attributes
    ----------
    name : str
        The name on the command line (``coopsearch experiment NAME``).
    title : str
        Figure and report title (names the thesis section and figure).
    mission_file : str
        Base mission, a file name in ``missions/``.
    setting : mapping
        Changes of the base for this experiment (may be empty).
    variants : mapping
        Label -> overrides of the base; every label is a line of the table.
    baseline : str
        The variant every other is compared with (paired, same seeds).
    runs : int
        The thesis's number of runs per variant (the default of ``--runs``).
    metric : str
        One of :data:`METRICS`.
    thesis : str
        What the thesis reports, for the results file.
    baselines : mapping
        Label -> the variant it is compared with instead of ``baseline`` (a group of variants
        with a baseline of its own, e.g. the same methods with another sensor); a label mapped
        to itself is the baseline of its group.
    """

    name: str
    title: str
    mission_file: str
    setting: Mapping
    variants: Mapping
    baseline: str
    runs: int
    metric: str
    thesis: str
    baselines: Mapping = dataclasses.field(default_factory=dict)

    def baseline_of(self, label: str) -> str:
        """The variant ``label`` is compared with (itself for a baseline)."""
        return self.baselines.get(label, self.baseline)

    def __post_init__(self):
        if self.metric not in METRICS:
            raise ValueError(f'metric: must be one of {METRICS}, got {self.metric!r}')
        if self.baseline not in self.variants:
            raise ValueError(
                f'baseline: must be one of the variants {list(self.variants)}, '
                f'got {self.baseline!r}'
            )
        for label, base in self.baselines.items():
            if label not in self.variants or base not in self.variants:
                raise ValueError(
                    f'baselines: {label!r} -> {base!r} must map a variant to a variant of '
                    f'{list(self.variants)}'
                )
        if self.runs < 1:
            raise ValueError(f'runs: must be >= 1, got {self.runs}')
        # read-only views: an experiment is a constant of the registry
        object.__setattr__(self, 'setting', types.MappingProxyType(dict(self.setting)))
        object.__setattr__(self, 'variants', types.MappingProxyType(dict(self.variants)))
        object.__setattr__(self, 'baselines', types.MappingProxyType(dict(self.baselines)))


def merge(base: Mapping, over: Mapping) -> dict:
    """``base`` with ``over`` on top, one level deep (sections merge, other keys replace)."""
    out = copy.deepcopy(dict(base))
    for key, value in over.items():
        if isinstance(value, Mapping):
            out[key] = {**out.get(key, {}), **copy.deepcopy(dict(value))}
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_mission_file(file_name: str, missions_dir: pathlib.Path = MISSIONS_DIR) -> dict:
    """The raw mission dict of ``missions_dir / file_name`` (not validated).

    Raises
    ------
    MissionError
        If the file is missing, not YAML or not a mapping.
    """
    path = pathlib.Path(missions_dir) / file_name
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise MissionError(f'cannot read mission file {path}: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise MissionError(f'{path}: not valid YAML: {exc}') from exc
    if not isinstance(raw, dict):
        raise MissionError(f'{path}: expected a mapping at the top level')
    return raw


def base_mission(exp: Experiment) -> dict:
    """The experiment's base mission as a raw dict: its file with its ``setting``."""
    return merge(read_mission_file(exp.mission_file), exp.setting)


def variant_mission(exp: Experiment, label: str) -> dict:
    """The raw mission of one variant (the base with the variant's overrides)."""
    if label not in exp.variants:
        raise ValueError(f'label: must be one of {list(exp.variants)}, got {label!r}')
    return merge(base_mission(exp), exp.variants[label])


def mission_for(exp: Experiment, label: str, seed: int) -> Mission:
    """The validated mission of run ``seed`` of variant ``label``."""
    return parse_mission(merge(variant_mission(exp, label), {'seed': int(seed)}))
