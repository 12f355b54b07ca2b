"""
The known obstacles as the planner uses them: tracks, wall chains and velocity-aware placement.

An ``obstacles`` message is the whole current list; each marker's ``ns``/``id`` names its
track (:func:`ripf_nav.io.messages.marker_key`) and its header stamp times it.  From successive
lists :func:`ripf_nav.core.perception.obstacle_tracks.update_tracks` estimates each obstacle's
velocity.  Markers in a namespace that starts with :data:`CHAIN_PREFIX` (the simulated robot puts
wall ``k``'s circles in ``wall_<k>``) are one chain per namespace: the cycle repels from the
chain's circle nearest the robot, so a wall pushes like one surface, not like its N circles
(:func:`ripf_nav.core.perception.scan_circles.nearest_in_cluster`, as for the scan's chains).

``moving_obstacles``:

``static``
    Each obstacle where it was last seen (the paper's model).
``predict``
    Each obstacle is first moved on to ``now`` with its estimated velocity (at most
    ``prediction_horizon`` past its stamp), then the cycle repels from its predicted point of
    closest approach to the robot within ``prediction_horizon``
    (:func:`ripf_nav.core.perception.prediction.closest_approach`, the robot moving with its last
    command); the clearance guard sees both, the obstacles where they are now and where they
    are predicted (as the offline models do, :mod:`ripf_nav.core.simulation.offline_loop`).  With
    every velocity zero this is ``static``, bit for bit.

Scan clusters are tracked here too (:func:`next_scan`), by finite differences or on the Kalman
tracks (``scan_tracker``); the module is over 400 lines because both trackers' scan rules (the
carried sector, surfaces, points, walkers) and their common view of velocities and sigmas sit
beside the known obstacles' placement.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.kalman_scan import (cluster_measurements, kalman_at_rest,
                                                  mark_kalman_walkers, SCAN_KALMAN)
from ripf_nav.core.perception.kalman_tracks import (KalmanTable, KalmanTrackParams,
                                                    track_kalman_circles, tracks_at,
                                                    update_kalman_tracks)
from ripf_nav.core.perception.obstacle_tracks import (at_rest, mark_walkers, track_circles,
                                                      TrackParams, TrackTable, update_tracks,
                                                      velocities_at)
from ripf_nav.core.perception.prediction import closest_approach
from ripf_nav.core.perception.scan_circles import nearest_in_cluster

#: Marker namespaces starting with this are chains (one per namespace): a wall's circles.
CHAIN_PREFIX = 'wall'
#: Track filter of the known obstacles (markers at 10 Hz; see
# ripf_nav.core.perception.obstacle_tracks).
MARKER_TRACKS = TrackParams()
#: Track filter of scan clusters (5 Hz, noisier: still posts read 0 m/s).
SCAN_TRACKS = TrackParams.for_scans()
#: The Kalman tracks of the known obstacles (``obstacle_tracker: kalman``; 10 Hz lists).
MARKER_KALMAN = KalmanTrackParams()
#: Tracks: finite differences or Kalman (``scan_tracker``, ``obstacle_tracker``).
ScanTracks = Union[TrackTable, KalmanTable]


@dataclass(frozen=True)
class KnownObstacles:
    """The latest ``obstacles`` list: circles, their track keys and stamps, chains, tracks."""

    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))   #: (N, 2) [m]
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))          #: (N,) [m]
    keys: Tuple[str, ...] = ()            #: track key of each circle; () when not given
    stamps: np.ndarray = field(default_factory=lambda: np.zeros(0))         #: (N,) [s]
    cluster: Optional[np.ndarray] = None  #: chain label per circle; None: no chains
    tracks: ScanTracks = field(default_factory=TrackTable.empty)


def chain_labels(keys: Sequence[str]) -> Optional[np.ndarray]:
    """
    Return a label per key, equal within one chain namespace, or None when there is no chain.

    A key is ``ns/id``; keys whose ``ns`` starts with :data:`CHAIN_PREFIX` share their
    namespace's label, every other key has a label of its own.
    """
    labels, seen = [], {}
    chained = False
    for index, key in enumerate(keys):
        namespace = key.rsplit('/', 1)[0]
        if namespace.startswith(CHAIN_PREFIX):
            chained = chained or namespace in seen
            labels.append(seen.setdefault(namespace, index))
        else:
            labels.append(index)
    return np.array(labels, np.int64) if chained else None


def update_known(previous: KnownObstacles, centres: np.ndarray, radii: np.ndarray,
                 keys: Optional[Sequence[str]] = None,
                 stamps: Optional[np.ndarray] = None, params: Optional[PlannerParams] = None
                 ) -> Tuple[KnownObstacles, Tuple[str, ...]]:
    """
    Take a new ``obstacles`` list; return the new known obstacles and the tracks' events.

    Without ``keys`` and ``stamps`` (a scenario's obstacles, an old bag) there are no tracks.
    ``params.obstacle_tracker`` (None: ``difference``) names the tracker: ``update_tracks``
    with :data:`MARKER_TRACKS` or ``update_kalman_tracks`` with :data:`MARKER_KALMAN`; tracks
    of the other kind (the parameter changed) are dropped.

    Raises
    ------
    ValueError
        A non-finite stamp or centre, or keys/stamps not one per circle (the message is
        rejected with this reason).

    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    radii = np.asarray(radii, float).reshape(-1)
    if keys is None or stamps is None:
        return KnownObstacles(centres, radii), ()
    keys = tuple(keys)
    stamps = np.asarray(stamps, float).reshape(-1)
    if len(keys) != len(radii) or len(stamps) != len(radii):
        raise ValueError(f'{len(keys)} keys and {len(stamps)} stamps for {len(radii)} circles')
    tracks, events = track_list(previous.tracks, stamps, keys, centres,
                                'difference' if params is None else params.obstacle_tracker)
    return KnownObstacles(centres, radii, keys, stamps, chain_labels(keys), tracks), events


def track_list(tracks: ScanTracks, stamps, keys: Sequence[str], centres: np.ndarray,
               tracker: str) -> Tuple[ScanTracks, Tuple[str, ...]]:
    """
    Update the tracks with one named list; return them and their events.

    ``tracker`` ``difference``: ``update_tracks`` with :data:`MARKER_TRACKS`; ``kalman``:
    ``update_kalman_tracks`` with :data:`MARKER_KALMAN`; then the walkers are marked at the
    list's latest stamp.  Tracks of the other kind (the parameter changed) are dropped.  The
    node's session (:func:`update_known`) and the offline models' marker lists both track here.
    """
    stamps = np.asarray(stamps, float).reshape(-1) if np.ndim(stamps) else stamps
    latest = float(np.max(stamps)) if np.size(stamps) else None
    if tracker == 'kalman':
        table = tracks if isinstance(tracks, KalmanTable) else KalmanTable.empty()
        table, _, _, events = update_kalman_tracks(table, stamps, keys, centres, MARKER_KALMAN)
        if latest is not None:
            table = mark_kalman_walkers(table, latest, MARKER_KALMAN, MARKER_TRACKS.walker_speed)
        return table, events
    table = tracks if isinstance(tracks, TrackTable) else TrackTable.empty()
    table, _, events = update_tracks(table, stamps, keys, centres, MARKER_TRACKS)
    if latest is not None:
        table = mark_walkers(table, latest, MARKER_TRACKS)
    return table, events


def obstacle_view(known: KnownObstacles, position: Tuple[float, float],
                  robot_velocity: Tuple[float, float], now: float, params: PlannerParams
                  ) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the known obstacles for the cycle and for the clearance guard at ``now``.

    See the module docstring (``moving_obstacles``, chains).

    Returns
    -------
    tuple of numpy.ndarray
        ``(cycle_centres, cycle_radii, guard_centres, guard_radii)``.

    """
    centres, radii = known.centres, known.radii
    cycle_centres = guard_centres = centres
    guard_radii = radii
    # no track has moved (all velocities zero): velocities_at would give zeros, nothing moves
    if (params.moving_obstacles == 'predict' and known.keys and len(radii)
            and (isinstance(known.tracks, KalmanTable) or known.tracks.velocities.any())):
        velocity = known_view(known, now)[0]
        if np.any(velocity):
            ahead = np.clip(now - known.stamps, 0.0, params.prediction_horizon)
            seen = centres + velocity * ahead[:, None]
            cycle_centres, _ = closest_approach(np.asarray(position, float),
                                                np.asarray(robot_velocity, float),
                                                seen, velocity, params.prediction_horizon)
            guard_centres = np.concatenate([seen, cycle_centres])
            guard_radii = np.concatenate([radii, radii])
    if known.cluster is not None:
        nearest = nearest_in_cluster(np.asarray(position, float), cycle_centres, radii,
                                     known.cluster, params.distance_mode)
        return cycle_centres[nearest], radii[nearest], guard_centres, guard_radii
    return cycle_centres, radii, guard_centres, guard_radii


def surface_clusters(centres: np.ndarray, radii: np.ndarray, inverse: np.ndarray,
                     groups: int, max_length: float, min_length: float = 0.0) -> np.ndarray:
    """
    Return which of ``groups`` clusters have no velocity: surfaces and points.

    A cluster's length is the larger side of the bounding box of its circles (``centres``
    ``(M, 2)``, ``radii`` ``(M,)``, cluster index ``inverse`` ``(M,)`` in ``range(groups)``):
    one circle of radius r is 2 r long, a wall seen along x or y its visible length, a wall at
    45 degrees ``1 / sqrt(2)`` of it.  Surfaces are longer than ``max_length`` [m] (0: none),
    points shorter than ``min_length`` [m] (0: none).
    """
    if (max_length <= 0.0 and min_length <= 0.0) or not groups:
        return np.zeros(groups, bool)
    centres = np.asarray(centres, float).reshape(-1, 2)
    reach = np.asarray(radii, float).reshape(-1, 1)
    low = np.full((groups, 2), np.inf)
    high = np.full((groups, 2), -np.inf)
    np.minimum.at(low, inverse, centres - reach)
    np.maximum.at(high, inverse, centres + reach)
    length = np.max(high - low, axis=1)
    return ((length > max_length) & (max_length > 0.0)) | (length < min_length)


def track_scan_clusters(tracks: TrackTable, seen_at: float, centres: np.ndarray,
                        cluster: np.ndarray, inherit: bool = True,
                        radii: Optional[np.ndarray] = None, surface_length: float = 0.0,
                        point_length: float = 0.0) -> Tuple[TrackTable, Tuple[str, ...]]:
    """
    Track one scan's clusters between scans; return the tracks and each circle's track key.

    Each cluster is tracked by its mean centre at ``seen_at`` (the sweep's middle) with
    :func:`ripf_nav.core.perception.obstacle_tracks.track_circles` and :data:`SCAN_TRACKS`: a
    cluster keeps its track only where the association with the previous scan's is unambiguous,
    otherwise it starts a new one, at its nearest moving predecessor's velocity (``inherit``,
    :func:`~ripf_nav.core.perception.obstacle_tracks.inherit_velocities`) or zero.

    A cluster longer than ``surface_length`` (:func:`surface_clusters` of the circles and their
    ``radii``; 0: none, as before) is a surface, a wall or a bed's side: its track's velocity
    is set to zero at every scan (:func:`~ripf_nav.core.perception.obstacle_tracks.at_rest`).
    The part of a wall in view slides with the robot, so its mean centre moves at about the
    robot's speed: as a track it reads as a person walking beside the robot.  A person is at
    most about 0.6 m wide from any side, so one standing apart from walls keeps her velocity;
    one whose cluster merges with a wall's is the wall's, at rest.

    A cluster shorter than ``point_length`` (0: none, as before) is a point, one or two beams,
    and its track's velocity is zero too.  The beams that hit a wall seen at a grazing angle
    are too far apart to cluster; each hit slides along the wall as the robot moves or turns
    (a person walking beside it), and an ambiguous association hands that velocity on to the
    next scan's point for as long as it stays ambiguous (a ward robot stood 80 s in front of a
    bed's side "walking" at 0.34 m/s, issue 18).  A person fully in view within the LDS-01's
    3.5 m is at least about 0.3 m long (eight beams at 3.5 m).  Used by the node's session and
    by the offline models' scan sensors alike.
    """
    names, inverse = np.unique(np.asarray(cluster), return_inverse=True)
    means = np.zeros((len(names), 2))
    np.add.at(means, inverse, np.asarray(centres, float).reshape(-1, 2))
    means /= np.maximum(np.bincount(inverse, minlength=len(names)), 1)[:, None]
    tracks, keys, _, _ = track_circles(tracks, seen_at, means, SCAN_TRACKS, inherit=inherit)
    if radii is not None:
        surface = surface_clusters(centres, radii, inverse, len(names), surface_length,
                                   point_length)
        tracks = at_rest(tracks, [key for key, flat in zip(keys, surface) if flat])
    tracks = mark_walkers(tracks, seen_at, SCAN_TRACKS)
    return tracks, tuple(keys[i] for i in inverse)


def empty_scan_tracks(params: PlannerParams) -> ScanTracks:
    """Return no scan tracks of the kind ``scan_tracker`` names."""
    return KalmanTable.empty() if params.scan_tracker == 'kalman' else TrackTable.empty()


def scan_velocities(tracks: ScanTracks, now: float,
                    keys: Optional[Sequence[str]] = None) -> np.ndarray:
    """
    Return scan tracks' velocities at ``now`` [s] ``(N, 2)`` [m/s], in the order of ``keys``.

    Finite differences: decayed (``velocities_at`` with :data:`SCAN_TRACKS`); Kalman: the
    confirmed tracks' believable velocities (``tracks_at`` with ``SCAN_KALMAN``).  An
    unknown key: zero; None: every track.
    """
    return scan_view(tracks, now, keys)[0]


def known_view(known: KnownObstacles, now: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return the known obstacles' velocities and sigmas at ``now`` (:func:`list_view`)."""
    if not known.keys or len(known.keys) != len(known.radii):
        return np.zeros((len(known.radii), 2)), np.zeros(len(known.radii))
    return list_view(known.tracks, known.keys, now)


def list_view(tracks: ScanTracks, keys: Sequence[str], now: float
              ) -> Tuple[np.ndarray, np.ndarray]:
    """Return named lists' tracks' velocities and sigmas at ``now`` (:func:`scan_view`'s rule)."""
    return scan_view(tracks, now, keys, MARKER_KALMAN, MARKER_TRACKS)


def scan_view(tracks: ScanTracks, now: float, keys: Optional[Sequence[str]] = None,
              kalman: KalmanTrackParams = SCAN_KALMAN, difference: TrackParams = SCAN_TRACKS
              ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`scan_velocities` and the position sigmas [m] ``(N,)`` at ``now`` [s].

    Kalman: a track that reports a velocity (a person), the covariance predicted to ``now``
    (``position_sigma``, the velocity's uncertainty included); a still one is where the scan
    saw it, 0, as every track of the finite differences (no covariance).  An unknown key: 0;
    None: every track.  A new track's velocity is unknown (sigma 1 m/s), but it reports none
    yet: its predicted sigma would grow a post by 0.5 m within 0.25 s.  ``kalman`` and
    ``difference``: the trackers' parameters (the scans'; :func:`list_view` the lists').
    """
    if isinstance(tracks, KalmanTable):
        estimates = tracks_at(tracks, now, kalman, keys)
        moving = np.any(estimates.velocities != 0.0, axis=1)
        return estimates.velocities, np.where(moving, estimates.sigmas, 0.0)
    return (velocities_at(tracks, now, difference, keys),
            np.zeros(len(tracks) if keys is None else len(keys)))


def track_kalman_clusters(tracks: KalmanTable, times: np.ndarray, sigmas: np.ndarray,
                          centres: np.ndarray, cluster: np.ndarray, radii: np.ndarray,
                          seen_at: float, params: PlannerParams, trials=None,
                          events: Optional[List[str]] = None
                          ) -> Tuple[KalmanTable, Tuple[str, ...]]:
    """
    Track one scan's clusters on the Kalman tracks; return the tracks and each circle's key.

    ``scan_tracker: kalman``.  Each cluster is one measurement (:func:`~ripf_nav.core.
    perception.kalman_scan.cluster_measurements`: its circles' mean centre at their mean time
    ``times`` in the sweep, its worst ``sigmas``), matched to the tracks by gated association
    (``track_kalman_circles`` with ``SCAN_KALMAN``: two people in each other's gates start new
    tracks, never merge; an unmatched confirmed track coasts).  Surfaces and points
    (``scan_surface_length``, ``scan_point_length``, :func:`surface_clusters`) have no
    velocity, as :func:`track_scan_clusters` says; then walkers are marked at ``seen_at``.
    ``scan_track_inherit`` does not apply: a track coasts through an ambiguous scan instead.
    ``trials``: a batch of trials' clusters, ``(circle_trials (N,), scanned)`` (the batched
    scan sensor); None: one robot.  ``events``: a list the tracks' events are added to.
    """
    inverse, means, mean_times, worst, groups = cluster_measurements(centres, cluster,
                                                                     times, sigmas)
    group_trials = None
    if trials is not None:
        group_trials = np.zeros(groups, np.int64)
        group_trials[inverse] = np.asarray(trials[0], np.int64).reshape(-1)
        group_trials = (group_trials, trials[1])
    tracks, keys, _, _, found = track_kalman_circles(tracks, mean_times, means, SCAN_KALMAN,
                                                     sigmas=worst, trials=group_trials,
                                                     rejoin=params.scan_track_rejoin)
    if events is not None:
        events.extend(found)
    surface = surface_clusters(centres, radii, inverse, groups, params.scan_surface_length,
                               params.scan_point_length)
    tracks = kalman_at_rest(tracks, [key for key, flat in zip(keys, surface) if flat])
    tracks = mark_kalman_walkers(tracks, seen_at, SCAN_KALMAN, SCAN_TRACKS.walker_speed)
    return tracks, tuple(keys[i] for i in inverse)


def predict_scan_circles(tracks: TrackTable, keys: Sequence[str], seen_at: float,
                         centres: np.ndarray, position: Tuple[float, float],
                         robot_velocity: Tuple[float, float], now: float,
                         params: PlannerParams) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return scan circles for the cycle and the guard under ``predict``: ``(placed, seen)``.

    ``seen`` moves each circle on from ``seen_at`` to ``now`` with its cluster's velocity
    (at most ``prediction_horizon``), ``placed`` is its point of closest approach as for the
    known obstacles; with ``static`` or zero velocities both are ``centres``.
    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    if (params.moving_obstacles != 'predict' or not len(centres) or not len(tracks)
            or isinstance(tracks, TrackTable) and not tracks.velocities.any()):
        return centres, centres                    # no track has moved: zero velocities
    velocity = scan_velocities(tracks, now, keys)
    if not np.any(velocity):
        return centres, centres
    seen = centres + velocity * min(max(now - seen_at, 0.0), params.prediction_horizon)
    placed, _ = closest_approach(np.asarray(position, float), np.asarray(robot_velocity, float),
                                 seen, velocity, params.prediction_horizon)
    return placed, seen


def in_sector(points: np.ndarray, x, y, start, width) -> np.ndarray:
    """
    Return which ``points`` ``(N, 2)`` lie in the sector ``[start, start + width)`` seen from x, y.

    Bearings counter-clockwise [rad]; ``x, y, start, width`` floats or ``(N,)`` arrays (one
    sector per point: the batched scan sensor's trials).
    """
    bearing = np.arctan2(points[:, 1] - y, points[:, 0] - x)
    return (bearing - start) % (2.0 * np.pi) < width


def unswept_rows(unswept: Optional[Tuple[float, float, float, float]], centres: np.ndarray,
                 velocities: np.ndarray, elapsed: float) -> np.ndarray:
    """
    Return the rows of the previous circles :func:`carry_unswept` carries, in their order.

    Those whose centre moved on, ``c + v elapsed``, lies in the sector ``unswept`` (None, no
    circles or ``elapsed <= 0``: none).
    """
    if unswept is None or not len(centres) or not elapsed > 0.0:
        return np.zeros(0, np.int64)
    return np.flatnonzero(in_sector(np.asarray(centres) + velocities * elapsed, *unswept))


def carry_unswept(circles: Tuple[np.ndarray, np.ndarray, np.ndarray],
                  unswept: Optional[Tuple[float, float, float, float]],
                  previous: Tuple[np.ndarray, np.ndarray, np.ndarray],
                  velocities: np.ndarray, elapsed: float,
                  person_max_accel: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return a scan's circles with the previous scan's in the sector it did not sweep.

    ``circles`` and ``previous`` are ``(centres (N, 2), radii (N,), cluster (N,))``;
    ``velocities`` ``(N, 2)`` [m/s] are the previous circles' tracks' at this scan's time,
    ``elapsed`` [s] the
    time since the previous scan's middle and ``unswept`` ``(x, y, start, width)`` the sector
    (:func:`ripf_nav.core.perception.scan_circles.unswept_sector`; None: nothing carried).
    A previous circle moved on by its track's velocity, ``c + v elapsed``, whose
    bearing from ``(x, y)`` lies in ``[start, start + width)`` is added as it is predicted, its
    radius grown by what a person may deviate from that in the meantime,
    ``person_max_accel elapsed^2 / 2`` [m]; each previous cluster carried is one new cluster.
    Without it a person in the sector vanishes for a scan: a robot turning in place against
    the spin sees an empty room and its tracks restart (scan + unicycle pacing, issue 18).
    Consecutive sectors of a robot that keeps turning are disjoint, so a circle is carried
    again only if it keeps pace with the sector round the robot.
    """
    centres, radii, cluster = circles
    inside = unswept_rows(unswept, previous[0], velocities, elapsed)
    if not len(inside):
        return circles
    moved = previous[0][inside] + velocities[inside] * elapsed
    _, label = np.unique(previous[2][inside], return_inverse=True)
    grown = previous[1][inside] + 0.5 * person_max_accel * elapsed * elapsed
    return (np.concatenate([np.asarray(centres, float).reshape(-1, 2), moved]),
            np.concatenate([radii, grown]),
            np.concatenate([np.asarray(cluster, np.int64),
                            int(np.max(cluster, initial=-1)) + 1 + label.astype(np.int64)]))


def next_scan(circles: Tuple[np.ndarray, np.ndarray, np.ndarray],
              unswept: Optional[Tuple[float, float, float, float]],
              previous: Tuple[np.ndarray, np.ndarray, np.ndarray], tracks: ScanTracks,
              keys: Sequence[str], previous_seen_at: float, seen_at: float,
              params: PlannerParams, timing: Optional[Tuple[np.ndarray, np.ndarray]] = None,
              events: Optional[List[str]] = None):
    """
    Take one scan's circles: ``(circles, tracks, keys)`` to keep until the next scan.

    ``previous`` are the circles still in use and ``keys`` their tracks; with
    ``scan_carry_unswept`` those in the sector the sweep missed are carried
    (:func:`carry_unswept`), then the clusters are tracked as ``scan_tracker`` says:
    :func:`track_scan_clusters` (``difference``, with ``scan_track_inherit``,
    ``scan_surface_length`` and ``scan_point_length``) or :func:`track_kalman_clusters`
    (``kalman``; ``timing`` each circle's time [s] and sigma [m] in the sweep, ``kalman_scan.
    sweep_measurements``; None: ``seen_at`` and ``measurement_sigma``).  A carried circle is
    no measurement for the Kalman tracks: it keeps its track's key, and the track coasts (fed
    its own prediction, it would stand beside her next real sighting, two candidates in one
    gate, and both would restart at 0 m/s: pacing, turning in place).  Tracks of the other
    kind (the parameter changed) are dropped.  The node's session and the one-trial scan
    sensor both take scans through here; ``events`` (a list) gets the Kalman tracks' events.
    """
    kalman = params.scan_tracker == 'kalman'
    if kalman != isinstance(tracks, KalmanTable):
        tracks, keys, previous = empty_scan_tracks(params), (), (np.zeros((0, 2)), np.zeros(0),
                                                                 np.zeros(0, np.int64))
    carried: Tuple[str, ...] = ()
    if params.scan_carry_unswept and unswept is not None and len(previous[1]):
        velocities = scan_velocities(tracks, seen_at, keys)
        elapsed = seen_at - previous_seen_at
        carried = tuple(keys[i] for i in unswept_rows(unswept, previous[0], velocities, elapsed))
        circles = carry_unswept(circles, unswept, previous, velocities, elapsed,
                                params.person_max_accel)
    if not kalman:
        tracks, keys = track_scan_clusters(tracks, seen_at, circles[0], circles[2],
                                           params.scan_track_inherit, circles[1],
                                           params.scan_surface_length, params.scan_point_length)
        return circles, tracks, keys
    fresh = len(circles[1]) - len(carried)
    if timing is None:
        timing = (np.full(fresh, seen_at), np.full(fresh, SCAN_KALMAN.measurement_sigma))
    tracks, keys = track_kalman_clusters(tracks, timing[0], timing[1], circles[0][:fresh],
                                         circles[2][:fresh], circles[1][:fresh], seen_at, params,
                                         events=events)
    return circles, tracks, keys + carried
