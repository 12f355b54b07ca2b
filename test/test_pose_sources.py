"""
The pose from odometry or AMCL (issue 19): ``pose_source``, ``use_odom_velocity``.

Core: every bad odometry and amcl_pose is rejected with its kind, counted, and gives no command
(the next good one drives again); the jump rule drops the goal with ``odometry`` and only the
correction with ``amcl``, an AMCL relocalisation keeps the goal; a correction is checked against
SE(2) matrices (numpy, not the module's own compose), a latched amcl_pose is judged by its stamp;
POOR_LOCALIZATION holds zero; the safety filter is handed odometry's twist (a recording wrapper
around the real filter) and not a stale one.  Over DDS: the node in each mode, and a bag recorded
with ``pose_source: odometry`` that ``replay --check`` reproduces.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.pose_checks import (AMCL_REJECTION_KINDS, AmclPoseMessage,
                                                  ODOMETRY_REJECTION_KINDS, OdometryMessage,
                                                  position_std)
from ripf_nav.core.perception.pose_sources import HISTORY_SECONDS
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.session import (GOAL_REJECTED, IDLE, INVALID_INPUT, NAVIGATING,
                                   NavigationSession, POOR_LOCALIZATION, Pose2D, STALE_POSE)
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import AMCL_POSE_QOS, COMMAND_QOS, GOAL_QOS, ODOM_QOS
from ros_helpers import Peer, start_node, stop_node

RATE = 100.0                   # odometry [Hz], as the Burger's bringup and the sim
ZERO_COVARIANCE = (0.0,) * 36  # the Turtlebot3 bringup publishes zeros


def quaternion(yaw):
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def odom(t, x, y, yaw, v=0.0, omega=0.0, frame='odom', **fields):
    """Return an OdometryMessage at ``t`` [s]; ``fields`` replace any field (to break it)."""
    values = {'stamp': t, 'frame_id': frame, 'child_frame_id': 'base_footprint',
              'position': (x, y, 0.0), 'orientation': quaternion(yaw), 'linear': (v, 0.0, 0.0),
              'angular': (0.0, 0.0, omega), 'pose_covariance': ZERO_COVARIANCE,
              'twist_covariance': ZERO_COVARIANCE}
    values.update(fields)
    return OdometryMessage(**values)


def amcl(t, x, y, yaw, std=0.05, frame='map', **fields):
    """Return an AmclPoseMessage at ``t`` [s], position std ``std`` [m]."""
    covariance = [0.0] * 36
    covariance[0] = covariance[7] = std ** 2
    covariance[35] = 0.01
    values = {'stamp': t, 'frame_id': frame, 'position': (x, y, 0.0),
              'orientation': quaternion(yaw), 'covariance': tuple(covariance)}
    values.update(fields)
    return AmclPoseMessage(**values)


def matrix(x, y, yaw):
    """Return the SE(2) homogeneous matrix of a pose (the oracle for compose / inverse)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def planar(m):
    return m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0])


def arc(t, v=0.2, omega=0.5):
    """Return the pose at ``t`` of a robot driving an arc from (0, 0, 0) (closed form)."""
    yaw = omega * t
    return v / omega * math.sin(yaw), v / omega * (1.0 - math.cos(yaw)), yaw


def session(**params):
    return NavigationSession(PlannerParams(**params))


def drive(s, t0, t1, path=arc, v=0.2, omega=0.5, frame='odom'):
    """Feed odometry along ``path`` from t0 to t1 at RATE; return [(t, command, rejection)]."""
    out = []
    for k in range(int(round((t1 - t0) * RATE)) + 1):
        t = round(t0 + k / RATE, 9)
        command, rejection = s.on_odometry(odom(t, *path(t), v, omega, frame=frame), t)
        out.append((t, command, rejection))
    return out


def localised(**params):
    """Return an amcl session at 1.0 s with a correction (at 0.5 s: the arc moved by (1, 2))."""
    s = session(pose_source='amcl', frame_id='map', **params)
    drive(s, 0.0, 0.6)
    x, y, yaw = arc(0.5)
    assert s.on_amcl_pose(amcl(0.5, x + 1.0, y + 2.0, yaw), 0.6) is None
    drive(s, 0.61, 1.0)
    return s


# ---------------------------------------------------------------------- parameters


def test_pose_source_parameters_and_an_unknown_source_refused_with_the_list():
    params = PlannerParams()
    assert (params.pose_source, params.use_odom_velocity, params.pose_max_std,
            params.max_pose_jump) == ('pose', False, 0.1, 0.2)
    with pytest.raises(ParameterError, match=r"pose_source = 'gps': must be one of pose, "
                                             r'odometry, amcl'):
        PlannerParams(pose_source='gps')
    for bad in ({'pose_max_std': -0.1}, {'max_pose_jump': 0.0}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            PlannerParams(**bad)
    # max_pose_jump: far above one 100 Hz step at v_max and pose_timeout's worth of driving
    assert params.max_pose_jump > 2 * params.v_max * params.pose_timeout > params.v_max / RATE


def test_position_std_is_the_largest_eigenvalue_of_the_xy_block():
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.normal(size=(2, 2))
        block = a @ a.T                                   # positive semi-definite
        covariance = np.zeros(36)
        covariance[[0, 1, 6, 7]] = block.ravel()
        expected = math.sqrt(np.linalg.eigvalsh(block).max())
        assert position_std(tuple(covariance)) == pytest.approx(expected, rel=1e-12)


# ---------------------------------------------------------------------- bad input

NAN, INF = float('nan'), float('inf')
BAD_ODOMETRY = {
    'nan_position': ('pose', {'position': (NAN, 0.0, 0.0)}),
    'inf_position': ('pose', {'position': (0.0, INF, 0.0)}),
    'nan_orientation': ('pose', {'orientation': (0.0, 0.0, NAN, 1.0)}),
    'zero_quaternion': ('quaternion', {'orientation': (0.0, 0.0, 0.0, 0.0)}),
    'nan_linear': ('twist', {'linear': (NAN, 0.0, 0.0)}),
    'inf_angular': ('twist', {'angular': (0.0, 0.0, -INF)}),
    'nan_pose_covariance': ('covariance', {'pose_covariance': (0.0,) * 8 + (NAN,) + (0.0,) * 27}),
    'negative_pose_variance': ('covariance', {'pose_covariance': (0.0,) * 7 + (-1e-3,)
                                              + (0.0,) * 28}),
    'nan_twist_covariance': ('covariance', {'twist_covariance': (NAN,) + (0.0,) * 35}),
    'negative_twist_variance': ('covariance', {'twist_covariance': (0.0,) * 35 + (-0.5,)}),
    'nan_stamp': ('stamp', {'stamp': NAN}),
    'other_frame': ('frame', {'frame_id': 'world'}),
}


@pytest.mark.parametrize('case', sorted(BAD_ODOMETRY))
def test_each_bad_odometry_is_rejected_counted_and_never_a_command(case):
    kind, fields = BAD_ODOMETRY[case]
    s = session(pose_source='odometry', frame_id='odom')
    assert s.set_goal(2.0, 0.0, 'odom', 0.0) is None
    assert all(c is not None for _, c, _ in drive(s, 0.0, 0.1))
    before = s.diagnostics(0.11)
    command, rejection = s.on_odometry(odom(0.11, *arc(0.11), 0.2, 0.5, **fields), 0.11)
    assert command is None and rejection is not None and rejection[0] == kind, rejection
    after = s.diagnostics(0.11)
    assert after[f'odom_rejected_{kind}'] == before[f'odom_rejected_{kind}'] + 1
    assert sum(after[f'odom_rejected_{k}'] for k in ODOMETRY_REJECTION_KINDS) == 1
    assert s.state == NAVIGATING and s.goal == (2.0, 0.0)        # the next good one drives
    command, rejection = s.on_odometry(odom(0.12, *arc(0.12), 0.2, 0.5), 0.12)
    assert rejection is None and command is not None and all(map(math.isfinite, command))
    # without a goal the state says why
    idle = session(pose_source='odometry', frame_id='odom')
    command, rejection = idle.on_odometry(odom(0.0, 0.0, 0.0, 0.0, **fields), 0.0)
    assert command is None and rejection[0] == kind
    assert idle.state == INVALID_INPUT and idle.reason == rejection[1]


BAD_AMCL = {
    'nan_position': ('pose', {'position': (NAN, 0.0, 0.0)}),
    'inf_orientation': ('pose', {'orientation': (0.0, 0.0, INF, 1.0)}),
    'zero_quaternion': ('quaternion', {'orientation': (0.0, 0.0, 0.0, 0.0)}),
    'nan_covariance': ('covariance', {'covariance': (NAN,) + (0.0,) * 35}),
    'negative_variance': ('covariance', {'covariance': (0.0,) * 35 + (-0.01,)}),
    'poor': ('poor', {'covariance': (0.25,) + (0.0,) * 6 + (0.25,) + (0.0,) * 28}),
    'other_frame': ('frame', {'frame_id': 'odom'}),
}


@pytest.mark.parametrize('case', sorted(BAD_AMCL))
def test_each_bad_amcl_pose_is_rejected_counted_and_leaves_the_correction(case):
    kind, fields = BAD_AMCL[case]
    fresh = session(pose_source='amcl', frame_id='map')
    assert fresh.state == POOR_LOCALIZATION
    assert fresh.set_goal(2.0, 2.0, 'map', 0.0) is None and fresh.state == POOR_LOCALIZATION
    drive(fresh, 0.0, 0.3)
    rejection = fresh.on_amcl_pose(amcl(0.2, 1.0, 2.0, 0.1, **fields), 0.3)
    assert rejection is not None and rejection[0] == kind, rejection
    assert fresh.diagnostics(0.3)[f'amcl_rejected_{kind}'] == 1
    assert sum(fresh.diagnostics(0.3)[f'amcl_rejected_{k}'] for k in AMCL_REJECTION_KINDS) == 1
    assert all(c is None for _, c, _ in drive(fresh, 0.31, 0.4))   # still not localised
    assert fresh.state == POOR_LOCALIZATION
    # a localised session keeps its correction: the same commands as without the bad one
    good, bad = localised(), localised()
    for s in (good, bad):
        assert s.set_goal(3.0, 3.0, 'map', 1.0) is None
    assert bad.on_amcl_pose(amcl(1.0, 5.0, 5.0, 1.0, **fields), 1.0)[0] == kind
    assert [c for _, c, _ in drive(bad, 1.01, 1.2)] == [c for _, c, _ in drive(good, 1.01, 1.2)]


def test_a_poor_amcl_pose_alone_holds_poor_localization_and_zero_then_a_good_one_drives():
    s = session(pose_source='amcl', frame_id='map')
    assert s.set_goal(1.0, 2.5, 'map', 0.0) is None
    drive(s, 0.0, 0.5)
    assert s.state == POOR_LOCALIZATION
    # RViz's 2D Pose Estimate: std 0.5 m
    assert s.on_amcl_pose(amcl(0.4, 0.5, 2.0, 0.0, std=0.5), 0.5)[0] == 'poor'
    assert all(c is None for _, c, _ in drive(s, 0.51, 1.0))
    assert s.on_watchdog(1.05) is None and s.state == POOR_LOCALIZATION   # odometry alive
    # converged: std within pose_max_std (the boundary itself is usable)
    assert s.on_amcl_pose(amcl(0.9, 0.5, 2.0, 0.0, std=0.1), 1.0) is None
    moving = drive(s, 1.01, 1.1)
    assert s.state == NAVIGATING and all(c is not None and c[0] > 0.0 for _, c, _ in moving)
    assert s.diagnostics(1.1)['amcl_rejected_poor'] == 1


def test_losing_the_correction_while_navigating_publishes_one_zero_and_keeps_the_goal():
    s = localised()
    assert s.set_goal(3.0, 3.0, 'map', 1.0) is None
    assert s.state == NAVIGATING
    drive(s, 1.01, 1.1)
    x, y, yaw = arc(1.11)
    jumped = drive(s, 1.11, 1.2, path=lambda t: (x - 0.5 + (t - 1.11), y, yaw))  # 0.5 m back
    commands = [c for _, c, _ in jumped]
    assert commands[0] == (0.0, 0.0) and all(c is None for c in commands[1:])
    assert s.state == POOR_LOCALIZATION and s.goal == (3.0, 3.0)
    assert s.pose_inputs.jumps == 1 and 'the goal kept' in s.pose_inputs.jump_note
    # the next amcl_pose (after the jump) localises it again, towards the same goal
    assert s.on_amcl_pose(amcl(1.15, 1.0, 2.0, 0.0), 1.2) is None
    again = drive(s, 1.21, 1.3, path=lambda t: (x - 0.5 + (t - 1.11), y, yaw))
    assert s.state == NAVIGATING and all(c is not None for _, c, _ in again)


def test_an_odometry_jump_drops_the_goal_once_and_a_step_below_max_pose_jump_does_not():
    s = session(pose_source='odometry', frame_id='odom')
    assert s.set_goal(2.0, 0.0, 'odom', 0.0) is None
    for k, x in enumerate((0.0, 0.19, 0.38, 0.38)):              # steps of 0.19 m: kept
        assert s.on_odometry(odom(0.01 * k, x, 0.0, 0.0), 0.01 * k)[0] is not None
    assert s.pose_inputs.jumps == 0 and s.state == NAVIGATING
    # a bringup restart: back to (0, 0, 0), 0.38 m in one message
    command, rejection = s.on_odometry(odom(0.04, 0.0, 0.0, 0.0), 0.04)
    assert rejection is None and command == (0.0, 0.0)          # zero once
    assert s.goal is None and s.state == IDLE
    assert s.pose_inputs.jump_note.startswith('odometry jumped 0.380 m in one message') and \
        s.pose_inputs.jump_note.endswith('the goal is dropped')
    assert s.reason == 'goal dropped: the odometry origin moved (max_pose_jump)'  # not again
    follow = [s.on_odometry(odom(0.05 + 0.01 * k, 0.001 * k, 0.0, 0.0), 0.05 + 0.01 * k)
              for k in range(50)]
    assert all(c is None and r is None for c, r in follow)
    assert s.pose_inputs.jumps == 1                              # logged once (node: once)
    assert s.diagnostics(0.6)['pose_jumps'] == 1
    # 0.21 m in one message: a jump too
    t = session(pose_source='odometry', frame_id='odom')
    t.set_goal(2.0, 0.0, 'odom', 0.0)
    t.on_odometry(odom(0.0, 0.0, 0.0, 0.0), 0.0)
    assert t.on_odometry(odom(0.01, 0.21, 0.0, 0.0), 0.01)[0] == (0.0, 0.0)
    assert t.goal is None and t.pose_inputs.jumps == 1


def test_an_amcl_relocalisation_changes_only_the_correction_and_keeps_the_goal():
    s = localised()
    assert s.set_goal(3.0, 4.0, 'map', 1.0) is None
    drive(s, 1.01, 1.5)
    # AMCL now puts the robot 1.2 m off (a relocalisation): the pose at 1.4 was elsewhere
    odom_at = arc(1.4)
    target = (odom_at[0] - 0.2, odom_at[1] + 3.2, odom_at[2] + 0.3)
    assert s.on_amcl_pose(amcl(1.4, *target), 1.5) is None
    assert s.pose_inputs.relocalisations == 1 and 'the goal kept' in \
        s.pose_inputs.relocalisation_note
    after = drive(s, 1.51, 1.6)
    assert s.goal == (3.0, 4.0) and s.state == NAVIGATING
    assert all(c is not None for _, c, _ in after)
    expected = planar(matrix(*target) @ np.linalg.inv(matrix(*odom_at)) @ matrix(*arc(1.6)))
    got = s.last_pose
    assert (got.x, got.y, got.yaw) == pytest.approx(expected, abs=1e-12)
    assert s.diagnostics(1.6)['relocalisations'] == 1


def test_the_correction_takes_the_odometry_interpolated_at_the_amcl_stamp():
    s = session(pose_source='amcl', frame_id='map')
    drive(s, 0.0, 2.0)
    target = (4.0, -1.0, 2.5)
    stamp = 1.2345                             # between two odometry stamps
    assert s.on_amcl_pose(amcl(stamp, *target), 2.0) is None
    drive(s, 2.01, 2.5)
    t0, t1 = 1.23, 1.24
    f = (stamp - t0) / (t1 - t0)
    p0, p1 = np.array(arc(t0)), np.array(arc(t1))
    at_stamp = p0 + f * (p1 - p0)              # linear; the yaw step is small, no wrap
    expected = planar(matrix(*target) @ np.linalg.inv(matrix(*at_stamp)) @ matrix(*arc(2.5)))
    got = s.last_pose
    assert (got.x, got.y, got.yaw) == pytest.approx(expected, abs=1e-12)
    # interpolated, not the closed form at the stamp (a chord of 10 ms: about 1e-6 m off)
    assert 1e-7 < np.hypot(*(np.array(arc(stamp))[:2] - at_stamp[:2])) < 1e-5


def test_a_latched_amcl_pose_is_judged_by_its_stamp_not_by_its_arrival():
    s = session(pose_source='amcl', frame_id='map')
    drive(s, 10.0, 12.0)
    target = (7.0, 7.0, 0.0)
    # stamped at 10.5, received at 12.0 (as a late subscriber receives a latched pose): the
    # correction takes the odometry at 10.5 onto it, not the odometry at 12.0
    assert s.on_amcl_pose(amcl(10.5, *target), 12.0) is None
    drive(s, 12.01, 12.01)
    expected = planar(matrix(*target) @ np.linalg.inv(matrix(*arc(10.5))) @ matrix(*arc(12.01)))
    got = s.last_pose
    assert (got.x, got.y, got.yaw) == pytest.approx(expected, abs=1e-9)
    by_arrival = planar(matrix(*target) @ np.linalg.inv(matrix(*arc(12.0))) @
                        matrix(*arc(12.01)))
    assert math.hypot(got.x - by_arrival[0], got.y - by_arrival[1]) > 0.2
    # stamped before the first odometry (from before the planner ran) of a robot that moved
    # at its first odometry: the odometry at its stamp is unknown, so it is not used
    late = session(pose_source='amcl', frame_id='map')
    drive(late, 10.0, 10.5)
    rejection = late.on_amcl_pose(amcl(9.0, *target), 10.5)
    assert rejection[0] == 'stamp' and 'before the odometry kept' in rejection[1]
    assert late.state == POOR_LOCALIZATION and late.pose_inputs.source.correction is None
    # ... also when it arrived before any odometry (latched, at start-up): settled by the first
    early = session(pose_source='amcl', frame_id='map')
    assert early.on_amcl_pose(amcl(9.0, *target), 9.9) is None          # waits
    drive(early, 10.0, 10.1)
    assert early.diagnostics(10.1)['amcl_rejected_stamp'] == 1 and early.last_pose is None
    # the same with the robot at rest at its first odometry: AMCL publishes after 0.25 m or
    # 0.2 rad and never at rest, so it stood there: that odometry is the one at the stamp
    # (at rest: the twist of the sim's robot creeping under its disturbance, at most)
    for arrival in (9.9, 10.2):                          # before any odometry, or after
        standing = session(pose_source='amcl', frame_id='map')
        here = (0.3, -0.4, 1.0)
        if arrival < 10.0:
            standing.on_amcl_pose(amcl(9.0, *target), arrival)
        drive(standing, 10.0, 10.2, path=lambda t: here, v=-0.012, omega=0.024)
        if arrival > 10.0:
            assert standing.on_amcl_pose(amcl(9.0, *target), arrival) is None
        drive(standing, 10.21, 10.21, path=lambda t: here, v=0.0, omega=0.0)
        got = standing.last_pose
        assert (got.x, got.y, got.yaw) == pytest.approx(target, abs=1e-12), arrival
    # before the odometry kept (trimmed after HISTORY_SECONDS), after the first: not used
    old = session(pose_source='amcl', frame_id='map')
    drive(old, 0.0, HISTORY_SECONDS + 1.0, path=lambda t: (0.0, 0.0, 0.0), v=0.0, omega=0.0)
    assert old.on_amcl_pose(amcl(0.5, *target), HISTORY_SECONDS + 1.0)[0] == 'stamp'


def test_an_amcl_pose_applies_from_the_odometry_after_its_stamp_whichever_arrived_first():
    """An amcl_pose stamped with an odometry (the sim publishes both on a tick), either order."""
    first, second = session(pose_source='amcl', frame_id='map'), session(
        pose_source='amcl', frame_id='map')
    for s in (first, second):
        s.set_goal(3.0, 3.0, 'map', 0.0)
        drive(s, 0.0, 0.5)
    pose = amcl(0.51, 1.0, 1.5, 0.2)
    assert first.on_amcl_pose(pose, 0.51) is None                # before the odometry of 0.51
    a = drive(first, 0.51, 0.8)
    b = [second.on_odometry(odom(0.51, *arc(0.51), 0.2, 0.5), 0.51)]
    assert second.on_amcl_pose(pose, 0.51) is None                 # after it
    b = [(0.51, *b[0])] + drive(second, 0.52, 0.8)
    assert [c for _, c, _ in a] == [c for _, c, _ in b]
    assert a[0][1] is None and a[1][1] is not None          # 0.51 itself: the old (none) one
    # an amcl_pose further ahead of the odometry than pose_timeout is not used
    assert first.on_amcl_pose(amcl(1.2, 1.0, 1.5, 0.2), 0.8)[0] == 'stamp'


# ---------------------------------------------------------------------- frames and the watchdog


def test_goal_and_odometry_frames_name_both_frames():
    s = session(pose_source='odometry', frame_id='odom')
    reason = s.set_goal(1.0, 0.0, 'world', 0.0)
    assert s.state == GOAL_REJECTED and "'world'" in reason and "'odom'" in reason
    assert 'pose_source odometry' in reason
    a = session(pose_source='amcl', frame_id='map')
    reason = a.set_goal(1.0, 0.0, 'odom', 0.0)
    assert "'odom'" in reason and "'map'" in reason
    # with amcl, the odometry's own frame is odom (not frame_id): accepted
    assert all(r is None for _, _, r in drive(a, 0.0, 0.1))
    command, rejection = s.on_odometry(odom(0.0, 0.0, 0.0, 0.0, frame='map'), 0.0)
    assert rejection[0] == 'frame' and "'map'" in rejection[1] and "'odom'" in rejection[1]


def test_the_watchdog_stops_a_robot_whose_odometry_stops():
    s = session(pose_source='odometry', frame_id='odom')
    s.set_goal(2.0, 0.0, 'odom', 0.0)
    drive(s, 0.0, 0.5)
    assert s.on_watchdog(0.7) is None
    assert s.on_watchdog(0.76) == (0.0, 0.0) and s.state == STALE_POSE
    assert drive(s, 0.8, 0.8)[0][1] is not None and s.state == NAVIGATING


def test_poses_are_not_used_with_odometry_and_odometry_is_ignored_with_pose():
    s = session(pose_source='odometry', frame_id='odom')
    s.set_goal(2.0, 0.0, 'odom', 0.0)
    assert s.on_pose(Pose2D(0.0, 0.0, 0.0, 0.0), 'odom', 0.0) == (None, None)
    mocap = session()
    mocap.set_goal(2.0, 0.0, 'world', 0.0)
    assert mocap.on_odometry(odom(0.0, 0.0, 0.0, 0.0, position=(NAN,) * 3), 0.0) == \
        (None, None)
    assert mocap.diagnostics(0.0)['odom_rejected_pose'] == 0


# ---------------------------------------------------------------------- the measured velocity


class RecordingFilter:
    """The session's own safety filter, called through; records the measured speed it gets."""

    def __init__(self, inner):
        self.inner, self.measured = inner, []

    def __call__(self, command, pose, measured_v, *rest, **named):
        self.measured.append(measured_v)
        return self.inner(command, pose, measured_v, *rest, **named)


def braking_scene(**params):
    """Return a robot at rest 0.05 m (body to disc) before a disc, no repulsion: the filter."""
    s = session(method='tapf', k_rep=0.0, clearance_guard=False, goal_approach_limit=False,
                **params)
    s.set_obstacles(np.array([[0.255, 0.0]]), np.array([0.1]))
    s.passive_filter = RecordingFilter(s.passive_filter)
    return s


def test_odometry_twist_is_the_safety_filters_measured_velocity():
    at_rest = braking_scene(pose_source='odometry', frame_id='odom')
    moving = braking_scene(pose_source='odometry', frame_id='odom')
    results = []
    for s, v in ((at_rest, 0.0), (moving, 0.22)):
        s.set_goal(3.0, 0.0, 'odom', 0.0)
        for k in range(20):                                    # the pose stands still
            t = k / RATE
            command, _ = s.on_odometry(odom(t, 0.0, 0.0, 0.0, v), t)
        results.append(command)
        assert s.passive_filter.measured == [v] * 20            # the twist, every cycle
        assert s.diagnostics(0.2)['measured_v_from'] == 'odom'
    # at rest it may creep forward; told it moves at v_max it brakes to zero
    assert results[0][0] > 0.05 and results[1] == (0.0, 0.0)
    assert (at_rest.safety_state, moving.safety_state) == ('slowed', 'braking')


def test_use_odom_velocity_takes_the_twist_stamped_before_the_pose_and_not_a_stale_one():
    def run(use_odom_velocity, twist_age=None, order='odom first'):
        s = braking_scene(use_odom_velocity=use_odom_velocity)
        s.set_goal(3.0, 0.0, 'world', 0.0)
        out = []
        for k in range(20):
            t = k / RATE
            twist = odom(t - (twist_age or 0.0), 0.0, 0.0, 0.0, 0.22 if k % 2 else 0.2)
            if order == 'odom first':
                s.on_odometry(twist, t)
            out.append(s.on_pose(Pose2D(0.0, 0.0, 0.0, t), 'world', t)[0])
            if order == 'pose first':
                s.on_odometry(twist, t)
        return s, out

    s, commands = run(True)
    # the twist stamped before each pose: the previous tick's (none before the first pose)
    assert s.passive_filter.measured[1:] == [0.22 if k % 2 else 0.2 for k in range(19)]
    assert s.passive_filter.measured[0] == PlannerParams().v_max       # the poses' fallback
    assert s.diagnostics(0.2)['measured_v_from'] == 'odom'
    # the same commands whichever of the same-stamped pose and odometry arrived first
    assert run(True, order='pose first')[1] == commands
    assert commands[-1] == (0.0, 0.0)                          # moving: it brakes
    # without use_odom_velocity the poses' speed (they stand still: 0)
    blind, from_poses = run(False)
    assert blind.passive_filter.measured[-1] == 0.0 and from_poses[-1][0] > 0.05
    assert blind.diagnostics(0.2)['measured_v_from'] == 'poses'
    # a twist older than pose_timeout: not used, the poses' speed as without it
    stale, old = run(True, twist_age=PlannerParams().pose_timeout + 0.02)
    assert old == from_poses and stale.passive_filter.measured == blind.passive_filter.measured
    assert stale.diagnostics(0.2)['measured_v_from'] == 'poses'
    # a twist just within pose_timeout is used
    recent, _ = run(True, twist_age=PlannerParams().pose_timeout - 0.02)
    assert recent.passive_filter.measured[-1] == 0.22


def test_a_replayed_pose_takes_the_twist_the_recorded_planner_took():
    """``twists_taken`` (a bag's ``~/odom_taken``) beats the twists fed; unnamed poses don't."""
    import dataclasses

    def run(twists_taken):
        s = braking_scene(use_odom_velocity=True)
        if twists_taken is not None:
            s.pose_inputs = dataclasses.replace(s.pose_inputs, twists_taken=twists_taken)
        s.set_goal(3.0, 0.0, 'world', 0.0)
        taken = []
        for k in range(20):
            t = k / RATE
            s.on_odometry(odom(t, 0.0, 0.0, 0.0, 0.0), t)        # fed: at rest
            s.on_pose(Pose2D(0.0, 0.0, 0.0, t), 'world', t)
            taken.append(s.twist_taken)
        return s, taken

    plain, taken = run(None)
    assert plain.passive_filter.measured[1:] == [0.0] * 19
    assert [stamp for stamp, _ in taken] == [k / RATE for k in range(20)]
    assert taken[0][1] is None and taken[5][1] == (4 / RATE, 0.0, 0.0)
    # the recorded planner took moving twists for poses 10-19 (which had arrived first there),
    # none for pose 5 (the poses' speed, 0: they stand still); the others are not named
    recorded = tuple([(5 / RATE, None)] + [(k / RATE + 1e-9, (k / RATE - 0.005, 0.22, 0.1))
                                           for k in range(10, 20)])
    replayed, taken = run(recorded)
    measured = replayed.passive_filter.measured
    assert measured[10:] == [0.22] * 10 and measured[1:10] == [0.0] * 9
    assert taken[5] == (5 / RATE, None) and taken[12][1] == (12 / RATE - 0.005, 0.22, 0.1)
    assert replayed.diagnostics(0.2)['measured_v_from'] == 'odom'


# ---------------------------------------------------------------------- over DDS

NAVIGATION = 'ripf_planner: navigation'


class OdomPeer:
    """A test peer for a planner process: odometry, amcl_pose, goals out; commands, states in."""

    def __init__(self, peer, frame='odom'):
        self.peer, self.frame = peer, frame
        node = peer.node
        self.commands, self.diagnostics = [], []
        node.create_subscription(TwistStamped, 'cmd_vel', self.commands.append, COMMAND_QOS)
        node.create_subscription(DiagnosticArray, 'diagnostics', self.on_diagnostics,
                                 COMMAND_QOS)
        self.odom_pub = node.create_publisher(Odometry, 'odom', ODOM_QOS)
        self.amcl_pub = node.create_publisher(PoseWithCovarianceStamped, 'amcl_pose',
                                              AMCL_POSE_QOS)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        self.x = 0.0

    def on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == NAVIGATION:
                self.diagnostics.append((status.level, status.message,
                                         {kv.key: kv.value for kv in status.values}))

    def odometry(self, x=None, **fields):
        """Publish the robot's odometry along +x now (``x`` None: 2 mm on); spin 20 ms."""
        self.x = self.x + 0.002 if x is None else x
        msg = conversions.odometry_to_msg(self.x, 0.0, 0.0, 0.1, 0.0, self.peer.now(),
                                          self.frame)
        for name, value in fields.items():            # break a field: 'pose.pose.position.x'
            *path, last = name.split('.')
            target = msg
            for part in path:
                target = getattr(target, part)
            setattr(target, last, value)
        self.odom_pub.publish(msg)
        self.peer.spin_for(0.02)

    def odometry_until(self, condition, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.odometry()
            if condition():
                return True
        return condition()

    def state(self):
        return self.diagnostics[-1][1] if self.diagnostics else None

    def value(self, key):
        return next((v[key] for _, _, v in reversed(self.diagnostics) if key in v), None)

    def moving(self):
        return [c for c in self.commands if c.twist.linear.x > 0.0]


@pytest.fixture
def ros_peer():
    peer = Peer('pose_source_peer')
    yield peer
    peer.close()


def start_planner(*params):
    args = ['-p', 'enable_stamped_cmd_vel:=true']
    for param in params:
        args += ['-p', param]
    return start_node('planner_node', *args)


@pytest.mark.ros
def test_node_refuses_an_unknown_pose_source_with_the_list():
    process = start_planner('pose_source:=gps')
    code, output = stop_node(process, timeout=20.0) if process.wait(timeout=20) is None else (
        process.returncode, process.stdout.read())
    assert code == 2, output
    assert 'must be one of pose, odometry, amcl' in output and 'Traceback' not in output


@pytest.mark.ros
def test_node_with_amcl_waits_in_poor_localization_judges_a_latched_pose_by_its_stamp(ros_peer):
    """
    Take the latched amcl_pose stamped 5 s before the planner started, then odometry, a goal.

    The planner has no odometry at that stamp: not used (counted), state POOR_LOCALIZATION
    (WARN) and no moving command, also after a poor pose (std 0.5 m); a NaN odometry is counted
    and the node goes on; a fresh pose localises it: NAVIGATING in map, moving commands.
    """
    loop = OdomPeer(ros_peer)
    latched = conversions.amcl_pose_to_msg(0.5, 0.5, 0.0, ros_peer.now() - 5.0, 0.05)
    loop.amcl_pub.publish(latched)
    process = start_planner('pose_source:=amcl', 'frame_id:=map')
    try:
        assert ros_peer.wait_matched((loop.odom_pub, loop.goal_pub, loop.amcl_pub),
                                     publishers_on={'/cmd_vel': 1}), stop_node(process)[1]
        assert ros_peer.node.count_subscribers('/pose') == 0        # not subscribed
        assert loop.odometry_until(lambda: loop.state() == POOR_LOCALIZATION
                                   and int(loop.value('amcl_rejected_stamp')) == 1)
        assert loop.diagnostics[-1][0] == DiagnosticStatus.WARN
        log = ros_peer.watch_log('ripf_planner')
        while not any(line.startswith('goal accepted') for line in log):
            loop.goal_pub.publish(conversions.pose_to_msg(2.0, 0.5, 0.0, ros_peer.now(), 'map'))
            assert loop.odometry_until(lambda: any(line.startswith('goal accepted')
                                                   for line in log), 2.0) or log
        loop.amcl_pub.publish(conversions.amcl_pose_to_msg(0.5, 0.5, 0.0, ros_peer.now() - 0.05,
                                                           0.5))
        assert loop.odometry_until(lambda: int(loop.value('amcl_rejected_poor') or 0) == 1)
        loop.odometry(**{'pose.pose.position.x': float('nan')})
        assert loop.odometry_until(lambda: int(loop.value('odom_rejected_pose') or 0) == 1)
        assert loop.state() == POOR_LOCALIZATION and not loop.moving()
        loop.amcl_pub.publish(conversions.amcl_pose_to_msg(0.5, 0.5, 0.0, ros_peer.now() - 0.05,
                                                           0.05))
        assert loop.odometry_until(lambda: len(loop.moving()) >= 10 and loop.state() ==
                                   NAVIGATING)
    finally:
        code, output = stop_node(process)
    assert code == 0, output
    assert all(0.0 <= c.twist.linear.x <= 0.22 for c in loop.commands)
    assert 'Traceback' not in output


@pytest.mark.ros
def test_node_with_odometry_drops_the_goal_on_a_jump_and_logs_it_once(ros_peer):
    loop = OdomPeer(ros_peer)
    process = start_planner('pose_source:=odometry', 'frame_id:=odom')
    try:
        assert ros_peer.wait_matched((loop.odom_pub, loop.goal_pub),
                                     publishers_on={'/cmd_vel': 1}), stop_node(process)[1]
        assert ros_peer.node.count_subscribers('/amcl_pose') == 0
        log = ros_peer.watch_log('ripf_planner')
        loop.goal_pub.publish(conversions.pose_to_msg(2.0, 0.0, 0.0, ros_peer.now(), 'world'))
        assert loop.odometry_until(lambda: any('goal rejected' in line for line in log))
        while not any(line.startswith('goal accepted') for line in log):
            loop.goal_pub.publish(conversions.pose_to_msg(2.0, 0.0, 0.0, ros_peer.now(), 'odom'))
            assert loop.odometry_until(lambda: any(line.startswith('goal accepted')
                                                   for line in log), 2.0) or log
        assert loop.odometry_until(lambda: len(loop.moving()) >= 10)
        ros_peer.spin_until(lambda: False, 0.1)      # the commands so far arrive
        jumped = len(loop.commands)
        loop.odometry(x=-1.0)                       # a bringup restart elsewhere
        assert loop.odometry_until(lambda: loop.state() == IDLE and
                                   int(loop.value('pose_jumps')) == 1)
        for _ in range(25):                          # odometry goes on: no goal, no command
            loop.odometry()
    finally:
        code, output = stop_node(process)
    assert code == 0, output
    after = loop.commands[jumped:]
    assert after and all(c.twist.linear.x == 0.0 and c.twist.angular.z == 0.0 for c in after)
    assert output.count('odometry jumped') == 1, output
    assert "goal frame 'world' is not 'odom'" in output


@pytest.mark.ros
def test_node_subscribes_odom_while_use_odom_velocity_is_set_at_run_time(ros_peer):
    loop = OdomPeer(ros_peer)
    process = start_planner()
    try:
        assert ros_peer.wait_matched(publishers_on={'/cmd_vel': 1}, subscribers={'/pose': 1}), \
            stop_node(process)[1]
        assert loop.odom_pub.get_subscription_count() == 0
        client = ros_peer.node.create_client(SetParameters, '/ripf_planner/set_parameters')
        assert ros_peer.spin_until(client.service_is_ready, 10.0)
        for value, count in ((True, 1), (False, 0)):
            future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(
                name='use_odom_velocity', value=ParameterValue(
                    type=ParameterType.PARAMETER_BOOL, bool_value=value))]))
            assert ros_peer.spin_until(future.done, 10.0) and \
                future.result().results[0].successful
            assert ros_peer.spin_until(lambda: loop.odom_pub.get_subscription_count() == count,
                                       10.0), value
        future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(
            name='pose_source', value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                     string_value='odometry'))]))
        assert ros_peer.spin_until(future.done, 10.0)
        assert not future.result().results[0].successful       # read-only, as frame_id
    finally:
        code, output = stop_node(process)
    assert code == 0, output


#: A post on the line from the start to the goal; tapf without repulsion drives at it, so the
#: safety filter brakes it to a stop before the post (the measured speed decides when)
POST_AHEAD = """
name: post_ahead
description: a post 0.6 m ahead on the way to the goal
frame_id: world
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.0, y: 0.0}
obstacles:
  - {x: 0.6, y: 0.0, radius: 0.2}
bounds: [-1.0, 4.0, -2.0, 2.0]
limits: {v_max: 0.22, omega_max: 2.84}
params: {}
"""
#: pose_source -> (sim parameters, planner parameters, goal frame): with odometry the sim's
#: frame is named odom (the start is its origin: odometry from (0, 0, 0), drift 0, the same
#: frame); with amcl it publishes amcl_pose in map and its odometry drifts (odom_drift 0.001)
RECORDED_RUNS = {
    'odometry': (['frame_id:=odom'], ['pose_source:=odometry', 'frame_id:=odom'], 'odom'),
    'amcl': (['frame_id:=map', 'publish_amcl_pose:=true', 'odom_drift:=0.001'],
             ['pose_source:=amcl', 'frame_id:=map'], 'map'),
    'pose_with_odom_velocity': ([], ['use_odom_velocity:=true'], 'world'),
}


@pytest.mark.ros
@pytest.mark.alone          # a live recording of 100 Hz best-effort poses and odometry
@pytest.mark.parametrize('source', sorted(RECORDED_RUNS))
def test_a_run_recorded_with_each_pose_source_replays_exactly(tmp_path, ros_peer, source):
    """
    Record sim, planner and recorder (real processes, /clock at 10 ms ticks), then replay.

    The goal goes out while the sim is stopped (SIGSTOP: no clock, no odometry), and the sim
    continues once the planner reports NAVIGATING and the recorder has the goal on disk, so
    the goal sits between the same two odometry messages for both; then 3 s of sim time.
    """
    import json
    import signal

    from helpers import messages_on_disk, run_cli
    from ripf_nav.ros.recorder import LOOP_TOPICS
    sim_params, planner_params, frame = RECORDED_RUNS[source]
    scenario = tmp_path / 'post_ahead.yaml'
    scenario.write_text(POST_AHEAD)
    bag = tmp_path / 'run'
    mcap = bag / 'run_0.mcap'
    topics = ', '.join((*LOOP_TOPICS, 'ripf_planner/amcl_taken'))
    recorder = start_node('recorder_node', '-p', f'output:={bag}', '-p', 'use_sim_time:=true',
                          '-p', 'flush_period:=0.1', '-p', f'topics:=[{topics}]')
    planner = start_planner('use_sim_time:=true', 'method:=tapf', 'k_rep:=0.0',
                            *planner_params)
    sim_args = []
    # at half speed: the planner on a loaded 2-core machine lost 10 % of the poses at 1x with
    # odometry beside them (replay allows 5 %)
    for param in ['publish_clock:=true', 'publish_scan:=false', 'enable_stamped_cmd_vel:=true',
                  'sim_speed:=0.5', f'scenario:={scenario}', *sim_params]:
        sim_args += ['-p', param]
    sim = start_node('sim_robot_node', *sim_args)
    loop = OdomPeer(ros_peer)
    processes = {'planner': planner, 'sim': sim, 'recorder': recorder}
    outputs = {}
    try:
        wanted = {'/odom': 2, '/goal_pose': 2, '/cmd_vel': 3, '/ripf_planner/parameters': 1,
                  '/diagnostics': 2, '/clock': 2, '/obstacles': 2,
                  '/pose': 2 if source == 'pose_with_odom_velocity' else 1}
        if source == 'amcl':
            wanted['/amcl_pose'] = 2
        assert ros_peer.wait_matched(subscribers=wanted, timeout=60.0), \
            {name: stop_node(p)[1][-2000:] for name, p in processes.items()}
        assert ros_peer.spin_until(lambda: loop.state() == 'IDLE', 30.0), loop.diagnostics[-1:]
        ros_peer.spin_for(1.0)                    # sim time passes: odometry recorded
        sim.send_signal(signal.SIGSTOP)
        try:
            ros_peer.spin_for(0.3)                # what is on its way arrives
            goal = conversions.pose_to_msg(3.0, 0.0, 0.0, 0.0, frame)
            log = ros_peer.watch_log('ripf_planner')
            loop.goal_pub.publish(goal)
            assert ros_peer.spin_until(lambda: any(line.startswith('goal accepted')
                                                   for line in log)
                                       and any(name == '/goal_pose' for name, _, _ in
                                               messages_on_disk(mcap)), 20.0), log
        finally:
            sim.send_signal(signal.SIGCONT)
        assert ros_peer.spin_until(lambda: len(loop.commands) >= 300, 60.0), len(loop.commands)
    finally:
        for name in ('planner', 'sim', 'recorder'):
            outputs[name] = stop_node(processes[name])
    assert all(code == 0 for code, _ in outputs.values()), outputs
    assert len(loop.moving()) >= 50, len(loop.moving())
    braked = [c for c in loop.commands[:-1] if c.twist.linear.x < 0.2]
    assert len(braked) >= 100, 'the safety filter did not stop the robot before the post'
    result = run_cli('replay', bag, '--check', '--json')
    report = json.loads(result.stdout)
    assert result.returncode == 0 and report['ok'] is True, (report, result.stderr[-2000:])
    assert report['commands_matched'] == report['commands_recorded'] >= 300
    assert report['pose_input'] == ('pose' if source == 'pose_with_odom_velocity' else 'odom')
    assert report['inputs']['odom'] >= 300 and report['inputs']['pose'] >= 300, report['inputs']
    if source == 'amcl':
        assert report['inputs']['amcl'] >= 1, report['inputs']
    if source == 'pose_with_odom_velocity':   # the twist each pose took (arrival order)
        assert report['inputs']['odom_taken'] >= 300, report['inputs']
    # the odometry (and its twist, the amcl_pose) reached the replayed decisions: without
    # them the replay fails
    changed = {'odometry': 'max_pose_jump=0.001', 'amcl': 'pose_max_std=0.01',
               'pose_with_odom_velocity': 'use_odom_velocity=false'}[source]
    other = run_cli('replay', bag, '--check', '--json', '--set', changed)
    assert other.returncode == 1 and json.loads(other.stdout)['ok'] is False, other.stdout[-500:]
