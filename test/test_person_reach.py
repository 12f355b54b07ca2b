"""
``benchmarks/person_reach.py``: how close a standing person may be for the robot to move.

Oracle: the closed form of the passive check for a person beside the path of a robot at rest,
``d > r + R + 2 sigma + a T^2 / 2`` with ``T`` the latency plus one period plus the stopping
model's settle time from the speed tried (``MEASURED_BOUND``: 0.77 s at the 0.04 m/s row, 1.04 s
at 0.22 m/s), ``a`` = 2 m/s^2.  The docs' statement that no robot under the closed-loop bound
crosses ``pacing``'s lane rests on these numbers.
"""

from benchmarks.person_reach import (admissible_speed, DISTANCES, LATENCIES, measure, MODELS,
                                     PERIOD, PERSON_RADIUS, ROBOT_RADIUS, SHIPPED)
import pytest
from ripf_nav.core.safety.stopping import MEASURED_BOUND, StoppingParams

CREEP, FULL = MEASURED_BOUND[0], MEASURED_BOUND[-2]       # (speed, distance, settle) rows


def needed(latency, settle):
    """Return the centre distance beyond which a speed settling in ``settle`` s is admitted."""
    return PERSON_RADIUS + ROBOT_RADIUS + 2 * 0.01 + (latency + PERIOD + settle) ** 2


@pytest.mark.parametrize('latency', LATENCIES)
def test_the_admitted_speed_follows_the_closed_form_of_the_growth(latency):
    speeds = [admissible_speed(d, latency, StoppingParams()) for d in DISTANCES]
    assert speeds == sorted(speeds)                           # nearer never admits more
    for d, v in zip(DISTANCES, speeds):
        creep, full = needed(latency, CREEP[2]), needed(latency, FULL[2])
        if abs(d - creep) > 0.02:
            assert (v > 0.0) == (d > creep), (d, v, creep)      # it creeps (the 0.04 row)
        if abs(d - full) > 0.02:
            assert (v == FULL[0]) == (d > full), (d, v, full)


def test_pacing_cannot_be_crossed_under_the_closed_loop_bound_and_can_at_constant_decel():
    farthest = SHIPPED['pacing: walker to the crossing point, at most']
    for latency in LATENCIES[1:]:                # a 5 Hz scan is 0.1 s old on average
        assert admissible_speed(farthest, latency, StoppingParams()) == 0.0
    assert 0.0 < admissible_speed(farthest, 0.0, StoppingParams()) <= CREEP[0]   # a creep
    assert all(admissible_speed(farthest, latency, MODELS['decel 2.5']) == 0.22
               for latency in LATENCIES)
    assert measure()['admitted_speed_m_s']['closed_loop']['0.1'][DISTANCES.index(1.1)] == 0.0
