"""Harder map families: the random generator's near_goal field and the four shipped families."""

import dataclasses
import json
import re

from helpers import run_cli
import numpy as np
import pytest
from ripf_nav.core.simulation.scenarios import (parse_scenario, random_obstacles, RandomMapSpec,
                                                ScenarioError)
from ripf_nav.core.simulation.trial_stats import maps_digest
from ripf_nav.io.scenarios import load_scenario, shipped_scenarios
import yaml

FAMILIES = ('random_dense_60', 'random_large_radii', 'random_near_goal', 'random_small_region')

#: Maps digests computed with the generator before near_goal existed (commit 3ac2305).
DIGEST_RANDOM_DENSE = {0: '32723db7c123e860', 3: 'd9938efb0ce551ca'}   # 100 maps per seed
DIGEST_SPEC = '58e0959f5aa48856'   # SPEC_BEFORE, 50 maps, default_rng(7)
SPEC_BEFORE = RandomMapSpec(count=40, radius=(2.0, 6.0), region=(0, 100, 0, 100),
                            start_clearance=3.0)


@pytest.mark.parametrize('seed', sorted(DIGEST_RANDOM_DENSE))
def test_without_near_goal_the_maps_are_bit_identical_to_before(seed):
    centres, radii = load_scenario('random_dense').obstacles(100, seed)
    assert maps_digest(centres, radii) == DIGEST_RANDOM_DENSE[seed]


def test_a_spec_without_near_goal_draws_as_before_and_count_0_changes_nothing():
    for spec in (SPEC_BEFORE, dataclasses.replace(SPEC_BEFORE, near_goal_distance=8.0)):
        centres, radii = random_obstacles(spec, np.zeros(2), 50, np.random.default_rng(7),
                                          goal=np.array([90.0, 90.0]))
        assert maps_digest(centres, radii) == DIGEST_SPEC


def test_near_goal_discs_lie_within_the_distance_of_the_goal_and_clear_of_the_start():
    spec = RandomMapSpec(count=30, radius=(2.0, 2.0), region=(0, 120, 0, 120),
                         start_clearance=1.0, near_goal_count=3, near_goal_distance=8.0)
    goal = np.array([100.0, 100.0])
    centres, radii = random_obstacles(spec, np.zeros(2), 2000, np.random.default_rng(3), goal)
    assert centres.shape == (2000, 30, 2) and radii.shape == (2000, 30)
    near = np.linalg.norm(centres[:, 27:] - goal, axis=-1)
    assert near.max() <= 8.0
    # uniform in the disc: E[d^2] = R^2 / 2 and a quarter of the points within R / 2
    assert np.mean(near ** 2) / 64.0 == pytest.approx(0.5, abs=0.02)
    assert np.mean(near <= 4.0) == pytest.approx(0.25, abs=0.02)
    # the other 27 are the Table 2 generator's: spread over the region, not near the goal
    assert np.mean(np.linalg.norm(centres[:, :27] - goal, axis=-1) <= 8.0) < 0.02
    # a start close to the goal: the near-goal discs are re-drawn to keep clear of it
    start = np.array([96.0, 100.0])
    centres, radii = random_obstacles(spec, start, 200, np.random.default_rng(4), goal)
    assert np.all(np.linalg.norm(centres - start, axis=-1) > radii + 1.0)


BASE = {'name': 'x', 'start': {'x': 0, 'y': 0}, 'goal': {'x': 50, 'y': 50}}


def test_near_goal_parses_from_a_scenario_and_reaches_the_goal():
    scenario = parse_scenario({**BASE, 'random': {
        'count': 5, 'radius': 1.0, 'size': [60, 60], 'near_goal': {'count': 2, 'distance': 3}}})
    assert (scenario.random.near_goal_count, scenario.random.near_goal_distance) == (2, 3.0)
    centres, _ = scenario.obstacles(50, seed=1)
    assert np.all(np.linalg.norm(centres[:, 3:] - (50, 50), axis=-1) <= 3.0)


@pytest.mark.parametrize('near_goal,message', [
    ({'count': 6, 'distance': 8.0}, 'random.near_goal.count = 6: expected an integer from 0 to '
                                    'count (5)'),
    ({'count': -1, 'distance': 8.0}, 'random.near_goal.count = -1'),
    ({'count': 1.5, 'distance': 8.0}, 'random.near_goal.count = 1.5'),
    ({'count': 2, 'distance': -8.0}, 'random.near_goal.distance = -8.0: must be > 0'),
    ({'count': 2, 'distance': 0}, 'random.near_goal.distance = 0.0: must be > 0'),
    ({'count': 2, 'distance': 'far'}, "random.near_goal.distance = 'far': expected a number"),
    ({'count': 2}, 'random.near_goal.distance: missing'),
    ({'count': 2, 'distance': 1, 'radius': 3}, 'random.near_goal.radius: unknown field'),
    ([2, 8.0], 'random.near_goal = [2, 8.0]: expected a mapping'),
])
def test_bad_near_goal_values_name_the_field_and_value(near_goal, message):
    data = {**BASE, 'random': {'count': 5, 'radius': 1.0, 'size': [60, 60],
                               'near_goal': near_goal}}
    with pytest.raises(ScenarioError, match=re.escape(message)):
        parse_scenario(data, 'bad.yaml')


def test_the_four_families_are_shipped_and_each_changes_one_thing_of_table_2():
    assert set(FAMILIES) <= set(shipped_scenarios())
    base = load_scenario('random_dense')
    expected = {
        'random_dense_60': {'count': 60},
        'random_large_radii': {'radius': (2.0, 6.0)},
        'random_near_goal': {'near_goal_count': 3, 'near_goal_distance': 8.0},
        'random_small_region': {'region': (0.0, 100.0, 0.0, 100.0)},
    }
    for name, change in expected.items():
        family = load_scenario(name)
        with open(family.source) as stream:
            assert yaml.safe_load(stream)['description']
        assert family.params == base.params and family.limits == base.limits
        assert (family.start, family.goal) == (base.start, base.goal)
        differs = {k: v for k, v in family.random.__dict__.items()
                   if base.random.__dict__[k] != v}
        assert differs == change, name


def test_the_families_script_gives_what_bench_gives():
    # 400 cycles (40 m of the 141 m): the runs time out, their final positions are compared
    from benchmarks.ri_apf_plus_families import run_family
    report = run_family('random_near_goal', [2], trials=3, methods=('ri-apf-plus',),
                        overrides={'max_cycles': 400})
    result = run_cli('bench', '--scenario', 'random_near_goal', '--seed', '2', '--trials', '3',
                     '--method', 'ri-apf-plus', '--set', 'max_cycles=400', '--per-trial',
                     '--json')
    assert result.returncode == 0, result.stderr
    bench = json.loads(result.stdout)['results'][0]
    row = report['methods']['ri-apf-plus']
    assert row['success']['mean'] == bench['success']
    assert row['timeout'] == bench['timeout'] and row['collision'] == bench['collision']
    assert report['maps'] == 3 and sum(report['no_path'].values()) == 3
    goal = np.array([100.0, 100.0])
    assert report['failures'], 'expected timeouts to compare final positions'
    for failure in report['failures']:
        trial = bench['per_trial'][failure['map']]
        assert trial['outcome'] == failure['outcome']
        distance = np.linalg.norm(np.array(trial['final_position']) - goal)
        assert failure['final_distance_to_goal_m'] == pytest.approx(distance, abs=1e-3)


def test_a_written_scenario_keeps_near_goal():
    from ripf_nav.report.sensitivity import scenario_yaml
    family = load_scenario('random_near_goal')
    again = parse_scenario(scenario_yaml(family), 'written.yaml')
    assert again.random == family.random
