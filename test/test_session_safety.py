"""
The passive-safety filter in the node's session (issue 18, item 2): the last layer on the command.

The session is driven here as the node drives it, by poses and ``obstacles`` lists with their
receipt times, and closed through an ideal unicycle (the command is the robot's velocity until
the next pose).  Oracles: the geometry of the people's discs (a contact is a robot body within a
person's), the closed-form speed of poses on a line, and the filter's own rule for the state.
"""

from dataclasses import replace
import math

import numpy as np
import pytest
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.session import MIN_SPEED_SPAN, NavigationSession, Pose2D, SPEED_WINDOW

ROBOT = 0.105
PERSON = 0.2
POSE_RATE = 100.0
MARKER_RATE = 10.0


def drive(params, person_start, person_velocity, seconds=12.0, marker_delay=0.0,
          goal=(4.0, 0.0), receipt_delay=None):
    """
    Run the session on a unicycle towards ``goal`` with one walking person; return the log.

    The person is an ``obstacles`` marker (``people/0``) sent at 10 Hz, stamped when seen and
    received ``marker_delay`` later; each pose is received ``receipt_delay[k]`` after its
    stamp (default 0).  Returns rows (t, x, y, v_command, gap) with gap the robot body to
    person surface distance, and the session.
    """
    session = NavigationSession(params)
    assert session.set_goal(*goal, 'world', 0.0) is None
    x = y = yaw = 0.0
    rows = []
    dt = 1.0 / POSE_RATE
    every = int(round(POSE_RATE / MARKER_RATE))
    person_start = np.asarray(person_start, float)
    person_velocity = np.asarray(person_velocity, float)
    for k in range(int(seconds * POSE_RATE)):
        t = k * dt
        if k % every == 0 and t >= marker_delay:
            seen = t - marker_delay
            centre = person_start + person_velocity * seen
            assert session.set_obstacles(centre[None], [PERSON], ['people/0'],
                                         np.array([seen])) is None
        now = t if receipt_delay is None else t + receipt_delay[k]
        command, rejection = session.on_pose(Pose2D(x, y, yaw, t), 'world', now)
        assert rejection is None
        if command is None:
            break
        v, omega = command
        person = person_start + person_velocity * t
        rows.append((t, x, y, v, math.hypot(x - person[0], y - person[1]) - PERSON - ROBOT))
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        yaw += omega * dt
        if session.goal is None:
            break
    return np.array(rows), session


def moving_contacts(rows):
    """Rows where the robot body overlaps the person while it is commanded to move."""
    return rows[(rows[:, 4] <= 0.0) & (rows[:, 3] > 0.02)]


def test_a_person_walking_at_the_robot_from_close_is_never_touched_while_it_moves():
    # from 3 m at 0.8 m/s: it turns out of her lane (about 2.4 s), checked against her
    # nominal walk while leaving (rule (b)); the planner alone, seeing her where she was last
    # seen (moving_obstacles static), drives into her
    params = PlannerParams(method='ri-apf', moving_obstacles='static')
    rows, _ = drive(params, (3.0, 0.0), (-0.8, 0.0), seconds=25.0)
    assert len(moving_contacts(rows)) == 0
    assert rows[:, 4].min() > 0.0, rows[:, 4].min()
    off, _ = drive(replace(params, safety_filter=False), (3.0, 0.0), (-0.8, 0.0), seconds=25.0)
    assert len(moving_contacts(off)) > 0                # the same run without the filter


@pytest.mark.parametrize('moving_obstacles', ['static', 'predict'])
def test_a_person_walking_at_the_robot_from_further_finds_it_out_of_her_lane(moving_obstacles):
    # from 6 m at 1.0 m/s her lane (yield_horizon 6 s) reaches the robot in time to step out
    params = PlannerParams(method='ri-apf', moving_obstacles=moving_obstacles)
    rows, session = drive(params, (6.0, 0.0), (-1.0, 0.0), seconds=25.0)
    assert rows[:, 4].min() > 0.0, rows[:, 4].min()
    assert session.state == 'GOAL_REACHED'
    if moving_obstacles == 'static':                    # the planner alone drives into her
        off, _ = drive(replace(params, safety_filter=False), (6.0, 0.0), (-1.0, 0.0),
                       seconds=25.0)
        assert len(moving_contacts(off)) > 0


def test_every_filtered_command_is_finite_within_the_limits_and_never_backwards():
    params = PlannerParams(method='ri-apf')
    rows, _ = drive(params, (2.0, 0.3), (-0.6, 0.0), seconds=6.0)
    assert np.all(np.isfinite(rows)) and len(rows) > 100
    assert np.all((rows[:, 3] >= 0.0) & (rows[:, 3] <= params.v_max))


def test_an_older_sighting_of_the_person_makes_the_filter_slow_down_sooner():
    # the same walk, the markers received 0.4 s after they were seen: the person may have
    # walked on by then, so the robot must stop further out (the latency grows by the age)
    params = PlannerParams(method='ri-apf', yield_horizon=0.0)     # passive check alone
    fresh, _ = drive(params, (3.0, 0.0), (-0.5, 0.0), seconds=5.0)
    late, _ = drive(params, (3.0, 0.0), (-0.5, 0.0), seconds=5.0, marker_delay=0.4)

    def first_limit(rows):
        return rows[np.argmax(rows[:, 3] < 0.9 * params.v_max), 0]

    assert len(moving_contacts(fresh)) == 0 and len(moving_contacts(late)) == 0
    assert first_limit(late) < first_limit(fresh)


def test_the_measured_speed_is_the_pose_streams_and_v_max_until_it_spans_enough():
    session = NavigationSession(PlannerParams())
    session.set_goal(5.0, 0.0, 'world', 0.0)
    yaw = 0.3
    speed = 0.15
    seen = []
    for k in range(40):
        t = 0.01 * k
        d = speed * t
        session.on_pose(Pose2D(d * math.cos(yaw), d * math.sin(yaw), yaw, t), 'world', t)
        seen.append((t, session.measured_speed(yaw)))
    assert all(v == session.params.v_max for t, v in seen if t < MIN_SPEED_SPAN - 1e-9)
    assert all(v == pytest.approx(speed, abs=1e-9) for t, v in seen if t >= MIN_SPEED_SPAN)
    poses = session.speed_poses
    assert poses[-1][0] - poses[0][0] <= SPEED_WINDOW + 1e-9
    # a restarted pose source (stamps back by 10 s): the speed starts over
    session.on_pose(Pose2D(0.0, 0.0, yaw, -10.0), 'world', 0.5)
    assert session.measured_speed(yaw) == session.params.v_max


def test_off_is_the_session_of_before_and_says_so():
    on, session_on = drive(PlannerParams(method='ri-apf'), (3.0, 3.0), (0.0, 0.0), seconds=3.0)
    off, session_off = drive(PlannerParams(method='ri-apf', safety_filter=False), (3.0, 3.0),
                             (0.0, 0.0), seconds=3.0)
    # a person standing far off the route: nothing to filter, the commands are the same
    assert np.array_equal(on[:, 3], off[:, 3])
    assert session_off.diagnostics(3.0)['safety'] == 'off'
    assert session_on.diagnostics(3.0)['safety'] == 'free'
    assert session_on.diagnostics(3.0)['safety_limited_v'] == 0.0


def test_the_filter_depends_on_stamps_not_on_when_the_poses_arrive():
    # bag replay feeds the recorder's receipt times, a few ms off the planner's: the filter
    # must take the same decisions whatever the receipt times (within pose_latency)
    params = PlannerParams(method='ri-apf', moving_obstacles='static')
    rng = np.random.default_rng(5)
    runs = [drive(params, (3.0, 0.0), (-0.8, 0.0), seconds=8.0,
                  receipt_delay=rng.uniform(0.0, 0.015, 800))[0] for _ in range(2)]
    assert np.array_equal(runs[0], runs[1])
    assert (runs[0][:, 3] < 0.9 * params.v_max).sum() > 50      # and the filter did act


def test_predicted_people_are_placed_at_the_poses_stamp_not_at_its_arrival():
    # moving_obstacles predict (the default) places a walking person where she is at a time:
    # with predict_at_stamp, the pose's stamp, so receipt times a few ms apart (the planner's
    # and the recorder's) give the same commands, bit for bit; at the receipt time they do not
    rng = np.random.default_rng(7)
    delays = [rng.uniform(0.0, 0.015, 800) for _ in range(2)]

    def runs(params):
        return [drive(params, (3.0, 0.0), (-0.8, 0.0), seconds=8.0, receipt_delay=d)[0]
                for d in delays]

    stamped = runs(PlannerParams(method='ri-apf'))
    assert PlannerParams().moving_obstacles == 'predict' and PlannerParams().predict_at_stamp
    assert np.array_equal(stamped[0], stamped[1])
    assert len(moving_contacts(stamped[0])) == 0
    received = runs(PlannerParams(method='ri-apf', predict_at_stamp=False))
    assert not np.array_equal(received[0][:, 3:], received[1][:, 3:])


@pytest.mark.parametrize('start, speed', [((3.0, 0.0), -0.8), ((6.0, 0.0), -1.0)])
def test_with_kalman_list_tracks_a_walker_has_a_sigma_and_is_never_touched_while_it_moves(
        start, speed):
    # obstacle_tracker kalman: the lists' tracks carry a covariance, which grows her disc
    params = PlannerParams(method='ri-apf', obstacle_tracker='kalman')
    rows, session = drive(params, start, (speed, 0.0), seconds=25.0)
    assert len(moving_contacts(rows)) == 0
    assert rows[:, 4].min() > 0.0, rows[:, 4].min()
    assert session.state == 'GOAL_REACHED'
    session = drive(params, start, (speed, 0.0), seconds=1.0)[1]
    obstacles, _ = session.safety_view
    assert obstacles.moving[0] and obstacles.position_std[0] > 0.0
    assert obstacles.velocities[0] == pytest.approx((speed, 0.0), abs=0.05)
