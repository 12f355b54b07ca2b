"""
Stopping models (ripf_nav.core.safety.stopping) against the closed loop they bound.

Oracles: stops measured here in the closed loop of the uncertain robot under the adaptive
controller (:func:`ripf_nav.core.control.stopping_response.stopping_response`), at commands,
turn rates and stop times off the benchmark's grid; the closed forms v^2 / (2 a) and v / a.
"""

import math

from hypothesis import given, strategies as st
import numpy as np
import pytest
from ripf_nav.core.control.stopping_response import stopping_response
from ripf_nav.core.control.velocity_tracking import make_tracking_setup, UncertaintyParams
from ripf_nav.core.safety.stopping import (MEASURED_BOUND, stopping_distance, stopping_time,
                                           StoppingParams)
from ripf_nav.core.schema import ParameterError

MEASURED = StoppingParams()


@pytest.mark.parametrize('command, cruise, disturbance', [
    ((0.13, 0.0), 2.2, 'sinusoid'), ((0.21, 0.5), 0.7, 'sinusoid'),
    ((0.19, 0.0), 1.7, 'random'), ((0.07, 2.0), 2.9, 'random'), ((0.22, 0.0), 0.3, 'sinusoid')])
def test_the_measured_bound_holds_for_stops_off_its_grid(command, cruise, disturbance):
    setup = make_tracking_setup(uncertainty=UncertaintyParams(disturbance=disturbance),
                                duration=cruise + 4.0, rng=np.random.default_rng(7))
    stop = stopping_response(command, cruise, setup=setup)
    assert stop.speed > 0.02                      # a stop from motion, not from rest
    assert stop.distance > 0.005 and stop.settle_time > 0.0
    assert stop.distance <= stopping_distance(stop.speed, MEASURED)
    assert stop.settle_time <= stopping_time(stop.speed, MEASURED)


def test_the_controller_settles_so_a_constant_deceleration_predicts_too_short_a_stop():
    stop = stopping_response((0.19, 0.0), 3.0)
    assert 0.17 < stop.speed < 0.21
    assert 0.6 < stop.peak_deceleration < 1.0            # about 0.8 m/s^2 at its peak
    naive = StoppingParams(model='decel', deceleration=0.8)
    assert stop.distance > 2.0 * stopping_distance(stop.speed, naive)
    assert stop.settle_time > 2.0 * stopping_time(stop.speed, naive)


def test_constant_deceleration_is_the_closed_form():
    params = StoppingParams(model='decel', deceleration=2.5)
    assert stopping_distance(0.22, params) == pytest.approx(0.22 ** 2 / 5.0)
    assert stopping_time(-0.22, params) == pytest.approx(0.22 / 2.5)
    assert np.allclose(stopping_distance(np.array([0.0, 0.1]), params), [0.0, 0.002])


@given(st.floats(0.0, 0.5), st.floats(0.0, 0.5),
       st.sampled_from(['closed_loop', 'decel']))
def test_bounds_grow_with_speed_and_are_finite(a, b, model):
    params = StoppingParams(model=model, deceleration=1.0)
    low, high = sorted((a, b))
    assert 0.0 <= stopping_distance(low, params) <= stopping_distance(high, params)
    assert 0.0 <= stopping_time(low, params) <= stopping_time(high, params)
    assert math.isfinite(stopping_distance(high, params) + stopping_time(high, params))


def test_the_table_is_monotone_and_nan_stays_nan():
    table = np.asarray(MEASURED_BOUND)
    assert table.shape == (11, 3) and np.all(np.diff(table, axis=0) >= 0.0)
    # a robot creeping under the 0.02 m/s 'stationary' line still has a stop ahead of it
    assert stopping_distance(0.019, MEASURED) == stopping_distance(0.04, MEASURED) > 0.01
    assert math.isnan(stopping_distance(math.nan, MEASURED))
    assert math.isnan(stopping_time(math.inf, MEASURED))


@pytest.mark.parametrize('values, name', [({'deceleration': 0.0}, 'deceleration'),
                                          ({'deceleration': -1.0}, 'deceleration'),
                                          ({'deceleration': 2.6}, 'deceleration'),
                                          ({'model': 'magic'}, 'model')])
def test_bad_stopping_parameters_are_refused_in_one_line_naming_them(values, name):
    with pytest.raises(ParameterError) as error:
        StoppingParams(**values)
    message = str(error.value)
    assert message.startswith(f'{name} = ') and '\n' not in message
