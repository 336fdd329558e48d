"""The experiments of thesis chapter 3 (search with cooperation and delays).

The settings are the files ``missions/ch3_geometric.yaml`` (3.4.1.2 and the geometric delay
experiment of 3.5.1.2), ``ch3_probabilistic.yaml`` (3.4.2.2) and ``ch3_delay.yaml`` (the
probabilistic delay experiment of 3.5.2); each experiment below names its file, what it changes
for this experiment, and its variants.  The found-target experiments also run every method
with the "one look" sensor (:data:`ONE_LOOK`, ours), each against its own non-cooperative
baseline.  Results and how they compare with the thesis:
``docs/results.md``.
"""

from __future__ import annotations

from coopsearch_tools.experiments.spec import Experiment

#: Step limit for time-to-find-all (Table 3-1; ERRATA 9: the printed 30-step cap cannot give 72).
TABLE31_STEP_CAP = 300


#: "One look" (ours, not the thesis's): a sensor whose single positive look is conclusive
#: (epsilon = 1e-4: with gamma 0.9 and the thesis's priors one hit gives a posterior above
#: 0.97), under which the thesis's gains in found targets come back (docs/results.md).
ONE_LOOK = {'sensor': {'epsilon': 1.0e-4}}
ONE_LOOK_SUFFIX = ', one look (ours)'

#: The five delays of thesis 3.5.1.2 (it does not print them; Figures 3-17 and 3-18 use 2, 4).
DELAYS = (0, 1, 2, 3, 4)


def _one_look(variants: dict, baseline: str) -> tuple[dict, dict]:
    """``variants`` again with the one-look sensor, and the map of each to its own baseline."""
    extra, baselines = {}, {}
    for label, over in variants.items():
        new = label + ONE_LOOK_SUFFIX
        extra[new] = {**over, **ONE_LOOK}
        baselines[new] = baseline + ONE_LOOK_SUFFIX
    return {**variants, **extra}, baselines


def _delay_variants(coop: str, delays, compensated) -> dict:
    """Delay ``d`` for every d in ``delays`` without compensation, and with the known and the
    estimated compensation (3-23 to 3-27) for every d in ``compensated``."""
    out = {}
    for d in delays:
        for comp in ('none', 'known', 'estimated') if d in compensated else ('none',):
            label = f'{coop}, d={d}' + (f', {comp} compensation' if d else '')
            out[label] = {
                'comms': {'delay': d},
                'planner': {'cooperation': coop, 'delay_compensation': comp},
            }
    return out


_GEOMETRIC, _GEOMETRIC_BASELINES = _one_look(
    {
        'cooperative (geometric)': {},
        'geometric, K = 2 (stronger discount)': {'planner': {'K': 2.0}},
        'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
        'non-cooperative': {'planner': {'cooperation': 'none'}},
    },
    'non-cooperative',
)
_PROBABILISTIC, _PROBABILISTIC_BASELINES = _one_look(
    {
        'cooperative (probabilistic)': {},
        'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
        'non-cooperative': {'planner': {'cooperation': 'none'}},
    },
    'non-cooperative',
)
_TABLE31, _TABLE31_BASELINES = _one_look(
    {
        'geometric': {'planner': {'cooperation': 'geometric'}},
        'probabilistic': {'planner': {'cooperation': 'probabilistic'}},
        # the thesis's fully cooperative method as a central plan, member by member
        # (the team's plan is one: the sequential order of the others does not apply)
        'fully cooperative': {
            'planner': {'cooperation': 'full', 'decision_order': 'simultaneous'}
        },
        'non-cooperative': {'planner': {'cooperation': 'none'}},
    },
    'non-cooperative',
)
_TABLE31.update(
    {
        'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
        # the exact joint tree (ours): 3^(3T) leaves, 14 million at T = 5; T = 3 keeps it at
        # about 4 ms a decision
        'joint tree (T=3, ours)': {
            'planner': {'cooperation': 'joint', 'T': 3, 'decision_order': 'simultaneous'}
        },
        # the thesis's methods deciding at once, as before: stacked agents stay stacked
        'geometric, simultaneous order': {
            'planner': {'cooperation': 'geometric', 'decision_order': 'simultaneous'}
        },
        'probabilistic, simultaneous order': {
            'planner': {'cooperation': 'probabilistic', 'decision_order': 'simultaneous'}
        },
    }
)


EXPERIMENTS = (
    Experiment(
        name='ch3-geometric',
        title='Geometric cooperation, 80x80 (thesis 3.4.1.2, Figure 3-5)',
        mission_file='ch3_geometric.yaml',
        setting={},
        variants=_GEOMETRIC,
        baseline='non-cooperative',
        baselines=_GEOMETRIC_BASELINES,
        runs=75,
        metric='found',
        thesis='about +25 % found targets at the end of the mission (25 steps)',
    ),
    Experiment(
        name='ch3-geometric-uncertainty',
        title='Geometric cooperation, uncertainty reduction (Figure 3-6)',
        mission_file='ch3_geometric.yaml',
        setting={
            'name': 'ch3-geometric-uncertainty',
            'belief': {
                'objective': 'uncertainty',
                'mu': 0.1,
                'zeta_region': 0.1,
                'zeta_outside': 0.01,
            },
        },
        variants={
            'cooperative (geometric)': {},
            'non-cooperative': {'planner': {'cooperation': 'none'}},
        },
        baseline='non-cooperative',
        runs=75,
        metric='uncertainty',
        thesis='the cooperative team reduces the total uncertainty faster',
    ),
    Experiment(
        name='ch3-probabilistic',
        title='Probabilistic cooperation, 20x20 (thesis 3.4.2.2, Figure 3-10)',
        mission_file='ch3_probabilistic.yaml',
        setting={},
        variants=_PROBABILISTIC,
        baseline='non-cooperative',
        baselines=_PROBABILISTIC_BASELINES,
        runs=50,
        metric='found',
        thesis='about +20 % found targets at the end of the mission (30 steps)',
    ),
    Experiment(
        name='ch3-table31',
        title='Table 3-1: steps to find all targets and computation per decision',
        mission_file='ch3_probabilistic.yaml',
        setting={'name': 'ch3-table31', 'steps': TABLE31_STEP_CAP},
        variants=_TABLE31,
        baseline='non-cooperative',
        baselines=_TABLE31_BASELINES,
        runs=50,
        metric='found',
        thesis='steps 48 / 37 / 29 / 72 and 508 / 545 / 1500 / 500 ms per decision '
        '(geometric / probabilistic / full / none, Matlab 2.4 GHz)',
    ),
    Experiment(
        name='ch3-delay',
        title='Communication delay, geometric cooperation, 80x80 (thesis 3.5.1.2, Figures '
        '3-16 to 3-18)',
        mission_file='ch3_geometric.yaml',
        setting={'name': 'ch3-delay'},
        variants=_delay_variants('geometric', DELAYS, (2, 4)),
        baseline='geometric, d=0',
        runs=75,
        metric='found',
        thesis='found targets fall as the delay grows (five delays); compensation recovers '
        'most of what a delay of 2 or 4 steps loses',
    ),
    Experiment(
        name='ch3-delay-probabilistic',
        title='Communication delay, probabilistic cooperation, 20x20 (thesis 3.5.2, Figure 3-19)',
        mission_file='ch3_delay.yaml',
        setting={},
        variants=_delay_variants('probabilistic', (0, 4), (4,)),
        baseline='probabilistic, d=0',
        runs=50,
        metric='found',
        thesis='compensation recovers most of the found targets lost to a delay of 4 steps',
    ),
)
