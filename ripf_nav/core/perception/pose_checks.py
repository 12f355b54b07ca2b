"""
The messages a pose source gives the planner, their checks, and the SE(2) they need.

Fields as they arrive (:class:`OdometryMessage`, :class:`AmclPoseMessage`, :class:`Pose2D` of a
PoseStamped), unchecked; :func:`check_odometry`, :func:`check_amcl_pose` and :func:`check_pose`
reject NaN or inf in the pose or the twist, a quaternion whose norm is outside
:data:`QUATERNION_NORM_RANGE` (0 included), a covariance with NaN or a negative variance, each
with a kind (counted in diagnostics) and a reason; :func:`position_std` is what ``pose_max_std``
bounds.  :mod:`ripf_nav.core.perception.pose_sources` keeps the state.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

#: x [m], y [m], yaw [rad]: a planar pose, or an SE(2) transform
Planar = Tuple[float, float, float]
#: (kind, reason) of a rejected message
Rejection = Tuple[str, str]

#: Quaternions with a norm in this range are normalised; others are rejected.
QUATERNION_NORM_RANGE = (0.5, 2.0)
#: Kinds of rejected odometry, each counted in diagnostics as ``odom_rejected_<kind>``.
ODOMETRY_REJECTION_KINDS = ('frame', 'stamp', 'pose', 'quaternion', 'twist', 'covariance')
#: Kinds of rejected amcl_pose, each counted as ``amcl_rejected_<kind>``; ``poor``: its
#: position standard deviation is above ``pose_max_std``.
AMCL_REJECTION_KINDS = ('frame', 'stamp', 'pose', 'quaternion', 'covariance', 'poor')


@dataclass(frozen=True)
class Pose2D:
    """A planar pose of the tracked body: x, y [m], yaw [rad], stamp [s] (header time)."""

    x: float
    y: float
    yaw: float
    stamp: float


def axle_pose(body: Pose2D,
              mocap_offset: Tuple[float, float, float]) -> Tuple[float, float, float]:
    """Axle midpoint from the tracked body pose: p = p_body + R(yaw) [ox, oy], yaw + oyaw."""
    ox, oy, oyaw = mocap_offset
    c, s = math.cos(body.yaw), math.sin(body.yaw)
    return body.x + c * ox - s * oy, body.y + s * ox + c * oy, body.yaw + oyaw


def check_pose(body: Pose2D, frame_id: str, expected: str) -> Optional[str]:
    """Return why a motion-capture pose in ``frame_id`` is unusable (frame, NaN), or None."""
    if frame_id != expected:
        return f'pose frame {frame_id!r} is not {expected!r}'
    if not _finite((body.x, body.y, body.yaw, body.stamp)):
        return 'pose has a non-finite value'
    return None


@dataclass(frozen=True)
class OdometryMessage:
    """The fields of a nav_msgs/Odometry, unchecked (stamp [s], SI units, row-major 6x6)."""

    stamp: float
    frame_id: str
    child_frame_id: str
    position: Tuple[float, float, float]
    orientation: Tuple[float, float, float, float]   # x, y, z, w
    linear: Tuple[float, float, float]               # in child_frame_id [m/s]
    angular: Tuple[float, float, float]              # [rad/s]
    pose_covariance: Tuple[float, ...]               # 36
    twist_covariance: Tuple[float, ...]              # 36


@dataclass(frozen=True)
class AmclPoseMessage:
    """The fields of a geometry_msgs/PoseWithCovarianceStamped, unchecked."""

    stamp: float
    frame_id: str
    position: Tuple[float, float, float]
    orientation: Tuple[float, float, float, float]
    covariance: Tuple[float, ...]                    # 36


@dataclass(frozen=True)
class OdometrySample:
    """A checked odometry: planar pose, forward speed v [m/s], turn rate omega [rad/s]."""

    stamp: float
    x: float
    y: float
    yaw: float
    v: float
    omega: float

    @property
    def pose(self) -> Planar:
        """Return the planar pose: x, y, yaw."""
        return self.x, self.y, self.yaw


# ---------------------------------------------------------------------- SE(2)


def wrap_angle(angle: float) -> float:
    """Return ``angle`` [rad] in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compose(a: Planar, b: Planar) -> Planar:
    """Return ``a b``: ``(a.x + R(a.yaw) b.xy, a.yaw + b.yaw)``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2])


def inverse(a: Planar) -> Planar:
    """Return ``a^-1``: ``(-R(a.yaw)^T a.xy, -a.yaw)``."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], wrap_angle(-a[2])


# ---------------------------------------------------------------------- checks


def quaternion_yaw(q: Sequence[float]) -> Optional[float]:
    """Return the yaw [rad] of quaternion ``(x, y, z, w)``, normalised; None for a bad norm."""
    x, y, z, w = q
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(norm)
            and QUATERNION_NORM_RANGE[0] <= norm <= QUATERNION_NORM_RANGE[1]):
        return None
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def covariance_problem(covariance: Sequence[float], name: str) -> Optional[str]:
    """Return why a 6x6 covariance (36 numbers) is unusable (NaN, negative variance), or None."""
    if len(covariance) != 36:
        return f'{name} has {len(covariance)} numbers, not 36'
    if any(math.isnan(c) for c in covariance):
        return f'{name} has NaN'
    negative = [k for k in range(6) if covariance[7 * k] < 0.0]
    if negative:
        return f'{name} has a negative variance {covariance[7 * negative[0]]!r} ' \
               f'(diagonal {negative[0]})'
    return None


def position_std(covariance: Sequence[float]) -> float:
    """
    Return the largest position standard deviation [m] of a 6x6 pose covariance.

    The square root of the larger eigenvalue of its x-y block ``[[a, b], [b, d]]`` (``b`` the
    mean of the two off-diagonal entries): ``sqrt((a + d) / 2 + hypot((a - d) / 2, b))``.
    """
    a, d = covariance[0], covariance[7]
    b = 0.5 * (covariance[1] + covariance[6])
    return math.sqrt(max(0.5 * (a + d) + math.hypot(0.5 * (a - d), b), 0.0))


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def _pose_problem(kind_of: str, stamp: float, position, orientation
                  ) -> Tuple[Optional[float], Optional[Rejection]]:
    """Return (yaw, None) of a finite pose with a usable quaternion, or (None, rejection)."""
    if not math.isfinite(stamp):
        return None, ('stamp', f'{kind_of} stamp is not finite')
    if not (_finite(position) and _finite(orientation)):
        return None, ('pose', f'{kind_of} pose has a non-finite value')
    yaw = quaternion_yaw(orientation)
    if yaw is None:
        norm = math.sqrt(sum(q * q for q in orientation))
        return None, ('quaternion', f'{kind_of} quaternion norm {norm:.3g} outside '
                      f'{list(QUATERNION_NORM_RANGE)}')
    return yaw, None


def check_odometry(msg: OdometryMessage
                   ) -> Tuple[Optional[OdometrySample], Optional[Rejection]]:
    """
    Return the sample of a usable odometry, or ``(None, (kind, reason))``.

    ``kind`` is one of :data:`ODOMETRY_REJECTION_KINDS` (not ``frame``: the session checks
    frames).  v is the twist's linear x, omega its angular z (both in the child frame).
    """
    yaw, rejection = _pose_problem('odometry', msg.stamp, msg.position, msg.orientation)
    if rejection is not None:
        return None, rejection
    if not (_finite(msg.linear) and _finite(msg.angular)):
        return None, ('twist', 'odometry twist has a non-finite value')
    for covariance, name in ((msg.pose_covariance, 'odometry pose covariance'),
                             (msg.twist_covariance, 'odometry twist covariance')):
        problem = covariance_problem(covariance, name)
        if problem is not None:
            return None, ('covariance', problem)
    return OdometrySample(msg.stamp, float(msg.position[0]), float(msg.position[1]), yaw,
                          float(msg.linear[0]), float(msg.angular[2])), None


def check_amcl_pose(msg: AmclPoseMessage, max_std: float
                    ) -> Tuple[Optional[Planar], Optional[Rejection]]:
    """
    Return the planar pose of a usable amcl_pose, or ``(None, (kind, reason))``.

    ``kind`` is one of :data:`AMCL_REJECTION_KINDS` (not ``frame`` nor the stamp's place in
    the odometry: :func:`take_amcl_pose`); ``poor`` when :func:`position_std` > ``max_std``.
    """
    yaw, rejection = _pose_problem('amcl_pose', msg.stamp, msg.position, msg.orientation)
    if rejection is not None:
        return None, rejection
    problem = covariance_problem(msg.covariance, 'amcl_pose covariance')
    if problem is not None:
        return None, ('covariance', problem)
    std = position_std(msg.covariance)
    if not std <= max_std:
        return None, ('poor', f'amcl_pose position std {std:.3f} m is above pose_max_std '
                      f'{max_std:g} m')
    return (float(msg.position[0]), float(msg.position[1]), yaw), None
