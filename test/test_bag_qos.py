"""
QoS profiles of a bag through rosbags' ``parse_qos`` / ``dump_qos_v9``, which are not public.

They live in ``rosbags.rosbag2.metadata`` but not in ``rosbags.rosbag2.__all__``, so a release
may change or drop them without notice: rosbags is pinned (constraints.txt) and these tests
hold their behaviour against profiles written out by hand (rmw's enum values, rosbag2's
version-9 names), so an upgrade that changes either fails here first.
"""

from importlib.metadata import version

from helpers import REPO
import pytest
from ripf_nav.io.bag.model import offered_qos
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

INFINITE = {'sec': 9223372036, 'nsec': 854775807}
#: What rosbag2 (Jazzy) writes for a remote best-effort publisher seen through discovery.
POSE_V9 = {'history': 'unknown', 'depth': 0, 'reliability': 'best_effort',
           'durability': 'volatile', 'deadline': INFINITE, 'lifespan': INFINITE,
           'liveliness': 'automatic', 'liveliness_lease_duration': INFINITE,
           'avoid_ros_namespace_conventions': False}
#: The same policies as rosbag2 before version 9 wrote them: rmw's numbers.
POSE_V8 = dict(POSE_V9, history=3, reliability=2, durability=2, liveliness=1)


def test_rosbags_is_the_pinned_version():
    pins = dict(line.split('==') for line in (REPO / 'constraints.txt').read_text().split()
                if '==' in line)
    assert version('rosbags') == pins['rosbags'] == '0.11.9'


def test_parse_qos_reads_names_and_numbers_into_rmw_enums():
    (named,) = parse_qos([POSE_V9])
    (numbered,) = parse_qos([POSE_V8])
    assert named == numbered == Qos(
        QosHistory.UNKNOWN, 0, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
        QosTime(9223372036, 854775807), QosTime(9223372036, 854775807),
        QosLiveliness.AUTOMATIC, QosTime(9223372036, 854775807), False)
    assert parse_qos('') == [] == parse_qos([])
    (unknown,) = parse_qos([dict(POSE_V9, reliability='sometimes', durability=99)])
    assert (unknown.reliability, unknown.durability) == (QosReliability.UNKNOWN,
                                                         QosDurability.UNKNOWN)


@pytest.mark.parametrize('liveliness, name', [(0, 'system_default'), (1, 'automatic'),
                                              (2, 'manual_by_node'), (3, 'manual_by_topic'),
                                              (4, 'unknown'), (5, 'best_available')])
def test_dump_qos_v9_writes_rosbag2s_names(liveliness, name):
    (qos,) = parse_qos([dict(POSE_V8, liveliness=liveliness)])
    assert dump_qos_v9([qos]) == [dict(POSE_V9, liveliness=name)]


def test_offered_qos_of_channel_yaml_and_metadata_lists():
    latched = dict(POSE_V9, history='keep_last', depth=1, reliability='reliable',
                   durability='transient_local')
    channel_yaml = ('- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n'
                    '  deadline: {sec: 9223372036, nsec: 854775807}\n'
                    '  lifespan: {sec: 9223372036, nsec: 854775807}\n  liveliness: 1\n'
                    '  liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}\n'
                    '  avoid_ros_namespace_conventions: false\n')
    assert offered_qos(channel_yaml) == (latched,)
    assert offered_qos([POSE_V9, POSE_V8]) == (POSE_V9, POSE_V9)
    for unreadable in ('', '  ', '[: not yaml', 'just a string', [{'depth': 1}], None, 7):
        assert offered_qos(unreadable) == ()
