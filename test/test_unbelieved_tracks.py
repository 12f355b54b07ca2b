"""
Bad input (issue 18): a track too fast to believe is a person standing where she was measured.

Her disc is grown by the acceleration bound, and the track's event is logged once.

The oracle is the filter's own rule for a velocity it does not believe (NaN or above
``max_track_speed``: zero velocity, ``moving``, so the disc grows): the session, fed a marker
that jumps or speeds up beyond 3 m/s, must filter exactly as the kernel does with that rule.
"""

import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.perception.kalman_tracks import (KalmanTable, KalmanTrackParams, tracks_at,
                                                    update_kalman_tracks)
from ripf_nav.core.perception.obstacle_tracks import TrackParams, TrackTable, update_tracks
from ripf_nav.core.perception.pose_checks import Pose2D
from ripf_nav.core.safety.filter_scalar_kernel import safety_filter
from ripf_nav.core.session import NavigationSession

KEY = 'people/0'


def _session_filter(tracker: str, positions):
    """Return a standing robot's session fed 10 Hz lists of one marker, its filter's view."""
    session = NavigationSession(PlannerParams(obstacle_tracker=tracker))
    session.set_goal(5.0, 0.0, 'world', 0.0)
    for k, centre in enumerate(positions):
        stamp = 0.1 * k
        assert session.set_obstacles([centre], [0.25], [KEY], np.array([stamp])) is None
        for j in range(5):
            session.on_pose(Pose2D(0.0, 0.0, 0.0, stamp + 0.02 * j), 'world', stamp + 0.02 * j)
    obstacles, latency = session.safety_view
    return session, obstacles, latency


@pytest.mark.parametrize('tracker', ['difference', 'kalman'])
def test_a_marker_jumping_faster_than_believable_is_a_person_standing_where_seen(tracker):
    # the id hops 0.6 m every list (6 m/s): each list restarts it, walked at that stamp
    hops = [(1.2, 0.6 if k % 2 else 0.0) for k in range(30)]
    session, obstacles, latency = _session_filter(tracker, hops)
    assert obstacles.velocities.tolist() == [[0.0, 0.0]]
    assert obstacles.centres.tolist() == [list(hops[-1])]
    assert obstacles.moving.tolist() == [True]              # the disc grows
    safety, stopping = session.safety_settings
    rule = obstacles._replace(velocities=np.array([[np.nan, np.nan]]), moving=np.array([False]))
    expected = safety_filter((0.22, 0.0), (0.0, 0.0, 0.0), 0.0, latency, 0.02, rule,
                             session.params.robot_radius, (0.22, 2.84), stopping, safety)
    assert session.safety_state == expected.state == 'slowed'
    assert session.safety_limited_v == pytest.approx(0.22 - expected.v, abs=1e-12)
    # the restarts say so, once each, in the events the node logs per track
    assert any(event.startswith(f'track {KEY} restarted: implied speed')
               for event in session.track_events)


def test_a_restarted_difference_track_walked_at_its_stamp():
    params = TrackParams()
    table, _, _ = update_tracks(TrackTable.empty(), 0.0, [KEY], [[0.0, 0.0]], params)
    table, velocities, events = update_tracks(table, 0.1, [KEY], [[1.0, 0.0]], params)
    assert velocities.tolist() == [[0.0, 0.0]] and table.walked().tolist() == [0.1]
    assert events == (f'track {KEY} restarted: implied speed 9.9 m/s > 3.0',)


def test_a_kalman_list_speeding_past_the_bound_is_not_believed_and_logged_once():
    params = KalmanTrackParams()
    table, x, logged, reported = KalmanTable.empty(), 0.0, [], []
    for k in range(40):                 # 2 m/s, then +0.1 m/s per list up to 4 m/s
        speed = min(2.0 + 0.1 * max(k - 10, 0), 4.0)
        x += 0.1 * speed
        table, velocities, _, events = update_kalman_tracks(
            table, 0.1 * k, [KEY], [[x, 0.0]], params)
        logged += [event for event in events if 'not believed' in event]
        reported.append(float(velocities[0, 0]))
        estimate = float(table.states[0, 2])
        if estimate > params.max_track_speed:
            assert reported[-1] == 0.0 and table.walked().tolist() == [0.1 * k]
            assert tracks_at(table, 0.1 * k + 0.05, params).velocities.tolist() == [[0.0, 0.0]]
        else:
            assert reported[-1] == estimate or reported[-1] == 0.0
    assert max(reported) > 2.5                   # believed below the bound
    assert reported[-1] == 0.0                   # not above it
    assert len(logged) == 1 and logged[0].startswith(f'track {KEY}: velocity 3.')
    # a late list (an older stamp) changes nothing, not even when she last walked
    late, _, _, events = update_kalman_tracks(table, 3.0, [KEY], [[x - 1.0, 0.0]], params)
    assert late.walked().tolist() == table.walked().tolist() == [0.1 * 39] and not events
    assert np.array_equal(late.states, table.states)


def test_a_scan_track_speeding_past_the_bound_is_logged_once_through_the_session_path():
    from ripf_nav.core.perception.obstacle_view import empty_scan_tracks, track_kalman_clusters
    params = PlannerParams()
    tracks, x, logged, estimates = empty_scan_tracks(params), 0.0, [], []
    for k in range(60):                 # a cluster at 2 m/s, then +0.1 m/s per 5 Hz scan
        speed = min(2.0 + 0.1 * max(k - 10, 0), 4.0)
        x += 0.2 * speed
        events = []
        tracks, keys = track_kalman_clusters(
            tracks, np.array([0.2 * k]), np.array([0.02]), np.array([[x, 0.0]]),
            np.array([0]), np.array([0.25]), 0.2 * k, params, events=events)
        logged += [event for event in events if 'not believed' in event]
        estimates.append(float(np.hypot(*tracks.states[0, 2:])))
    assert max(estimates) > 3.0                  # the gate let the track follow her
    assert len(logged) == 1 and logged[0].startswith(f'track {keys[0]}: velocity 3.')
