"""
Pure message rows: message fields -> core values, for any message object with the fields.

The planner node's conversions (:mod:`ripf_nav.ros.conversions` re-exports these) and the offline
replay's (rosbags' message classes, :mod:`ripf_nav.tools.replay`) are the same functions, read
attributes only (``msg.pose.position.x``, ``stamp.sec``), and import no message package: rclpy's
classes and rosbags' dataclasses both fit.  Builders of messages (``*_to_msg``) need the message
classes and stay in :mod:`ripf_nav.ros.conversions`.
"""

from __future__ import annotations

import math
from typing import Iterable, Tuple

import numpy as np

from ripf_nav.core.perception.pose_checks import (AmclPoseMessage, OdometryMessage, Pose2D,
                                                  QUATERNION_NORM_RANGE)
from ripf_nav.core.perception.scan_circles import Scan
from ripf_nav.io.cdr import MarkerRow, MarkerTrackRow

#: ``visualization_msgs/msg/Marker`` constants an obstacle list uses (checked against the
#: message package in ``test/test_ros_free.py``).
MARKER_ADD = 0
MARKER_SPHERE = 2
MARKER_CYLINDER = 3


class ConversionError(ValueError):
    """A message cannot be converted; the message says why."""


def time_to_seconds(stamp) -> float:
    """builtin_interfaces/Time (``sec``, ``nanosec``) -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(seconds: float) -> Tuple[int, int]:
    """Seconds -> ``(sec, nanosec)`` of a builtin_interfaces/Time (nanosec < 1e9)."""
    sec = math.floor(seconds)
    return int(sec), min(int(round((seconds - sec) * 1e9)), 999_999_999)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """
    Yaw [rad] of a quaternion, normalised first.

    Raises
    ------
    ConversionError
        The norm is not finite or outside :data:`QUATERNION_NORM_RANGE`.

    """
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or not QUATERNION_NORM_RANGE[0] <= norm <= QUATERNION_NORM_RANGE[1]:
        raise ConversionError(f'quaternion norm {norm:.3g} outside {list(QUATERNION_NORM_RANGE)}')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: The planner node's topics (relative names) and the replay's kind of each: the node names them
#: as it resolved them in ``~/parameters`` (``ripf_planner_topics``), the replay reads them so.
PLANNER_TOPIC_KINDS = {'pose': 'pose', 'goal_pose': 'goal', 'obstacles': 'obstacles',
                       'scan': 'scan', 'odom': 'odom', 'amcl_pose': 'amcl',
                       'cmd_vel': 'command', 'diagnostics': 'diagnostics'}


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation about z by ``yaw`` [rad]."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def pose_from_msg(msg) -> Tuple[Pose2D, str]:
    """Convert a PoseStamped to (Pose2D, frame_id); raise ConversionError on a bad quaternion."""
    q, p, stamp = msg.pose.orientation, msg.pose.position, msg.header.stamp
    return pose_from_fields(p.x, p.y, q.x, q.y, q.z, q.w, stamp.sec, stamp.nanosec,
                            msg.header.frame_id)


def pose_from_fields(x: float, y: float, qx: float, qy: float, qz: float, qw: float, sec: int,
                     nanosec: int, frame_id: str) -> Tuple[Pose2D, str]:
    """
    Convert a PoseStamped's fields to (Pose2D, frame_id), as :func:`pose_from_msg`.

    :func:`ripf_nav.io.cdr.decode_pose_stamped` reads these straight from the CDR bytes.
    """
    return Pose2D(x, y, yaw_from_quaternion(qx, qy, qz, qw), sec + nanosec * 1e-9), frame_id


def _xyz(vector) -> Tuple[float, float, float]:
    return float(vector.x), float(vector.y), float(vector.z)


def _pose_fields(pose) -> tuple:
    q = pose.orientation
    return _xyz(pose.position), (float(q.x), float(q.y), float(q.z), float(q.w))


def odometry_from_msg(msg) -> OdometryMessage:
    """
    Convert a nav_msgs/Odometry to the core's unchecked fields.

    Nothing is checked here: :func:`ripf_nav.core.perception.pose_checks.check_odometry`
    rejects a bad one with a reason.
    """
    position, orientation = _pose_fields(msg.pose.pose)
    return OdometryMessage(time_to_seconds(msg.header.stamp), msg.header.frame_id,
                           msg.child_frame_id, position, orientation,
                           _xyz(msg.twist.twist.linear), _xyz(msg.twist.twist.angular),
                           tuple(float(c) for c in msg.pose.covariance),
                           tuple(float(c) for c in msg.twist.covariance))


def amcl_pose_from_msg(msg) -> AmclPoseMessage:
    """Convert a geometry_msgs/PoseWithCovarianceStamped to the core's unchecked fields."""
    position, orientation = _pose_fields(msg.pose.pose)
    return AmclPoseMessage(time_to_seconds(msg.header.stamp), msg.header.frame_id, position,
                           orientation, tuple(float(c) for c in msg.pose.covariance))


def goal_from_msg(msg) -> Tuple[float, float, str]:
    """Goal PoseStamped -> (x, y, frame_id) (orientation unused)."""
    return msg.pose.position.x, msg.pose.position.y, msg.header.frame_id


def obstacles_from_msg(msg) -> Tuple[np.ndarray, np.ndarray, str]:
    """
    Convert a MarkerArray of CYLINDER/SPHERE markers to obstacles.

    Returns ((N, 2) centres [m], (N,) radii [m], frame_id).  Radius = scale.x / 2;
    DELETE/DELETEALL markers and other shapes are skipped.
    """
    return obstacles_from_rows([(m.header.frame_id, m.type, m.action, m.pose.position.x,
                                 m.pose.position.y, m.scale.x) for m in msg.markers])


def obstacles_from_rows(rows: Iterable[MarkerRow]) -> Tuple[np.ndarray, np.ndarray, str]:
    """
    Do :func:`obstacles_from_msg` from ``(frame_id, type, action, x, y, scale.x)`` per marker.

    :func:`ripf_nav.io.cdr.decode_marker_array` reads these straight from the CDR bytes.  The
    frame is the first non-empty one among the obstacles.
    """
    centres, radii, frame = [], [], ''
    for frame_id, kind, action, x, y, scale_x in rows:
        if action != MARKER_ADD or kind not in (MARKER_CYLINDER, MARKER_SPHERE):
            continue
        centres.append((x, y))
        radii.append(scale_x / 2.0)
        frame = frame or frame_id
    return np.array(centres, float).reshape(-1, 2), np.array(radii, float), frame


def marker_key(ns: str, marker_id: int) -> str:
    """Return the track name ``f'{ns}/{id}'`` of a marker (same ns and id: same obstacle)."""
    return f'{ns}/{marker_id}'


def tracked_obstacles_from_msg(msg) -> Tuple[np.ndarray, np.ndarray, str, Tuple[str, ...],
                                             np.ndarray]:
    """
    Do :func:`tracked_obstacles_from_rows` for a MarkerArray message object (rclpy or rosbags).

    The full deserialiser's path, when :func:`ripf_nav.io.cdr.decode_marker_tracks` returns
    None.
    """
    return tracked_obstacles_from_rows([
        (m.header.frame_id, m.type, m.action, m.pose.position.x, m.pose.position.y, m.scale.x,
         m.ns, m.id, m.header.stamp.sec, m.header.stamp.nanosec) for m in msg.markers])


def tracked_obstacles_from_rows(rows: Iterable[MarkerTrackRow]
                                ) -> Tuple[np.ndarray, np.ndarray, str, Tuple[str, ...],
                                           np.ndarray]:
    """
    Do :func:`obstacles_from_rows` and also name each obstacle's track and time.

    Parameters
    ----------
    rows
        :data:`ripf_nav.io.cdr.MarkerTrackRow` per marker
        (:func:`ripf_nav.io.cdr.decode_marker_tracks`).

    Returns
    -------
    centres, radii, frame_id
        As :func:`obstacles_from_rows` (the same obstacles, in the same order).
    keys : tuple of str
        :func:`marker_key` of each obstacle, for
        :func:`ripf_nav.core.perception.obstacle_tracks.update_tracks`.
    stamps : numpy.ndarray
        ``(N,)`` header stamp of each obstacle's marker [s].

    """
    rows = [row for row in rows
            if row[2] == MARKER_ADD and row[1] in (MARKER_CYLINDER, MARKER_SPHERE)]
    centres, radii, frame = obstacles_from_rows(row[:6] for row in rows)
    keys = tuple(marker_key(row[6], row[7]) for row in rows)
    stamps = np.array([row[8] + row[9] * 1e-9 for row in rows], float)
    return centres, radii, frame, keys, stamps


def command_from_msg(msg) -> Tuple[float, float]:
    """Twist or TwistStamped -> (v [m/s], omega [rad/s])."""
    twist = getattr(msg, 'twist', msg)
    return twist.linear.x, twist.angular.z


def scan_from_msg(msg) -> Tuple[Scan, str]:
    """
    Convert a sensor_msgs/LaserScan to a core :class:`~ripf_nav.core.perception.scan_circles.Scan`.

    Parameters
    ----------
    msg
        A LaserScan (rclpy's or rosbags'); ``ranges`` and ``intensities`` as sequences or
        arrays of float32.

    Returns
    -------
    tuple
        ``(Scan, frame_id)``; the stamp is the header's [s].  Nothing is checked here:
        :func:`~ripf_nav.core.perception.scan_circles.scan_to_circles` rejects a bad scan with a
        reason.

    """
    return Scan(angle_min=float(msg.angle_min), angle_increment=float(msg.angle_increment),
                time_increment=float(msg.time_increment), scan_time=float(msg.scan_time),
                range_min=float(msg.range_min), range_max=float(msg.range_max),
                ranges=np.asarray(msg.ranges, float), intensities=np.asarray(
                    msg.intensities, float), stamp=time_to_seconds(msg.header.stamp)), \
        msg.header.frame_id
