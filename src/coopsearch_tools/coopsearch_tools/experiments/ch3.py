"""The experiments of thesis chapter 3 (search with cooperation and delays).

The settings are the files ``missions/ch3_geometric.yaml`` (3.4.1.2), ``ch3_probabilistic.yaml``
(3.4.2.2) and ``ch3_delay.yaml`` (3.5); each experiment below names its file, what it changes
for this experiment, and its variants.  Results and how they compare with the thesis:
``docs/results.md``.
"""

from __future__ import annotations

from coopsearch_tools.experiments.spec import Experiment

#: Step limit for time-to-find-all (Table 3-1; ERRATA 9: the printed 30-step cap cannot give 72).
TABLE31_STEP_CAP = 300


def _delay_variants() -> dict:
    """Delays d = 0, 2, 4 for both cooperation modes, without and with the known-d
    compensation (3-23 to 3-27)."""
    out = {}
    for coop in ('geometric', 'probabilistic'):
        for d in (0, 2, 4):
            for comp in ('none', 'known') if d else ('none',):
                label = f'{coop}, d={d}' + (f', {comp} compensation' if d else '')
                out[label] = {
                    'comms': {'delay': d},
                    'planner': {'cooperation': coop, 'delay_compensation': comp},
                }
    return out


EXPERIMENTS = (
    Experiment(
        name='ch3-geometric',
        title='Geometric cooperation, 80x80 (thesis 3.4.1.2, Figure 3-5)',
        mission_file='ch3_geometric.yaml',
        setting={},
        variants={
            'cooperative (geometric)': {},
            'geometric, K = 2 (stronger discount)': {'planner': {'K': 2.0}},
            'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
            'non-cooperative': {'planner': {'cooperation': 'none'}},
        },
        baseline='non-cooperative',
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
        variants={
            'cooperative (probabilistic)': {},
            'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
            'non-cooperative': {'planner': {'cooperation': 'none'}},
        },
        baseline='non-cooperative',
        runs=50,
        metric='found',
        thesis='about +20 % found targets at the end of the mission (30 steps)',
    ),
    Experiment(
        name='ch3-table31',
        title='Table 3-1: steps to find all targets and computation per decision',
        mission_file='ch3_probabilistic.yaml',
        setting={'name': 'ch3-table31', 'steps': TABLE31_STEP_CAP},
        variants={
            'geometric': {'planner': {'cooperation': 'geometric'}},
            'probabilistic': {'planner': {'cooperation': 'probabilistic'}},
            # the thesis's fully cooperative method as a central plan, member by member
            'fully cooperative': {'planner': {'cooperation': 'full'}},
            # the exact joint tree (ours): 3^(3T) leaves, 14 million at T = 5; T = 3 keeps it
            # at about 4 ms a decision
            'joint tree (T=3, ours)': {'planner': {'cooperation': 'joint', 'T': 3}},
            'non-cooperative': {'planner': {'cooperation': 'none'}},
            'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
        },
        baseline='non-cooperative',
        runs=50,
        metric='found',
        thesis='steps 48 / 37 / 29 / 72 and 508 / 545 / 1500 / 500 ms per decision '
        '(geometric / probabilistic / full / none, Matlab 2.4 GHz)',
    ),
    Experiment(
        name='ch3-delay',
        title='Communication delay with and without compensation (Figures 3-16 to 3-19)',
        mission_file='ch3_delay.yaml',
        setting={},
        variants=_delay_variants(),
        baseline='geometric, d=0',
        runs=50,
        metric='found',
        thesis='compensation recovers most of the found targets lost to a delay of 2 or 4 steps',
    ),
)
