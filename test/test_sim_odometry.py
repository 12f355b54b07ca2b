"""
The simulated Burger's wheel odometry and AMCL-like poses: the core models, then the node.

Core oracles: the closed form of a circle arc driven at constant (v, omega) seen from its start
pose, the scale model's error statistics over many seeds, scripted pose streams against
nav2_amcl's update rule (0.25 m in x or y, 0.2 rad), and the 6 x 6 row-major covariance layout
of geometry_msgs.  The ROS tests run sim_robot_node and recorder_node as processes over loopback
DDS; the bag is read back with mcap + mcap_ros2.
"""

import math
import os
import signal
import subprocess
import sys

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from helpers import read_with_mcap
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ripf_nav.core.simulation.odometry import (amcl_covariance, amcl_step, AmclParams, AmclState,
                                               measured_twist, odometry_covariance,
                                               start_wheel_odometry, wheel_odometry_step,
                                               WheelOdometryParams)
from ripf_nav.core.simulation.sim_robot_params import odometry_streams, sim_streams, SimParams
from ripf_nav.io.scenarios import load_scenario
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS
from ros_helpers import OBSERVER_POSE_QOS, Peer, start_node
import yaml

L, R = 0.160, 0.033     #: the Burger's wheel separation and radius [m] (turtlebot3 burger.yaml)


def drive_arc(start, v, omega, dt, steps):
    """Return the true poses of a unicycle at constant (v, omega) from ``start`` (closed form)."""
    x0, y0, th0 = start
    poses = []
    for k in range(steps + 1):
        t = k * dt
        th = th0 + omega * t
        poses.append((x0 + v / omega * (math.sin(th) - math.sin(th0)),
                      y0 - v / omega * (math.cos(th) - math.cos(th0)), th))
    return poses


def run_odometry(poses, params, rng):
    """Feed the true poses through the odometry; the states after each step, the first too."""
    state = start_wheel_odometry(params, rng)
    states = [state]
    for before, after in zip(poses, poses[1:]):
        state = wheel_odometry_step(state, before, after, params, rng)
        states.append(state)
    return states


def angle_error(a, b):
    return math.remainder(a - b, 2.0 * math.pi)


# -- wheel odometry --------------------------------------------------------------------------

def test_exact_odometry_is_the_arc_seen_from_its_start_and_draws_nothing():
    v, omega, dt, steps = 0.2, 0.5, 0.01, 1500       # 15 s: more than a full circle (7.5 rad)
    rng = np.random.default_rng(5)
    states = run_odometry(drive_arc((1.5, -0.7, 2.3), v, omega, dt, steps),
                          WheelOdometryParams(), rng)
    assert states[0].pose == (0.0, 0.0, 0.0) and states[0].distance == 0.0
    for k in (1, 10, 400, 1000, steps):
        t = k * dt
        # the arc from the origin heading +x: (v / omega) (sin wt, 1 - cos wt), yaw wt
        x, y, yaw = states[k].pose
        assert x == pytest.approx(v / omega * math.sin(omega * t), abs=1e-9)
        assert y == pytest.approx(v / omega * (1.0 - math.cos(omega * t)), abs=1e-9)
        assert angle_error(yaw, omega * t) == pytest.approx(0.0, abs=1e-9)
    assert states[-1].distance == pytest.approx(v * steps * dt, rel=1e-12)
    assert measured_twist(states[-1], v, omega, WheelOdometryParams()) == (
        pytest.approx(v, abs=1e-15), pytest.approx(omega, abs=1e-15))
    assert rng.random() == np.random.default_rng(5).random()      # no draw at drift 0


def test_a_tiny_drift_takes_the_wheel_path_and_stays_on_the_exact_arc():
    # the wheel branch (wheel travels and back, the measured arc) against the exact one: an
    # error in its geometry (the wheel separation one way and not the other, the arc) shows
    v, omega, dt, steps = 0.2, -0.8, 0.01, 800
    poses = drive_arc((0.3, 0.4, -1.0), v, omega, dt, steps)
    exact = run_odometry(poses, WheelOdometryParams(), np.random.default_rng(0))[-1].pose
    tiny = run_odometry(poses, WheelOdometryParams(drift=1e-12), np.random.default_rng(0))[-1]
    assert tiny.scale != (1.0, 1.0)
    assert tiny.pose == pytest.approx(exact, abs=1e-9)


def straight_errors(drift, distance, seed, step=0.01):
    """Return the odometry's errors (distance, across, yaw) after ``distance`` straight on."""
    steps = round(distance / step)
    poses = [(k * step, 0.0, 0.0) for k in range(steps + 1)]
    state = run_odometry(poses, WheelOdometryParams(drift=drift), np.random.default_rng(seed))[-1]
    return state.distance - distance, state.pose[1], state.pose[2]


def test_drift_errors_grow_with_distance_as_the_scale_and_slip_model_says():
    drift, seeds = 0.01, range(100)
    spreads = []
    for distance in (0.5, 1.0, 2.0, 4.0):
        errors = np.array([straight_errors(drift, distance, seed, step=0.05) for seed in seeds])
        spreads.append(errors.std(axis=0))
        # independent of the code's arithmetic: each wheel's travel error has variance
        # drift^2 D^2 (scale) + drift^2 D (slip, SLIP_LENGTH 1 m); yaw = (e_r - e_l) / L,
        # distance = (e_r + e_l) / 2
        wheel_var = drift ** 2 * (distance ** 2 + distance)
        assert errors[:, 2].std() == pytest.approx(math.sqrt(2.0 * wheel_var) / L, rel=0.25)
        assert errors[:, 0].std() == pytest.approx(math.sqrt(wheel_var / 2.0), rel=0.25)
    spreads = np.array(spreads)
    assert np.all(np.diff(spreads, axis=0) > 0.0), spreads      # every error grows with D
    assert spreads[-1, 1] > 5 * spreads[0, 1]                   # across: from the heading error


def test_drift_is_reproducible_for_a_seed_and_differs_for_another():
    a = straight_errors(0.01, 1.0, seed=3)
    assert straight_errors(0.01, 1.0, seed=3) == a
    b = straight_errors(0.01, 1.0, seed=4)
    assert all(abs(p - q) > 1e-6 for p, q in zip(a, b))
    assert abs(a[1]) > 1e-4            # drift on: an error there is


def test_measured_twist_and_covariances_follow_the_scale_model():
    params = WheelOdometryParams(drift=0.02)
    v, omega = 0.2, 1.5
    twists = np.array([measured_twist(start_wheel_odometry(params, np.random.default_rng(s)),
                                      v, omega, params) for s in range(4000)])
    _, twist_cov = odometry_covariance(start_wheel_odometry(params, np.random.default_rng(0)),
                                       v, omega, params)
    cov = np.reshape(twist_cov, (6, 6))           # rows/columns: vx vy vz wx wy wz
    sample = np.cov(twists.T)
    assert twists.mean(axis=0) == pytest.approx([v, omega], abs=2e-3)
    floor = np.diag([(0.229 * 2 * math.pi / 60 * R) ** 2, (2 * 0.229 * 2 * math.pi / 60 * R / L)
                     ** 2])
    model = cov[np.ix_([0, 5], [0, 5])] - floor
    assert sample == pytest.approx(model, rel=0.1)
    assert cov[0, 5] == cov[5, 0] != 0.0 and np.allclose(cov, cov.T)
    assert np.count_nonzero(cov) == 4
    # the pose covariance: x, y, yaw only, growing with the distance measured
    poses = drive_arc((0.0, 0.0, 0.0), 0.2, 0.1, 0.1, 50)
    states = run_odometry(poses, params, np.random.default_rng(1))
    small, _ = odometry_covariance(states[1], v, omega, params)
    large, _ = odometry_covariance(states[-1], v, omega, params)
    for pose_cov in (small, large):
        matrix = np.reshape(pose_cov, (6, 6))
        assert np.count_nonzero(matrix) == 3 and matrix[0, 0] == matrix[1, 1] > 0.0
        assert matrix[5, 5] > 0.0 and np.all(np.linalg.eigvalsh(matrix) >= 0.0)
    assert large[0] > 100 * small[0] and large[35] > 100 * small[35]


# -- AMCL-like poses ---------------------------------------------------------------------------

def publications(odometry_poses, params=AmclParams(noise_xy=0.0, noise_yaw=0.0), rng=None):
    """Return the indices of the poses at which the AMCL model publishes, and what it published."""
    rng = rng if rng is not None else np.random.default_rng(0)
    state, out = AmclState(), []
    for k, pose in enumerate(odometry_poses):
        # the true map pose: the odometry shifted, so a wrong argument order shows
        state, published = amcl_step(state, pose, (pose[0] + 10.0, pose[1] - 3.0, pose[2]),
                                     params, rng)
        if published is not None:
            out.append((k, published))
    return out


def test_amcl_publishes_at_start_then_only_after_its_thresholds_and_never_at_rest():
    step = 0.0625     # exact in binary: 4 steps are 0.25 m exactly (not more), 5 steps are more
    stream = [(0.0, 0.0, 0.0)] * 50                                      # standing: 0
    stream += [(k * step, 0.0, 0.0) for k in range(1, 11)]               # x: 50 + 4, 50 + 9
    stream += [(10 * step, 0.0, 0.0)] * 50                               # standing
    stream += [(10 * step + k * step, k * step, 0.0) for k in range(1, 5)]   # diagonal
    stream += [(14 * step, 4 * step, 0.0)] * 10
    stream += [(14 * step, 4 * step, k * step) for k in range(1, 5)]     # turn > 0.2: 3rd step
    stream += [(14 * step, 4 * step, 4 * step)] * 50                     # standing
    out = publications(stream)
    indices = [k for k, _ in out]
    # at start-up (AMCL's initial pose); 0.3125 m in x (0.25 is not more); again 0.3125 m;
    # the diagonal drive's 0.25 m in x and 0.25 m in y is not enough (0.354 m Euclidean)
    # nor is 4 more standing; the turn publishes at 0.1875 + 0.0625 = 0.25 rad > 0.2
    assert indices == [0, 54, 59, 50 + 10 + 50 + 4 + 10 + 3]
    assert out[0][1] == (10.0, -3.0, 0.0)                          # the true pose, no noise
    assert out[-1][1] == pytest.approx((10.0 + 14 * step, -3.0 + 4 * step, 4 * step))


def test_amcl_turn_is_measured_across_the_wrap():
    stream = [(0.0, 0.0, 3.1), (0.0, 0.0, -3.1), (0.0, 0.0, -2.95)]   # 0.083, then 0.233 rad
    assert [k for k, _ in publications(stream)] == [0, 2]


def test_amcl_noise_has_its_size_and_draws_only_when_publishing():
    params = AmclParams(noise_xy=0.05, noise_yaw=0.03)
    rng = np.random.default_rng(11)
    stream = [(0.3 * k, 0.0, 0.0) for k in range(3000)]               # a publication each
    out = publications(stream, params, rng)
    assert len(out) == 3000
    errors = np.array([(p[0] - (0.3 * k + 10.0), p[1] + 3.0, p[2]) for k, p in out])
    assert errors.std(axis=0) == pytest.approx([0.05, 0.05, 0.03], rel=0.05)
    assert np.abs(errors.mean(axis=0)).max() < 0.004
    rng = np.random.default_rng(12)
    publications([(0.0, 0.0, 0.0)] * 100, params, rng)                  # one publication
    reference = np.random.default_rng(12)
    reference.normal(size=3)
    assert rng.random() == reference.random()


def test_amcl_covariance_is_the_noise_in_the_row_major_6x6_layout():
    cov = amcl_covariance(AmclParams(noise_xy=0.05, noise_yaw=0.03))
    assert len(cov) == 36
    # PoseWithCovariance: row-major (x, y, z, rotation about X, Y, Z)
    matrix = np.array(cov).reshape(6, 6)
    assert np.array_equal(matrix, np.diag([0.05 ** 2, 0.05 ** 2, 0.0, 0.0, 0.0, 0.03 ** 2]))
    assert cov[0] == cov[7] == 0.05 ** 2 and cov[35] == 0.03 ** 2


def test_sim_parameters_and_streams_for_odometry_and_amcl():
    params = SimParams(odom_drift=0.01, amcl_noise=(0.1, 0.02))
    assert (SimParams().odom_drift, SimParams().publish_amcl_pose) == (0.0, False)
    assert params.wheel_odometry == WheelOdometryParams(drift=0.01)
    assert (params.amcl.noise_xy, params.amcl.noise_yaw) == (0.1, 0.02)
    assert (params.amcl.update_min_d, params.amcl.update_min_a) == (0.25, 0.2)
    odometry, amcl = odometry_streams(0)
    drawn = [rng.normal(size=100) for rng in (*sim_streams(0), odometry, amcl)]
    for i in range(5):
        for j in range(i):
            assert abs(np.corrcoef(drawn[i], drawn[j])[0, 1]) < 0.4
    assert np.array_equal(odometry_streams(0)[0].normal(size=100), drawn[3])
    for bad in ({'odom_drift': -0.01}, {'odom_drift': 0.6}, {'amcl_noise': (0.05,)}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            SimParams(**bad)


# -- over DDS ------------------------------------------------------------------------------------

#: A test reader of amcl_pose: reliable, transient local (gets the latched one), deep enough to
#: keep every pose while the test is not spinning.
AMCL_READER_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
FLUSH_PERIOD = 0.5   # [s]


def stamp_of(msg):
    return conversions.time_to_seconds(msg.header.stamp)


def at(series, stamp):
    """
    Return the value of ``{stamp: value}`` nearest ``stamp`` (best effort may lose one).

    A stamp before the first message (the sim's first ticks, before discovery matched the
    peer: the robot stood) takes the first message.
    """
    nearest = min(series, key=lambda t: abs(t - stamp))
    assert abs(nearest - stamp) < 0.05 or stamp < nearest == min(series), (nearest, stamp)
    return series[nearest]


def moved(a, b):
    """Return |dx|, |dy|, |dyaw| from odometry pose ``a`` to ``b``."""
    return abs(b[0] - a[0]), abs(b[1] - a[1]), abs(angle_error(b[2], a[2]))


def planar(pose):
    """(x, y, yaw) of a geometry_msgs/Pose."""
    q = pose.orientation
    return pose.position.x, pose.position.y, 2.0 * math.atan2(q.z, q.w)


class SimRun:
    """One sim process (publish_amcl_pose), a recorder of the default topics, and a peer."""

    def __init__(self, tmp_path):
        self.peer = Peer('odometry_test_peer')
        node = self.peer.node
        self.odom, self.poses, self.amcl, self.late = [], [], [], []
        node.create_subscription(Odometry, 'odom', self.odom.append, OBSERVER_POSE_QOS)
        node.create_subscription(PoseStamped, 'pose', self.poses.append, OBSERVER_POSE_QOS)
        node.create_subscription(PoseWithCovarianceStamped, 'amcl_pose', self.amcl.append,
                                 AMCL_READER_QOS)
        self.cmd = node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
        self.bag = tmp_path / 'bag'
        self.sim = start_node('sim_robot_node', '-p', 'publish_amcl_pose:=true',
                              '-p', 'publish_scan:=false', '-p', 'command_timeout:=0.3')
        log = open(tmp_path / 'recorder.log', 'w')
        try:
            self.recorder = subprocess.Popen(
                [sys.executable, '-m', 'ripf_nav.ros.recorder', '--ros-args',
                 '-p', f'output:={self.bag}', '-p', f'flush_period:={FLUSH_PERIOD}'],
                env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT, text=True)
        finally:
            log.close()

    def odom_time(self):
        return stamp_of(self.odom[-1]) if self.odom else -math.inf

    def wait_odom_time(self, seconds, timeout=30.0):
        """Spin until odometry stamped ``seconds`` after the latest one now has arrived."""
        until = self.odom_time() + seconds
        return self.peer.spin_until(lambda: self.odom_time() >= until, timeout)

    def drive(self, v, omega, turn, timeout=30.0):
        """Command (v, omega) at about 20 Hz until odometry has turned ``turn`` [rad]."""
        twist = Twist()
        twist.linear.x, twist.angular.z = v, omega
        last, turned = planar(self.odom[-1].pose.pose)[2], 0.0
        end = self.peer.now() + timeout
        while turned < turn:
            assert self.sim.poll() is None and self.peer.now() < end
            self.cmd.publish(twist)
            self.peer.spin_for(0.05)
            yaw = planar(self.odom[-1].pose.pose)[2]
            turned, last = turned + abs(angle_error(yaw, last)), yaw
        self.cmd.publish(Twist())

    def close(self):
        codes = []
        for process in (self.recorder, self.sim):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            try:
                codes.append(process.wait(timeout=15.0))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
                codes.append('killed')
        self.peer.close()
        return codes


@pytest.fixture(scope='module')
def sim_run(tmp_path_factory):
    """
    Stand, drive an arc, stand again, then subscribe late: everything the ROS tests look at.

    Every phase ends on a polled condition of the messages (odometry stamps, counts).
    """
    run = SimRun(tmp_path_factory.mktemp('sim_odometry'))
    try:
        peer = run.peer
        assert peer.wait_matched((run.cmd,), timeout=30.0,
                                 also=lambda: bool(run.odom and run.poses and run.amcl)), (
            len(run.odom), len(run.poses), len(run.amcl), run.sim.poll())
        # the recorder (default topics) is up: it subscribes what the sim has on the graph in
        # one pass (amcl_pose, if it records it, then too: its latched initial pose included)
        assert peer.spin_until(lambda: peer.node.count_subscribers('odom') >= 2, 30.0)
        run.qos = {topic: peer.node.get_publishers_info_by_topic(topic)
                   for topic in ('/odom', '/amcl_pose')}
        assert run.wait_odom_time(1.5)                      # standing 1.5 s of odometry
        run.standing = list(run.amcl)
        run.drive(0.15, 0.6, turn=2.0)                     # an arc: turns and moves
        # stopped: odometry says so, then 1.5 s more of it
        assert peer.spin_until(
            lambda: abs(run.odom[-1].twist.twist.linear.x) < 0.02
            and abs(run.odom[-1].twist.twist.angular.z) < 0.05, 10.0)
        run.stopped_at, run.stop_odom = len(run.amcl), len(run.odom)
        assert run.wait_odom_time(1.5)
        run.after_stop, run.after_stop_odom = list(run.amcl), len(run.odom)
        # a late subscriber gets the last pose, and only it
        peer.node.create_subscription(PoseWithCovarianceStamped, 'amcl_pose', run.late.append,
                                      AMCL_READER_QOS)
        assert peer.spin_until(lambda: bool(run.late), 10.0)
        peer.spin_for(0.5)
        run.codes = run.close()
        yield run
    finally:
        if run.sim.poll() is None or run.recorder.poll() is None:
            run.close()


@pytest.mark.ros
def test_sim_odom_starts_at_zero_in_frame_odom_while_pose_is_the_truth(sim_run):
    assert sim_run.codes == [0, 0]
    assert all((m.header.frame_id, m.child_frame_id) == ('odom', 'base_footprint')
               for m in sim_run.odom)
    assert all(p.header.frame_id == 'world' for p in sim_run.poses)
    # the first messages the peer got (after discovery; the robot stood, the controller
    # holding it against the disturbance within millimetres): odom near 0, pose near the start
    start = load_scenario('fixed_local_minima').start
    assert planar(sim_run.odom[0].pose.pose) == pytest.approx((0.0, 0.0, 0.0), abs=0.03)
    assert planar(sim_run.poses[0].pose) == pytest.approx(start, abs=0.03)
    # drift 0: each odometry pose is the true pose seen from the scenario's start, so odom
    # started at (0, 0, 0) there (matched by stamp: one tick publishes both)
    truth = {stamp_of(p): planar(p.pose) for p in sim_run.poses}
    c, s = math.cos(start[2]), math.sin(start[2])
    compared = 0
    for msg in sim_run.odom:
        if stamp_of(msg) in truth:
            x, y, yaw = truth[stamp_of(msg)]
            dx, dy = x - start[0], y - start[1]
            expected = (c * dx + s * dy, -s * dx + c * dy)
            assert planar(msg.pose.pose)[:2] == pytest.approx(expected, abs=1e-9)
            assert angle_error(planar(msg.pose.pose)[2], yaw - start[2]) == pytest.approx(
                0.0, abs=1e-9)
            compared += 1
    assert compared > 0.9 * len(sim_run.odom)
    moved = planar(sim_run.odom[-1].pose.pose)
    assert math.hypot(*moved[:2]) > 0.3
    assert max(m.twist.twist.angular.z for m in sim_run.odom) == pytest.approx(0.6, abs=0.05)
    (odom_pub,) = sim_run.qos['/odom']
    assert odom_pub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT   # sensor data


@pytest.mark.ros
def test_sim_amcl_pose_comes_at_start_then_only_after_motion_and_is_latched(sim_run):
    amcl, odom = sim_run.amcl, sim_run.odom
    truth = {stamp_of(p): planar(p.pose) for p in sim_run.poses}
    odometry = {stamp_of(m): planar(m.pose.pose) for m in odom}
    # standing 1.5 s at start-up: AMCL's initial pose, then nothing
    assert len(sim_run.standing) == 1 and amcl[0].header.frame_id == 'world'
    # standing after the drive: nothing while odometry stays within the thresholds of the last
    # publication (the controller's residual creep could cross one: then a pose is due)
    last = at(odometry, stamp_of(amcl[sim_run.stopped_at - 1]))
    window = [planar(m.pose.pose) for m in odom[sim_run.stop_odom:sim_run.after_stop_odom]]
    creep = np.max([moved(last, pose) for pose in window], axis=0)
    if creep[0] <= 0.25 and creep[1] <= 0.25 and creep[2] <= 0.2:
        assert sim_run.after_stop == amcl[:sim_run.stopped_at], creep
    assert len(amcl) >= 1 + 5                 # 2 rad of turning: a pose per 0.2-0.32 rad
    for previous, msg in zip(amcl, amcl[1:]):
        assert msg.header.frame_id == 'world'
        step = moved(at(odometry, stamp_of(previous)), at(odometry, stamp_of(msg)))
        # nav2_amcl's rule, by odometry, and soon after it held (0.2 s checks, + slack)
        assert step[0] > 0.25 or step[1] > 0.25 or step[2] > 0.2, step
        assert step[0] < 0.45 and step[1] < 0.45 and step[2] < 0.45, step
    errors = []
    assert planar(amcl[0].pose.pose)[:2] == pytest.approx(at(truth, stamp_of(amcl[0]))[:2],
                                                          abs=5 * 0.05)
    for msg in amcl:
        x, y, yaw = at(truth, stamp_of(msg))
        px, py, pyaw = planar(msg.pose.pose)
        errors.append((px - x, py - y, angle_error(pyaw, yaw)))
        assert np.array_equal(np.reshape(msg.pose.covariance, (6, 6)),
                              np.diag([0.05 ** 2, 0.05 ** 2, 0, 0, 0, 0.03 ** 2]))
    errors = np.abs(errors)
    assert errors[:, :2].max() < 5 * 0.05 and errors[:, 2].max() < 5 * 0.03
    assert errors[:, :2].max() > 0.01 and errors[:, 2].max() > 0.005     # noise there is
    # latched: a late subscriber gets exactly the last pose
    assert len(sim_run.late) == 1
    assert stamp_of(sim_run.late[0]) == stamp_of(amcl[-1])
    assert planar(sim_run.late[0].pose.pose) == planar(amcl[-1].pose.pose)
    (amcl_pub,) = sim_run.qos['/amcl_pose']
    profile = amcl_pub.qos_profile          # (discovery reports no remote depth)
    assert (profile.reliability, profile.durability) == (ReliabilityPolicy.RELIABLE,
                                                         DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.mark.ros
def test_recorder_bag_holds_the_amcl_poses(sim_run):
    summary, messages = read_with_mcap(sim_run.bag / 'bag_0.mcap', decode=True)
    recorded = [decoded for topic, _, decoded in messages if topic == '/amcl_pose']
    received = [(stamp_of(m), planar(m.pose.pose)) for m in sim_run.amcl]
    assert [(stamp_of(m), planar(m.pose.pose)) for m in recorded] == received
    assert list(recorded[0].pose.covariance) == list(sim_run.amcl[0].pose.covariance)
    (channel,) = [c for c in summary.channels.values() if c.topic == '/amcl_pose']
    (offered,) = yaml.safe_load(channel.metadata['offered_qos_profiles'])
    assert (offered['reliability'], offered['durability']) == ('reliable', 'transient_local')
    assert sum(1 for topic, *_ in messages if topic == '/odom') > 100
