"""
``reproduce``'s "beyond the paper" section: ri-apf-plus beside the paper's methods.

The section's counts are checked against :func:`ripf_nav.core.simulation.offline_loop.simulate` run
on the same maps (the Monte-Carlo loop's independent twin); the line it prints is marked as ours.
"""

import numpy as np

from ripf_nav.core.simulation import bench_runs
from ripf_nav.core.simulation.offline_loop import COLLISION, simulate, SUCCESS
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.report.beyond import BEYOND_LABEL, beyond_the_paper, rotation_sign_changes


def test_beyond_the_paper_counts_match_simulate_and_are_marked():
    scenario = load_scenario('random_dense')
    lines = []
    summary = beyond_the_paper(scenario, trials=3, seeds=1, log=lines.append, fixed=False)
    row = summary['table2']['per_seed'][0]['results']['ri-apf-plus']
    params, sim = effective_params(scenario, None, {'method': 'ri-apf-plus'})
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 3, 0)
    run = simulate(start, goal, centres, radii, params, sim)
    assert row['success'] == int((run.outcome == SUCCESS).sum())
    assert row['collision'] == int((run.outcome == COLLISION).sum())
    np.testing.assert_allclose(row['path_length_mean_m'],
                               run.path_length[run.outcome == SUCCESS].mean(), rtol=1e-5)
    marked = [line for line in lines if 'ri-apf-plus' in line]
    assert marked and all(BEYOND_LABEL in line for line in marked), lines
    assert summary['label'] == BEYOND_LABEL and summary['fixed'] is None


def test_rotation_sign_changes_skips_zeros():
    assert rotation_sign_changes(np.array([0.1, 0.0, 0.2, -0.1, 0.0, -0.3, 0.2])) == 2
    assert rotation_sign_changes(np.zeros(4)) == 0
