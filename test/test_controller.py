"""
Tests of the adaptive controller (20)-(25) and the tracking loop.

The Lyapunov bound (28)-(29), error bounds under 50 % mismatch and disturbances, baselines,
and a sign-flipped law that must fail.
"""

import dataclasses
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from ripf_nav.core.control.controller import (controller_step, controller_step_prepared,
                                              ControllerParams, initial_controller_state,
                                              prepare_controller, rho, rho_integral)
from ripf_nav.core.control.dynamics import input_matrix, parameter_vector, RobotParams
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, lyapunov_value,
                                                     make_tracking_setup, simulate_tracking,
                                                     tracking_step, true_robot, UncertaintyParams)
from ripf_nav.core.schema import ParameterError

NOMINAL = RobotParams()
SPEC_GAINS = ControllerParams()
# SPEC 9's gains miss |e1| < 0.01 m/s after 2 s (max ~0.014-0.016 m/s with b1 = 0.05 N); these
# meet it: stiffer damping, faster mass adaptation and faster robust-bound growth.
TUNED_GAINS = ControllerParams(damping_gains=(5.0, 0.1), adaptation_gains=(100.0, 0.1, 0.1),
                               robust_gains=(5.0, 0.5))


def smooth_reference(t):
    return 0.1 + 0.05 * math.sin(0.5 * t), 0.5 * math.sin(0.3 * t)


def run(kind='sinusoid', gains=TUNED_GAINS, mode='adaptive', duration=20.0, seed=0,
        mismatch=0.5, adaptation_sign=-1.0):
    unc = UncertaintyParams(mass_mismatch=mismatch, inertia_mismatch=mismatch, com_offset=-0.01,
                            disturbance=kind, disturbance_bounds=(0.05, 0.002),
                            disturbance_seed=seed, disturbance_step_time=5.0)
    setup = make_tracking_setup(NOMINAL, unc, dataclasses.replace(gains, mode=mode), duration,
                                adaptation_sign=adaptation_sign)
    with np.errstate(all='ignore'):
        return simulate_tracking(smooth_reference, duration, 0.01, setup), setup


def rms(record):
    return np.sqrt(np.mean(record['e'] ** 2, axis=0))


@pytest.mark.parametrize('gains', [SPEC_GAINS, TUNED_GAINS], ids=['spec', 'tuned'])
@pytest.mark.parametrize('kind', ['sinusoid', 'random', 'step'])
def test_lyapunov_bound_holds_throughout_a_disturbed_run(kind, gains):
    record, setup = run(kind, gains)
    assert not record['torque_saturated'].any()        # the proof assumes no saturation
    assert np.all(record['V_max'] <= record['V_bound'] + 1e-12)
    # what V <= bound implies for each estimate (28): |g_i - g_hat_i| <= sqrt(2 lambda_i Vb)
    bound = record['V_bound'][:, None]
    g = parameter_vector(setup.true_robot)
    lam, kappa = np.array(gains.adaptation_gains), np.array(gains.robust_gains)
    assert np.all(np.abs(record['g_hat'] - g) <= np.sqrt(2 * lam * bound) + 1e-12)
    assert np.all(np.abs(record['b_hat'] - (0.05, 0.002)) <= np.sqrt(2 * kappa * bound) + 1e-12)
    assert np.all(np.isfinite(record['state']))


@pytest.mark.parametrize('kind,seed', [('sinusoid', 0), ('step', 0), ('random', 0),
                                       ('random', 1), ('random', 2)])
def test_tracking_error_bounds_with_50_percent_mismatch(kind, seed):
    record, _ = run(kind, TUNED_GAINS, duration=30.0, seed=seed)
    late = record['t'] > 2.0
    e_max = record['e_abs_max'][late].max(axis=0)
    assert e_max[0] < 0.01 and e_max[1] < 0.05, e_max
    assert np.all(record['b_hat'] >= 0.0) and np.all(record['b_hat'] < 1.0)
    assert np.all(record['g_hat'][:, :2] > 0.0)          # estimates of m_bar, I_bar stay physical


def spec_rho_integral(t, gains):
    """
    Return int_0^t rho of (24) in closed form.

    rho0 e^(-c t) until it meets the floor, then the floor (ControllerParams; written here,
    not taken from the controller).
    """
    c, rho0, floor = gains.rho_decay, gains.rho_initial, gains.rho_floor
    t_floor = math.log(rho0 / floor) / c if floor > 0.0 else math.inf
    t = np.asarray(t, float)
    return rho0 / c * (1.0 - np.exp(-c * np.minimum(t, t_floor))) \
        + floor * np.maximum(t - t_floor, 0.0)


@pytest.mark.parametrize('gains', [SPEC_GAINS, TUNED_GAINS], ids=['spec', 'tuned'])
def test_dissipation_inequality_of_29_holds_on_every_window(gains):
    """
    Check the dissipation inequality (29) integrated over any window [t1, t2].

    The inequality is

        V(t2) - V(t1) + int k_d1 e1^2 + k_d2 e2^2 dt <= (b1 + b2) int rho dt,

    with V from (28) computed here from the recorded e, g_hat, b_hat and the true parameters,
    and int rho in closed form.  It bounds the tracking error by the gains (e in L2, the
    only quantitative result of the proof) and fails for a wrong damping term, a wrong
    update law or a V that rises faster than the disturbance allows.
    """
    record, setup = run('sinusoid', gains, duration=30.0)
    g = parameter_vector(setup.true_robot)               # (m_bar, I_bar, m d); M = diag of 2
    lam, kappa = np.array(gains.adaptation_gains), np.array(gains.robust_gains)
    kd, b = np.array(gains.damping_gains), np.array((0.05, 0.002))
    t, e = record['t'], record['e']
    V = (0.5 * (e ** 2 @ g[:2]) + 0.5 * np.sum((g - record['g_hat']) ** 2 / lam, axis=1)
         + np.sum((record['b_hat'] - b) ** 2 / (2 * kappa), axis=1))
    dissipated = e ** 2 @ kd
    D = np.concatenate([[0.0], np.cumsum(0.5 * (dissipated[1:] + dissipated[:-1])
                                         * np.diff(t))])
    R = b.sum() * spec_rho_integral(t, gains)
    k = np.arange(0, len(t), 50)                         # every pair of 0.5 s marks
    lhs = (V[k][None, :] - V[k][:, None]) + (D[k][None, :] - D[k][:, None])
    allowed = R[k][None, :] - R[k][:, None]
    later = k[None, :] > k[:, None]
    # e and (g_hat, b_hat) are sampled half a sub-step apart: 2e-5 J of slack for that
    excess = (lhs - allowed)[later]
    assert excess.max() <= 2e-5, excess.max()


def test_characterisation_spec_gains_miss_the_linear_bound_early():
    """
    Check that SPEC 9's gains miss the 0.01 m/s bound on |e1| early: a characterisation.

    Characterisation, not a paper number: with SPEC 9's gains, max |e1| after 2 s was
    0.014-0.016 m/s (recorded from this run at commit f942542 on 2026-12-16), above the
    0.01 m/s the tuned gains meet; that finding is why TUNED_GAINS exist.  A change means the
    controller changed: see REPRODUCTION.md before moving it.
    """
    record, _ = run('sinusoid', SPEC_GAINS, duration=30.0)
    e_max = record['e_abs_max'][record['t'] > 2.0].max(axis=0)
    assert e_max[1] < 0.05
    assert e_max[0] > 0.01, e_max


@pytest.mark.parametrize('gains', [SPEC_GAINS, TUNED_GAINS], ids=['spec', 'tuned'])
@pytest.mark.parametrize('kind', ['sinusoid', 'random', 'step'])
def test_adaptive_law_beats_the_adaptation_off_baseline(kind, gains):
    adaptive, _ = run(kind, gains, 'adaptive', duration=30.0)
    fixed, _ = run(kind, gains, 'fixed', duration=30.0)
    assert np.all(rms(adaptive) < rms(fixed)), (rms(adaptive), rms(fixed))
    np.testing.assert_array_equal(fixed['g_hat'], np.broadcast_to(fixed['g_hat'][0],
                                                                  fixed['g_hat'].shape))
    assert np.all(fixed['b_hat'] == 0.0)


def test_oracle_computed_torque_tracks_up_to_the_zero_order_hold_error():
    """
    Check that the oracle's error halves with the sub-step (zero-order hold error only).

    Exact parameters, no disturbance: what is left is the first-order error of holding
    the torque over a sub-step, so it must halve when the sub-step does.
    """
    _, setup = run('none', TUNED_GAINS, 'oracle', duration=10.0)
    late = []
    for substep in (1e-3, 5e-4):
        record = simulate_tracking(smooth_reference, 10.0, 0.01, setup, substep_dt=substep)
        late.append(np.abs(record['e'][record['t'] > 2.0]).max())
    assert late[0] < 1e-4
    assert 1.6 < late[0] / late[1] < 2.4


def test_sign_flipped_update_law_breaks_the_lyapunov_bound():
    fast = dataclasses.replace(TUNED_GAINS, adaptation_gains=(1000.0, 1.0, 1.0))
    good, setup = run('sinusoid', fast, duration=20.0)
    flipped, _ = run('sinusoid', fast, duration=20.0, adaptation_sign=+1.0)
    assert np.all(good['V_max'] <= good['V_bound'] + 1e-12)
    assert np.max(flipped['V_max'] / flipped['V_bound']) > 2.0
    m_bar = parameter_vector(setup.true_robot)[0]
    assert abs(good['g_hat'][-1, 0] - m_bar) < abs(good['g_hat'][0, 0] - m_bar)
    assert flipped['g_hat'][-1, 0] < 0.0                 # a negative mass estimate: diverged


def test_runs_are_reproducible_from_the_seed():
    a, _ = run('random', duration=5.0, seed=4)
    b, _ = run('random', duration=5.0, seed=4)
    c, _ = run('random', duration=5.0, seed=5)
    for key in ('state', 'e', 'g_hat', 'b_hat', 'tau', 'V'):
        np.testing.assert_array_equal(a[key], b[key])
    assert not np.array_equal(a['state'], c['state'])


def test_tracking_step_is_a_zero_order_hold_over_its_substeps():
    setup = make_tracking_setup(uncertainty=UncertaintyParams(disturbance='random'))
    state = initial_tracking_state(setup, pose=(1.0, 2.0, 0.3))
    once, diag = tracking_step(state, (0.15, 0.4), 0.02, 20, setup)
    stepped = state
    for _ in range(20):
        stepped, _ = tracking_step(stepped, (0.15, 0.4), 0.001, 1, setup)
    np.testing.assert_allclose(once.robot, stepped.robot, rtol=1e-12, atol=1e-15)
    assert once.time == pytest.approx(0.02)
    assert diag.V_max >= diag.V and not diag.torque_saturated
    assert state.robot == (1.0, 2.0, 0.3, 0.0, 0.0)       # the input state is untouched
    with pytest.raises(ValueError, match='n_substeps'):
        tracking_step(state, (0.1, 0.0), 0.01, 0, setup)


def test_filter_is_exact_first_order_and_commands_are_saturated():
    params = dataclasses.replace(SPEC_GAINS, mode='fixed', limit_to_wheel_speed=False)
    state = initial_controller_state(NOMINAL, params)
    for _ in range(100):
        state, _, info = controller_step(state, (0.0, 0.0), (1.0, -9.0), 1e-3, NOMINAL, NOMINAL,
                                         params)
    t, tf = 0.1, params.filter_time_constant
    expected = np.array([0.22, -2.84]) * (1 - math.exp(-t / tf))
    np.testing.assert_allclose(state.u_d, expected, rtol=1e-12)
    np.testing.assert_allclose(info.u_d_dot, (np.array([0.22, -2.84]) - info.u_d) / tf)


def test_commands_are_scaled_to_what_the_wheels_can_reach():
    params = dataclasses.replace(SPEC_GAINS, mode='fixed')
    state = initial_controller_state(NOMINAL, params)
    _, _, info = controller_step(state, (0.0, 0.0), (0.22, 1.0), 1e-3, NOMINAL, NOMINAL, params)
    commanded = np.array(info.u_d_dot) * params.filter_time_constant   # u_d(0) = 0
    rim = NOMINAL.wheel_radius * NOMINAL.max_wheel_speed
    assert abs(commanded[0]) + NOMINAL.half_axle * abs(commanded[1]) == pytest.approx(rim)
    assert commanded[1] / commanded[0] == pytest.approx(1.0 / 0.22)     # curvature kept


@pytest.mark.parametrize('limit', [True, False])
def test_full_speed_commands_do_not_wind_up_the_bound_estimates(limit):
    """The planner mostly asks for v_max = 0.22 m/s, beyond the wheels' 0.197 m/s."""
    params = dataclasses.replace(SPEC_GAINS, limit_to_wheel_speed=limit)
    setup = make_tracking_setup(NOMINAL, UncertaintyParams(), params, 60.0)
    record = simulate_tracking(lambda t: (0.22, 0.0), 60.0, 0.01, setup)
    held = bool(np.all(record['V_max'] <= record['V_bound'] + 1e-12))
    if limit:
        assert held and record['b_hat'][-1, 0] < 0.2
    else:                                            # e1 stays near -0.023 m/s: b_hat grows
        assert not held and record['b_hat'][-1, 0] > 1.0


def test_wheel_torques_are_b_inverse_of_tau_bar_and_match_the_prepared_path():
    truth = true_robot(NOMINAL, UncertaintyParams())
    state = initial_controller_state(NOMINAL, SPEC_GAINS, (0.05, 0.1))
    new, torques, info = controller_step(state, (0.08, 0.3), (0.1, 0.2), 1e-3, NOMINAL, truth,
                                         SPEC_GAINS, (0.05, 0.002))
    np.testing.assert_allclose(input_matrix(NOMINAL) @ np.array(torques), info.tau_bar,
                               rtol=1e-12)
    prepared = prepare_controller(NOMINAL, truth, SPEC_GAINS, (0.05, 0.002))
    assert controller_step_prepared(state, (0.08, 0.3), (0.1, 0.2), 1e-3, prepared) == \
        (new, torques, info)
    assert info.e == pytest.approx((0.03, 0.2))
    assert state.g_hat == pytest.approx(tuple(0.5 * parameter_vector(NOMINAL)))


def test_v_matches_equation_28_at_the_start():
    setup = make_tracking_setup(uncertainty=UncertaintyParams(disturbance_bounds=(0.05, 0.002)))
    state = initial_tracking_state(setup)
    g = parameter_vector(setup.true_robot)
    g0 = 0.5 * parameter_vector(NOMINAL)
    lam, kappa = np.array(SPEC_GAINS.adaptation_gains), np.array(SPEC_GAINS.robust_gains)
    expected = (0.5 * np.sum((g - g0) ** 2 / lam)
                + np.sum(np.array([0.05, 0.002]) ** 2 / (2 * kappa)))
    assert lyapunov_value(state, setup) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize('schedule,limit', [('exponential', 0.5), ('inverse_square', 0.05)])
@pytest.mark.parametrize('floor', [0.0, 0.005])
def test_rho_integral_matches_quadrature(schedule, limit, floor):
    params = ControllerParams(rho_schedule=schedule, rho_floor=floor)
    ts = np.linspace(0.0, 40.0, 400001)
    values = np.array([rho(t, params) for t in ts])
    assert values.min() >= floor and values.max() == pytest.approx(0.05)
    quadrature = np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(ts))
    assert rho_integral(40.0, params) == pytest.approx(quadrature, rel=1e-7)
    if floor == 0.0:                                   # the paper: finite integral
        assert rho_integral(1e9, params) == pytest.approx(limit, rel=1e-6)
    else:                                              # the floor: linear growth
        assert rho_integral(1e4 + 1.0, params) - rho_integral(1e4, params) == \
            pytest.approx(floor)
    state = initial_controller_state(NOMINAL, params)
    for _ in range(700):
        state, _, _ = controller_step(state, (0.0, 0.0), (0.1, 0.0), 0.01, NOMINAL, NOMINAL,
                                      params)
    assert state.rho_integral == pytest.approx(rho_integral(7.0, params), rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize('floor', [0.0, 0.005])
def test_long_runs_need_the_rho_floor(floor):
    """With rho -> 0 the sampled robust term chatters and b_hat (non-decreasing) winds up."""
    gains = dataclasses.replace(SPEC_GAINS, rho_floor=floor)
    record, _ = run('random', gains, duration=300.0)
    late = record['t'] > 250.0
    held = bool(np.all(record['V_max'] <= record['V_bound'] + 1e-12))
    if floor > 0.0:
        assert held and record['e_abs_max'][late].max() < 0.005
    else:
        assert not held and record['e_abs_max'][late, 1].max() > 0.01


def test_bound_estimates_can_be_projected():
    gains = dataclasses.replace(TUNED_GAINS, bound_estimate_limit=(0.06, 0.003))
    record, _ = run('step', gains, duration=20.0)
    assert record['b_hat'].max(axis=0) == pytest.approx((0.06, 0.003))
    assert np.all(record['V_max'] <= record['V_bound'] + 1e-12)   # limits >= (b1, b2)


@settings(max_examples=60, deadline=None)
@given(velocity=st.tuples(st.floats(-1, 1), st.floats(-5, 5)),
       command=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
       mode=st.sampled_from(['adaptive', 'fixed', 'oracle']))
def test_controller_outputs_are_finite_and_commands_within_limits(velocity, command, mode):
    params = ControllerParams(mode=mode)
    state = initial_controller_state(NOMINAL, params)
    new, torques, info = controller_step(state, velocity, command, 1e-3, NOMINAL, NOMINAL,
                                         params)
    assert all(math.isfinite(x) for x in (*torques, info.V, *new.g_hat, *new.b_hat))
    assert abs(new.u_d[0]) <= params.v_max and abs(new.u_d[1]) <= params.omega_max
    assert new.b_hat[0] >= 0.0 and new.b_hat[1] >= 0.0


def test_controller_parameters_are_validated():
    with pytest.raises(ParameterError, match='mode'):
        ControllerParams(mode='pid')
    with pytest.raises(ParameterError, match='damping_gains'):
        ControllerParams(damping_gains=(0.0, 1.0))
    with pytest.raises(ParameterError, match='adaptation_gains'):
        ControllerParams(adaptation_gains=(1.0, 1.0))
