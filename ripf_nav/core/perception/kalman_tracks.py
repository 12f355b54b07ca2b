"""
Kalman tracks: a constant-velocity Kalman filter per obstacle, with gated association, no ROS.

Beside :mod:`ripf_nav.core.perception.obstacle_tracks`: the same inputs (stamps, keys or unnamed
circles, centres), and each track's position standard deviation (:func:`position_sigma`, the
filter's ``position_std``; scan timing and rules: :mod:`ripf_nav.core.perception.kalman_scan`)::

    table = KalmanTable.empty()
    table, velocities, sigmas, events = update_kalman_tracks(table, stamps, keys, centres,
                                                             KalmanTrackParams())
    times, noise = sweep_measurements(scan, centres, radii, pose, scan_offset, params)
    table, keys, velocities, sigmas, events = track_kalman_circles(table, times, centres,
                                                                   params, sigmas=noise)
    estimates = tracks_at(table, now, params, keys)        # positions, velocities, sigmas

The model (Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to Tracking and
Navigation*, 2001, sec. 6.2, continuous white-noise acceleration): per track the state is
``x = (p_x, p_y, v_x, v_y)`` [m, m/s] with covariance ``P``, the velocity driven by white
acceleration of power spectral density ``q`` [m^2/s^3].  Over ``dt`` [s]::

    x- = F x,  P- = F P F^T + Q,   F = [[I, dt I], [0, I]],
    Q  = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]                          (predict)

A centre ``z`` [m] measured with ``R = r^2 I`` (``r = measurement_sigma``, or one per
measurement)::

    nu = z - H x-,  S = H P- H^T + R,  K = P- H^T S^-1,  H = [I, 0],
    x = x- + K nu,  P = (I - K H) P- (I - K H)^T + K R K^T         (update, Joseph form)

Each step is predicted with ``q = accel_psd`` (a steady walk) unless its normalised innovation
``nu^T S^-1 nu`` exceeds ``maneuver_chi2``; then with ``q = maneuver_psd`` (a turn, a stop:
process noise switched on the innovation, ch. 11, a cheap stand-in for a two-model IMM; the
scan gate uses ``maneuver_psd``, so a turning walker keeps its track).  A new track starts at
``x = (z, 0, 0)``, ``P = diag(r^2, r^2, s0^2, s0^2)``, ``s0 = initial_speed_sigma``.

Association.  Named lists (:func:`update_kalman_tracks`): the key is the track; a jump from the
prediction faster than ``max_track_speed`` means the id was reused (restart, event).  Scan
circles (:func:`track_kalman_circles`): measurement ``j`` is *near* track ``i`` (predicted to
``j``'s time with ``maneuver_psd``) when ``nu^T S^-1 nu <= gate_chi2`` and ``|nu| <= max_gate``;
a pair is matched only when each is the other's only near candidate (:func:`associate_pairs`),
among confirmed tracks first.  A measurement goes to at most one track, and two people in each
other's gates start new tracks, never merge.  A track split into measurements near it alone (a
person seen as two clusters) goes on in the nearest (in ``nu^T S^-1 nu``), each other one in a
track of its own from the same prediction; with ``rejoin``, one measurement near several
confirmed tracks near it alone (that person seen whole again) goes on in the nearest, the others
coast; a new track within ``2 max_gate`` of a track's prediction takes the time it last walked
(``walked_at``: a person turned round out of her gate).

Life cycle.  A track is *confirmed* after ``confirm_hits`` measurements; only a confirmed track
reports a velocity, and only a believable one (:func:`reported_velocities`), else exactly zero
(a post); one above ``max_track_speed``, or a reused id, leaves the track walked (a person).
A tentative track missed once (absent from a list, unmatched in a scan) is deleted; a
confirmed one coasts and is deleted ``max_coast`` after its last measurement.  ``dt`` is the
stamp difference to the track's last measurement: ``dt <= 0`` (a repeated or late stamp)
changes nothing, older than ``max_coast`` (a clock that went back) restarts the track with an
event.  A centre that is not finite is rejected with an event; the others are used.  The
module is over 400 lines because the filter and its associations share one table and checks.
"""

from __future__ import annotations

from collections import Counter
import dataclasses
from dataclasses import dataclass
import math
from typing import List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.perception.kalman_association import associate_pairs
from ripf_nav.core.schema import parameter, validate_fields


@dataclass(frozen=True)
class KalmanTrackParams:
    """
    The tracks' model, gates and life cycle (defaults: marker lists at 10 Hz; scans below).

    ``accel_psd`` 0.02 m^2/s^3 (a velocity random walk of 0.14 m/s after 1 s) suits a steady
    walk; ``maneuver_psd`` 1.0 m^2/s^3 is about ``a^2 dt`` for a walker's 2 m/s^2 over a 0.2 s
    scan, so a turn or a stop is followed within a few scans (``benchmarks/scan_tracks.py``:
    a 2 m/s^2 reversal at 1 m/s peaks at 0.35 m/s of error and keeps its track; with
    ``accel_psd`` alone at 0.02-0.05 the track is lost).  ``measurement_sigma`` 5 mm is above
    the sim's motion capture.  ``initial_speed_sigma`` 1 m/s: a new track may be a walker.
    ``gate_chi2``, ``maneuver_chi2`` and ``still_chi2`` 13.8 hold 99.9 % of a chi-square with 2
    degrees of freedom.  ``max_gate`` 0.5 m: a 1.5 m/s walker moves 0.3 m between 5 Hz scans.
    ``confirm_hits`` 3 is 0.4 s at 5 Hz, 0.2 s at 10 Hz.  ``still_speed`` 0.03 m/s is above
    the largest false speed of a post under 1 mm of noise at 10 Hz (0.021 m/s over 30 s);
    slower velocities must be significant, which in the steady state (velocity sigma about
    0.05 m/s at ``accel_psd`` 0.02) takes about 0.2 m/s.  ``max_coast`` 1 s is five scans.
    """

    accel_psd: float = parameter(0.02, 'Power spectral density of the white acceleration '
                                 "driving a track's velocity", 'm^2/s^3', 1e-6, 100.0)
    maneuver_psd: float = parameter(1.0, 'The same for a step whose innovation is beyond '
                                    'maneuver_chi2 (a turn, a stop); the scan gate uses it',
                                    'm^2/s^3', 1e-6, 1000.0)
    maneuver_chi2: float = parameter(13.8, 'Normalised innovation squared above which a step '
                                     'is predicted with maneuver_psd', '', 0.1, 1e4)
    measurement_sigma: float = parameter(0.005, 'Standard deviation of a measured centre, per '
                                         'axis', 'm', 1e-5, 10.0)
    initial_speed_sigma: float = parameter(1.0, "Standard deviation of a new track's "
                                           'velocity (at rest a priori), per axis', 'm/s',
                                           1e-3, 100.0)
    gate_chi2: float = parameter(13.8, 'Scans: gate on the normalised innovation squared (2 '
                                 'degrees of freedom)', '', 0.1, 1e4)
    max_gate: float = parameter(0.5, "Scans: gate on the innovation's length", 'm', 0.0,
                                100.0)
    confirm_hits: int = parameter(3, 'Measurements before a track is confirmed and reports '
                                  'a velocity', 'hits', 1, 1000, integer=True)
    still_speed: float = parameter(0.03, 'A velocity this fast is reported whatever its '
                                   'significance', 'm/s', 0.0, 100.0)
    still_chi2: float = parameter(13.8, 'A slower velocity v is reported only when '
                                  'v^T P_v^-1 v exceeds this', '', 0.0, 1e6)
    fast_chi2: float = parameter(0.0, 'A faster one only when it exceeds this', '', 0.0, 1e6)
    max_coast: float = parameter(1.0, 'A confirmed track not measured for this long is '
                                 'deleted', 's', 1e-3, 3600.0)
    max_track_speed: float = parameter(3.0, 'Named lists: a jump implying more restarts the '
                                       'track; a faster velocity is not believed (static, '
                                       'walked)', 'm/s', 0.01, 1e4)
    seam_sigma: float = parameter(0.15, "Scans: sigma of a circle near the sweep's seam "
                                  '(sweep_measurements)', 'm', 1e-5, 10.0)
    seam_margin: float = parameter(0.3, 'Scans: a circle is near the seam when the seam '
                                   'passes within its radius plus this', 'm', 0.0, 10.0)

    def __post_init__(self) -> None:
        validate_fields(self)

    @staticmethod
    def for_scans() -> 'KalmanTrackParams':
        """
        Return the parameters chosen for 5 Hz scans by ``benchmarks/scan_tracks.py``.

        A post's cluster centre wanders by about 8 mm per axis between LDS-01 scans, a walker's
        by a few mm once each circle has its own time (:func:`sweep_measurements`):
        ``measurement_sigma`` 1 cm.  A post's raw velocity estimate reaches 0.09-0.14 m/s in
        a run (its first estimates, at three hits): ``still_speed`` 0.2 m/s.
        """
        return KalmanTrackParams(measurement_sigma=0.01, still_speed=0.2, fast_chi2=2.0)


@dataclass(frozen=True, eq=False)
class KalmanTable:
    """
    Tracks, one row each; immutable (every update returns a new table).

    ``states`` ``(N, 4)`` [m, m, m/s, m/s] and ``covariances`` ``(N, 4, 4)`` as of the last
    measurement, at ``stamps`` ``(N,)`` [s]; ``born`` ``(N,)`` [s] the first measurement's
    stamp, ``hits`` ``(N,)`` the measurements so far; ``serial`` counts the names
    :func:`track_kalman_circles` has given; ``trial`` ``(N,)`` each track's trial (a batch of
    trials' scans in one table; None: all 0) and ``walked_at`` ``(N,)`` [s] when it last read
    as a walking person (:func:`ripf_nav.core.perception.kalman_scan.mark_kalman_walkers`;
    None: never), both carried by every update.
    """

    keys: Tuple[str, ...]
    states: np.ndarray
    covariances: np.ndarray
    stamps: np.ndarray
    born: np.ndarray
    hits: np.ndarray
    serial: int = 0
    trial: Optional[np.ndarray] = None
    walked_at: Optional[np.ndarray] = None

    @staticmethod
    def empty() -> 'KalmanTable':
        """Return a table without tracks."""
        return KalmanTable((), np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0),
                           np.zeros(0, np.int64))

    def __len__(self) -> int:
        """Return the number of tracks."""
        return len(self.keys)

    def trials(self) -> np.ndarray:
        """Return ``trial`` as an array (0: one robot)."""
        return np.zeros(len(self.keys), np.int64) if self.trial is None else self.trial

    def walked(self) -> np.ndarray:
        """Return ``walked_at`` as an array (-inf: never walked)."""
        return np.full(len(self.keys), -math.inf) if self.walked_at is None else self.walked_at


class TrackEstimates(NamedTuple):
    """Tracks at one time: ``positions`` (N, 2) [m], ``velocities`` (N, 2) [m/s], ``sigmas``."""

    positions: np.ndarray
    velocities: np.ndarray
    sigmas: np.ndarray      #: (N,) [m], :func:`position_sigma`


def predict(states: np.ndarray, covariances: np.ndarray, dt, accel_psd: float
            ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``(x-, P-)``: states ``(N, 4)`` and covariances ``(N, 4, 4)`` moved on by ``dt``.

    ``x- = F x``, ``P- = F P F^T + Q`` (module docstring); ``dt`` [s] a float or ``(N,)``.
    """
    n = len(states)
    dt = np.broadcast_to(np.asarray(dt, float), (n,))
    jacobian = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    jacobian[:, 0, 2] = jacobian[:, 1, 3] = dt
    noise = np.zeros((n, 4, 4))
    noise[:, 0, 0] = noise[:, 1, 1] = accel_psd * dt ** 3 / 3.0
    noise[:, 0, 2] = noise[:, 2, 0] = noise[:, 1, 3] = noise[:, 3, 1] = accel_psd * dt ** 2 / 2
    noise[:, 2, 2] = noise[:, 3, 3] = accel_psd * dt
    moved = np.einsum('nij,nj->ni', jacobian, states)
    return moved, jacobian @ covariances @ jacobian.transpose(0, 2, 1) + noise


def _inverse2(matrices: np.ndarray) -> np.ndarray:
    """Inverse of ``(..., 2, 2)`` matrices in closed form."""
    a, b = matrices[..., 0, 0], matrices[..., 0, 1]
    c, d = matrices[..., 1, 0], matrices[..., 1, 1]
    det = a * d - b * c
    return np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]


def correct(states: np.ndarray, covariances: np.ndarray, measured: np.ndarray,
            measurement_sigma) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return ``(x, P)`` after measuring the centres ``measured`` ``(N, 2)`` [m] (Joseph form).

    ``nu = z - H x-``, ``S = H P- H^T + r^2 I``, ``K = P- H^T S^-1``, ``x = x- + K nu``,
    ``P = (I - K H) P- (I - K H)^T + r^2 K K^T``; ``r`` [m] a float or ``(N,)``.
    """
    r2 = np.broadcast_to(np.asarray(measurement_sigma, float) ** 2, (len(states),))[:, None, None]
    gain = covariances[:, :, :2] @ _inverse2(covariances[:, :2, :2] + r2 * np.eye(2))
    states = states + np.einsum('nij,nj->ni', gain, measured - states[:, :2])
    keep = np.broadcast_to(np.eye(4), covariances.shape).copy()
    keep[:, :, :2] -= gain
    updated = keep @ covariances @ keep.transpose(0, 2, 1) + r2 * gain @ gain.transpose(0, 2, 1)
    return states, 0.5 * (updated + updated.transpose(0, 2, 1))


def _nis(states: np.ndarray, covariances: np.ndarray, measured: np.ndarray,
         sigmas: np.ndarray) -> np.ndarray:
    """Normalised innovation squared ``nu^T S^-1 nu`` of ``(K,)`` predictions and centres."""
    innovation = measured - states[:, :2]
    spread = covariances[:, :2, :2] + (sigmas ** 2)[:, None, None] * np.eye(2)
    return np.einsum('ki,kij,kj->k', innovation, _inverse2(spread), innovation)


def position_sigma(covariances: np.ndarray) -> np.ndarray:
    """
    Return the position standard deviation [m] of each track along its worst direction.

    ``sigma = sqrt(lambda_max)`` of the position block ``[[a, b], [b, c]]`` of ``(..., 2, 2)``
    or ``(..., 4, 4)`` covariances: ``lambda_max = (a + c) / 2 + sqrt(((a - c) / 2)^2 + b^2)``.
    A disc of radius ``k sigma`` holds the ``k``-sigma ellipse (the passive-safety filter's
    ``sigma_scale``); :func:`tracks_at` at a later time includes the velocity's uncertainty.
    """
    a, b, c = covariances[..., 0, 0], covariances[..., 0, 1], covariances[..., 1, 1]
    return np.sqrt(np.maximum(0.5 * (a + c) + np.hypot(0.5 * (a - c), b), 0.0))


def reported_velocities(states: np.ndarray, covariances: np.ndarray, confirmed: np.ndarray,
                        params: KalmanTrackParams) -> np.ndarray:
    """
    Return ``(N, 2)`` [m/s]: each confirmed track's believable velocity, else zero.

    Believable: ``|v| > still_speed`` and ``v^T P_v^-1 v > fast_chi2``, or ``v^T P_v^-1 v >
    still_chi2``, and ``|v| <= max_track_speed`` (faster: not believed, zero; walked, a person).
    """
    velocity = states[:, 2:]
    significance = np.einsum('ni,nij,nj->n', velocity, _inverse2(covariances[:, 2:, 2:]),
                             velocity)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    report = np.asarray(confirmed, bool) & (
        (speed > params.still_speed) & (significance > params.fast_chi2)
        | (significance > params.still_chi2)) & (speed <= params.max_track_speed)
    return np.where(report[:, None], velocity, 0.0)


def _number(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} = {value!r} is not a number') from None
    if not math.isfinite(value):
        raise ValueError(f'{name} = {value!r} is not finite')
    return value


def _stamps(stamp, n: int) -> Tuple[np.ndarray, float]:
    """Return ``(N,)`` stamps from one stamp or one per row, and the latest (``now``)."""
    if np.ndim(stamp) == 0:
        return np.full(n, _number('stamp', stamp)), float(stamp)
    if (isinstance(stamp, np.ndarray) and stamp.dtype == np.float64 and stamp.ndim == 1
            and np.isfinite(stamp).all()):
        stamps = stamp.copy()       # what the check below gives these, without a call a row
    else:
        stamps = np.array([_number(f'stamp[{i}]', s) for i, s in enumerate(stamp)])
    if stamps.shape != (n,):
        raise ValueError(f'stamp has shape {stamps.shape}, expected ({n},)')
    return stamps, float(stamps.max()) if n else -math.inf


def _sigmas(sigmas, n: int, params: KalmanTrackParams) -> np.ndarray:
    """Return ``(N,)`` measurement standard deviations (None: ``measurement_sigma``)."""
    if sigmas is None:
        return np.full(n, params.measurement_sigma)
    array = np.array(sigmas, dtype=float).reshape(-1)
    if array.shape != (n,) or not np.all((array > 0.0) & np.isfinite(array)):
        raise ValueError(f'sigmas = {array.tolist()}: expected {n} finite values > 0')
    return array


def _centres(centres, n: Optional[int], events: List[str], what: str):
    """Return ``(N, 2)`` centres and the mask of finite rows (an event per rejected row)."""
    try:
        array = np.array(centres, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'centres = {centres!r} is not numbers') from None
    if array.size == 0:
        array = array.reshape(0, 2)
    if array.ndim != 2 or array.shape[1] != 2 or (n is not None and len(array) != n):
        raise ValueError(f'centres has shape {array.shape}, expected ({n}, 2)')
    finite = np.isfinite(array).all(axis=1)
    events += [f'{what} {i} rejected: centre {array[i].tolist()} is not finite'
               for i in np.flatnonzero(~finite)]
    return np.where(finite[:, None], array, 0.0), finite


def _advance(table: KalmanTable, keys: Sequence[str], rows: np.ndarray, stamps: np.ndarray,
             centres: np.ndarray, sigmas: np.ndarray, valid: np.ndarray, scope: np.ndarray,
             now, params: KalmanTrackParams, jump_speed: float, events: List[str],
             trial: Optional[np.ndarray] = None, walked: Optional[np.ndarray] = None):
    """
    Apply one list's measurements (``rows``: each one's track or -1); module docstring.

    ``now`` [s] a float or one per track of ``table``; ``trial`` each measurement's (None: 0),
    ``walked`` a new track's ``walked_at`` (None: never).
    """
    # an empty table: index a row of zeros (every row then starts a track)
    padded = (lambda a: a) if len(table) else (lambda a: np.zeros((1,) + a.shape[1:], a.dtype))
    known = valid & (rows >= 0)
    old = np.where(known, rows, 0)
    x_old, p_old = padded(table.states)[old], padded(table.covariances)[old]
    t_old = padded(table.stamps)[old]
    dt = np.where(known, stamps - t_old, 0.0)
    hold = known & (dt <= 0.0) & (dt >= -params.max_coast)      # nothing changes
    back = known & (dt < -params.max_coast)
    going = known & (dt > 0.0) & (dt <= params.max_coast)       # later: a stale track restarts
    step = np.where(going, dt, 0.0)
    x_pred, p_pred = predict(x_old, p_old, step, params.accel_psd)
    turning = _nis(x_pred, p_pred, centres, sigmas) > params.maneuver_chi2
    if turning.any():           # each row's prediction is its own: only the turning ones
        p_pred[turning] = predict(x_old[turning], p_old[turning], step[turning],
                                  params.maneuver_psd)[1]
    jump = np.hypot(*(centres - x_pred[:, :2]).T) / np.where(going, dt, 1.0)
    reused = going & (jump > jump_speed)
    events += [f'track {keys[i]} restarted: implied speed {jump[i]:.1f} m/s > '
               f'{params.max_track_speed!r}' for i in np.flatnonzero(reused)]
    events += [f'track {keys[i]} restarted: stamp {-dt[i]:.3f} s older than its last'
               for i in np.flatnonzero(back)]
    measured = going & ~reused
    kept = measured | hold
    x_new, p_new = correct(x_pred, p_pred, centres, sigmas)
    fresh = np.concatenate([centres, np.zeros((len(keys), 2))], axis=1)
    x_new = np.where(measured[:, None], x_new, np.where(hold[:, None], x_old, fresh))
    start = np.zeros((len(keys), 4, 4))
    start[:, 0, 0] = start[:, 1, 1] = sigmas ** 2
    start[:, 2, 2] = start[:, 3, 3] = params.initial_speed_sigma ** 2
    p_new = np.where(measured[:, None, None], p_new, np.where(hold[:, None, None], p_old, start))
    stamp_new = np.where(hold, t_old, stamps)
    born = np.where(kept, padded(table.born)[old], stamps)
    hits = np.where(kept, padded(table.hits)[old] + measured, 1)
    velocities = reported_velocities(x_new, p_new, hits >= params.confirm_hits, params)
    velocities[~valid] = 0.0
    out_sigmas = np.where(valid, position_sigma(p_new), 0.0)

    taken = np.zeros(len(table), bool)
    taken[rows[known]] = True
    coasting = (table.hits >= params.confirm_hits) & (now - table.stamps <= params.max_coast)
    rest = np.flatnonzero(~taken & (~scope | coasting))
    mine = np.flatnonzero(valid)
    trial = np.zeros(len(keys), np.int64) if trial is None else trial
    # too fast to believe, or a reused id: a person standing where measured (an event at first)
    speed, fast = np.hypot(x_new[:, 2], x_new[:, 3]), params.max_track_speed
    over = valid & (speed > fast)
    events += [f'track {keys[i]}: velocity {speed[i]:.1f} m/s > {fast!r} not believed: static, '
               'its disc grown' for i in np.flatnonzero(over & ~(kept & (np.hypot(
                   x_old[:, 2], x_old[:, 3]) > fast)))]
    walked = np.where(over & ~hold | reused, stamps, np.where(
        kept, padded(table.walked())[old], -math.inf if walked is None else walked))
    new_table = KalmanTable(
        tuple(keys[i] for i in mine.tolist()) + tuple(table.keys[i] for i in rest.tolist()),
        np.concatenate([x_new[mine], table.states[rest]]).reshape(-1, 4),
        np.concatenate([p_new[mine], table.covariances[rest]]).reshape(-1, 4, 4),
        np.concatenate([stamp_new[mine], table.stamps[rest]]),
        np.concatenate([born[mine], table.born[rest]]),
        np.concatenate([hits[mine], table.hits[rest]]).astype(np.int64),
        table.serial, np.concatenate([trial[mine], table.trials()[rest]]).astype(np.int64),
        np.concatenate([walked[mine], table.walked()[rest]]))
    return new_table, velocities, out_sigmas


def update_kalman_tracks(table: KalmanTable, stamp, keys: Sequence[str], centres,
                         params: KalmanTrackParams
                         ) -> Tuple[KalmanTable, np.ndarray, np.ndarray, Tuple[str, ...]]:
    """
    Update the tracks with one named obstacle list (``obstacles`` markers at 10 Hz).

    Parameters
    ----------
    table
        Tracks so far (:meth:`KalmanTable.empty` at first).
    stamp
        Header stamp [s] of the list, a float, or ``(N,)`` one per obstacle.
    keys
        ``N`` track names (``f'{ns}/{id}'``); a key used more than once in one list is not
        tracked (zero velocity, an event).
    centres
        ``(N, 2)`` obstacle centres [m]; a row that is not finite is rejected (an event).
    params
        The filter, its gates and life cycle.

    Returns
    -------
    tuple
        ``(table, velocities, sigmas, events)``: this list's tracks, then the confirmed others
        measured within ``max_coast``; ``(N, 2)`` [m/s] in the order of ``keys``
        (:func:`reported_velocities`); ``(N,)`` [m] (:func:`position_sigma`; 0 if not
        tracked); a line per restarted track, velocity not believed, repeated key or centre.

    Raises
    ------
    ValueError
        A stamp is not finite, the sizes differ, or a key is not a string.

    """
    keys = tuple(keys)
    if not all(isinstance(key, str) for key in keys):
        raise ValueError('keys must be strings')
    n = len(keys)
    events: List[str] = []
    stamps, now = _stamps(stamp, n)
    centres, valid = _centres(centres, n, events, 'measurement')
    counts = Counter(keys)
    events += [f'track {key} not tracked: the key appears {count} times in one list'
               for key, count in sorted(counts.items()) if count > 1]
    valid &= np.array([counts[key] == 1 for key in keys], bool).reshape(n)
    index = {key: i for i, key in enumerate(table.keys)}
    rows = np.array([index.get(key, -1) for key in keys], np.int64).reshape(n)
    new_table, velocities, out_sigmas = _advance(
        table, keys, rows, stamps, centres, np.full(n, params.measurement_sigma), valid,
        np.ones(len(table), bool), now, params, params.max_track_speed, events)
    return new_table, velocities, out_sigmas, tuple(events)


def track_kalman_circles(table: KalmanTable, stamp, centres, params: KalmanTrackParams,
                         prefix: str = 'scan', sigmas=None, trials=None,
                         rejoin: bool = False
                         ) -> Tuple[KalmanTable, Tuple[str, ...], np.ndarray, np.ndarray,
                                    Tuple[str, ...]]:
    """
    Name one scan's circles by gated association with the scan tracks, then update them.

    The tracks keyed ``prefix/<n>`` are predicted to each measurement's time and matched by
    :func:`associate_pairs` (module docstring); a matched circle keeps its track's key, the
    others start tentative tracks ``prefix/<serial>``.  Unmatched scan tracks coast
    (confirmed) or go (tentative); tracks with other keys are left as they are.

    Parameters
    ----------
    table
        Tracks so far.
    stamp
        Time [s] of each circle ``(N,)`` (``kalman_scan.sweep_measurements``), or one for the
        scan (a walker's centre is then up to a sweep early or late: p95 speed errors 0.55 m/s
        instead of 0.06-0.07 in ``benchmarks/scan_tracks.py``).
    centres
        ``(N, 2)`` circle centres [m]; a row that is not finite is rejected (key ``''``).
    params
        :meth:`KalmanTrackParams.for_scans` for 5 Hz scans.
    prefix
        Key prefix of scan tracks.
    sigmas
        ``(N,)`` measurement standard deviations [m]; None: ``measurement_sigma``.
    trials
        A batch of trials' scans at once: ``(circle_trials (N,), scanned)``, each circle's
        trial and the trials scanned; a circle is matched with its trial's tracks only, and
        the other trials' tracks are left as they are (``table.trial``).  None: one robot.
    rejoin
        A circle whose confirmed candidates are near it alone goes on in the nearest (a person
        split into two tracks, seen whole again; :func:`associate_pairs`); False: it starts a
        track.

    Returns
    -------
    tuple
        ``(table, keys, velocities, sigmas, events)``: the new tracks, each circle's key,
        ``(N, 2)`` [m/s], ``(N,)`` [m] and events as :func:`update_kalman_tracks`.

    """
    events: List[str] = []
    centres, valid = _centres(centres, None, events, 'cluster')
    n = len(centres)
    stamps, _ = _stamps(stamp, n)
    noise = _sigmas(sigmas, n, params)
    circle_trial, scanned = ((np.zeros(n, np.int64), [0]) if trials is None
                             else (np.asarray(trials[0], np.int64).reshape(n), trials[1]))
    track_trial = table.trials()
    size = int(max(circle_trial.max(initial=-1), track_trial.max(initial=-1))) + 1
    latest = np.full(size, -math.inf)          # each trial's ``now``: its latest measurement
    np.maximum.at(latest, circle_trial, stamps)
    now = latest[track_trial]
    scope = (np.array([key.startswith(prefix + '/') for key in table.keys], bool).reshape(-1)
             & np.isin(track_trial, np.asarray(scanned, np.int64)))
    candidates = np.flatnonzero(scope & (now - table.stamps <= params.max_coast))
    # the (measurement, candidate) pairs of one trial each, measurement by measurement
    order = candidates[np.argsort(track_trial[candidates], kind='stable')]
    low = np.searchsorted(track_trial[order], circle_trial, 'left')
    count = np.searchsorted(track_trial[order], circle_trial, 'right') - low
    mine = np.repeat(np.arange(n), count)
    theirs = order[np.repeat(low, count) + np.arange(len(mine))
                   - np.repeat(np.cumsum(count) - count, count)]
    # each candidate's position block predicted to its measurement's time: the predict step's
    # position rows, p + v dt and P_pp + dt (P_pv + P_vp) + dt^2 P_vv + q dt^3/3
    states = table.states[theirs]
    ahead = np.maximum(stamps[mine] - table.stamps[theirs], 0.0)[:, None]
    innovation = centres[mine] - (states[:, :2] + ahead * states[:, 2:])
    offset = np.hypot(innovation[:, 0], innovation[:, 1])
    # a pair farther than 2 max_gate is neither gated (max_gate) nor close (below): dropped
    kept = offset <= 2.0 * params.max_gate
    if not kept.all():
        mine, theirs, ahead, innovation, offset = (
            a[kept] for a in (mine, theirs, ahead, innovation, offset))
    covariances = table.covariances[theirs]
    ahead = ahead[..., None]
    spread = (covariances[:, :2, :2] + ahead * (covariances[:, :2, 2:] + covariances[:, 2:, :2])
              + ahead ** 2 * covariances[:, 2:, 2:]
              + (params.maneuver_psd * ahead ** 3 / 3.0 + (noise[mine] ** 2)[:, None, None])
              * np.eye(2))
    nis = np.einsum('ki,kij,kj->k', innovation, _inverse2(spread), innovation)
    near = (nis <= params.gate_chi2) & (offset <= params.max_gate) & valid[mine]
    rows = associate_pairs(mine[near], theirs[near],
                           table.hits[theirs[near]] >= params.confirm_hits, n, split=True,
                           rejoin=nis[near] if rejoin else None)
    # a new track within 2 max_gate of a track's prediction walked when it did (a person
    # turned round out of her gate; person_memory)
    walked = np.full(n, -math.inf)
    close = offset <= 2.0 * params.max_gate
    np.maximum.at(walked, mine[close], table.walked()[theirs[close]])
    best = np.full(n, math.inf)           # a split track goes on in its nearest part
    matched = near & (rows[mine] == theirs)
    best[mine[matched]] = nis[matched]
    # each matched track goes on in the circle of lowest (best, index); the others start tracks
    taken = np.flatnonzero(rows >= 0)
    taken = taken[np.lexsort((taken, best[taken], rows[taken]))]
    goes_on = np.zeros(n, bool)
    goes_on[taken[np.diff(rows[taken], prepend=-1) != 0]] = True
    serial = table.serial
    keys: List[str] = []
    for row, on, ok in zip(rows.tolist(), goes_on.tolist(), valid.tolist()):
        if on:
            keys.append(table.keys[row])
        elif ok:
            keys.append(f'{prefix}/{serial}')
            serial += 1
        else:
            keys.append('')
    base = dataclasses.replace(table, serial=serial)
    new_table, velocities, out_sigmas = _advance(
        base, keys, rows, stamps, centres, noise, valid, scope, now, params, math.inf, events,
        circle_trial, walked)
    return new_table, tuple(keys), velocities, out_sigmas, tuple(events)


def tracks_at(table: KalmanTable, now: float, params: KalmanTrackParams,
              keys: Optional[Sequence[str]] = None) -> TrackEstimates:
    """
    Return the tracks predicted to ``now`` [s]: positions, reported velocities and sigmas.

    Each track is predicted by ``max(0, now - stamp)`` with ``accel_psd``; the velocity test
    uses the predicted covariance, and a track older than ``max_coast`` reads still.
    ``keys``: the tracks to return, in this order (an unknown key: position NaN, velocity and
    sigma 0); None: every track.
    """
    now = _number('now', now)
    ahead = now - table.stamps
    states, covariances = predict(table.states, table.covariances, np.maximum(ahead, 0.0),
                                  params.accel_psd)
    alive = (table.hits >= params.confirm_hits) & (ahead <= params.max_coast)
    out = TrackEstimates(states[:, :2], reported_velocities(states, covariances, alive, params),
                         position_sigma(covariances))
    if keys is None:
        return out
    index = {key: i for i, key in enumerate(table.keys)}
    rows = np.array([index.get(key, -1) for key in keys], np.int64).reshape(-1)
    found = rows >= 0

    def take(array, fill):
        picked = np.full((len(rows),) + array.shape[1:], fill)
        picked[found] = array[rows[found]]
        return picked
    return TrackEstimates(take(out.positions, math.nan), take(out.velocities, 0.0),
                          take(out.sigmas, 0.0))
