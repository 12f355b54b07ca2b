"""
Progress monitor and state STUCK (issue 11, item 4).

Navigating, a robot that moved less than ``progress_distance`` in ``progress_timeout`` is
STUCK: the pure monitor with explicit times, the session's state and ``stuck_action``, and a
real planner node fed a robot that does not move.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.planning.progress import Progress, start_progress, update_progress
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.session import GOAL_REACHED, NAVIGATING, NavigationSession, Pose2D, STUCK
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS
from ros_helpers import Peer, start_node, stop_node

MARGIN = 0.3   # scheduling slack on a loaded 2-core machine [s]


# ---------------------------------------------------------------------- the pure monitor


def run_monitor(track, distance=0.1, timeout=10.0):
    """Feed ``[(t, x, y)]`` to the monitor; return the stuck flag after each sample."""
    t0, x0, y0 = track[0]
    progress = start_progress((x0, y0), t0)
    flags = []
    for t, x, y in track[1:]:
        progress = update_progress(progress, (x, y), t, distance, timeout)
        flags.append(progress.stuck)
    return flags


def test_a_robot_that_holds_still_is_stuck_exactly_at_the_timeout():
    track = [(0.1 * k, 1.0, 2.0) for k in range(0, 121)]          # 12 s at 10 Hz, still
    flags = run_monitor(track)
    first = flags.index(True) + 1                                  # index into track
    assert track[first][0] == pytest.approx(10.0)
    assert not any(flags[:first - 1]) and all(flags[first - 1:])


def test_moving_the_distance_within_the_timeout_is_progress():
    # 0.11 m every 9.9 s: never 10 s without moving 0.1 m
    track = [(0.0, 0.0, 0.0)]
    for k in range(1, 6):
        track += [(9.9 * k - 5.0, 0.11 * (k - 1), 0.0), (9.9 * k, 0.11 * k, 0.0)]
    assert not any(run_monitor(track))


def test_creeping_slower_than_the_distance_per_timeout_is_stuck():
    # 0.09 m per 10 s, in small steps: the anchor never moves, so stuck at 10 s
    track = [(0.5 * k, 0.0045 * k, 0.0) for k in range(0, 25)]
    flags = run_monitor(track)
    assert flags.index(True) + 1 == 20 and track[20][0] == 10.0


def test_oscillating_in_place_is_stuck():
    track = [(0.1 * k, 0.04 * (-1) ** k, 0.02 * (k % 3)) for k in range(0, 110)]
    assert run_monitor(track)[-1] is True


def test_progress_after_stuck_clears_it_and_restarts_the_clock():
    progress = start_progress((0.0, 0.0), 0.0)
    progress = update_progress(progress, (0.05, 0.0), 10.0, 0.1, 10.0)
    assert progress.stuck
    progress = update_progress(progress, (0.2, 0.0), 10.5, 0.1, 10.0)
    assert not progress.stuck and progress.since == 10.5 and progress.anchor == (0.2, 0.0)
    assert not update_progress(progress, (0.2, 0.0), 20.4, 0.1, 10.0).stuck
    assert update_progress(progress, (0.2, 0.0), 20.5, 0.1, 10.0).stuck


def test_the_monitor_is_immutable_and_a_backward_clock_restarts_it():
    progress = start_progress((0.0, 0.0), 100.0)
    later = update_progress(progress, (0.0, 0.0), 111.0, 0.1, 10.0)
    assert later.stuck and not progress.stuck and progress == Progress((0.0, 0.0), 100.0)
    back = update_progress(later, (0.0, 0.0), 5.0, 0.1, 10.0)      # clock jumped back
    assert not back.stuck and back.since == 5.0


def test_progress_parameters_have_ranges_and_choices():
    for bad in ({'progress_timeout': 0.0}, {'progress_distance': -0.1},
                {'stuck_action': 'panic'}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            PlannerParams(**bad)


# ---------------------------------------------------------------------- the session


def still_session(**params):
    session = NavigationSession(PlannerParams(**params))
    assert session.set_goal(3.0, 0.0, 'world', 0.0) is None
    return session


def hold_still(session, t0, t1, rate=20.0):
    """Feed poses at (0, 0) from t0 to t1; return [(t, command, state)]."""
    out = []
    k = 0
    while t0 + k / rate <= t1 + 1e-9:
        t = t0 + k / rate
        command, rejection = session.on_pose(Pose2D(0.0, 0.0, 0.0, t), 'world', t)
        assert rejection is None
        out.append((t, command, session.state))
        k += 1
    return out


def test_session_reports_stuck_keeps_driving_and_recovers_on_progress():
    session = still_session(progress_timeout=2.0)
    out = hold_still(session, 0.0, 3.0)
    states = [s for _, _, s in out]
    first = states.index(STUCK)
    assert out[first][0] == pytest.approx(2.0)                  # first pose at t = 0
    assert set(states[:first]) == {NAVIGATING} and set(states[first:]) == {STUCK}
    assert all(c is not None and c[0] > 0.0 for _, c, _ in out)   # report: keeps driving
    assert session.diagnostics(3.0)['state'] == STUCK and 'progress_timeout' in session.reason
    command, _ = session.on_pose(Pose2D(0.2, 0.0, 0.0, 3.05), 'world', 3.05)
    assert session.state == NAVIGATING and command[0] > 0.0


def test_session_stop_publishes_zero_and_drops_the_goal():
    session = still_session(progress_timeout=2.0, stuck_action='stop')
    out = hold_still(session, 0.0, 3.0)
    commands = [c for _, c, _ in out]
    first = [s for _, _, s in out].index(STUCK)
    assert commands[first] == (0.0, 0.0) and all(c[0] > 0.0 for c in commands[:first])
    assert all(c is None for c in commands[first + 1:])          # no goal: no command
    assert session.goal is None and session.state == STUCK
    assert session.on_watchdog(10.0) is None                      # nothing more to stop


def test_a_new_goal_restarts_the_progress_measure():
    session = still_session(progress_timeout=2.0)
    hold_still(session, 0.0, 1.9)
    assert session.set_goal(3.0, 1.0, 'world', 1.95) is None
    out = hold_still(session, 2.0, 3.9)
    assert {s for _, _, s in out} == {NAVIGATING}
    assert hold_still(session, 4.0, 4.0)[0][2] == STUCK


def test_reaching_the_goal_is_not_stuck():
    session = NavigationSession(PlannerParams(progress_timeout=0.5))
    assert session.set_goal(0.03, 0.0, 'world', 0.0) is None
    out = hold_still(session, 0.0, 1.0)
    assert out[0][2] == GOAL_REACHED and STUCK not in {s for _, _, s in out}


# ---------------------------------------------------------------------- over DDS


@pytest.mark.ros
def test_node_held_still_goes_stuck_within_the_timeout_and_stop_publishes_zero():
    timeout = 1.5
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', f'progress_timeout:={timeout}', '-p', 'stuck_action:=stop')
    peer = Peer('stuck_peer')
    try:
        commands, statuses = [], []
        log = peer.watch_log('ripf_planner')
        peer.node.create_subscription(TwistStamped, 'cmd_vel', commands.append, COMMAND_QOS)
        peer.node.create_subscription(
            DiagnosticArray, 'diagnostics',
            lambda m: statuses.extend((conversions.time_to_seconds(m.header.stamp), s)
                                      for s in m.status), COMMAND_QOS)
        pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        assert peer.wait_matched((pose_pub, goal_pub), publishers_on={'/cmd_vel': 1}), \
            stop_node(process)[1]
        peer.spin_for(0.3)
        goal_pub.publish(conversions.pose_to_msg(3.0, 0.0, 0.0, peer.now(), 'world'))
        peer.spin_for(0.2)

        def still_pose():                                  # the robot does not move
            pose_pub.publish(conversions.pose_to_msg(0.0, 0.0, 0.0, peer.now(), 'world'))
            peer.spin_for(0.02)
            return any(s.message == 'STUCK' for _, s in statuses) and \
                any(c.twist.linear.x == 0.0 for c in commands)
        deadline = timeout + 1.0 + 5.0 * MARGIN
        assert peer.spin_until(still_pose, deadline) or still_pose(), (commands[-3:], statuses)
        for _ in range(25):                                # poses go on: no more commands
            still_pose()
        peer.spin_for(0.3)
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    stamps = [(conversions.time_to_seconds(c.header.stamp), c.twist.linear.x) for c in commands]
    moving = [t for t, v in stamps if v > 0.0]
    assert moving, stamps
    # before the first pose, the watchdog's zero (no pose yet) may come; the measure starts
    # at the first pose after it, which the first moving command answers
    zero = [t for t, v in stamps if v == 0.0 and t > moving[0]]
    assert zero, stamps
    assert timeout <= zero[0] - moving[0] <= timeout + MARGIN, (moving[0], zero[:2])
    assert max(moving) < zero[0] and len(zero) == 1, stamps[-5:]   # the stop, nothing after
    stuck = [(t, s) for t, s in statuses if s.message == 'STUCK']
    assert stuck[0][1].level == DiagnosticStatus.WARN
    assert abs(stuck[0][0] - zero[0]) <= 0.05, (stuck[0][0], zero[0])
    assert sum('state STUCK' in line for line in log) == 1, log
    assert 'Traceback' not in output
