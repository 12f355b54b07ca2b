"""The whole loop over real DDS: simulated robot + planner on simulated time reach the goal."""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
import pytest
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, POSE_QOS
from ros_helpers import Peer, start_node, stop_node

pytestmark = pytest.mark.ros


def test_sim_and_planner_reach_the_goal_on_fixed_local_minima():
    sim = start_node('sim_robot_node', '-p', 'publish_clock:=true', '-p', 'sim_speed:=2.0')
    planner = start_node('planner_node', '-p', 'use_sim_time:=true')
    peer = Peer()
    try:
        poses, commands, states = [], [], []
        peer.node.create_subscription(PoseStamped, 'pose', poses.append, POSE_QOS)
        peer.node.create_subscription(Twist, 'cmd_vel', commands.append, COMMAND_QOS)
        peer.node.create_subscription(
            DiagnosticArray, 'diagnostics',
            lambda m: states.extend(s.message for s in m.status
                                    if s.name == 'ripf_planner: navigation'), COMMAND_QOS)
        goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
        assert peer.wait_matched((goal_pub,), subscribers={'pose': 2}, timeout=30.0,
                                 also=lambda: bool(poses))
        peer.spin_for(0.5)
        goal_pub.publish(conversions.pose_to_msg(5.0, 2.0, 0.0, 0.0, 'world'))
        reached = peer.spin_until(lambda: 'GOAL_REACHED' in states, 150.0)
        assert reached, (states[-5:], len(poses), len(commands))
        last = poses[-1].pose.position
        assert math.hypot(last.x - 5.0, last.y - 2.0) < 0.1
        # the peer saw the commands that drove the robot there (one per 100 Hz pose): 5 m at
        # up to 0.22 m/s is over 20 s of them, most moving, some near the speed limit
        moving = [c for c in commands if c.linear.x > 0.0]
        assert len(moving) >= 500 and max(c.linear.x for c in moving) > 0.15, len(commands)
        assert all(0.0 <= c.linear.x <= 0.22 and abs(c.angular.z) <= 2.84 for c in commands)
    finally:
        peer.close()
        for process in (planner, sim):
            code, output = stop_node(process)
            assert code == 0, output
