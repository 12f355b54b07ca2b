"""Paired message conversions: ``x_from_msg`` / ``x_to_msg``; the only place that reads or
builds message fields."""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ripf_nav.core.session import Pose2D

#: Quaternions with a norm in this range are normalised; others are rejected.
QUATERNION_NORM_RANGE = (0.5, 2.0)


class ConversionError(ValueError):
    """A message cannot be converted; the message says why."""


def time_to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_time(seconds: float) -> Time:
    """Seconds -> builtin_interfaces/Time."""
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=min(int(round((seconds - sec) * 1e9)), 999_999_999))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw of a quaternion, normalised first; raises ConversionError if the norm is off."""
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or not QUATERNION_NORM_RANGE[0] <= norm <= QUATERNION_NORM_RANGE[1]:
        raise ConversionError(f'quaternion norm {norm:.3g} outside {list(QUATERNION_NORM_RANGE)}')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def pose_from_msg(msg: PoseStamped) -> Tuple[Pose2D, str]:
    """PoseStamped -> (Pose2D, frame_id); raises ConversionError on a bad quaternion."""
    q, p, stamp = msg.pose.orientation, msg.pose.position, msg.header.stamp
    return pose_from_fields(p.x, p.y, q.x, q.y, q.z, q.w, stamp.sec, stamp.nanosec,
                            msg.header.frame_id)


def pose_from_fields(x: float, y: float, qx: float, qy: float, qz: float, qw: float, sec: int,
                     nanosec: int, frame_id: str) -> Tuple[Pose2D, str]:
    """A PoseStamped's fields -> (Pose2D, frame_id), as :func:`pose_from_msg` (bag replay
    decodes recorded poses straight to these fields)."""
    return Pose2D(x, y, yaw_from_quaternion(qx, qy, qz, qw), sec + nanosec * 1e-9), frame_id


def pose_to_msg(x: float, y: float, yaw: float, stamp: float, frame_id: str) -> PoseStamped:
    """Planar pose -> PoseStamped."""
    msg = PoseStamped()
    msg.header = Header(stamp=seconds_to_time(stamp), frame_id=frame_id)
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
     msg.pose.orientation.w) = quaternion_from_yaw(yaw)
    return msg


def goal_from_msg(msg: PoseStamped) -> Tuple[float, float, str]:
    """Goal PoseStamped -> (x, y, frame_id) (orientation unused)."""
    return msg.pose.position.x, msg.pose.position.y, msg.header.frame_id


def obstacles_from_msg(msg: MarkerArray) -> Tuple[np.ndarray, np.ndarray, str]:
    """MarkerArray of CYLINDER/SPHERE markers -> ((N, 2) centres, (N,) radii, frame_id).

    Radius = scale.x / 2; DELETE/DELETEALL markers and other shapes are skipped."""
    return obstacles_from_rows([(m.header.frame_id, m.type, m.action, m.pose.position.x,
                                 m.pose.position.y, m.scale.x) for m in msg.markers])


def obstacles_from_rows(rows) -> Tuple[np.ndarray, np.ndarray, str]:
    """:func:`obstacles_from_msg` from ``(frame_id, type, action, x, y, scale.x)`` per marker
    (:func:`ripf_nav.io.cdr.decode_marker_array` reads these straight from the CDR bytes).  The
    frame is the first non-empty one among the obstacles."""
    centres, radii, frame = [], [], ''
    for frame_id, kind, action, x, y, scale_x in rows:
        if action != Marker.ADD or kind not in (Marker.CYLINDER, Marker.SPHERE):
            continue
        centres.append((x, y))
        radii.append(scale_x / 2.0)
        frame = frame or frame_id
    return np.array(centres, float).reshape(-1, 2), np.array(radii, float), frame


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


def command_from_msg(msg) -> Tuple[float, float]:
    """Twist or TwistStamped (rclpy's or rosbags' classes) -> (v, omega)."""
    twist = getattr(msg, 'twist', msg)
    return twist.linear.x, twist.angular.z


def command_type(stamped: bool):
    """The cmd_vel message class for ``enable_stamped_cmd_vel``."""
    return TwistStamped if stamped else Twist
