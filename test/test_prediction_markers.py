"""
The planner node draws its safety filter's people on ``~/markers`` (namespace ``prediction``).

A real planner node gets poses, a goal and an ``obstacles`` list at 10 Hz with one person
(``people/0``) walking along -x at 0.5 m/s and one post.  Oracles: the lane's width is ``2 rho``
with ``rho = r + R + yield_min_spread + yield_margin`` (the difference track reports no
covariance, so the least spread counts), it points along her walk, and the post (standing
still) has no prediction.
"""

import math

from geometry_msgs.msg import PoseStamped
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.ros import conversions
from ripf_nav.ros.qos import COMMAND_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
from ros_helpers import cylinder_markers, Peer, start_node, stop_node
from visualization_msgs.msg import Marker, MarkerArray

pytestmark = pytest.mark.ros
PERSON = 0.2
ROBOT = 0.105
YIELD_MARGIN = PlannerParams().yield_margin
MIN_SPREAD = PlannerParams().yield_min_spread
SPEED = 0.5


def test_a_walking_person_gets_a_disc_and_a_lane_a_post_gets_none():
    peer = Peer('prediction_watcher')
    arrays = []
    peer.node.create_subscription(MarkerArray, '/ripf_planner/markers', arrays.append,
                                  COMMAND_QOS)
    pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
    goal_pub = peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    obstacle_pub = peer.node.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
    process = start_node('planner_node')
    start = peer.now()
    state = {'sent': 0.0}

    def feed():
        now = peer.now()
        pose_pub.publish(conversions.pose_to_msg(0.0, 0.0, 0.0, now, 'world'))
        if now - state['sent'] >= 0.1:
            state['sent'] = now
            goal_pub.publish(conversions.pose_to_msg(6.0, 0.0, 0.0, now, 'world'))
            x = 5.0 - SPEED * (now - start)
            array = cylinder_markers([(x, 1.5, PERSON)], namespace='people', stamp=now)
            array.markers += cylinder_markers([(3.0, -1.5, 0.15)], namespace='posts',
                                              stamp=now).markers
            obstacle_pub.publish(array)

    def prediction():
        return [m for a in arrays[-1:] for m in a.markers if m.ns == 'prediction']

    try:
        assert peer.wait_matched((pose_pub, goal_pub, obstacle_pub)), stop_node(process)[1]
        # a track needs a few lists to read her speed; markers go out every 0.5 s
        assert peer.spin_until(lambda: (feed(), any(
            m.type == Marker.CUBE for m in prediction()))[1], 30.0), arrays[-1:]
        markers = prediction()
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output
    discs = [m for m in markers if m.type == Marker.CYLINDER]
    lanes = [m for m in markers if m.type == Marker.CUBE]
    assert len(discs) == 1 and len(lanes) == 1          # her, not the post
    assert abs(discs[0].pose.position.y - 1.5) < 1e-6
    assert discs[0].scale.x >= 2 * PERSON              # grown, never shrunk
    lane = lanes[0]
    rho = PERSON + ROBOT + MIN_SPREAD + YIELD_MARGIN
    assert lane.scale.y == pytest.approx(2 * rho, abs=1e-9)
    yaw = 2.0 * math.atan2(lane.pose.orientation.z, lane.pose.orientation.w)
    assert math.cos(yaw) < -0.99                        # along -x, where she walks
    assert abs(lane.pose.position.y - 1.5) < 1e-6
    # longer than her disc: she walks at least yield_min_speed (0.2 m/s) for 6 s
    assert lane.scale.x >= 0.2 * 6.0 + 2 * rho
