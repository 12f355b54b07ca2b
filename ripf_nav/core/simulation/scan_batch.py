"""
The LiDAR-only view of ``T`` trials at once: the Monte-Carlo's batched scan sensor.

:class:`BatchScanSensor` is :class:`ripf_nav.core.simulation.scan_sensor.ScanSensor` (one
robot, ``plan --obstacles scan``) for a batch of trials, each with its own world and its own
random stream, and gives trial i what the one-trial sensor gives it with the same seed, bit for
bit, whatever the other trials of the batch (``test/test_scan_batch.py``):

* every ``1 / rate`` s the trials' sweeps are cast in one call
  (:func:`ripf_nav.core.simulation.lidar.simulate_scans`: the ``T x 360`` beams are one ray
  axis, each trial's noise drawn from its own generator), the moving discs evaluated at every
  beam's time for all trials at once;
* the trials' scans become circles in one call
  (:func:`ripf_nav.core.perception.scan_circles.scans_to_circles`: every trial's beams placed,
  clustered and fitted at once, each with its own pose history and the bits it gets alone),
  and its last circles in a sector the sweep missed added
  (:func:`ripf_nav.core.perception.obstacle_view.carry_unswept`, ``scan_carry_unswept``);
* the clusters of every trial are tracked in one pass: the clusters' mean centres, the
  association with the trial's previous clusters (:func:`associate_batch`, the rule of
  :func:`ripf_nav.core.perception.obstacle_tracks.associate` over the pairs of one trial only)
  and one :func:`ripf_nav.core.perception.obstacle_tracks.update_tracks` over all trials' rows
  (its arithmetic is row by row), then the surfaces put at rest
  (:func:`ripf_nav.core.perception.obstacle_view.surface_clusters` over all trials' groups), as
  :func:`ripf_nav.core.perception.obstacle_view.track_scan_clusters` does for one; with
  ``scan_tracker: kalman`` one ``track_kalman_clusters`` over all trials' clusters, each
  matched with its own trial's tracks only (``KalmanTable.trial``), every circle timed in its
  sweep as the one-trial sensor times it;
* each cycle the nearest circle of every cluster, its track's velocity and the ``predict``
  extrapolation for all trials in a few array operations.

Trials hold different numbers of circles: the ``(T, M, ...)`` arrays the planner sees are
padded with circles of radius 0 at :data:`PAD_CENTRE`, far beyond any influence range, which add
nothing to the repulsion sum (a zero term after the trial's own), never bind the clearance guard
and are outside every pair the safety filter gathers.  Finished trials (``running`` False) are
not scanned any more: their streams stop where a trial run alone would stop.

The module is over 400 lines because the batched scan, the batched tracking and the per-cycle
view share the padded per-trial arrays; a third of it is docstrings.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams, ScanParams
from ripf_nav.core.perception.kalman_scan import SCAN_KALMAN, sweep_measurements_of_trials
from ripf_nav.core.perception.kalman_tracks import KalmanTable
from ripf_nav.core.perception.obstacle_tracks import (at_rest, inherit_velocities,
                                                      mark_walkers, TrackTable, update_tracks,
                                                      velocities_at)
from ripf_nav.core.perception.obstacle_view import (carry_unswept, empty_scan_tracks, in_sector,
                                                    SCAN_TRACKS, scan_view,
                                                    surface_clusters, track_kalman_clusters,
                                                    unswept_rows)
from ripf_nav.core.perception.scan_circles import nearest_rows, ScanCircles, scans_to_circles
from ripf_nav.core.simulation.lidar import LidarParams, simulate_scans, SweptDiscs
from ripf_nav.core.simulation.scan_sensor import sweep_history_start
from ripf_nav.core.simulation.walkers import make_walks, walk_state
from ripf_nav.core.simulation.world import stack_worlds, VELOCITY, World

#: Centre [m] of the padding circles (radius 0, velocity 0): beyond every range.
PAD_CENTRE = 1.0e6

#: A sweep's walkers are placed in groups by how many beams may meet them (at most this many).
WALK_GROUPS = (24, 96)


def associate_batch(owner: np.ndarray, centres: np.ndarray, previous_owner: np.ndarray,
                    previous: np.ndarray, gate: float) -> np.ndarray:
    """
    Match each cluster to its trial's previous cluster where that is unambiguous.

    The rule of :func:`ripf_nav.core.perception.obstacle_tracks.associate`, for the clusters of
    many trials at once: cluster ``i`` and previous cluster ``j`` of the same trial match
    exactly when ``|centres[i] - previous[j]| <= gate`` and neither has another candidate of its
    trial within the gate.

    Parameters
    ----------
    owner, previous_owner
        ``(N,)`` and ``(M,)`` trial of each cluster, ascending.
    centres, previous
        ``(N, 2)`` and ``(M, 2)`` [m].
    gate
        Largest matching distance [m].

    Returns
    -------
    numpy.ndarray
        ``(N,)`` int64: the index into ``previous`` of each cluster's match, or -1.

    """
    match = np.full(len(owner), -1, np.int64)
    if not len(owner) or not len(previous_owner):
        return match
    trials = int(max(owner.max(), previous_owner.max())) + 1
    first = np.searchsorted(previous_owner, np.arange(trials))
    count = np.bincount(previous_owner, minlength=trials)
    per = count[owner]                                   # candidates of each cluster's trial
    cluster = np.repeat(np.arange(len(owner)), per)
    start = np.cumsum(per) - per
    prior = np.repeat(first[owner] - start, per) + np.arange(len(cluster))
    near = np.hypot(centres[cluster, 0] - previous[prior, 0],
                    centres[cluster, 1] - previous[prior, 1]) <= gate
    cluster, prior = cluster[near], prior[near]
    only = ((np.bincount(cluster, minlength=len(owner)) == 1)[cluster]
            & (np.bincount(prior, minlength=len(previous_owner)) == 1)[prior])
    match[cluster[only]] = prior[only]
    return match


class BatchScanSensor:
    """
    ``T`` trials' planners seeing their worlds only through their simulated LiDARs.

    Trial i with ``seeds[i]`` sees what ``ScanSensor(worlds[i], seed=seeds[i])`` shows its
    planner (module docstring).  :meth:`observe_batch` is called once per cycle with every
    trial's pose; :meth:`filter_view` gives the safety filter every circle of each trial's last
    scan.  ``scans`` and ``rejected`` count each trial's scans.
    """

    def __init__(self, worlds: Sequence[World], seeds: Sequence[int],
                 lidar: Optional[LidarParams] = None,
                 scan_params: Optional[ScanParams] = None) -> None:
        self.trials = len(worlds)
        if len(seeds) != self.trials:
            raise ValueError(f'{len(seeds)} seeds for {self.trials} worlds: need one per world')
        walls = worlds[0].walls
        if any(w.walls.shape != walls.shape or np.any(w.walls != walls) for w in worlds):
            raise ValueError('worlds: the trials of one batch must share their walls')
        self.walls = walls
        self.stacked = stack_worlds(worlds)
        self.per_trial = worlds[0].count
        self.world_radii = self.stacked.radii.reshape(self.trials, self.per_trial)
        self.lidar = lidar if lidar is not None else LidarParams()
        self.scan_params = scan_params if scan_params is not None else ScanParams()
        # how far each disc may move during a sweep: its path speed or velocity, bounded
        stacked = self.stacked
        top = np.maximum(stacked.speed, np.hypot(stacked.velocity[:, 0], stacked.velocity[:, 1]))
        self.reach = (top * (1.0 / self.lidar.rate) * (1.0 + 1e-9) + 1e-9).reshape(
            self.trials, self.per_trial)
        self.walker_row = np.full(len(stacked.radii), -1, np.int64)
        self.walker_row[stacked.walkers] = np.arange(len(stacked.walkers))
        self.rngs = [np.random.default_rng(seed) for seed in seeds]
        self.period = 1.0 / self.lidar.rate
        self.next_scan = self.period
        self.times: List[float] = []
        self.history = np.zeros((self.trials, 64, 3))       # poses of the cycles so far
        self.yaw = np.zeros((self.trials, 64))              # their yaw, unwrapped as it came
        self.unwrapping = np.zeros(self.trials)             # its correction so far [rad]
        # every trial's circles of its last accepted scan, in trial order
        self.owner = np.zeros(0, np.int64)
        self.centres = np.zeros((0, 2))
        self.radii = np.zeros(0)
        self.cluster = np.zeros(0, np.int64)
        self.track = np.zeros(0, np.int64)                   # row in ``tracks`` of the cluster
        # one track per cluster of those scans, in trial order (Kalman: any order, by key)
        self.tracks = TrackTable.empty()
        self.circle_keys: List[str] = []                     # Kalman: each circle's track
        self.carried_keys: Dict[int, List[str]] = {}        # Kalman: a scan's carried ones
        self.viewed: tuple = (None, None, None)              # the last _view: time, table, view
        self.track_owner = np.zeros(0, np.int64)
        self.serial = 0
        self.seen_at = np.zeros(self.trials)                 # the circles' mid-sweep time [s]
        self.stamp = np.zeros(self.trials)                   # their scan's stamp [s]
        self.scans = np.zeros(self.trials, np.int64)
        self.rejected = np.zeros(self.trials, np.int64)
        self.follow(PlannerParams())

    def follow(self, params: PlannerParams) -> None:
        """Track as ``params`` say (``scan_tracker``, ``scan_surface_length``, ...)."""
        self.params = params
        self.inherit, self.surface_length, self.point_length = (
            params.scan_track_inherit, params.scan_surface_length, params.scan_point_length)
        self.carry = params.scan_carry_unswept
        self.person_max_accel = params.person_max_accel
        if not len(self.tracks):
            self.tracks = empty_scan_tracks(params)

    # ------------------------------------------------------------------ scans

    def _poses_at(self, active: np.ndarray, times: np.ndarray) -> np.ndarray:
        """
        Return ``(A, C, 3)`` poses of the active trials at ``(A, C)`` beam times.

        Only the poses from the one before the earliest time to the one after the latest are
        read: np.interp takes the pair that brackets a time (an end beyond the ends), so the
        bits are those of the whole history.
        """
        clock = np.asarray(self.times)
        low = max(int(np.searchsorted(clock, times.min(initial=np.inf), 'right')) - 1, 0)
        high = int(np.searchsorted(clock, times.max(initial=-np.inf), 'left')) + 1
        clock = clock[low:high]
        history = self.history[active, low:high]
        yaw = self.yaw[active, low:high]
        out = np.empty(times.shape + (3,))
        for j in range(len(active)):
            out[j, :, 0] = np.interp(times[j], clock, history[j, :, 0])
            out[j, :, 1] = np.interp(times[j], clock, history[j, :, 1])
            out[j, :, 2] = np.interp(times[j], clock, yaw[j])
        return out

    def _discs(self, active: np.ndarray, stamp: float) -> SweptDiscs:
        """Return the active trials' discs for one sweep from ``stamp`` (placed on demand)."""
        start = self.stacked.centres_at([stamp]).reshape(self.trials, self.per_trial, 2)

        def at(trial: np.ndarray, disc: np.ndarray, times: np.ndarray) -> np.ndarray:
            return self._place(active[trial] * self.per_trial + disc, times)

        return SweptDiscs(start[active], self.reach[active], at)

    def _place(self, column: np.ndarray, times: np.ndarray) -> np.ndarray:
        """
        Return obstacles ``column`` of the stacked world at ``times``: ``(P, 2)`` [m].

        ``World.centres_at`` at one time per obstacle: a static disc where it is, a linear one
        moved on since its start, a walker by :func:`ripf_nav.core.simulation.walkers.walk_state`
        (its tables alone, the walkers that need few beams apart from those that need many).
        """
        world = self.stacked
        tau = np.maximum(times - world.start_time[column], 0.0)
        linear = (world.kind[column] == VELOCITY)[:, None]
        out = np.where(linear, world.centres[column] + tau[:, None] * world.velocity[column],
                       world.centres[column])
        row = self.walker_row[column]
        walking = np.flatnonzero(row >= 0)
        if not len(walking):
            return out
        order = walking[np.argsort(row[walking], kind='stable')]      # pairs by walker
        names, first, count = np.unique(row[order], return_index=True, return_counts=True)
        walks = world.walks
        low = 0
        for high in WALK_GROUPS + (int(count.max()),):
            group = np.flatnonzero((count > low) & (count <= high))
            low = high
            if not len(group):
                continue
            members = names[group]
            table = make_walks([walks.knots[r] for r in members],
                               [walks.pieces[r] for r in members], walks.cycle[members],
                               walks.after[members])
            # one column per walker, its times down the rows (padded with its first)
            size = count[group]
            pairs = np.concatenate([order[first[g]:first[g] + count[g]] for g in group])
            member = np.repeat(np.arange(len(group)), size)
            depth = np.arange(len(pairs)) - np.repeat(np.cumsum(size) - size, size)
            taus = np.repeat(tau[order[first[group]]][None], int(size.max()), axis=0)
            taus[depth, member] = tau[pairs]
            position, _ = walk_state(taus, table)
            out[pairs] = position[depth, member]
        return out

    def _scan(self, time: float, active: np.ndarray) -> None:
        """Simulate and read the sweep that ended at ``time`` for the active trials."""
        stamp = time - self.period
        scans = simulate_scans(stamp, lambda t: self._poses_at(active, t),
                               self._discs(active, stamp), self.world_radii[active],
                               self.walls, self.lidar, [self.rngs[i] for i in active])
        clock = np.asarray(self.times)
        count = len(self.times)
        first = sweep_history_start(clock, stamp)
        clock = clock[first:]
        seen_at = stamp + 0.5 * self.period
        accepted, circles, taken = [], [], []
        every = scans_to_circles(scans, clock, self.history[active, first:count],
                                 self.scan_params)
        for trial, scan, seen in zip(active, scans, every):
            self.scans[trial] += 1
            if seen.accepted:
                accepted.append(trial)
                circles.append(seen)
                taken.append(scan)
            else:
                self.rejected[trial] += 1
        if accepted:
            accepted = np.array(accepted, np.int64)
            kalman = isinstance(self.tracks, KalmanTable)
            if kalman:              # as ScanSensor: each circle's time and sigma in the sweep
                poses = self._poses_at(accepted, np.full((len(accepted), 1), seen_at))[:, 0]
                scanned = [len(seen.radii) for seen in circles]   # before any is carried
                timing = sweep_measurements_of_trials(
                    taken, np.concatenate([seen.centres for seen in circles]),
                    np.concatenate([seen.radii for seen in circles]),
                    np.cumsum([0] + scanned), poses, self.scan_params.scan_offset,
                    SCAN_KALMAN) + (scanned,)
            if self.carry:
                circles = self._carried(accepted, circles, seen_at)
            self.seen_at[accepted] = seen_at
            self.stamp[accepted] = stamp
            if kalman:
                self._replace_kalman(accepted, circles, timing, seen_at)
            else:
                self._replace(accepted, circles, seen_at)

    def _carried(self, trials: np.ndarray, circles: List[ScanCircles],
                 seen_at: float) -> List[ScanCircles]:
        """
        Return the trials' scans with their last circles in their unswept sectors added.

        The trials whose last circles, moved on, lie in their sectors are found at once
        (:func:`~ripf_nav.core.perception.obstacle_view.in_sector` over every trial's circles);
        only those are carried, each by ``carry_unswept`` as the one-trial sensor does.
        """
        swept = [k for k, seen in enumerate(circles) if seen.unswept is not None]
        if not swept or not len(self.owner):
            return circles
        trial = trials[swept]
        low = np.searchsorted(self.owner, trial)        # the circles are in trial order
        counts = np.searchsorted(self.owner, trial + 1) - low
        elapsed = seen_at - self.seen_at[trial]
        group = np.repeat(np.arange(len(swept)), counts)
        rows = low[group] + np.arange(len(group)) - np.repeat(np.cumsum(counts) - counts, counts)
        velocities = self._of_circles(self._view(seen_at)[0], rows)
        moved = self.centres[rows] + velocities * elapsed[group][:, None]
        sector = np.array([circles[k].unswept for k in swept]).reshape(-1, 4)[group]
        hit = np.zeros(len(swept), bool)
        hit[group[in_sector(moved, *sector.T)]] = True
        out = list(circles)
        for s in np.flatnonzero(hit & (elapsed > 0.0)):
            k, mine = swept[s], slice(low[s], low[s] + counts[s])
            seen = circles[k]
            centres, radii, cluster = carry_unswept(
                (seen.centres, seen.radii, seen.cluster), seen.unswept,
                (self.centres[mine], self.radii[mine], self.cluster[mine]),
                velocities[group == s], float(elapsed[s]), self.person_max_accel)
            out[k] = replace(seen, centres=centres, radii=radii, cluster=cluster)
            if isinstance(self.tracks, KalmanTable):      # the carried circles' tracks
                rows = unswept_rows(seen.unswept, self.centres[mine], velocities[group == s],
                                    float(elapsed[s]))
                self.carried_keys[int(trial[s])] = [self.circle_keys[low[s] + i] for i in rows]
        return out

    def _replace(self, accepted: np.ndarray, circles, seen_at: float) -> None:
        """Replace the accepted trials' circles and track their clusters (one pass)."""
        owner = np.concatenate([np.full(len(c.radii), t, np.int64)
                                for t, c in zip(accepted, circles)])
        centres = np.concatenate([c.centres for c in circles]).reshape(-1, 2)
        radii = np.concatenate([c.radii for c in circles])
        cluster = np.concatenate([c.cluster for c in circles]).astype(np.int64)
        # each cluster's mean centre (track_scan_clusters), trial by trial in cluster order
        width = int(cluster.max(initial=0)) + 1
        names, inverse = np.unique(owner * width + cluster, return_inverse=True)
        group_owner = names // width
        means = np.zeros((len(names), 2))
        np.add.at(means, inverse, centres)
        means /= np.maximum(np.bincount(inverse, minlength=len(names)), 1)[:, None]
        # the previous clusters' tracks of these trials, moved on to this scan (track_circles)
        mine = np.isin(self.track_owner, accepted)
        prior = np.flatnonzero(mine)
        table = self._rows(prior)
        lead = np.clip(seen_at - table.stamps, 0.0, None)[:, None]
        predicted = table.positions + velocities_at(table, seen_at, SCAN_TRACKS) * lead
        match = associate_batch(group_owner, means, self.track_owner[prior], predicted,
                                SCAN_TRACKS.association_gate)
        keys = []
        for j in match:
            if j >= 0:
                keys.append(table.keys[j])
            else:
                keys.append(f'scan/{self.serial}')
                self.serial += 1
        base = self._rows(prior[match[match >= 0]])
        fresh, _, _ = update_tracks(base, seen_at, keys, means, SCAN_TRACKS)
        if self.inherit:
            fresh = inherit_velocities(fresh, match < 0, means, predicted,
                                       velocities_at(table, seen_at, SCAN_TRACKS), group_owner,
                                       self.track_owner[prior], seen_at, SCAN_TRACKS,
                                       table.walked())
        surface = surface_clusters(centres, radii, inverse, len(names), self.surface_length,
                                   self.point_length)
        fresh = at_rest(fresh, [key for key, flat in zip(keys, surface) if flat])
        fresh = mark_walkers(fresh, seen_at, SCAN_TRACKS)
        # merge: the other trials' tracks and circles stay, in trial order
        kept, kept_circles = np.flatnonzero(~mine), np.flatnonzero(~np.isin(self.owner, accepted))
        track_owner = np.concatenate([self.track_owner[kept], group_owner])
        order = np.argsort(track_owner, kind='stable')
        rows = np.empty(len(order), np.int64)
        rows[order] = np.arange(len(order))        # new row of each (kept, then fresh) track
        old = self._rows(kept)
        self.tracks = TrackTable(
            tuple((old.keys + fresh.keys)[i] for i in order),
            *(np.concatenate([getattr(old, name), getattr(fresh, name)])[order]
              for name in ('positions', 'stamps', 'anchors', 'last_change', 'velocities')),
            self.serial, np.concatenate([old.walked(), fresh.walked()])[order])
        self.track_owner = track_owner[order]
        circle_owner = np.concatenate([self.owner[kept_circles], owner])
        circle_order = np.argsort(circle_owner, kind='stable')
        old_track = rows[np.searchsorted(kept, self.track[kept_circles])]
        self.owner = circle_owner[circle_order]
        self.centres = np.concatenate([self.centres[kept_circles], centres])[circle_order]
        self.radii = np.concatenate([self.radii[kept_circles], radii])[circle_order]
        self.cluster = np.concatenate([self.cluster[kept_circles], cluster])[circle_order]
        self.track = np.concatenate([old_track, rows[len(kept) + inverse]])[circle_order]

    def _replace_kalman(self, accepted: np.ndarray, circles, timing, seen_at: float) -> None:
        """
        Replace the accepted trials' circles and track their clusters on the Kalman tracks.

        One :func:`~ripf_nav.core.perception.obstacle_view.track_kalman_clusters` over every
        accepted trial's clusters (each matched with its own trial's tracks only: ``trial``
        of the table), each circle timed as the one-trial sensor times it (a carried circle:
        ``seen_at``, ``seam_sigma``).  ``timing``: the scanned circles' times and sigmas, in
        trial order, and how many each trial scanned (its carried circles follow them).
        """
        times, sigmas, scanned = timing
        owner = np.concatenate([np.full(len(c.radii), t, np.int64)
                                for t, c in zip(accepted, circles)])
        centres = np.concatenate([c.centres for c in circles]).reshape(-1, 2)
        radii = np.concatenate([c.radii for c in circles])
        cluster = np.concatenate([c.cluster for c in circles]).astype(np.int64)
        # each trial's scanned circles, then those carried (no measurements: next_scan)
        fresh = np.concatenate([np.arange(len(c.radii)) < count
                                for c, count in zip(circles, scanned)]).astype(bool)
        width = int(cluster.max(initial=0)) + 1
        self.tracks, measured = track_kalman_clusters(
            self.tracks, times, sigmas, centres[fresh],
            (owner * width + cluster)[fresh], radii[fresh], seen_at, self.params,
            trials=(owner[fresh], accepted))
        measured, at, keys = list(measured), 0, []
        for trial, c, count in zip(accepted.tolist(), circles, scanned):
            keys += measured[at:at + count]
            at += count
            keys += self.carried_keys.pop(trial, [])[:len(c.radii) - count]
        kept = np.flatnonzero(~np.isin(self.owner, accepted))
        circle_owner = np.concatenate([self.owner[kept], owner])
        order = np.argsort(circle_owner, kind='stable')
        self.owner = circle_owner[order]
        self.centres = np.concatenate([self.centres[kept], centres])[order]
        self.radii = np.concatenate([self.radii[kept], radii])[order]
        self.cluster = np.concatenate([self.cluster[kept], cluster])[order]
        old_keys = self.circle_keys
        every = [old_keys[i] for i in kept.tolist()] + keys
        self.circle_keys = [every[i] for i in order.tolist()]
        row = {key: i for i, key in enumerate(self.tracks.keys)}       # -1: the track is gone
        self.track = np.array([row.get(key, -1) for key in self.circle_keys],
                              np.int64).reshape(-1)

    def _view(self, time: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``scan_view`` of every track at ``time``, once per cycle and table."""
        if self.viewed[0] != time or self.viewed[1] is not self.tracks:
            self.viewed = (time, self.tracks, scan_view(self.tracks, time))
        return self.viewed[2]

    def _of_circles(self, values: np.ndarray, rows: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Return per-track ``values`` of circles ``rows``' tracks (``fill``: a track gone)."""
        track = self.track[rows]
        if not len(values):
            return np.full(track.shape + values.shape[1:], fill)
        known = (track >= 0).reshape((-1,) + (1,) * (values.ndim - 1))
        return np.where(known, values[np.maximum(track, 0)], fill)

    def _rows(self, rows: np.ndarray) -> TrackTable:
        t = self.tracks
        return TrackTable(tuple(t.keys[i] for i in rows), t.positions[rows], t.stamps[rows],
                          t.anchors[rows], t.last_change[rows], t.velocities[rows], t.serial,
                          t.walked()[rows])

    # ------------------------------------------------------------------ per cycle

    def _record(self, time: float, poses: np.ndarray) -> None:
        """
        Append the trials' poses at ``time``, and their yaw unwrapped.

        The yaw as ``np.unwrap`` over the whole history gives it, bit for bit, one step at a
        time: each step's correction (to the shorter arc, +-pi towards its sign) added to the
        running sum in order, as its cumulative sum adds them.
        """
        count = len(self.times)
        if count == self.history.shape[1]:
            grown = np.zeros((self.trials, 2 * count, 3))
            grown[:, :count] = self.history
            self.history = grown
            wider = np.zeros((self.trials, 2 * count))
            wider[:, :count] = self.yaw
            self.yaw = wider
        poses = np.asarray(poses, float)[:, :3]
        yaw = poses[:, 2]
        if count:
            step = yaw - self.history[:, count - 1, 2]
            shorter = np.mod(step + math.pi, 2.0 * math.pi) - math.pi
            np.copyto(shorter, math.pi, where=(shorter == -math.pi) & (step > 0.0))
            correction = shorter - step
            np.copyto(correction, 0.0, where=np.abs(step) < math.pi)
            self.unwrapping = correction if count == 1 else self.unwrapping + correction
            self.yaw[:, count] = yaw + self.unwrapping
        else:
            self.yaw[:, 0] = yaw
        self.history[:, count] = poses
        self.times.append(float(time))

    def _padded(self, rows: np.ndarray, *values: np.ndarray) -> Tuple[np.ndarray, ...]:
        """Spread per-circle ``values`` of ``rows`` (trial order) over ``(T, M, ...)``."""
        owner = self.owner[rows]
        counts = np.bincount(owner, minlength=self.trials)
        width = int(counts.max(initial=0))
        slot = np.arange(len(rows)) - (np.cumsum(counts) - counts)[owner]
        out = []
        for value, fill in zip(values, (PAD_CENTRE, 0.0, 0.0, math.inf, 0.0)):
            array = np.full((self.trials, width) + value.shape[1:], fill)
            array[owner, slot] = value
            out.append(array)
        return tuple(out)

    def observe_batch(self, time: float, poses: np.ndarray, running: Optional[np.ndarray] = None,
                      distance_mode: str = 'center', extrapolate: bool = False
                      ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Record the poses at ``time`` [s]; return what each trial's planner knows then.

        As ``ScanSensor.observe`` for every trial: the nearest circle of each cluster of the
        trial's last scan (``distance_mode`` as the planner's), its radius and its cluster's
        track velocity at ``time``, moved on from mid-sweep to ``time`` with ``extrapolate``.

        Parameters
        ----------
        time
            Cycle time [s].
        poses
            ``(T, 3)`` axle poses x, y, yaw [m, m, rad].
        running
            ``(T,)`` bool, the trials still running (None: all); the others are not scanned
            and see nothing.
        distance_mode, extrapolate
            ``PlannerParams.distance_mode``; ``moving_obstacles == 'predict'``.

        Returns
        -------
        tuple of numpy.ndarray
            Centres ``(T, M, 2)`` [m], radii ``(T, M)`` [m], velocities ``(T, M, 2)`` [m/s],
            padded (module docstring).

        """
        running = (np.ones(self.trials, bool) if running is None
                   else np.asarray(running, bool).reshape(self.trials))
        self._record(time, poses)
        if time >= self.next_scan - 1e-9:
            active = np.flatnonzero(running)
            if len(active):
                self._scan(time, active)
            self.next_scan += self.period
        rows = np.flatnonzero(running[self.owner])
        owner = self.owner[rows]
        position = np.asarray(poses, float)[owner]
        rho = np.hypot(self.centres[rows, 0] - position[:, 0],
                       self.centres[rows, 1] - position[:, 1])
        if distance_mode == 'surface':
            rho = rho - self.radii[rows]
        # nearest_in_cluster per trial: each trial's rows in chain order, in trial order
        order = np.argsort(owner, kind='stable')
        group = owner[order] * (int(self.cluster.max(initial=0)) + 1) + self.cluster[rows][order]
        keep = rows[order[nearest_rows(rho[order], group, self.params.scan_wall_sides)]]
        velocities = self._of_circles(self._view(time)[0], keep)
        centres = self.centres[keep]
        if extrapolate:
            centres = centres + velocities * np.maximum(time - self.seen_at[self.owner[keep]],
                                                        0.0)[:, None]
        return self._padded(keep, centres, self.radii[keep], velocities)

    def filter_view(self, time: float) -> tuple:
        """
        Return what the safety filter sees at ``time``: every circle of each trial's last scan.

        As ``ScanSensor.filter_view``: centres ``(T, M, 2)`` as scanned, radii ``(T, M)``,
        their clusters' track velocities at ``time`` ``(T, M, 2)`` (padded), each scan's age
        ``time - stamp`` ``(T,)`` [s] (a float for one trial, as the one-trial sensor's),
        False (no walls beyond those the scans saw), None (every entry valid: padding is a
        zero disc far away), the time since each circle's track last walked ``(T, M)`` [s]
        (inf: never) and its track's position sigma ``(T, M)`` [m] (0 without Kalman tracks).
        """
        rows = np.arange(len(self.owner))
        velocities, sigmas = self._view(time)
        age = time - self.stamp
        centres, radii, velocities, since, sigmas = self._padded(
            rows, self.centres, self.radii, self._of_circles(velocities, rows),
            time - self._of_circles(self.tracks.walked(), rows, -math.inf),
            self._of_circles(sigmas, rows))
        return (centres, radii, velocities, age if self.trials > 1 else float(age[0]), False,
                None, since, sigmas)
