"""
Paired message conversions: ``x_from_msg`` / ``x_to_msg``.

The only place that builds message fields.

Reading a message needs no message class: the ``*_from_msg`` functions live in
:mod:`ripf_nav.io.messages` (shared with the offline replay, which has no rclpy) and are
re-exported here; the builders below need rclpy's message classes.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from ripf_nav.io.messages import (amcl_pose_from_msg, command_from_msg, ConversionError,
                                  goal_from_msg, obstacles_from_msg, obstacles_from_rows,
                                  odometry_from_msg, PLANNER_TOPIC_KINDS, pose_from_fields,
                                  pose_from_msg, quaternion_from_yaw, QUATERNION_NORM_RANGE,
                                  scan_from_msg, seconds_to_stamp, time_to_seconds,
                                  tracked_obstacles_from_msg, tracked_obstacles_from_rows,
                                  yaw_from_quaternion)
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

__all__ = ['QUATERNION_NORM_RANGE', 'ConversionError', 'amcl_pose_from_msg',
           'amcl_pose_to_msg', 'command_from_msg', 'command_to_msg', 'command_type',
           'goal_from_msg', 'obstacles_from_msg', 'obstacles_from_rows', 'obstacles_to_msg',
           'odometry_from_msg', 'odometry_to_msg', 'PLANNER_TOPIC_KINDS', 'pose_from_fields',
           'pose_from_msg', 'pose_to_msg',
           'quaternion_from_yaw', 'scan_from_msg', 'scan_to_msg', 'seconds_to_stamp',
           'seconds_to_time', 'time_to_seconds', 'tracked_obstacles_from_msg',
           'tracked_obstacles_from_rows', 'yaw_from_quaternion']


def seconds_to_time(seconds: float) -> Time:
    """Seconds -> builtin_interfaces/Time."""
    sec, nanosec = seconds_to_stamp(seconds)
    return Time(sec=sec, nanosec=nanosec)


def pose_to_msg(x: float, y: float, yaw: float, stamp: float, frame_id: str) -> PoseStamped:
    """Planar pose -> PoseStamped."""
    msg = PoseStamped()
    msg.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
     msg.pose.orientation.w) = quaternion_from_yaw(yaw)
    return msg


def odometry_to_msg(x: float, y: float, yaw: float, v: float, omega: float, stamp: float,
                    frame_id: str = 'odom', child_frame_id: str = 'base_footprint') -> Odometry:
    """Planar odometry -> nav_msgs/Odometry (twist in the child frame; covariances zero)."""
    msg = Odometry()
    msg.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
    msg.child_frame_id = child_frame_id
    msg.pose.pose = pose_to_msg(x, y, yaw, stamp, frame_id).pose
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(omega)
    return msg


def amcl_pose_to_msg(x: float, y: float, yaw: float, stamp: float, std: float,
                     frame_id: str = 'map') -> PoseWithCovarianceStamped:
    """Planar pose -> PoseWithCovarianceStamped with position variances ``std^2`` (as AMCL)."""
    msg = PoseWithCovarianceStamped()
    msg.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
    msg.pose.pose = pose_to_msg(x, y, yaw, stamp, frame_id).pose
    covariance = np.zeros(36)
    covariance[0] = covariance[7] = float(std) ** 2
    covariance[35] = 0.01                      # yaw: (0.1 rad)^2
    msg.pose.covariance = covariance
    return msg


def obstacles_to_msg(centres: np.ndarray, radii: np.ndarray, frame_id: str, stamp: float,
                     namespace: str = 'obstacles', height: float = 0.3) -> MarkerArray:
    """Obstacles -> MarkerArray of CYLINDER markers (diameter scale.x = scale.y = 2 R)."""
    array = MarkerArray()
    for index, (centre, radius) in enumerate(zip(np.asarray(centres), np.asarray(radii))):
        marker = Marker()
        marker.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
        marker.ns, marker.id = namespace, index
        marker.type, marker.action = Marker.CYLINDER, Marker.ADD
        marker.pose.position.x, marker.pose.position.y = float(centre[0]), float(centre[1])
        marker.pose.position.z = height / 2.0
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = 2.0 * float(radius)
        marker.scale.z = height
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = 0.4, 0.4, 0.4, 1.0
        array.markers.append(marker)
    return array


def scan_to_msg(scan, frame_id: str) -> LaserScan:
    """Core :class:`~ripf_nav.core.perception.scan_circles.Scan` -> sensor_msgs/LaserScan."""
    msg = LaserScan()
    msg.header = Header(stamp=seconds_to_time(scan.stamp), frame_id=frame_id)
    msg.angle_min = float(scan.angle_min)
    msg.angle_increment = float(scan.angle_increment)
    count = len(scan.ranges)
    msg.angle_max = float(scan.angle_min + (count - 1) * scan.angle_increment)
    msg.time_increment = float(scan.time_increment)
    msg.scan_time = float(scan.scan_time)
    msg.range_min, msg.range_max = float(scan.range_min), float(scan.range_max)
    msg.ranges = np.asarray(scan.ranges, np.float32)
    msg.intensities = np.asarray(scan.intensities, np.float32)
    return msg


def command_to_msg(v: float, omega: float, stamped: bool, stamp: float = 0.0,
                   frame_id: str = 'base_link'):
    """(v, omega) -> Twist, or TwistStamped when ``stamped``."""
    twist = Twist()
    twist.linear.x, twist.angular.z = float(v), float(omega)
    if not stamped:
        return twist
    msg = TwistStamped()
    msg.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
    msg.twist = twist
    return msg


def command_type(stamped: bool):
    """Return the cmd_vel message class for ``enable_stamped_cmd_vel``."""
    return TwistStamped if stamped else Twist
