"""
A pose source that restarts its clock, and ROS time jumping back (issue 10, bug 1).

A pose stamp more than ``pose_restart_threshold`` before the last one is a restart of the pose
source (mocap driver restart, simulator reset): it is logged once and accepted, and the stamp
order check starts over from it; smaller backward steps stay dropped as out of order.  A new
goal and ``~/cancel`` also start the check over.  With ``use_sim_time``, ROS time itself jumps
back when ``bag play --loop --clock`` starts a pass again: the node then restarts the pose age,
the slew limit's timer and its marker throttle from the new time.
"""

from geometry_msgs.msg import PoseStamped, TwistStamped
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.schema import ParameterError
from ripf_nav.core.session import NAVIGATING, NavigationSession, Pose2D
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import CLOCK_QOS, COMMAND_QOS, GOAL_QOS, POSE_QOS
from ros_helpers import BIN, Peer, start_node, stop_node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

MARGIN = 0.25   # scheduling slack on a loaded 2-core machine [s]


def navigating_session(**params):
    session = NavigationSession(PlannerParams(**params))
    assert session.set_goal(5.0, 2.0, 'world', 0.0) is None
    return session


def test_a_backward_jump_beyond_the_threshold_is_a_source_restart():
    session = navigating_session()                     # pose_restart_threshold 1 s
    for k in range(5):
        command, rejection = session.on_pose(Pose2D(0.01 * k, 2.0, 0.0, 1000.0 + 0.02 * k),
                                             'world', 10.0 + 0.02 * k)
        assert command is not None and rejection is None
    # 900 s back: a restarted source, accepted, and the order check goes on from there
    command, rejection = session.on_pose(Pose2D(0.05, 2.0, 0.0, 100.0), 'world', 10.1)
    assert rejection is None and command is not None and command[0] > 0.0
    assert session.pose_restarts == 1 and session.state == NAVIGATING
    command, rejection = session.on_pose(Pose2D(0.06, 2.0, 0.0, 100.02), 'world', 10.12)
    assert rejection is None and command is not None
    # a step back of less than the threshold is still out of order, from the new stamps on
    command, rejection = session.on_pose(Pose2D(0.07, 2.0, 0.0, 99.5), 'world', 10.14)
    assert command is None and 'out of order' in rejection
    command, rejection = session.on_pose(Pose2D(0.07, 2.0, 0.0, 100.02), 'world', 10.16)
    assert command is None and 'out of order' in rejection
    assert session.pose_restarts == 1


def test_the_threshold_is_a_parameter_with_a_range():
    session = navigating_session(pose_restart_threshold=2000.0)
    session.on_pose(Pose2D(0.0, 2.0, 0.0, 1000.0), 'world', 10.0)
    command, rejection = session.on_pose(Pose2D(0.0, 2.0, 0.0, 100.0), 'world', 10.02)
    assert command is None and 'out of order' in rejection      # 900 s < 2000 s: dropped
    with pytest.raises(ParameterError, match='pose_restart_threshold'):
        PlannerParams(pose_restart_threshold=0.0)


def test_a_new_goal_and_cancel_restart_the_stamp_check():
    session = navigating_session()
    session.on_pose(Pose2D(0.0, 2.0, 0.0, 50.0), 'world', 10.0)
    assert session.set_goal(5.0, 3.0, 'world', 10.01) is None
    command, rejection = session.on_pose(Pose2D(0.0, 2.0, 0.0, 49.9), 'world', 10.02)
    assert rejection is None and command is not None            # 0.1 s back, new goal
    assert session.cancel(10.03) == (0.0, 0.0)
    assert session.on_pose(Pose2D(0.0, 2.0, 0.0, 49.8), 'world', 10.04) == (None, None)
    assert session.pose_restarts == 0


def test_ros_time_jumping_back_restarts_the_pose_age_and_the_slew_timer():
    session = navigating_session(max_accel=(0.5, 0.0))
    for k in range(60):
        session.on_pose(Pose2D(0.0, 2.0, 0.0, 1000.0 + 0.02 * k), 'world', 1000.0 + 0.02 * k)
    assert session.last_command[0] > 0.2
    session.on_time_jump(100.0)
    assert session.pose_age(100.0) == 0.0
    assert session.on_watchdog(100.2) is None and session.on_watchdog(100.26) == (0.0, 0.0)
    command, rejection = session.on_pose(Pose2D(0.0, 2.0, 0.0, 100.3), 'world', 100.3)
    assert rejection is None and 0.0 < command[0] <= 0.5 * 0.04 + 1e-12


# ---------------------------------------------------------------------- over DDS


def stamp(msg):
    return conversions.time_to_seconds(msg.header.stamp)


@pytest.mark.ros
def test_node_takes_poses_again_after_the_source_clock_jumps_back_900_s():
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true')
    peer = Peer('restart_peer')
    try:
        commands = []
        peer.node.create_subscription(TwistStamped, 'cmd_vel', commands.append, COMMAND_QOS)
        pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        assert peer.wait_matched((pose_pub, goal_pub), publishers_on={'/cmd_vel': 1}), \
            stop_node(process)[1]
        peer.spin_for(0.3)
        goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, peer.now(), 'world'))
        peer.spin_for(0.2)
        offset, jump_time, sent_after = 0.0, None, 0
        for i in range(150):
            if i == 50:                        # the source restarts: its stamps go 900 s back
                offset, jump_time = -900.0, peer.now()
            pose_pub.publish(conversions.pose_to_msg(0.002 * i, 2.0, 0.0,
                                                     peer.now() + offset, 'world'))
            sent_after += jump_time is not None
            peer.spin_for(0.02)
        peer.spin_for(0.3)
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    moving = [stamp(c) for c in commands if c.twist.linear.x > 0.0]
    before = [t for t in moving if t < jump_time]
    after = [t for t in moving if t >= jump_time]
    assert len(before) >= 25, (len(before), output)
    assert after, f'no command after the pose stamps jumped back; node output:\n{output}'
    assert after[0] - jump_time <= 1.0, after[0] - jump_time
    assert len(after) >= 0.5 * sent_after, (len(after), sent_after)
    assert output.count('pose source restarted') == 1, output


@pytest.mark.ros
def test_node_handles_ros_time_jumping_back_as_bag_play_loop_clock_does():
    """
    Jump /clock back, 1000 s -> 100 s, with no pose after the jump.

    The watchdog's zero comes pose_timeout after the jump (not 900 s later); poses then drive
    commands and markers.
    """
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', 'use_sim_time:=true', '-p', 'max_accel:=[0.5, 0.0]')
    peer = Peer('clock_peer')
    try:
        commands, markers = [], []
        peer.node.create_subscription(TwistStamped, 'cmd_vel', commands.append, COMMAND_QOS)
        peer.node.create_subscription(MarkerArray, '/ripf_planner/markers', markers.append,
                                      COMMAND_QOS)
        clock_pub = peer.node.create_publisher(Clock, '/clock', CLOCK_QOS)
        pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        sim = {'t': 1000.0}

        def tick(pose=True):
            sim['t'] = round(sim['t'] + 0.02, 9)
            clock_pub.publish(Clock(clock=conversions.seconds_to_time(sim['t'])))
            if pose:
                pose_pub.publish(conversions.pose_to_msg(0.0, 2.0, 0.0, sim['t'], 'world'))
            peer.spin_for(0.02)

        def matched():
            tick(pose=False)
            return (pose_pub.get_subscription_count() > 0 and clock_pub.get_subscription_count()
                    > 0 and goal_pub.get_subscription_count() > 0
                    and len(peer.node.get_publishers_info_by_topic('/cmd_vel')) > 0)
        assert peer.spin_until(matched, 20.0), stop_node(process)[1]
        for _ in range(15):
            tick(pose=False)
        goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, sim['t'], 'world'))
        for _ in range(10):
            tick(pose=False)
        for _ in range(60):
            tick()
        assert peer.spin_until(lambda: commands and commands[-1].twist.linear.x > 0.2, 5.0)
        sim['t'] = 100.0                         # the bag starts its next pass
        for _ in range(40):
            tick(pose=False)
        for _ in range(40):
            tick()
        peer.spin_for(0.3)
    finally:
        peer.close()
        code, output = stop_node(process)
    assert code == 0, output
    after = [(stamp(c), c.twist.linear.x) for c in commands if stamp(c) < 500.0]
    assert after, f'no command after ROS time jumped back; node output:\n{output}'
    zero_time, v = after[0]
    assert v == 0.0 and 100.0 + 0.25 <= zero_time <= 100.02 + 0.25 + 0.05 + MARGIN, after[:3]
    moving = [(t, v) for t, v in after if v > 0.0]
    assert len(moving) >= 20, (len(moving), output)
    assert moving[0][0] >= 100.8 and moving[0][1] <= 0.5 * 0.25 + 1e-9, moving[0]
    assert any(100.8 <= stamp(m.markers[0]) < 500.0 for m in markers if m.markers), \
        'no markers after the jump'
    assert output.count('clock jumped by -90') == 1 and 'Traceback' not in output, output


def write_pose_bag(path, seconds=0.8, rate=50.0, t0_ns=1_700_000_000_000_000_000):
    """
    Write a bag of poses along +x, stamped with their log times.

    The bag is shorter than the restart threshold, so only the clock jump tells the planner
    that a new pass began.
    """
    from rclpy.serialization import serialize_message
    from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition
    definitions = MessageDefinitions()
    msgtype = 'geometry_msgs/msg/PoseStamped'
    with BagWriter(path) as writer:
        topic = writer.add_topic(TopicDefinition('/pose', msgtype,
                                                 *definitions.lookup(msgtype)))
        for k in range(int(seconds * rate)):
            log_time = t0_ns + int(k * 1e9 / rate)
            msg = conversions.pose_to_msg(0.002 * k, 2.0, 0.0, log_time * 1e-9, 'world')
            writer.write(topic, serialize_message(msg), log_time, log_time)


# alone: a pass is 0.8 s of poses at 50 Hz; beside the other worker's nodes (load 5-8) the
# planner sent 1 moving command in one pass (2, then 4) in two full-suite runs; alone, 3 of 3
# runs pass, also beside three busy loops
@pytest.mark.ros
@pytest.mark.alone
def test_bag_play_loop_clock_keeps_the_planner_answering_every_pass(tmp_path):
    import subprocess
    bag = tmp_path / 'poses'
    write_pose_bag(bag)
    planner = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true',
                         '-p', 'use_sim_time:=true')
    peer = Peer('loop_clock_peer')
    player = None
    try:
        passes = {'count': 0, 'last': None}
        answered = []                     # (stamp [ns], v) per command

        def on_clock(msg):
            t = msg.clock.sec * 10**9 + msg.clock.nanosec
            if passes['last'] is None or t < passes['last']:
                passes['count'] += 1
            passes['last'] = t
        peer.node.create_subscription(Clock, '/clock', on_clock, CLOCK_QOS)
        peer.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: answered.append(
            (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.twist.linear.x)),
            COMMAND_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        assert peer.wait_matched((goal_pub,), publishers_on={'/cmd_vel': 1}), \
            stop_node(planner)[1]
        peer.spin_for(0.3)
        goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, 0.0, 'world'))
        peer.spin_for(0.3)
        player = subprocess.Popen([str(BIN / 'ripf-nav'), 'bag', 'play', str(bag),
                                   '--loop', '--clock', '100', '--wait-for-subscribers',
                                   '/pose', '/clock'], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True)
        assert peer.spin_until(lambda: passes['count'] >= 5, 60.0), stop_node(player)[1]
    finally:
        if player is not None:
            stop_node(player)
        peer.close()
        code, output = stop_node(planner)
    assert code == 0, output
    # a command belongs to the pass its stamp (the planner's sim time) says: a new pass where
    # the stamps go back.  Not by arrival beside /clock: a peer that lags on a loaded machine
    # takes the two topics' backlogs in its own order.
    moving, number, last = [], 1, None
    for stamp, v in answered:
        if last is not None and stamp < last:
            number += 1
        last = stamp
        if v > 0.0:
            moving.append(number)
    for later in (2, 3, 4):              # passes after the clock first jumped back
        assert moving.count(later) >= 10, (later, moving.count(later), output)
    assert output.count('clock jumped by -0.') >= 3, output
