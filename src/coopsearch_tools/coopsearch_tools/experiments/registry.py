"""Every experiment by name: the chapters' lists in one table.

A chapter adds its experiments in its own module (``ch3.py``; chapters 4-6: ``ch4.py`` ...)
and one entry to :data:`CHAPTERS`.
"""

from __future__ import annotations

from coopsearch_tools.experiments import ch3
from coopsearch_tools.experiments.spec import Experiment

#: The chapter modules, each with an ``EXPERIMENTS`` tuple.
CHAPTERS = (ch3,)


def _table() -> dict[str, Experiment]:
    table = {}
    for chapter in CHAPTERS:
        for exp in chapter.EXPERIMENTS:
            if exp.name in table:
                raise ValueError(f'experiment name {exp.name!r} is defined twice')
            table[exp.name] = exp
    return table


#: Name -> :class:`Experiment`.
EXPERIMENTS: dict[str, Experiment] = _table()


def get(name: str) -> Experiment:
    """The experiment called ``name``; ValueError lists the names there are."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ValueError(f'name: must be one of {sorted(EXPERIMENTS)}, got {name!r}') from None
