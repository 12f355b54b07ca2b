"""The planner node over real DDS (loopback, own domain id), started as ``ros2 run`` would."""

import signal
import time

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
import pytest
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
from ros_helpers import Peer, start_node, stop_node
from std_msgs.msg import String
import yaml

pytestmark = pytest.mark.ros
WATCHDOG_PERIOD = 0.05
MARGIN = 0.25   # scheduling slack on a loaded 2-core machine [s]


@pytest.fixture
def peer():
    peer = Peer()
    yield peer
    peer.close()


def drive(peer, process, cmd_type=Twist, pose_topic='pose', poses=60, rate=50.0, x0=0.0):
    """Send a goal then ``poses`` poses along +x; return the received commands."""
    commands = []
    peer.node.create_subscription(cmd_type, 'cmd_vel', commands.append, COMMAND_QOS)
    pose_pub = peer.node.create_publisher(PoseStamped, pose_topic, POSE_QOS)
    goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    matched = peer.wait_matched((pose_pub, goal_pub), publishers_on={'/cmd_vel': 1})
    assert matched, stop_node(process)[1]
    log = peer.watch_log('ripf_planner')
    deadline = time.monotonic() + 20.0          # a goal sent right after matching may be lost
    while not any(line.startswith('goal accepted') for line in log):
        assert time.monotonic() < deadline, log
        goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, peer.now(), 'world'))
        peer.spin_until(lambda: any(line.startswith('goal accepted') for line in log), 1.0)
    sent = []
    for i in range(poses):
        stamp = peer.now()
        pose_pub.publish(conversions.pose_to_msg(x0 + 0.002 * i, 2.0, 0.0, stamp, 'world'))
        sent.append(stamp)
        peer.spin_for(1.0 / rate)
    return commands, sent


def test_commands_toward_the_goal_then_zero_after_poses_stop(peer):
    process = start_node('planner_node', '-p', 'enable_stamped_cmd_vel:=true')
    commands, sent = drive(peer, process, TwistStamped)
    assert peer.spin_until(lambda: any(                 # the watchdog's zero
        c.twist.linear.x == 0.0 and conversions.time_to_seconds(c.header.stamp) > sent[-1]
        for c in commands), 5.0)
    code, output = stop_node(process)
    assert code == 0, output
    moving = [c for c in commands if c.twist.linear.x > 0.0]
    assert len(moving) >= 0.9 * len(sent), (len(moving), len(sent))
    for command in commands:
        assert 0.0 <= command.twist.linear.x <= 0.22
        assert abs(command.twist.angular.z) <= 2.84
    # facing +x with the goal at +x and O1/O2 symmetric: straight ahead at full speed
    assert moving[5].twist.linear.x == pytest.approx(0.22)
    assert abs(moving[5].twist.angular.z) < 0.05
    last_pose = sent[-1]
    zeros = [conversions.time_to_seconds(c.header.stamp) for c in commands
             if c.twist.linear.x == 0.0
             and conversions.time_to_seconds(c.header.stamp) > last_pose]
    assert zeros, 'no zero command after the poses stopped'
    delay = zeros[0] - last_pose
    assert 0.25 - 0.01 <= delay <= 0.25 + WATCHDOG_PERIOD + MARGIN, delay


def test_remapping_and_parameter_file(peer, tmp_path):
    params = tmp_path / 'planner.yaml'
    params.write_text('ripf_planner:\n  ros__parameters:\n    method: tapf\n    k_v: 0.01\n')
    process = start_node('planner_node', '--params-file', str(params),
                         '-r', 'pose:=/vrpn_mocap/burger/pose')
    snapshots = []
    peer.node.create_subscription(String, '/ripf_planner/parameters', snapshots.append,
                                  LATCHED_QOS)
    commands, _ = drive(peer, process, pose_topic='/vrpn_mocap/burger/pose', poses=20)
    peer.spin_for(0.3)
    code, output = stop_node(process)
    assert code == 0, output
    assert snapshots, 'no ~/parameters snapshot'
    effective = yaml.safe_load(snapshots[-1].data)['ripf_planner']['ros__parameters']
    assert effective['method'] == 'tapf' and effective['k_v'] == 0.01
    moving = [c for c in commands if c.linear.x > 0]
    assert moving
    # tapf with k_v = 0.01: v = 0.01 * 3 * |(5, 2) - (x, 2)| < 0.22
    assert all(c.linear.x < 0.16 for c in moving)


def test_sigint_sends_a_last_zero_and_exits_0(peer):
    process = start_node('planner_node')
    commands, _ = drive(peer, process, poses=30, rate=100.0)
    assert commands and commands[-1].linear.x > 0.0
    before = len(commands)
    code, output = stop_node(process, signal.SIGINT)
    assert code == 0, output
    assert peer.spin_until(lambda: len(commands) > before and commands[-1].linear.x == 0.0,
                           5.0), commands[-1]
    assert len(commands) > before and commands[-1].linear.x == 0.0


def test_sigterm_exits_0():
    process = start_node('planner_node')
    peer = Peer()
    try:
        up = peer.wait_matched(publishers_on={'/cmd_vel': 1})
    finally:
        peer.close()
    code, output = stop_node(process, signal.SIGTERM)
    assert up and code == 0, output


@pytest.mark.parametrize('override,message', [('v_max:=0.5', 'v_max'),
                                              ('method:=apf', 'method')])
def test_unsafe_or_invalid_parameters_are_refused(override, message):
    process = start_node('planner_node', '-p', override)
    code, output = stop_node(process, timeout=20.0) if process.wait(timeout=20) is None else (
        process.returncode, process.stdout.read())
    assert code == 2, output
    assert message in output and 'Traceback' not in output


def call(peer, srv_type, name, request, timeout=10.0):
    client = peer.node.create_client(srv_type, name)
    assert peer.spin_until(client.service_is_ready, 20.0), name
    future = client.call_async(request)
    assert peer.spin_until(future.done, timeout), name
    return future.result()


def test_runtime_parameter_changes_cancel_and_scenario_obstacles(peer):
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from std_srvs.srv import Trigger

    process = start_node('planner_node', '-p', 'scenario:=fixed_local_minima')

    def set_param(name, value):
        if isinstance(value, str):
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])
        return call(peer, SetParameters, '/ripf_planner/set_parameters', request).results[0]

    try:
        ok = set_param('k_att', 5.0)
        assert ok.successful, ok.reason
        too_fast = set_param('v_max', 0.5)
        assert not too_fast.successful and 'v_max' in too_fast.reason
        frame = set_param('frame_id', 'map')
        assert not frame.successful
        bad = set_param('method', 'apf')
        assert not bad.successful and 'method' in bad.reason
        snapshots = []
        peer.node.create_subscription(String, '/ripf_planner/parameters', snapshots.append,
                                      LATCHED_QOS)
        assert peer.spin_until(lambda: snapshots, 10.0)
        effective = yaml.safe_load(snapshots[-1].data)['ripf_planner']['ros__parameters']
        assert effective['k_att'] == 5.0 and effective['v_max'] == 0.22
        # navigate a little, then cancel: a zero command and no more motion
        commands, _ = drive(peer, process, poses=20)
        assert commands and commands[-1].linear.x > 0
        response = call(peer, Trigger, '/ripf_planner/cancel', Trigger.Request())
        assert response.success and response.message == 'goal cancelled'
        assert peer.spin_until(lambda: commands[-1].linear.x == 0.0, 5.0)
    finally:
        code, output = stop_node(process)
    assert code == 0, output
    assert '5 obstacles from scenario fixed_local_minima' in output


def test_warns_when_cmd_vel_subscriber_expects_the_other_type(peer):
    process = start_node('planner_node')   # publishes Twist
    peer.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: None, COMMAND_QOS)
    log = peer.watch_log('ripf_planner')
    assert peer.spin_until(lambda: any('geometry_msgs/msg/TwistStamped' in line
                                       for line in log), 20.0), log   # graph check every 2 s
    code, output = stop_node(process)
    assert code == 0, output
    assert 'geometry_msgs/msg/TwistStamped' in output and 'enable_stamped_cmd_vel:=true' in output


def test_bad_pose_and_obstacle_bytes_are_rejected_with_a_reason_and_the_node_goes_on(peer):
    """
    Log and drop bad pose and obstacle bytes, and go on answering good poses.

    The node reads pose and obstacle CDR bytes itself (ripf_nav.io.cdr): bytes that are not a
    message, a zero quaternion and a wrong frame are logged and dropped; a big-endian pose
    (which the fast decoder leaves to rclpy) is taken; a good pose afterwards is answered.
    """
    from rosbags.typesys import Stores, get_typestore
    from visualization_msgs.msg import MarkerArray
    store = get_typestore(Stores.ROS2_JAZZY)
    process = start_node('planner_node')
    commands = []
    peer.node.create_subscription(Twist, 'cmd_vel', commands.append, COMMAND_QOS)
    pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
    goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    obstacle_pub = peer.node.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
    assert peer.wait_matched((pose_pub, goal_pub, obstacle_pub))
    peer.spin_for(0.3)
    goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, peer.now(), 'world'))
    peer.spin_for(0.3)
    obstacle_pub.publish(b'\x00\x01\x00\x00\xff\xff\xff\x7f' + b'\x01' * 40)   # 2^31 markers
    pose_pub.publish(b'\x00\x01\x00\x00garbage')
    peer.spin_for(0.3)                       # best effort, depth 5: no overrun before it
    zero_quaternion = conversions.pose_to_msg(0.0, 2.0, 0.0, peer.now(), 'world')
    zero_quaternion.pose.orientation.w = 0.0
    for _ in range(20):                      # a stream of the same fault: logged once
        zero_quaternion.header.stamp = conversions.seconds_to_time(peer.now())
        pose_pub.publish(zero_quaternion)
    peer.spin_for(0.3)
    pose_pub.publish(conversions.pose_to_msg(0.0, 2.0, 0.0, peer.now(), 'map'))
    peer.spin_for(0.5)
    moving = lambda: [c for c in commands if c.linear.x > 0.0]   # noqa: E731
    assert moving() == []            # none of those was answered (the watchdog's zero may be)
    stamp = peer.now()
    big_endian = store.types['geometry_msgs/msg/PoseStamped'](
        header=store.types['std_msgs/msg/Header'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=int(stamp),
                                                             nanosec=int(stamp % 1 * 1e9)),
            frame_id='world'),
        pose=store.types['geometry_msgs/msg/Pose'](
            position=store.types['geometry_msgs/msg/Point'](x=0.0, y=2.0, z=0.0),
            orientation=store.types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0,
                                                                    w=1.0)))
    pose_pub.publish(bytes(store.serialize_cdr(big_endian, 'geometry_msgs/msg/PoseStamped',
                                               little_endian=False)))
    assert peer.spin_until(lambda: len(moving()) >= 1, 5.0)
    pose_pub.publish(conversions.pose_to_msg(0.01, 2.0, 0.0, peer.now() + 0.01, 'world'))
    assert peer.spin_until(lambda: len(moving()) >= 2, 5.0)
    assert all(0.0 <= c.linear.x <= 0.22 and abs(c.angular.z) <= 2.84 for c in commands)
    code, output = stop_node(process)
    assert code == 0 and 'Traceback' not in output, output
    assert 'obstacles rejected: the message does not deserialise' in output, output
    assert 'pose rejected: the message does not deserialise' in output, output
    assert output.count('quaternion norm') == 1 and "pose frame 'map'" in output, output
