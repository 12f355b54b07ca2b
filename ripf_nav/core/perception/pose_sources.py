"""
The planner's pose from odometry, or from odometry corrected by AMCL (``pose_source``).

``pose_source`` (:class:`ripf_nav.core.params.PlannerParams`):

``pose``
    A PoseStamped from motion capture (``pose_checks.Pose2D``, ``axle_pose`` with
    ``mocap_offset``); the measured speed from the pose stream (:func:`pose_stream_speed`).
    With ``use_odom_velocity`` the odometry twists are kept (:func:`remember_twist`) and a
    pose takes the newest one stamped before it (:func:`twist_before`), or in bag replay the
    one the recorded planner took (its ``~/odom_taken``, :func:`pose_twist`).
``odometry``
    A nav_msgs/Odometry: its pose is the robot's pose, in its own frame (``odom``), its twist
    the measured velocity.
``amcl``
    Odometry corrected as TF's map -> odom would do it.  An ``amcl_pose`` ``A`` stamped ``t``
    sets the correction ``C = A O(t)^-1`` (SE(2)), ``O(t)`` the odometry pose at ``t``,
    interpolated in the odometry history (linear in x, y; yaw along the shorter arc); the
    pose is then ``C O`` for every odometry ``O`` stamped after ``t``.  An ``amcl_pose``
    stamped after the newest odometry waits for it (at most ``pose_timeout`` ahead).  One
    stamped before the first odometry (a latched pose from before the planner started) takes
    that first odometry for ``O(t)`` if it is at rest (:data:`AT_REST`): AMCL publishes after
    each 0.25 m or 0.2 rad of motion and never at rest, so the robot moved less than that
    since (0 if it stood throughout, the usual start); else, and before the history kept
    (trimmed after :data:`HISTORY_SECONDS`), it is not used: the odometry at its stamp is
    unknown.  A pose whose position standard deviation (``pose_checks.position_std``)
    exceeds ``pose_max_std`` is not used.

The messages' fields and their checks (NaN, inf, quaternion norm, covariance) are in
:mod:`ripf_nav.core.perception.pose_checks`.

Jumps (:func:`take_odometry`): an odometry position more than ``max_pose_jump`` from the one
before (a bringup restart) has moved its origin.  The history starts over from it and the
AMCL correction, which mapped the old origin, is dropped; the session drops the goal with
``odometry`` (it names another place now) and keeps it with ``amcl`` (in ``map``).  An AMCL
relocalisation only changes the correction (:func:`take_amcl_pose` reports how far the pose
moved).

Everything is a function of the messages' stamps and of their order, never of a clock, so bag
replay reproduces it.  States are frozen and replaced, never mutated (the session's
checkpoint copies them by reference).

The module is over 400 lines because the odometry history, the AMCL correction (and the
corrections a recorded planner took), the twists and the session's counts of both inputs are
one frozen state with the functions that replace it; the messages' checks are in pose_checks.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field, replace
import math
from typing import Mapping, Optional, Sequence, Tuple

from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.pose_checks import (AMCL_REJECTION_KINDS, AmclPoseMessage,
                                                  check_amcl_pose, check_odometry, compose,
                                                  inverse, ODOMETRY_REJECTION_KINDS,
                                                  OdometryMessage, OdometrySample, Planar,
                                                  Rejection, wrap_angle)

#: Odometry kept for the AMCL correction: this much older than the newest is dropped [s] ...
HISTORY_SECONDS = 3.0
#: ... and at most this many (a 500 Hz source for 3 s, a 100 Hz one for 20 s)
HISTORY_LENGTH = 1500
#: A recorded ``~/amcl_taken`` names the amcl_pose stamped within this of its stamp [s]
#: (a stamp's float loses up to 0.12 us through sec / nanosec at today's epoch seconds)
TAKEN_STAMP_TOLERANCE = 1e-6
#: Twists kept for ``use_odom_velocity`` (pose_source pose), the newest ones
TWIST_HISTORY_LENGTH = 64
#: An odometry twist within these (|v| [m/s], |omega| [rad/s]) is a robot at rest: a real
#: Burger's encoders read 0; the sim's robot creeps up to 0.012 m/s, 0.024 rad/s (measured,
#: 13 s, zero command) under its random disturbance
AT_REST = (0.02, 0.05)


def remember_speed_pose(poses: Tuple[Tuple[float, float, float], ...], stamp: float, x: float,
                        y: float, window: float) -> Tuple[Tuple[float, float, float], ...]:
    """Return the axle positions ``(stamp, x, y)`` of the last ``window`` [s] (a restart: anew)."""
    if poses and stamp < poses[-1][0]:
        poses = ()
    start = bisect.bisect_left([p[0] for p in poses], stamp - window)
    return poses[start:] + ((stamp, x, y),)


def pose_stream_speed(poses: Sequence[Tuple[float, float, float]], yaw: float, v_max: float,
                      min_span: float) -> float:
    """
    Return the forward speed [m/s] the pose stream shows along ``yaw``.

    ``((p_new - p_old) . (cos yaw, sin yaw)) / (t_new - t_old)`` over ``poses`` (of
    :func:`remember_speed_pose`); ``v_max`` while they span less than ``min_span`` [s].
    """
    if len(poses) < 2 or poses[-1][0] - poses[0][0] < min_span:
        return v_max
    (t0, x0, y0), (t1, x1, y1) = poses[0], poses[-1]
    return ((x1 - x0) * math.cos(yaw) + (y1 - y0) * math.sin(yaw)) / (t1 - t0)


@dataclass(frozen=True)
class PoseSourceState:
    """The odometry history, the AMCL correction and the twists kept (frozen, replaced)."""

    times: Tuple[float, ...] = ()          # odometry stamps, increasing
    poses: Tuple[Planar, ...] = ()         # the raw odometry pose at each
    correction: Optional[Planar] = None    # map <- odom of the amcl_pose in use
    correction_stamp: float = -math.inf    # that amcl_pose's stamp
    pending: Optional[Tuple[float, Planar]] = None   # an amcl_pose ahead of the odometry
    twists: Tuple[Tuple[float, float, float], ...] = ()   # (stamp, v, omega)
    # the first odometry of this history: stamp, pose, at rest (AT_REST)
    origin: Optional[Tuple[float, Planar, bool]] = None


@dataclass(frozen=True)
class OdometryStep:
    """
    What one odometry did (:func:`take_odometry`).

    ``pose``: the robot's pose (``C O`` with amcl; None: no correction yet); ``jump``: how
    far it jumped [m] (None: no jump); ``amcl_rejection``: a waiting amcl_pose it settled as
    unusable; ``relocalised``: how far a waiting amcl_pose it settled moved the pose [m].
    """

    pose: Optional[Planar]
    jump: Optional[float] = None
    amcl_rejection: Optional[Rejection] = None
    relocalised: Optional[float] = None
    correction_change: Optional[Planar] = None   # new C * old C^-1, when it changed


def interpolate(times: Sequence[float], poses: Sequence[Planar], t: float
                ) -> Optional[Planar]:
    """
    Return the pose at ``t`` [s] between the two poses stamped around it, or None outside.

    x and y linear in time, yaw along the shorter arc.
    """
    if not times or not times[0] <= t <= times[-1]:
        return None
    k = bisect.bisect_left(times, t)
    if times[k] == t:
        return poses[k]
    (t0, p0), (t1, p1) = (times[k - 1], poses[k - 1]), (times[k], poses[k])
    f = (t - t0) / (t1 - t0)
    return (p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1]),
            wrap_angle(p0[2] + f * wrap_angle(p1[2] - p0[2])))


# ---------------------------------------------------------------------- the sources


def remember_twist(state: PoseSourceState, sample: OdometrySample) -> PoseSourceState:
    """Keep the sample's twist (the newest :data:`TWIST_HISTORY_LENGTH`; a restart: anew)."""
    twists = state.twists
    if twists and sample.stamp <= twists[-1][0]:
        twists = () if sample.stamp < twists[-1][0] else twists[:-1]
    twists = twists[-(TWIST_HISTORY_LENGTH - 1):] + ((sample.stamp, sample.v, sample.omega),)
    return replace(state, twists=twists)


def twist_before(state: PoseSourceState, stamp: float, timeout: float
                 ) -> Optional[Tuple[float, float, float]]:
    """
    Return the newest twist ``(stamp, v, omega)`` stamped before ``stamp``, or None.

    Strictly before: an odometry stamped with the pose (a simulator publishes both on one
    tick) is not taken, so the answer does not depend on which of the two arrived first.
    None when that twist is more than ``timeout`` [s] older than ``stamp``.
    """
    twists = state.twists
    k = bisect.bisect_left([t[0] for t in twists], stamp)
    if k == 0 or stamp - twists[k - 1][0] > timeout:
        return None
    return twists[k - 1]


def pose_twist(inputs: PoseInputs, stamp: float, timeout: float
               ) -> Optional[Tuple[float, float, float]]:
    """
    Return the twist ``(stamp, v, omega)`` a pose stamped ``stamp`` takes, or None.

    The recorded planner's choice when ``inputs.twists_taken`` names this pose (bag replay:
    which twist was newest depended on the arrival order of two best-effort topics, which the
    bag does not hold); else :func:`twist_before`.
    """
    taken = inputs.twists_taken
    if taken:
        k = bisect.bisect_left(taken, (stamp - TAKEN_STAMP_TOLERANCE,))
        if k < len(taken) and abs(taken[k][0] - stamp) <= TAKEN_STAMP_TOLERANCE:
            return taken[k][1]
    return twist_before(inputs.source, stamp, timeout)


def _remember(state: PoseSourceState, stamp: float, pose: Planar) -> PoseSourceState:
    times, poses = remember_pose(state.times, state.poses, stamp, pose, HISTORY_SECONDS,
                                 HISTORY_LENGTH)
    return replace(state, times=times, poses=poses)


def _corrected(state: PoseSourceState, pose: Planar) -> Optional[Planar]:
    return None if state.correction is None else compose(state.correction, pose)


def taken_correction(taken: Sequence[Tuple[float, Planar]], stamp: float) -> Optional[Planar]:
    """Return the correction a recorded planner took from the amcl_pose stamped ``stamp``."""
    return next((c for t, c in taken if abs(t - stamp) <= TAKEN_STAMP_TOLERANCE), None)


def _set_correction(state: PoseSourceState, stamp: float, correction: Planar,
                    ) -> Tuple[PoseSourceState, Optional[float], Optional[Planar]]:
    """Install the correction ``C``; return (state, distance moved, C C_old^-1)."""
    moved = change = None
    if state.correction is not None and state.poses:
        newest = state.poses[-1]
        before, after = compose(state.correction, newest), compose(correction, newest)
        moved = math.hypot(after[0] - before[0], after[1] - before[1])
        change = compose(correction, inverse(state.correction))
    return (replace(state, correction=correction, correction_stamp=stamp, pending=None),
            moved, change)


def take_amcl_pose(state: PoseSourceState, stamp: float, pose: Planar,
                   params: PlannerParams, taken: Optional[Sequence[Tuple[float, Planar]]] = None
                   ) -> Tuple[PoseSourceState, Optional[Rejection], Optional[float],
                              Optional[Planar]]:
    """
    Take a checked amcl_pose stamped ``stamp`` [s].

    ``taken`` (bag replay): the ``(stamp, correction)`` each amcl_pose the recorded planner
    took set (its ``~/amcl_taken``); the correction is then that one, bit for bit, and an
    amcl_pose it did not take is not used (the recorded planner's odometry may have begun
    before or after the bag's).

    Returns
    -------
    tuple
        ``(state, rejection or None, moved, change)``: ``moved`` how far the new correction
        moved the newest pose [m] (None: no correction before, or the pose waits for the
        odometry at its stamp), ``change`` the new correction times the old one's inverse.

    """
    if stamp <= state.correction_stamp:
        return state, ('stamp', f'amcl_pose stamp {stamp:.6f} is not after the one in use '
                       f'({state.correction_stamp:.6f})'), None, None
    recorded = None if taken is None else taken_correction(taken, stamp)
    if taken is not None and recorded is None:
        return state, ('stamp', f'amcl_pose stamp {stamp:.6f}: not taken by the recorded '
                       'planner (~/amcl_taken)'), None, None
    times = state.times
    if not times or stamp > times[-1]:      # settled by the first odometry stamped after it
        if times and stamp - times[-1] > params.pose_timeout:
            return state, ('stamp', f'amcl_pose stamp {stamp:.6f} is {stamp - times[-1]:.3f}'
                           f' s after the newest odometry (more than pose_timeout '
                           f'{params.pose_timeout:g} s)'), None, None
        return replace(state, pending=(stamp, pose)), None, None, None
    odometry = interpolate(times, state.poses, stamp)
    origin = state.origin
    if odometry is None and origin is not None and stamp < origin[0] and origin[2]:
        odometry = origin[1]      # before the first odometry, which stood: it stood there
    if odometry is None and recorded is None:
        return state, ('stamp', f'amcl_pose stamp {stamp:.6f} is before the odometry kept '
                       f'(from {times[0]:.6f}): the odometry at its stamp is unknown'), \
            None, None
    state, moved, change = _set_correction(
        state, stamp, recorded if recorded is not None else compose(pose, inverse(odometry)))
    return state, None, moved, change


def take_odometry(state: PoseSourceState, sample: OdometrySample, params: PlannerParams,
                  taken: Optional[Sequence[Tuple[float, Planar]]] = None
                  ) -> Tuple[PoseSourceState, OdometryStep]:
    """
    Take a checked odometry whose stamp is after the one before (or a restart's).

    Remembers it, applies the jump rule (``max_pose_jump``), settles a waiting amcl_pose
    once an odometry stamped after it arrives (a correction applies to the odometry stamped
    after its amcl_pose, whichever arrived first), and returns the pose: the odometry's with
    ``pose_source: odometry``, the corrected one with ``amcl`` (None without a correction).
    A restart (a stamp before the last one's) starts the history and the correction anew.
    """
    pose = sample.pose
    jump = None
    if state.poses:
        last = state.poses[-1]
        distance = math.hypot(pose[0] - last[0], pose[1] - last[1])
        if distance > params.max_pose_jump:
            jump = distance
    if jump is not None or state.times and sample.stamp < state.times[-1]:
        # the origin moved, or the source restarted (its stamps went back): all anew
        state = PoseSourceState(twists=state.twists)
    if not state.times:
        state = replace(state, origin=(sample.stamp, pose, abs(sample.v) <= AT_REST[0]
                                       and abs(sample.omega) <= AT_REST[1]))
    state = _remember(state, sample.stamp, pose)
    if params.pose_source != 'amcl':
        return state, OdometryStep(pose, jump)
    rejection = moved = change = None
    # strictly after: the odometry stamped with the amcl_pose still takes the old correction,
    # as it did when it arrived before the amcl_pose (the order within a tick does not matter)
    if state.pending is not None and sample.stamp > state.pending[0]:
        stamp, target = state.pending
        state, rejection, moved, change = take_amcl_pose(replace(state, pending=None), stamp,
                                                         target, params, taken)
    return state, OdometryStep(_corrected(state, pose), jump, rejection, moved, change)


def reexpress(change: Planar, poses: Sequence[Planar],
              positions: Sequence[Tuple[float, float, float]]):
    """
    Return poses and ``(stamp, x, y)`` positions made with the old correction in the new one.

    ``change`` is the new correction times the old one's inverse: ``change pose`` each.
    """
    return (tuple(compose(change, pose) for pose in poses),
            tuple((t,) + compose(change, (x, y, 0.0))[:2] for t, x, y in positions))


def stamp_order(last: Optional[float], stamp: float, restart_threshold: float
                ) -> Tuple[Optional[str], Optional[str]]:
    """
    Return ``(why out of order or None, restart note or None)`` of a pose stamped ``stamp``.

    Stamps must increase; one more than ``restart_threshold`` [s] before ``last`` is a
    restart of the source (accepted, noted); smaller steps back are out of order (dropped).
    """
    if last is None or stamp > last:
        return None, None
    back = last - stamp
    if back <= restart_threshold:
        return f'pose stamp {stamp:.6f} is not after {last:.6f} (out of order, dropped)', None
    return None, (f'pose stamp {stamp:.6f} is {back:.3f} s before {last:.6f} (more than '
                  f'pose_restart_threshold {restart_threshold:g} s)')


def remember_pose(times: Tuple[float, ...], poses: Tuple[Planar, ...], stamp: float,
                  pose: Planar, seconds: float, length: int
                  ) -> Tuple[Tuple[float, ...], Tuple[Planar, ...]]:
    """Return the bounded history with ``pose`` appended (the last ``seconds``, ``length``)."""
    start = max(bisect.bisect_left(times, stamp - seconds), len(times) + 1 - length, 0)
    if times and stamp < times[-1]:            # a restarted source: its old poses go
        start = len(times)
    return times[start:] + (stamp,), poses[start:] + (pose,)


# ---------------------------------------------------------------------- the session's inputs


@dataclass(frozen=True)
class PoseInputs:
    """What the session keeps of odometry and amcl_pose: state, counts, notes (replaced)."""

    source: PoseSourceState = PoseSourceState()
    odom_rejected: Mapping[str, int] = field(
        default_factory=lambda: dict.fromkeys(ODOMETRY_REJECTION_KINDS, 0))
    amcl_rejected: Mapping[str, int] = field(
        default_factory=lambda: dict.fromkeys(AMCL_REJECTION_KINDS, 0))
    jumps: int = 0                 # odometry jumps (origin moved)
    jump_note: str = ''            # the last one, for the log
    relocalisations: int = 0       # amcl_poses that moved the pose more than max_pose_jump
    relocalisation_note: str = ''
    amcl_note: str = ''            # the last amcl_pose rejection's reason, for the log
    #: bag replay: (stamp, correction) of each amcl_pose the recorded planner took, or None
    taken: Optional[Tuple[Tuple[float, Planar], ...]] = None
    #: bag replay (``use_odom_velocity``): (pose stamp, twist or None) of each pose the
    #: recorded planner took, in stamp order (its ``~/odom_taken``), or None
    twists_taken: Optional[Tuple[Tuple[float, Optional[Tuple[float, float, float]]], ...]] = None

    def diagnostics(self) -> dict:
        """Return the diagnostics values: jumps, relocalisations, rejections per kind."""
        return {'pose_jumps': self.jumps, 'relocalisations': self.relocalisations,
                **{f'odom_rejected_{kind}': n for kind, n in self.odom_rejected.items()},
                **{f'amcl_rejected_{kind}': n for kind, n in self.amcl_rejected.items()}}

    def counted(self, which: str, kind: str, reason: str = '') -> 'PoseInputs':
        """Return these inputs with one more ``which`` (odom, amcl) rejection of ``kind``."""
        name = f'{which}_rejected'
        counts = getattr(self, name)
        return replace(self, **{name: {**counts, kind: counts[kind] + 1}},
                       amcl_note=reason if which == 'amcl' else self.amcl_note)


def odometry_message(inputs: PoseInputs, msg: OdometryMessage, params: PlannerParams
                     ) -> Tuple[PoseInputs, Optional[OdometrySample], Optional[Rejection]]:
    """
    Check one odometry: ``(inputs, sample or None, rejection or None)``, a rejection counted.

    With ``pose_source: odometry`` its frame must be ``frame_id``; with ``pose`` (and
    ``use_odom_velocity``) its twist is kept for :func:`twist_before`.
    """
    sample, rejection = check_odometry(msg)
    if rejection is None and params.pose_source == 'odometry' \
            and msg.frame_id != params.frame_id:
        rejection = ('frame', f'odometry frame {msg.frame_id!r} is not {params.frame_id!r} '
                     '(frame_id, the frame of pose_source odometry)')
    if rejection is not None:
        return inputs.counted('odom', rejection[0]), None, rejection
    if params.pose_source == 'pose':
        inputs = replace(inputs, source=remember_twist(inputs.source, sample))
    return inputs, sample, None


def _noted(inputs: PoseInputs, moved: Optional[float], params: PlannerParams) -> PoseInputs:
    if moved is None or moved <= params.max_pose_jump:
        return inputs
    return replace(inputs, relocalisations=inputs.relocalisations + 1,
                   relocalisation_note=f'amcl_pose moved the pose {moved:.3f} m (more than '
                   f'max_pose_jump {params.max_pose_jump:g} m): relocalised, the goal kept')


def odometry_step(inputs: PoseInputs, sample: OdometrySample, params: PlannerParams,
                  goal_held: bool) -> Tuple[PoseInputs, OdometryStep]:
    """Do :func:`take_odometry` on a checked sample in order; count and note what happened."""
    source, step = take_odometry(inputs.source, sample, params, inputs.taken)
    inputs = replace(inputs, source=source)
    if step.amcl_rejection is not None:
        inputs = inputs.counted('amcl', *step.amcl_rejection)
    if step.jump is not None:
        dropped = ('the amcl correction is dropped, the goal kept'
                   if params.pose_source == 'amcl' else
                   'the goal is dropped' if goal_held else 'no goal held')
        inputs = replace(inputs, jumps=inputs.jumps + 1, jump_note=(
            f'odometry jumped {step.jump:.3f} m in one message (more than max_pose_jump '
            f'{params.max_pose_jump:g} m): its origin moved; {dropped}'))
    return _noted(inputs, step.relocalised, params), step


def amcl_message(inputs: PoseInputs, msg: AmclPoseMessage, params: PlannerParams
                 ) -> Tuple[PoseInputs, Optional[Rejection], Optional[Planar]]:
    """
    Take one amcl_pose: ``(inputs, rejection or None, correction change or None)``.

    Its frame must be ``frame_id``; then :func:`check_amcl_pose` and :func:`take_amcl_pose`.
    The change (new correction times the old one's inverse) re-expresses poses kept.
    """
    pose, rejection = check_amcl_pose(msg, params.pose_max_std)
    if rejection is None and msg.frame_id != params.frame_id:
        rejection = ('frame', f'amcl_pose frame {msg.frame_id!r} is not {params.frame_id!r} '
                     '(frame_id, the frame of pose_source amcl)')
    if rejection is None:
        source, rejection, moved, change = take_amcl_pose(inputs.source, msg.stamp, pose,
                                                          params, inputs.taken)
    if rejection is not None:
        return inputs.counted('amcl', *rejection), rejection, None
    return _noted(replace(inputs, source=source), moved, params), None, change
