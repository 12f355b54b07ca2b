"""
``reproduce``'s "beyond the paper" section: ri-apf-plus beside the paper's methods.

The section's counts come from the Monte-Carlo loop, whose forces are the batched kernel's
(:func:`ripf_nav.core.planning.batched_kernel.batched_forces`, as are ``simulate``'s).  They are
checked against the other kernel: the scalar one (:class:`FastCycle`, the node's per-cycle path
through ``NavigationSession``) run trial by trial on the same maps, with the point model and the
segment-disc events written here in float math.  A profile of that oracle shows it calls no
function of the batched kernel or of :mod:`ripf_nav.core.planning.fields` except the parameter and
state helpers listed in ``SHARED``, so a force bug of the batched kernel is in the section and
not in the oracle.  The line the section prints is marked as ours.
"""

import math
from pathlib import Path
import sys

import numpy as np

from ripf_nav.core.planning import batched_kernel
from ripf_nav.core.planning.batched_kernel import initial_state
from ripf_nav.core.planning.escape import cycle_time
from ripf_nav.core.planning.scalar_kernel import FastCycle
from ripf_nav.core.simulation import bench_runs
from ripf_nav.core.simulation.offline_loop import COLLISION, SUCCESS, TIMEOUT
from ripf_nav.io.config import effective_params
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.report.beyond import BEYOND_LABEL, beyond_the_paper, rotation_sign_changes

PLANNING = Path(batched_kernel.__file__).parent
#: The functions of the shared planning modules the scalar oracle may call: parameters and
#: state, no force
SHARED = {('batched_kernel.py', 'initial_state'), ('batched_kernel.py', 'keeps_direction'),
          ('batched_kernel.py', 'rotation_dwell_time'), ('escape.py', 'cycle_time'),
          ('escape.py', 'escape_scales'), ('escape.py', 'initial_escape')}


def disc_entry(px, py, dx, dy, cx, cy, radius):
    """Fraction t in [0, 1] at which (px, py) + t (dx, dy) first enters the disc, else inf."""
    ax, ay = px - cx, py - cy
    c = ax * ax + ay * ay - radius * radius
    if c <= 0.0:
        return 0.0
    a = dx * dx + dy * dy
    b = 2.0 * (dx * ax + dy * ay)
    disc = b * b - 4.0 * a * c
    if a <= 0.0 or disc < 0.0:
        return math.inf
    t = (-b - math.sqrt(disc)) / (2.0 * a)
    return t if 0.0 <= t <= 1.0 else math.inf


def scalar_trial(start, goal, centres, radii, params, sim):
    """
    One trial of the point model (SPEC 9) through the scalar kernel: outcome, length [m].

    Each cycle moves min(step, free distance) along F/|F| (none when F = 0); the first disc
    the segment enters (goal: success, obstacle plus robot radius: collision) ends the trial.
    """
    kernel = FastCycle()
    state = initial_state(params)
    x, y, yaw = (float(v) for v in start)
    gx, gy = (float(v) for v in goal)
    discs = [(float(c[0]), float(c[1]), float(r) + params.robot_radius)
             for c, r in zip(centres, radii)]
    tau = cycle_time(params, sim)
    length = 0.0
    for k in range(sim.max_cycles):
        state, cycle = kernel(state, (x, y), yaw, goal, centres, radii, params, None, k * tau)
        fx, fy = cycle.force.tolist()
        norm = math.hypot(fx, fy)
        if not (norm > 0.0 and math.isfinite(norm)):
            continue
        step = min(sim.step, float(cycle.free_distance))
        dx, dy = step * fx / norm, step * fy / norm
        goal_t = disc_entry(x, y, dx, dy, gx, gy, params.goal_tolerance)
        obstacle_t = min((disc_entry(x, y, dx, dy, *disc) for disc in discs), default=math.inf)
        if min(goal_t, obstacle_t) <= 1.0:
            return (COLLISION if obstacle_t <= goal_t else SUCCESS,
                    length + min(goal_t, obstacle_t) * step)
        length += step
        x, y, yaw = x + dx, y + dy, math.atan2(fy, fx)
    return TIMEOUT, length


def test_beyond_the_paper_counts_match_the_scalar_kernel_and_are_marked():
    scenario = load_scenario('random_dense')
    lines = []
    summary = beyond_the_paper(scenario, trials=3, seeds=1, log=lines.append, fixed=False)
    row = summary['table2']['per_seed'][0]['results']['ri-apf-plus']
    params, sim = effective_params(scenario, None, {'method': 'ri-apf-plus'})
    assert params.plus and params.escape and params.safe_step and sim.model == 'point'
    start, goal, centres, radii = bench_runs.bench_maps(scenario, 3, 0)
    called = set()

    def profile(frame, event, arg):
        if event == 'call':
            called.add((frame.f_code.co_filename, frame.f_code.co_name))

    sys.setprofile(profile)
    try:
        runs = [scalar_trial(*trial, params, sim) for trial in zip(start, goal, centres, radii)]
    finally:
        sys.setprofile(None)
    shared = {(Path(path).name, name) for path, name in called
              if Path(path).parent == PLANNING and Path(path).name != 'scalar_kernel.py'}
    assert ('scalar_kernel.py', '__call__') in {(Path(p).name, n) for p, n in called}
    assert shared <= SHARED, shared - SHARED
    outcomes = [outcome for outcome, _ in runs]
    assert row['success'] == outcomes.count(SUCCESS) > 0, (row, runs)
    assert row['collision'] == outcomes.count(COLLISION), (row, runs)
    assert row['timeout'] == outcomes.count(TIMEOUT), (row, runs)
    # the kernels agree to a few ulps a cycle (test_kernels), the lengths of 1,400-1,700
    # cycles to 1e-13; the row holds them rounded to 1e-6 m
    lengths = [length for outcome, length in runs if outcome == SUCCESS]
    np.testing.assert_allclose(row['path_length_mean_m'], np.mean(lengths), rtol=0, atol=1e-6)
    np.testing.assert_allclose(row['path_length_std_m'], np.std(lengths, ddof=1), rtol=0,
                               atol=1e-6)
    marked = [line for line in lines if 'ri-apf-plus' in line]
    assert marked and all(BEYOND_LABEL in line for line in marked), lines
    assert summary['label'] == BEYOND_LABEL and summary['fixed'] is None


def test_rotation_sign_changes_skips_zeros():
    assert rotation_sign_changes(np.array([0.1, 0.0, 0.2, -0.1, 0.0, -0.3, 0.2])) == 2
    assert rotation_sign_changes(np.zeros(4)) == 0
