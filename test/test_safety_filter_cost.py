"""
``benchmarks/safety_filter_cost`` counts what it times.

The batched kernel's 200 trials equal the scalar filter's results, the lane it leaves included
(it once compared four of the five fields, so every trial read as different once ``leaving``
was added).
"""

from benchmarks.safety_filter_cost import measure


def test_the_cost_benchmark_finds_both_kernels_equal_and_times_each_state():
    report = measure(calls=60)
    results = report['results']
    assert results['batched_equals_scalar'] == '200/200'
    assert sum(s['calls'] for s in results['filter_by_state'].values()) == 60
    assert {'braking', 'yielding'} <= set(results['filter_by_state'])
    assert results['filter_median_us'] > 0 and results['ratio_vs_cycle_same_scene'] > 0
