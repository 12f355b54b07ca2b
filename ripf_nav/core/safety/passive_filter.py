"""
Passive safety and yielding: the rule of the last layer on the command, and its parameters.

If a contact happens, the robot is at rest (Fraichard's passive safety; Bouraine et al. for
moving obstacles), and it does not stop where a person will walk (issue 18).  The rule is
stated here once.  Two kernels implement it and ``test/test_passive_filter.py`` holds them
to each other: :func:`ripf_nav.core.safety.filter_batched_kernel.safety_filter_batch` (numpy,
B trials x N obstacles: the Monte-Carlo) and
:func:`ripf_nav.core.safety.filter_scalar_kernel.safety_filter` (float math, one robot: the
node's session, through a :class:`~ripf_nav.core.safety.filter_scalar_kernel.SafetyFilter`
that keeps the obstacles prepared).  Both evaluate the same float64 expressions in the same
order, so they take the same decisions and bisect to the same speeds; each skips only checks
that a bound, padded by 1e-9, shows cannot fail.

Inputs
    The command ``(v_c, w_c)`` [m/s, rad/s] after the slew limit, the goal-approach limit,
    the clearance guard and the clamp; the measured pose ``p = (x, y)`` [m], ``theta`` [rad];
    the forward speed ``v_m`` estimated from the pose stream; the latency ``lam`` (pose age
    plus scan age) and the control period ``dt`` [s]; the robot radius ``R``; the limits
    ``v_max``, ``w_max``; ``hold`` (the session holds zero: no goal, goal reached, stale pose,
    cancel); obstacles ``j`` (known circles, wall chains, scan circles, tracks): centre
    ``c_j``, radius ``r_j``, velocity ``u_j`` (zero when static), position standard deviation
    ``sigma_j``, ``m_j`` (moving: a tracked person, whose disc grows with the acceleration;
    :func:`tracked_obstacles` tells them by speed and, with ``person_memory``, by when their
    track last walked).
Guards
    ``hold`` gives ``(0, 0)``, ``free``.  Any non-finite input (command, pose, ``v_m``,
    ``lam``, ``dt``, limits, an obstacle's centre, radius or sigma) gives ``(0, 0)``,
    ``braking``.  A velocity that is not finite or above ``max_track_speed`` is not believed:
    ``u_j = 0``, ``m_j = True`` (static with the growth; :func:`sanitise_tracks` gives the mask
    the caller logs once).  Then ``v_c <- min(v_c, v_max)``, ``w_c <- clip(w_c, +-w_max)``.
Reach of a speed ``v >= 0`` (turn rate ``w_c``)
    ``s = max(v_m, v, 0)`` (the controller settles towards the command without overshoot
    worth the name), ``tau = lam + dt``; the robot drives at most ``D(v) = s tau +
    d_stop(s)`` along its arc and is at rest by ``T(v) = tau + t_stop(s)`` (the stopping
    model, :mod:`ripf_nav.core.safety.stopping`).  With ``kappa = w_c / v`` (0 when ``v <=
    1e-9``) and ``beta = kappa D``, the arc is held as the segment ``A(v)`` from ``p`` to ``p +
    l (cos(theta + beta/2), sin(theta + beta/2))`` widened by ``w``::

        |beta| < 1e-9:      l = D,                   w = 0
        |beta| <= pi:       l = 2 sin(beta/2) / kappa,  w = (1 - cos(beta/2)) / |kappa|
        |beta| > pi:        l = 0,                   w = D        (the disc of radius D)

    (chord and sagitta), occupied over all of ``[0, T]``.
Passive check ``P(v)``
    With ``t_k = T k / K`` (``K = intervals``), for every obstacle and ``k = 0 .. K-1``::

        dist(A(v), [c_j + u_j t_k, c_j + u_j t_k+1]) > r_j + R + (sigma_scale sigma_j
                                                     + g_j a t_k+1^2 / 2) + w

    ``a = person_max_accel``, ``dist`` the distance between segments: over part ``k`` the
    disc's centre sweeps that segment and its radius is at most the one at ``t_k+1`` (no
    sampling gap).  ``g_j = m_j``, except for the person whose lane the robot leaves (rule
    (b)): ``g_j = 0``, her nominal prediction (why, under Guarantees).
Sweeps (state ``yielding``)
    A track (``m_j``) with ``|u_j| > 0`` and ``|u_j| >= yield_min_speed`` has, over ``H =
    yield_horizon``, the lane ``L_j = [c_j, c_j + u_j H]`` and the sweep ``{q : dist(q, L_j) <=
    rho_j}``, ``rho_j = r_j + R + max(sigma_scale sigma_j, yield_min_spread) + yield_margin``:
    where the person's disc goes if she walks on.  It does not grow with ``a t^2 / 2``: that
    worst case (9 m at 3 s) covers the room and leaves no lane to step out of; the worst case
    stays ``P``'s (but for the person being left, (b)).  The robot
    is inside when ``dist(p, L_j) <= rho_j``; the person arrives at ``p`` at the earliest ``t
    >= 0`` with ``|p - c_j - u_j t| = rho_j`` (0 when already within).
(b) Leave
    Inside a sweep (the earliest arrival; the lowest index on a tie), the command is replaced.
    With ``e = u_j / |u_j|``, its left normal ``l = (-e_y, e_x)`` and the robot's offset
    across the lane ``n = (p - c_j).l``, the exit is the side ``s`` (``l`` or ``-l``, headings
    ``psi_s``) with the smaller ``|wrap(psi_s - theta)| / w_l + (rho_j -+ n) / v_max`` (turn
    plus travel; compared multiplied by ``v_max w_l``, left on a tie; ``w_l = min(w_max,
    yield_turn_limit)``, ``w_max`` when the limit is 0), the right side's cost
    raised by ``B |e . (cos theta, sin theta)|`` (``B = yield_pass_bias``): the robot ends on
    her left, as two people who keep right pass when she comes head-on and as one overtakes
    on the left, unless that takes ``B`` longer; the bias fades for a person crossing the
    robot's heading, whose exits are ahead and behind (``B < 0``: left-hand traffic).  With
    ``yield_keep_bias`` the weight ``|e . (cos theta, sin theta)|`` is the one of the cycle
    the robot began to leave the lane: the caller passes back the ``leaving`` of the cycle
    before, ``(e_x, e_y, weight)`` (:data:`NOT_LEAVING` when it left none), and a lane with
    ``e . e_kept >= cos 60 deg`` (:data:`SAME_LANE_COS`) takes that weight.  Else, turning in
    place towards the exit on her left, the robot passes a heading along her motion, where
    the weight peaks, and one across it, where it vanishes: the choice could flip between
    the exits and the robot turn back and forth in her lane, or cross her path (while it
    stands, only the turn costs change, and they favour the exit it turns to)::

        v_c = v_max max(0, cos(psi - theta)),   w_c = clip(g wrap(psi - theta), +-w_l)

    with ``wrap(a) = atan2(sin a, cos a)``, ``g = yield_turn_gain``: forward at up to
    ``v_max``, turning in place while the exit is more than 90 deg off.  The turn is limited
    to ``w_l`` (``yield_turn_limit`` 1.5 rad/s where the LiDAR sees the people, ``use_scan``;
    off for obstacle lists, :func:`ripf_nav.core.params.safety_params`): spinning at
    ``omega_max`` (2.84) the LiDAR blurs the person being left (de-skew, a cluster split in
    two), her track's heading swings and the exit side with it (head_on in the deployment
    configuration).  The one case where
    the filter may raise the speed (a zero command moves, unless ``hold``).  While it leaves,
    ``P`` checks THAT person with her nominal prediction: her disc moves at ``u_j`` and grows
    with ``sigma_j`` but not with ``a t^2 / 2`` (``g_j = 0``); every other obstacle keeps the
    full check.  If even that fails at every ``v > 0``, it stops (``v = 0``, turning kept);
    with ``yield_leave_nominal`` (default on) it first tries ``P`` with ``g_j = 0`` for every
    walking person (a track whose believed velocity is not zero; static obstacles and tracks
    not believed keep their growth), the largest such speed, and stops only if that fails
    too: at rest in her lane the robot is sure to be walked into, moving only if someone
    swerves at it.
(c) Escape (``yield_escape`` = ``E`` > 0 s, default 0.1; 0: off)
    Where (b) would stop it (no ``v > 0`` passes), the robot drives on at the leave command
    ``(v_c, w_c)`` if its body gets out of her nominal path before she reaches it.  With
    ``e``, ``l`` as in (b), ``n = (p - c_j).l`` (across), ``s = (p - c_j).e`` (ahead of her),
    the heading ``h``, ``k = h.l`` (its rate across) and ``b = r_j + R + sigma_scale sigma_j``:
    ``v_m > 0``, ``k n >= 0`` and ``|k| >= 1/2`` (driving away from her line, within 60 deg of
    across); the time it needs, ``tau + max(b - |n|, 0) / (v_m |k|)`` (standing for the
    latency, then no slower than it moves now: the controller settles towards ``v_c``), plus
    ``E`` is at most her arrival ``(s - sqrt(b^2 - n^2)) / (|u_j| + max(v_m, v_max) max(0,
    -h.e))`` (if ``|n| < b``; she closes on it at most that fast while ``|n|`` only grows;
    never when that is <= 0); every other obstacle passes ``P(v_c)``.  Driving straight on at
    any speed from ``v_m`` to ``max(v_m, v_max)`` it then misses her nominal disc
    (``test/test_passive_filter.py`` checks both kernels' decisions against that).
(a) Wait outside
    The crossing test: the robot, driving ``(v_c, w_c)``, ``v_c > 0``, for ``H``, meets the
    person when it comes where the passive check would stop it in her way.  With ``t_i = H i
    / M`` (``M = yield_intervals``), the arc ``q(t) = p + l(v_c t) (cos(theta + w_c t / 2),
    sin(theta + w_c t / 2))`` (``l(L) = L`` when ``|kappa L| < 1e-9``, else ``2 sin(kappa L /
    2) / kappa``), and ``T = T(v_c)``, for some ``i < M``::

        dist([q(t_i), q(t_i+1)], [c_j + u_j t_i, c_j + u_j (t_i+1 + T)])
            <= rho_j + a T^2 / 2 + w_p

    with ``w_p`` the sagitta of a piece of length ``v_c H / M`` as in ``A`` (for a bend above
    pi the piece is the disc of that radius round ``q(t_i)``): over piece ``i`` the person
    may be anywhere the passive check grows her disc to within ``T`` after it.  A sweep the
    robot is outside of and whose person it meets makes it wait outside (it cannot cross
    before she comes so near that the passive check would stop it in her lane, where (b)
    would have to get it out again): the speed becomes the largest ``v <= v_c`` with
    ``Y(v)``: ``dist(A(v), L_j) > rho_j + w(v)`` for every such ``j``.
The largest admissible speed under a check ``X`` (``Y``, then ``P``)
    ``v_c <= 0`` gives 0 (``w_c`` kept).  ``X(v_c)``: ``v_c``.  Else, with ``v_lo =
    min(max(v_m, 0), v_c)``, if ``v_lo < v_c`` and ``X(v_lo)``: ``bisection_steps`` halvings
    of ``[v_lo, v_c]`` keeping the admissible lower end, if above 0; else 0.  For ``P`` these
    are ``free``, ``slowed`` and ``braking``: speed zero with ``w_c`` kept, since turning in
    place is always admissible and a zero command is the fastest stop the model knows.
State
    ``yielding`` if (a) or (b) changed the command (the passive check may have lowered the
    speed further: ``limited_v`` says by how much); else ``free``, ``slowed`` or ``braking``
    from ``P``.  ``limited_v = max(v_in, 0) - v`` (negative while leaving a sweep).  Always
    ``0 <= v <= v_max``, ``|w| <= w_max``, finite; outside ``yielding`` also ``v <= max(v_in,
    0)`` and ``|w| <= |w_in|``, so ``v_in <= 0`` gives ``v = 0``.

Guarantees (README, "Among people", quotes them)
    Assumptions: people accelerate within ``person_max_accel``, every obstacle is seen (its
    track within ``sigma_scale sigma_j``), the robot stops within the stopping model.
    Outside rule (b): passive safety against every obstacle: if a contact happens, the robot
    is at rest.  While leaving the lane of person ``j`` (rule (b)): passive safety against
    every other obstacle as above (with ``yield_leave_nominal``, where that leaves no speed,
    against the other walkers' nominal motion only), and against ``j``'s nominal motion
    only (with ``yield_escape``, where ``P`` leaves no speed, by (c)'s timing bound instead):
    if she walks on at her tracked velocity, no contact happens while the robot moves;
    if she swerves towards a robot stepping out of her way (up to ``a`` towards it), a
    contact may come while it moves.  That is a choice, not an oversight: her worst case is
    exactly what would freeze the robot where she will certainly walk.  Over ``T = tau +
    t_stop`` (the measured model: >= 0.77 s even from 0.04 m/s, 1.04 s from 0.2) her disc grows
    by ``a T^2 / 2`` >= 0.6-1.2 m, plus ``u_j T``, so the full ``P`` stops the leave once she
    is within about 2-2.6 m and she walks into a robot at rest in her lane (a person from 3 m
    at 0.8 m/s: at rest from 1.8 s, contact at 3.3 s).  A robot standing in her lane is hit if
    she walks on; one leaving it only if she swerves at it.  What stays: if its body (with
    ``sigma_scale sigma_j``) is still in her nominal path when she is within ``u_j T`` of it,
    no speed is passive-safe even against her nominal motion; it stops there, and she may
    walk into it at rest (a person who turns round next to the robot: the lane it was
    outside of flips onto it).

``person_max_accel`` = 2.0 m/s^2: pedestrians' acceleration towards their desired speed in the
social-force model relaxes with tau = 0.5 s (Helbing and Molnar, Phys. Rev. E 51, 1995) at
walking speeds of about 1.0-1.3 m/s, i.e. 2.0-2.6 m/s^2 at the start of a step; walking people
do not sustain more.  A person who runs at the robot exceeds it (README, "Among people").

``yield_horizon`` = 6 s: a robot standing in a lane must be out of it (``rho`` across, after
turning up to 90 deg: about 3.3 s for the Burger) before the passive check stops it.  With her
worst case that was once a person walking at it at 1.0-1.3 m/s is within about 3 m (2.4-2.9 s
away): 3.3 + 2.9 s, rounded up.  With her nominal prediction in (b) it stops only while its
body is still in her path when she is within ``u_j T`` plus the radii (about 1.5 s away at
1.3 m/s), so 6 s keeps about 1 s to spare (``test/test_yielding.py`` closes the loop at 0.8,
1.0 and 1.3 m/s).

Status (issue 18): the last layer of the node's session and of the offline unicycle and
dynamics models.  Cost (``python -m benchmarks.safety_filter_cost``, 2026-12-24, 2 shared cores
at load 6-7): the scalar filter at 30 discs + 10 walking tracks in the ward 37-41 us, 2.35-2.44x
the scalar planner cycle of the same run (goal 2x; 28-31 us with 3 tracks), as before (b)'s
nominal prediction (37 us, 2.39-2.43x); the batched kernel 34 us a trial at B = 200.  Rule
(c) does not move the ratio: 2.96x with it, 3.06x without, measured side by side at load
1.2-1.6 (the ratio follows the machine's load).
"""

from __future__ import annotations

from typing import NamedTuple, Tuple

import numpy as np

# the schema lives with the planner's (the node declares it as planner parameters)
from ripf_nav.core.params import SafetyFilterParams  # noqa: F401 (re-exported)

SAFETY_STATES = ('free', 'slowed', 'braking', 'yielding')
#: A lane being left keeps the bias weight of the one left in the cycle before when their
#: directions are within 60 deg (``yield_keep_bias``): the same person, turning at most that
#: between two cycles
SAME_LANE_COS = 0.5
#: ``leaving`` of a cycle that left no lane (a zero direction matches no lane)
NOT_LEAVING = (0.0, 0.0, 0.0)
FREE, SLOWED, BRAKING, YIELDING = range(4)


class Obstacles(NamedTuple):
    """
    Every obstacle the filter checks (known circles, wall chains, scan circles, tracks).

    One robot: ``centres`` (N, 2) [m], ``radii`` (N,) [m], ``velocities`` (N, 2) [m/s] (zero
    when static), ``position_std`` (N,) [m], ``moving`` (N,) bool (the acceleration growth and
    the lane apply: tracks of people).  The batched kernel takes the same fields with a
    leading trial axis, (B, N, 2) and (B, N), and a validity mask (B, N).
    """

    centres: np.ndarray
    radii: np.ndarray
    velocities: np.ndarray
    position_std: np.ndarray
    moving: np.ndarray

    @staticmethod
    def static(centres, radii) -> 'Obstacles':
        """Return static discs (known circles, wall chains, scan circles) of one robot."""
        centres = np.asarray(centres, float).reshape(-1, 2)
        n = centres.shape[0]
        return Obstacles(centres, np.asarray(radii, float).reshape(n), np.zeros((n, 2)),
                         np.zeros(n), np.zeros(n, bool))


class FilterResult(NamedTuple):
    """The filtered command, the filter's state and the speed limit it set."""

    v: float
    omega: float
    state: str             #: one of :data:`SAFETY_STATES`
    limited_v: float       #: max(incoming v, 0) minus the output v [m/s] (< 0 leaving a lane)
    #: leaving a lane: (e_x, e_y) her direction and the pass bias's weight; else NOT_LEAVING
    leaving: Tuple[float, float, float] = NOT_LEAVING


class BatchFilterResult(NamedTuple):
    """:class:`FilterResult` for B trials: (B,) arrays; ``state`` indexes SAFETY_STATES."""

    v: np.ndarray
    omega: np.ndarray
    state: np.ndarray
    limited_v: np.ndarray
    leaving: np.ndarray    #: (B, 3): FilterResult.leaving of each trial


def lane_half_width(base, spread, params: SafetyFilterParams):
    """
    Return ``rho = r + R + max(sigma_scale sigma, yield_min_spread) + yield_margin`` (Sweeps).

    ``base`` = r + R and ``spread`` = sigma_scale sigma [m], arrays of any shape (the scalar
    kernel writes the same float expression inline).
    """
    return base + np.maximum(spread, params.yield_min_spread) + params.yield_margin


def leave_turn_rate(omega_max: float, params: SafetyFilterParams) -> float:
    """Return ``w_l`` of (b): ``min(omega_max, yield_turn_limit)``, ``omega_max`` if it is 0."""
    limit = params.yield_turn_limit
    return min(omega_max, limit) if limit > 0.0 else omega_max


def sanitise_tracks(obstacles: Obstacles, params: SafetyFilterParams
                    ) -> Tuple[Obstacles, np.ndarray]:
    """
    Return the obstacles with unbelievable track velocities zeroed, and which were zeroed.

    A velocity that is not finite or faster than ``max_track_speed`` is set to zero; the
    obstacle keeps its acceleration growth (``moving`` set).  The caller logs the mask once;
    both kernels apply the same rule themselves.
    """
    velocities = obstacles.velocities
    speed = np.sqrt(velocities[..., 0] * velocities[..., 0]
                    + velocities[..., 1] * velocities[..., 1])
    bad = ~(speed <= params.max_track_speed)        # nan compares False: bad
    if not bad.any():
        return obstacles, bad
    return obstacles._replace(velocities=np.where(bad[..., None], 0.0, velocities),
                              moving=obstacles.moving | bad), bad


def tracked_obstacles(centres, radii, velocities, position_std,
                      params: SafetyFilterParams, walked_since=None) -> Obstacles:
    """
    Return obstacles as the filter takes them, people told from posts by their speed.

    The one rule of the session and the offline models: an obstacle whose velocity is at least
    ``person_min_speed`` (or not finite: not believed, see :func:`sanitise_tracks`) is a person
    (``moving``: the acceleration growth and, from ``yield_min_speed``, the lane); a slower one
    (a standing person, a post whose track reads a little noise, a wall) is static and keeps its
    velocity.  With ``person_memory`` > 0, an obstacle whose track read as a walking person
    at most that long ago (``walked_since`` [s], its tracker's
    :func:`~ripf_nav.core.perception.obstacle_tracks.mark_walkers`; inf or None: never) is a
    person too, at whatever speed: a person who slows to turn round, stops, or whose cluster
    merges with a wall's may walk on at ``person_max_accel``.  Shapes as :class:`Obstacles`:
    ``(N, ...)`` for one robot, ``(B, N, ...)`` for B trials; ``velocities``,
    ``position_std`` and ``walked_since`` broadcast against ``radii``.
    """
    radii = np.asarray(radii, float)
    centres = np.asarray(centres, float).reshape(radii.shape + (2,))
    velocities = np.broadcast_to(np.asarray(velocities, float), radii.shape + (2,))
    speed = np.sqrt(velocities[..., 0] * velocities[..., 0]
                    + velocities[..., 1] * velocities[..., 1])
    moving = ~(speed < params.person_min_speed)          # nan compares False: a person
    if walked_since is not None and params.person_memory > 0.0:
        moving = moving | (np.broadcast_to(np.asarray(walked_since, float), radii.shape)
                           <= params.person_memory)
    return Obstacles(centres, radii, velocities,
                     np.broadcast_to(np.asarray(position_std, float), radii.shape), moving)
