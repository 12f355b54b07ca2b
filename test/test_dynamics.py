"""
Test the differential-drive model (1)-(3) against closed forms and a Newton-Euler derivation.

The oracles are closed forms and an independent derivation, not the implementation's formulas.
"""

import dataclasses
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from ripf_nav.core.control.dynamics import (coriolis_matrix, dynamics_derivative, dynamics_step,
                                            dynamics_step_floats, input_matrix,
                                            input_matrix_inverse, mass_matrix, parameter_vector,
                                            plant_constants, quantise_command, reflected_inertia,
                                            reflected_mass, regressor, RobotParams, wheel_speeds)
from ripf_nav.core.control.velocity_tracking import (disturbance, disturbance_table, true_robot,
                                                     UncertaintyParams)
from ripf_nav.core.schema import ParameterError

BURGER = RobotParams()
OFFSET = RobotParams(com_offset=-0.01)
UNLIMITED = RobotParams(max_wheel_speed=1e5)        # closed forms without the speed governor
finite = st.floats(-5.0, 5.0, allow_nan=False)


def newton_euler_wheel_torques(robot, v, omega, v_dot, omega_dot):
    """
    Return the wheel torques that produce (v_dot, omega_dot), from first principles.

    Chassis (with the wheel masses) of mass m, yaw inertia I_c about the CoM at d ahead of
    the axle; ground traction f_R, f_L and a lateral constraint force lam at the axle; each
    wheel obeys I_w phi_ddot = tau - r f with phi_dot = (v +- b omega) / r.
    """
    m, ic, r, b, iw, d = (robot.mass, robot.yaw_inertia, robot.wheel_radius,
                          robot.half_axle, robot.wheel_inertia, robot.com_offset)
    lam = m * (v * omega + d * omega_dot)                 # lateral Newton at the CoM
    traction_sum = m * (v_dot - d * omega ** 2)           # longitudinal Newton at the CoM
    traction_diff = (ic * omega_dot + d * lam) / b        # yaw about the CoM
    f_r, f_l = 0.5 * (traction_sum + traction_diff), 0.5 * (traction_sum - traction_diff)
    tau_r = r * f_r + iw * (v_dot + b * omega_dot) / r
    tau_l = r * f_l + iw * (v_dot - b * omega_dot) / r
    return np.array([tau_r, tau_l])


def test_nominal_numbers_match_spec_1_1():
    robot = RobotParams(com_offset=-0.01)
    assert reflected_mass(robot) == pytest.approx(0.921, abs=5e-4)
    assert reflected_inertia(robot) == pytest.approx(2.70e-3, abs=5e-6)
    np.testing.assert_allclose(input_matrix_inverse(robot),
                               [[0.0165, 0.2062], [0.0165, -0.2062]], atol=1e-4)
    np.testing.assert_allclose(input_matrix(robot) @ input_matrix_inverse(robot), np.eye(2),
                               atol=1e-12)
    assert np.linalg.det(input_matrix(robot)) == pytest.approx(-2 * 0.08 / 0.033 ** 2)


def model_inertias(robot, states):
    """
    Return the inertia matrix the model integrates at each of ``states`` ``(K, 5)``, identified.

    By (3), u_dot(tau) - u_dot(0) = M(q, q_dot)^-1 B tau: the two unit torque pairs give
    M^-1 B column by column (exact, the map is affine in tau), so M = B (M^-1 B)^-1.  This reads
    the inertia off dynamics_derivative, which is what the simulations integrate, rather than
    off mass_matrix, which cannot see the state.  Also returns the drift u_dot at zero torque.
    """
    torques = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    u_dot = dynamics_derivative(np.repeat(states, 3, axis=0), np.tile(torques, (len(states), 1)),
                                [0.0, 0.0], robot)[:, 3:].reshape(len(states), 3, 2)
    response = np.swapaxes(u_dot[:, 1:] - u_dot[:, :1], 1, 2)      # columns: M^-1 B e_j
    return input_matrix(robot) @ np.linalg.inv(response), u_dot[:, 0]


@settings(max_examples=50)          # an algebraic identity: 50 states are plenty
@given(pose=st.tuples(finite, finite, st.floats(-math.pi, math.pi)),
       velocity=st.tuples(st.floats(-0.3, 0.3), st.floats(-3.0, 3.0)), d=st.floats(-0.05, 0.05))
def test_property_1_mdot_minus_2c_is_skew_symmetric(pose, velocity, d):
    """
    Property 1 for the matrices the model integrates: M_dot = 0, and so M_dot - 2C = -2C is skew.

    M identified from the model's response at a drawn state (pose and velocity) equals M at the
    origin at rest and mass_matrix: it depends on neither q nor q_dot, so M_dot = 0 along every
    trajectory.  C is the one the model applies: C(omega) u equals minus the model's drift
    M u_dot at zero torque.
    """
    robot = RobotParams(com_offset=d)
    state = np.array([*pose, *velocity])
    (inertia, at_rest), (drift, _) = model_inertias(robot, np.stack([state, np.zeros(5)]))
    np.testing.assert_allclose(inertia, at_rest, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(inertia, mass_matrix(robot), rtol=1e-9, atol=1e-12)
    m_dot = np.zeros((2, 2))                     # what the two lines above established
    omega, u = state[4], state[3:]
    np.testing.assert_allclose(coriolis_matrix(robot, omega) @ u, -inertia @ drift,
                               rtol=1e-9, atol=1e-12)
    skew = m_dot - 2.0 * coriolis_matrix(robot, omega)
    np.testing.assert_allclose(skew + skew.T, 0.0, atol=1e-15)
    x = np.array([0.3, -1.7])
    assert x @ skew @ x == pytest.approx(0.0, abs=1e-15)


@given(omega=finite, xi=st.tuples(finite, finite), xi_dot=st.tuples(finite, finite),
       d=st.floats(-0.05, 0.05))
def test_property_2_regressor_is_linear_in_parameters(omega, xi, xi_dot, d):
    robot = RobotParams(com_offset=d)
    lhs = mass_matrix(robot) @ np.array(xi_dot) + coriolis_matrix(robot, omega) @ np.array(xi)
    rhs = regressor(omega, xi, xi_dot) @ parameter_vector(robot)
    np.testing.assert_allclose(rhs, lhs, rtol=1e-12, atol=1e-12)


@given(v=finite, omega=finite, v_dot=finite, omega_dot=finite, d=st.floats(-0.05, 0.05))
def test_model_matches_independent_newton_euler_derivation(v, omega, v_dot, omega_dot, d):
    robot = RobotParams(com_offset=d)
    torques = newton_euler_wheel_torques(robot, v, omega, v_dot, omega_dot)
    generalised = input_matrix(robot) @ torques
    u, u_dot = np.array([v, omega]), np.array([v_dot, omega_dot])
    expected = mass_matrix(robot) @ u_dot + coriolis_matrix(robot, omega) @ u
    np.testing.assert_allclose(generalised, expected, rtol=1e-9, atol=1e-9)
    deriv = dynamics_derivative([0.0, 0.0, 0.3, v, omega], torques, [0.0, 0.0], robot)
    np.testing.assert_allclose(deriv[3:], u_dot, rtol=1e-8, atol=1e-8)


def test_regressor_and_coriolis_vectorise_over_a_batch():
    rng = np.random.default_rng(3)
    omega, xi, xi_dot = rng.normal(size=7), rng.normal(size=(7, 2)), rng.normal(size=(7, 2))
    batch = regressor(omega, xi, xi_dot)
    assert batch.shape == (7, 2, 3) and coriolis_matrix(OFFSET, omega).shape == (7, 2, 2)
    for i in range(7):
        np.testing.assert_array_equal(batch[i], regressor(omega[i], xi[i], xi_dot[i]))


def test_constant_equal_torques_from_rest_give_uniform_acceleration_on_a_line():
    tau, dt, steps = 0.002, 1e-3, 1000
    state = np.zeros(5)
    for _ in range(steps):
        state = dynamics_step(state, [tau, tau], [0.0, 0.0], dt, BURGER)
    t = dt * steps
    accel = 2 * tau / (BURGER.wheel_radius * reflected_mass(BURGER))
    np.testing.assert_allclose(state, [0.5 * accel * t ** 2, 0.0, 0.0, accel * t, 0.0],
                               atol=1e-12)


def test_pure_spin_from_rest():
    tau, dt, steps = 1e-4, 1e-3, 800
    state = np.array([1.0, 2.0, 0.5, 0.0, 0.0])
    for _ in range(steps):
        state = dynamics_step(state, [tau, -tau], [0.0, 0.0], dt, BURGER)
    t = dt * steps
    alpha = 2 * BURGER.half_axle * tau / (BURGER.wheel_radius * reflected_inertia(BURGER))
    np.testing.assert_allclose(state, [1.0, 2.0, 0.5 + 0.5 * alpha * t ** 2, 0.0, alpha * t],
                               atol=1e-12)


def test_constant_torques_give_the_fresnel_closed_form():
    """
    Check constant unequal torques from rest against the Fresnel closed form (d = 0).

    d = 0, tau_R != tau_L from rest: v = a t, omega = alpha t, theta = alpha t^2 / 2, and
    x = (a/alpha) sin(theta), y = (a/alpha) (1 - cos(theta)).
    """
    tau_r, tau_l, dt, steps = 3e-3, 1e-3, 1e-3, 2000
    state = (0.0,) * 5
    plant = plant_constants(UNLIMITED)
    for _ in range(steps):
        state = dynamics_step_floats(state, tau_r, tau_l, 0.0, 0.0, dt, plant)
    t = dt * steps
    r, b = UNLIMITED.wheel_radius, UNLIMITED.half_axle
    a = (tau_r + tau_l) / (r * reflected_mass(UNLIMITED))
    alpha = b * (tau_r - tau_l) / (r * reflected_inertia(UNLIMITED))
    theta = 0.5 * alpha * t ** 2
    expected = [a / alpha * math.sin(theta), a / alpha * (1 - math.cos(theta)), theta,
                a * t, alpha * t]
    np.testing.assert_allclose(state, expected, rtol=1e-9, atol=1e-10)


def test_coriolis_terms_do_no_work_energy_is_conserved_with_zero_torque():
    robot = dataclasses.replace(OFFSET, max_wheel_speed=1e5)
    state = np.array([0.0, 0.0, 0.0, 0.15, 1.5])

    def energy(s):
        return 0.5 * (reflected_mass(robot) * s[3] ** 2 + reflected_inertia(robot) * s[4] ** 2)

    e0 = energy(state)
    for _ in range(3000):
        state = dynamics_step(state, [0.0, 0.0], [0.0, 0.0], 1e-3, robot)
    assert abs(state[3] - 0.15) > 1e-4          # d != 0 really couples v and omega
    assert energy(state) == pytest.approx(e0, rel=1e-10)


def test_viscous_friction_decays_exponentially():
    robot = RobotParams(linear_friction=0.2)
    state = (0.0, 0.0, 0.0, 0.1, 0.0)
    for _ in range(1000):
        state = dynamics_step_floats(state, 0.0, 0.0, 0.0, 0.0, 1e-3, plant_constants(robot))
    assert state[3] == pytest.approx(0.1 * math.exp(-0.2 / reflected_mass(robot)), rel=1e-10)


def test_disturbance_enters_with_the_sign_of_eq_3():
    deriv = dynamics_derivative(np.zeros(5), [0.0, 0.0], [0.1, 0.002], BURGER)
    assert deriv[3] == pytest.approx(-0.1 / reflected_mass(BURGER))
    assert deriv[4] == pytest.approx(-0.002 / reflected_inertia(BURGER))


def test_torque_saturation_and_wheel_speed_limit():
    stepped = dynamics_step(np.zeros(5), [50.0, 50.0], [0.0, 0.0], 1e-3, BURGER)
    limited = dynamics_step(np.zeros(5), [1.4, 1.4], [0.0, 0.0], 1e-3, BURGER)
    np.testing.assert_allclose(stepped, limited)
    state = np.zeros(5)
    for _ in range(200):
        state = dynamics_step(state, [1.0, 0.5], [0.0, 0.0], 1e-3, BURGER)
    phi = wheel_speeds(state[3:5], BURGER)
    assert np.max(np.abs(phi)) == pytest.approx(BURGER.max_wheel_speed)
    assert np.all(np.abs(phi) <= BURGER.max_wheel_speed + 1e-12)


@settings(max_examples=50)
@given(state=st.tuples(finite, finite, finite, st.floats(-0.2, 0.2), st.floats(-3, 3)),
       torques=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       tau_d=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.01, 0.01)))
def test_scalar_fast_path_equals_numpy_path(state, torques, tau_d):
    robot = RobotParams(com_offset=-0.02, linear_friction=0.05, angular_friction=1e-3)
    fast = dynamics_step_floats(state, *torques, *tau_d, 1e-3, plant_constants(robot))
    slow = dynamics_step(np.array(state), torques, tau_d, 1e-3, robot)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_batch_step_equals_row_by_row_and_does_not_mutate_inputs():
    rng = np.random.default_rng(0)
    states = rng.normal(size=(6, 5)) * [1, 1, 1, 0.1, 1]
    torques, tau_d = rng.normal(size=(6, 2)) * 0.1, rng.normal(size=(6, 2)) * 0.01
    before = states.copy()
    batch = dynamics_step(states, torques, tau_d, 1e-3, OFFSET)
    np.testing.assert_array_equal(states, before)
    for i in range(6):
        np.testing.assert_allclose(batch[i], dynamics_step(states[i], torques[i], tau_d[i],
                                                           1e-3, OFFSET), rtol=1e-14)


def test_command_quantisation():
    robot = RobotParams(command_quantisation=True)
    assert quantise_command((0.1234, -0.456), robot) == pytest.approx((0.12, -0.46))
    assert quantise_command((0.1234, -0.456), BURGER) == (0.1234, -0.456)


def test_parameter_validation_names_the_field():
    with pytest.raises(ParameterError, match='wheel_radius'):
        RobotParams(wheel_radius=-1.0)
    with pytest.raises(ParameterError, match='disturbance'):
        UncertaintyParams(disturbance='gaussian')


def test_true_robot_applies_the_mismatch():
    unc = UncertaintyParams(mass_mismatch=0.5, inertia_mismatch=0.5, com_offset=-0.01,
                            viscous_friction=True)
    robot = true_robot(BURGER, unc)
    assert robot.mass == pytest.approx(1.5 * BURGER.mass)
    assert robot.yaw_inertia == pytest.approx(1.5 * BURGER.yaw_inertia)
    assert robot.com_offset == -0.01
    assert (robot.linear_friction, robot.angular_friction) == unc.friction_coefficients
    assert robot.wheel_radius == BURGER.wheel_radius


@pytest.mark.parametrize('kind', ['none', 'sinusoid', 'random', 'step'])
def test_disturbances_respect_their_bounds(kind):
    unc = UncertaintyParams(disturbance=kind, disturbance_bounds=(0.05, 0.002),
                            disturbance_step_time=1.0)
    table = disturbance_table(unc, 20.0)
    values = np.array([disturbance(t, unc, table) for t in np.linspace(0, 30, 3001)])
    assert np.all(np.abs(values) <= np.array([0.05, 0.002]) + 1e-15)
    if kind != 'none':
        assert np.max(np.abs(values[:, 0])) > 0.6 * 0.05


def test_random_disturbance_is_reproducible_from_seed_or_generator():
    unc = UncertaintyParams(disturbance='random', disturbance_seed=7)
    a, b = disturbance_table(unc, 10.0), disturbance_table(unc, 10.0)
    c = disturbance_table(unc, 10.0, np.random.default_rng(7))
    other = disturbance_table(dataclasses.replace(unc, disturbance_seed=8), 10.0)
    assert a == b == c and a != other
    with pytest.raises(ValueError, match='DisturbanceTable'):
        disturbance(1.0, unc)
