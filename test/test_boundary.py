"""
The import boundaries, each checked in a fresh interpreter: what a layer must not load.

- ``ripf_nav.core`` (every module of every room) and the CLI's entry: no rclpy, no message
  package, no matplotlib (figures are ``report/``'s, loaded by the subcommands that draw);
- the bag layer and ``ripf-nav bag``: no rclpy, no message package (they run on a machine
  without ROS);
- the Monte-Carlo path and the scalar kernel: no matplotlib, no tqdm, no rclpy (progress and
  plotting are the CLI's).

``test_ros_free`` goes further for core/ and io/: it blocks rclpy and shows they still import.
"""

from import_checks import forbidden_in, modules_loaded_by
import pytest

ROS_AND_MESSAGES = ('rclpy', 'rosidl_parser', '*_msgs')

CASES = {
    'core and the cli entry': ({'walk': ('ripf_nav.core',), 'modules': ('ripf_nav.cli.main',)},
                               ROS_AND_MESSAGES + ('matplotlib',),
                               ('ripf_nav.core.planning.batched_kernel',
                                'ripf_nav.core.simulation.bench_runs',
                                'ripf_nav.core.perception.obstacle_tracks',
                                'ripf_nav.core.safety.guard',
                                'ripf_nav.core.control.velocity_tracking', 'numpy')),
    'bag layer and bag cli': ({'walk': ('ripf_nav.io.bag',), 'modules': ('ripf_nav.cli.bag',)},
                              ROS_AND_MESSAGES,
                              ('ripf_nav.io.bag.reader', 'ripf_nav.io.bag.writer', 'mcap')),
    'monte carlo and scalar kernel': ({'modules': ('ripf_nav.core.simulation.monte_carlo',
                                                   'ripf_nav.core.simulation.bench_runs',
                                                   'ripf_nav.core.planning.scalar_kernel')},
                                      ('matplotlib', 'tqdm', 'rclpy'),
                                      ('ripf_nav.core.planning.batched_kernel',)),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_layer_loads_nothing_it_must_not(case):
    what, forbidden, expected = CASES[case]
    loaded = modules_loaded_by(**what)
    assert set(expected) <= set(loaded)     # the walk reached the modules, not only the top
    assert forbidden_in(loaded, forbidden) == []


def test_the_check_sees_a_forbidden_module():
    loaded = modules_loaded_by(modules=('ripf_nav.ros.qos', 'json'))
    assert 'rclpy' in forbidden_in(loaded, ROS_AND_MESSAGES)
    assert forbidden_in(['geometry_msgs.msg', 'numpy', 'rclpy_message_converter'],
                        ROS_AND_MESSAGES) == ['geometry_msgs.msg']
