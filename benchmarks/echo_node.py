"""
Answer every PoseStamped on ``pose`` with a Twist on ``cmd_vel``: a minimal rclpy peer.

Same QoS as the planner; the ping-pong baseline of the node latency benchmark.
"""

from geometry_msgs.msg import PoseStamped, Twist
from rclpy.node import Node

from ripf_nav.ros.qos import COMMAND_QOS, POSE_QOS
from ripf_nav.ros.runner import run_node


class EchoNode(Node):
    """pose -> cmd_vel, nothing else."""

    def __init__(self, **kwargs) -> None:
        super().__init__('ripf_echo', **kwargs)
        self.publisher = self.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
        self.create_subscription(PoseStamped, 'pose', self.on_pose, POSE_QOS)

    def on_pose(self, msg: PoseStamped) -> None:
        """Answer at once."""
        reply = Twist()
        reply.linear.x = 1.0 + msg.pose.position.x
        self.publisher.publish(reply)


def main(args=None) -> int:
    """Run the echo node until SIGINT/SIGTERM."""
    return run_node(EchoNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
