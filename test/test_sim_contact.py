"""
The simulated robot reports contact with the true world on ``diagnostics`` (issue 18, item 6).

A real ``sim_robot_node`` runs a scenario written here with a static obstacle straight ahead
and a wall behind; the test drives it with ``cmd_vel`` and reads its diagnostics.  The oracle
is the scenario's geometry: the robot's disc (R = 0.105 m) first touches the obstacle's at
x = 0.5 - 0.1 - 0.105 and stands 0.295 m from it at the start.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
import pytest
from ripf_nav.ros.qos import COMMAND_QOS
from ros_helpers import Peer, start_node, stop_node

pytestmark = pytest.mark.ros
TIMEOUT = 30.0   # [s] for each wait on a loaded machine
ROBOT_RADIUS = 0.105
CONTACT_X = 0.5 - 0.1 - ROBOT_RADIUS

SCENARIO = """
name: post_ahead
frame_id: world
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 3.0, y: 0.0}
obstacles:
  - {x: 0.5, y: 0.0, radius: 0.1}
walls: [[-0.6, -1.0, -0.6, 1.0]]
"""


def sim_values(array):
    """Return the sim's diagnostics key/values of one message, or None."""
    for status in array.status:
        if status.name == 'ripf_sim_robot: controller':
            return {kv.key: kv.value for kv in status.values}
    return None


def run_sim(tmp_path, speed, until, scenario=SCENARIO):
    """Drive the sim at ``speed`` [m/s] until ``until(reports)``; return the last values."""
    path = tmp_path / 'post.yaml'
    path.write_text(scenario)
    peer = Peer('contact_listener')
    reports = []
    peer.node.create_subscription(
        DiagnosticArray, 'diagnostics',
        lambda msg: reports.append(sim_values(msg)) if sim_values(msg) else None, COMMAND_QOS)
    command = peer.node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
    # the node's own time (publish_clock): fixed 10 ms ticks put the first contact within a tick
    process = start_node('sim_robot_node', '-p', f'scenario:={path}', '-p', 'publish_scan:=false',
                         '-p', 'publish_clock:=true')
    twist = Twist()
    twist.linear.x = speed
    try:
        assert peer.wait_matched((command,), also=lambda: bool(reports)), 'sim not up'
        assert peer.spin_until(lambda: (command.publish(twist), until(reports))[1],
                               TIMEOUT), reports[-1:]
    finally:
        code, output = stop_node(process)
        peer.close()
    assert code == 0, output
    return reports[-1]


def test_driving_into_a_post_reports_a_moving_contact_where_the_discs_touch(tmp_path):
    values = run_sim(tmp_path, 0.2, lambda r: r[-1]['contact_moving'] == 'True')
    assert values['contact'] == 'True'
    assert float(values['min_clearance_m']) <= 0.0
    # first contact where the discs touch: within one 10 ms tick at <= 0.22 m/s
    assert abs(float(values['contact_x']) - CONTACT_X) < 0.005, values
    assert abs(float(values['contact_y'])) < 0.01, values


def test_standing_clear_reports_no_contact_and_the_true_clearance(tmp_path):
    # zero commands: two reports (about 2 s) of a robot standing at the start
    values = run_sim(tmp_path, 0.0, lambda r: len(r) >= 2)
    assert values['contact'] == 'False' and values['contact_moving'] == 'False'
    assert 'contact_x' not in values
    assert float(values['min_clearance_m']) == pytest.approx(0.5 - 0.1 - ROBOT_RADIUS, abs=2e-3)


@pytest.mark.parametrize('post_x, moving', [(-0.15, False), (0.15, True)])
def test_driving_out_of_a_disc_it_stands_in_is_not_a_moving_contact(tmp_path, post_x, moving):
    # the robot starts inside a post's disc (as after a person walked into it at rest) and
    # drives forward: out of a post behind it (the clearance grows: the contact stays
    # stationary), into one ahead of it (deeper: a contact while moving)
    scenario = SCENARIO.replace('{x: 0.5, y: 0.0, radius: 0.1}', f'{{x: {post_x}, y: 0.0, '
                                'radius: 0.1}').replace('[[-0.6, -1.0, -0.6, 1.0]]', '[]')

    def driven_two_seconds(reports):
        # from the first report with the commands flowing (discovery may take seconds)
        fresh = [float(r['sim_time_s']) for r in reports if r['command_fresh'] == 'True']
        return reports[-1]['contact_moving'] == 'True' or (
            bool(fresh) and float(reports[-1]['sim_time_s']) > fresh[0] + 2.0)

    values = run_sim(tmp_path, 0.2, driven_two_seconds, scenario)
    assert values['contact'] == 'True'
    assert values['contact_moving'] == str(moving), {k: values[k] for k in (
        'contact_x', 'min_clearance_m', 'command_fresh', 'sim_time_s')}
    if not moving:   # it drove out (the controller's start-up creeps back about 1 cm first)
        assert float(values['min_clearance_m']) > 0.15 - 0.1 - ROBOT_RADIUS - 0.02
