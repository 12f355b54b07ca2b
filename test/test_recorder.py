"""
recorder_node as a process over loopback DDS: what it writes must read back with two libraries.

The recorder runs as ``python -m ripf_nav.ros.recorder`` (works before the console script is
installed); the test publishes from its own rclpy Context. The bag is read with rosbags (reader and
type store) and, independently, with ``mcap`` + ``mcap_ros2`` (the round-trip oracle).
"""

import os
import shutil
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist
from helpers import by_topic, count_on_disk, messages_on_disk, read_with_mcap, read_with_rosbags
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition
from ripf_nav.ros.qos import CLOCK_QOS, COMMAND_QOS, GOAL_QOS, LATCHED_QOS, POSE_QOS
from ros_helpers import cylinder_markers, Peer
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray
import yaml

POSE_RATE = 100.0      # [Hz]
POSE_SECONDS = 2.0     # [s]
CMD_EVERY = 5          # one Twist per this many poses (20 Hz)
FLUSH_PERIOD = 0.5     # [s]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def start_recorder(output, *ros_args, log_path):
    """Start the recorder as a user would, output to ``log_path`` (no pipe to fill)."""
    log = open(log_path, 'w')
    command = [sys.executable, '-m', 'ripf_nav.ros.recorder', '--ros-args',
               '-p', f'output:={output}', '-p', f'flush_period:={FLUSH_PERIOD}', *ros_args]
    try:
        return subprocess.Popen(command, env=dict(os.environ), stdout=log,
                                stderr=subprocess.STDOUT, text=True)
    finally:
        log.close()


def finish(process, sig, timeout=15.0):
    """Send ``sig`` and wait for the exit code (kill if it hangs, so the test cannot)."""
    process.send_signal(sig)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        raise


class LoopPublisher:
    """The test's side of the loop: pose (sensor data), cmd_vel (reliable), obstacles (latched)."""

    def __init__(self):
        self.peer = Peer('recorder_test_peer')
        node = self.peer.node
        self.pose_pub = node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        self.cmd_pub = node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
        self.obstacle_pub = node.create_publisher(MarkerArray, 'obstacles', LATCHED_QOS)
        self.poses_sent = []    # (x, monotonic send time)
        self.cmds_sent = []

    def publish_obstacles(self):
        self.obstacle_pub.publish(cylinder_markers([(1.0, 2.0, 0.3), (-1.5, 0.5, 0.25)]))

    def wait_for_recorder(self, process, timeout=15.0):
        """Until the recorder's subscriptions have matched all three publishers."""
        matched = self.peer.wait_matched((self.pose_pub, self.cmd_pub, self.obstacle_pub),
                                         timeout=timeout)
        assert process.poll() is None, 'recorder exited early'
        assert matched, 'recorder did not subscribe to pose, cmd_vel and obstacles'

    def publish_loop(self, seconds):
        """Poses at POSE_RATE, a Twist every CMD_EVERY poses, for ``seconds``."""
        start = time.monotonic()
        n = 0
        while time.monotonic() - start < seconds:
            k = len(self.poses_sent)
            pose = PoseStamped()
            pose.header.frame_id = 'world'
            pose.header.stamp = self.peer.node.get_clock().now().to_msg()
            pose.pose.position.x = 0.01 * k
            pose.pose.position.y = -0.5
            pose.pose.orientation.w = 1.0
            self.pose_pub.publish(pose)
            self.poses_sent.append((pose.pose.position.x, time.monotonic()))
            if k % CMD_EVERY == 0:
                cmd = Twist()
                cmd.linear.x = 0.001 * len(self.cmds_sent)
                cmd.angular.z = -0.5
                self.cmd_pub.publish(cmd)
                self.cmds_sent.append(cmd.linear.x)
            n += 1
            time.sleep(max(0.0, start + n / POSE_RATE - time.monotonic()))

    def close(self):
        self.peer.close()


@pytest.fixture
def loop():
    publisher = LoopPublisher()
    yield publisher
    publisher.close()


def decoded_with_rosbags(bag):
    """``({topic: [(log_time, message)]}, {topic: connection})``: rosbags' Reader, type store."""
    connections, messages = read_with_rosbags(bag, TYPESTORE)
    return by_topic(messages), connections


@pytest.mark.ros
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_records_loop_and_finalises_on_signal(tmp_path, loop, sig):
    bag = tmp_path / 'bag'
    loop.publish_obstacles()                     # before the recorder exists: a late joiner
    t_begin = time.time_ns()
    process = start_recorder(bag, log_path=tmp_path / 'recorder.log')
    try:
        loop.wait_for_recorder(process)
        loop.publish_loop(POSE_SECONDS)
        # in-flight messages land: wait until a flush has put every (reliable) command on disk
        assert loop.peer.spin_until(lambda: count_on_disk(
            bag / 'bag_0.mcap', '/cmd_vel') == len(loop.cmds_sent), 20.0)
    finally:
        code = finish(process, sig)
    t_end = time.time_ns()
    log = (tmp_path / 'recorder.log').read_text()
    assert code == 0, log

    # metadata.yaml: rosbag2 version 9 over MCAP, offered QoS as the publishers offer it.
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag_0.mcap']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {'/pose', '/cmd_vel', '/obstacles'} <= set(topics)
    qos = {name: t['topic_metadata']['offered_qos_profiles'] for name, t in topics.items()}
    assert [q['reliability'] for q in qos['/pose']] == ['best_effort']
    assert [(q['reliability'], q['durability']) for q in qos['/obstacles']] == [
        ('reliable', 'transient_local')]
    assert [(q['reliability'], q['durability']) for q in qos['/cmd_vel']] == [
        ('reliable', 'volatile')]
    assert all(t['topic_metadata']['serialization_format'] == 'cdr' for t in topics.values())
    assert topics['/pose']['topic_metadata']['type_description_hash'].startswith('RIHS01_')

    # rosbags: types, counts, values, offered QoS as parsed back.
    messages, connections = decoded_with_rosbags(bag)
    assert connections['/pose'].msgtype == 'geometry_msgs/msg/PoseStamped'
    assert connections['/cmd_vel'].msgtype == 'geometry_msgs/msg/Twist'
    assert connections['/obstacles'].msgtype == 'visualization_msgs/msg/MarkerArray'
    assert connections['/pose'].ext.offered_qos_profiles[0].reliability.name == 'BEST_EFFORT'
    assert connections['/obstacles'].ext.offered_qos_profiles[0].durability.name == \
        'TRANSIENT_LOCAL'
    sent_x = [x for x, _ in loop.poses_sent]
    got_x = [m.pose.position.x for _, m in messages['/pose']]
    assert len(got_x) >= 0.9 * len(sent_x), (len(got_x), len(sent_x))
    assert set(got_x) <= set(sent_x)
    assert got_x == sorted(got_x)                # log-time order is send order on one link
    assert [m.linear.x for _, m in messages['/cmd_vel']] == loop.cmds_sent   # reliable: all
    assert len(messages['/obstacles']) == 1      # the latched list reached a late joiner
    obstacles = messages['/obstacles'][0][1].markers
    assert [(o.pose.position.x, o.scale.x) for o in obstacles] == [(1.0, 0.6), (-1.5, 0.5)]
    log_times = [t for msgs in messages.values() for t, _ in msgs]
    assert t_begin <= min(log_times) and max(log_times) <= t_end   # receipt, ROS (system) time
    for name, msgs in messages.items():
        assert topics[name]['message_count'] == len(msgs)
    assert info['message_count'] == sum(len(m) for m in messages.values())

    # mcap + mcap_ros2, independently: schemas, encodings, the same values and times.
    mcap_path = bag / 'bag_0.mcap'
    with open(mcap_path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        channel_qos = {c.topic: yaml.safe_load(c.metadata['offered_qos_profiles'])
                       for c in summary.channels.values()}
        assert channel_qos['/pose'][0]['reliability'] == 'best_effort'
        assert channel_qos['/obstacles'][0]['durability'] == 'transient_local'
    decoded = by_topic(read_with_mcap(mcap_path, decode=True)[1])
    assert [m.pose.position.x for _, m in decoded['/pose']] == got_x
    assert [m.linear.x for _, m in decoded['/cmd_vel']] == loop.cmds_sent
    assert [r.log_time for r, _ in decoded['/pose']] == [t for t, _ in messages['/pose']]
    for record, _ in decoded['/pose']:             # publish time: the sender's stamp, earlier
        assert 0 <= record.log_time - record.publish_time < 1_000_000_000


@pytest.mark.ros
def test_sigkill_keeps_everything_up_to_the_last_flush(tmp_path, loop):
    """
    Kill mid-stream once flushes are seen on disk.

    Everything the file held before the kill is still readable after it, nothing that was not
    sent is there, and the order holds.
    """
    bag = tmp_path / 'bag'
    mcap_path = bag / 'bag_0.mcap'
    process = start_recorder(bag, log_path=tmp_path / 'recorder.log')

    def poses_on_disk():
        return [x for topic, _, x in decoded_on_disk(mcap_path) if topic == '/pose']

    try:
        loop.wait_for_recorder(process)
        deadline = time.monotonic() + 30.0
        while len(poses_on_disk()) < 50:         # at least two flushes, observed
            assert time.monotonic() < deadline and process.poll() is None, poses_on_disk()
            loop.publish_loop(0.1)
        seen = poses_on_disk()
        loop.publish_loop(0.2)                    # ... and kill mid-stream
        process.kill()
        assert process.wait(timeout=10) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert not (bag / 'metadata.yaml').exists()  # never finalised

    recovered, truncated = [], False
    with open(mcap_path, 'rb') as stream:
        reader = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        try:
            for _, channel, _, msg in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == '/pose':
                    recovered.append(msg.pose.position.x)
        except EndOfFile:                         # no footer: the stream just ends
            truncated = True
    assert truncated
    assert recovered[:len(seen)] == seen, (len(recovered), len(seen))
    assert set(recovered) <= {x for x, _ in loop.poses_sent}
    assert recovered == sorted(recovered)


def decoded_on_disk(mcap_path):
    """``[(topic, log_time, PoseStamped.x or None)]`` of what is on disk now."""
    out = []
    for topic, log_time, data in messages_on_disk(mcap_path):
        x = None
        if topic == '/pose':
            x = TYPESTORE.deserialize_cdr(data, 'geometry_msgs/msg/PoseStamped').pose.position.x
        out.append((topic, log_time, x))
    return out


@pytest.mark.ros
def test_log_time_is_simulated_time_with_use_sim_time(tmp_path, loop):
    bag = tmp_path / 'bag'
    clock_pub = loop.peer.node.create_publisher(Clock, '/clock', CLOCK_QOS)
    sim_start = 1000.0                            # [s], far from the wall clock

    def tick(k):
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = int(sim_start), k * 10_000_000
        clock_pub.publish(clock)

    process = start_recorder(bag, '-p', 'use_sim_time:=true', log_path=tmp_path / 'rec.log')
    try:
        loop.wait_for_recorder(process)
        assert loop.peer.wait_matched({clock_pub: 2}, timeout=10.0)
        for k in range(50):                       # /clock for 0.5 s before the first pose
            tick(k)
            time.sleep(0.01)
        for k in range(50, 95):                   # then poses, each just after a clock tick
            tick(k)
            loop.publish_loop(1 / POSE_RATE)
        loop.peer.spin_until(lambda: count_on_disk(bag / 'bag_0.mcap', '/pose') >= 45, 10.0)
    finally:
        code = finish(process, signal.SIGINT)
    assert code == 0, (tmp_path / 'rec.log').read_text()
    messages, _ = decoded_with_rosbags(bag)
    pose_times = [t for t, _ in messages['/pose']]
    assert len(pose_times) >= 0.9 * 45
    assert all(1000.0e9 <= t <= 1000.95e9 for t in pose_times), pose_times
    clocks = [m.clock.nanosec for _, m in messages['/clock']]
    assert clocks and clocks == sorted(clocks)


@pytest.mark.ros
def test_latched_message_before_the_first_clock_is_logged_at_the_first_sim_time(tmp_path, loop):
    """
    Log a latched message that arrives before the first /clock at the first simulated time.

    With use_sim_time the node clock reads 0 until /clock starts: a latched obstacle list
    received before it must not be logged at 0 (it would sort before the whole bag and stall
    a timed playback) but at the first simulated time.
    """
    bag = tmp_path / 'bag'
    clock_pub = loop.peer.node.create_publisher(Clock, '/clock', CLOCK_QOS)
    loop.publish_obstacles()                      # latched, before any /clock exists
    process = start_recorder(bag, '-p', 'use_sim_time:=true', log_path=tmp_path / 'rec.log')
    try:
        loop.wait_for_recorder(process)
        assert loop.peer.wait_matched({clock_pub: 2}, timeout=10.0)
        for k in range(1, 40):
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = 500, k * 10_000_000
            clock_pub.publish(clock)
            loop.publish_loop(1 / POSE_RATE)
        assert loop.peer.spin_until(
            lambda: count_on_disk(bag / 'bag_0.mcap', '/obstacles') >= 1
            and count_on_disk(bag / 'bag_0.mcap', '/pose') >= 20, 10.0)
    finally:
        code = finish(process, signal.SIGINT)
    assert code == 0, (tmp_path / 'rec.log').read_text()
    messages, _ = decoded_with_rosbags(bag)
    obstacle_times = [t for t, _ in messages['/obstacles']]
    assert len(obstacle_times) == 1
    assert 500.0e9 <= obstacle_times[0] <= 501.0e9, obstacle_times
    assert all(t > 0 for topic in messages.values() for t, _ in topic)


@pytest.mark.ros
def test_a_weaker_late_publisher_is_recorded_too(tmp_path, loop):
    """A best-effort publisher joining a reliable topic makes the recorder resubscribe."""
    bag = tmp_path / 'bag'
    reliable = loop.peer.node.create_publisher(PoseStamped, 'goal_pose', GOAL_QOS)
    process = start_recorder(bag, '-p', 'topics:=[goal_pose]', log_path=tmp_path / 'rec.log')
    try:
        assert loop.peer.wait_matched((reliable,), timeout=15.0)
        best_effort = loop.peer.node.create_publisher(PoseStamped, 'goal_pose', POSE_QOS)
        # a reliable reader never matches it
        assert loop.peer.wait_matched((best_effort, reliable), timeout=15.0)
        for k in range(10):
            for publisher, y in ((reliable, 1.0), (best_effort, 2.0)):
                goal = PoseStamped()
                goal.pose.position.x, goal.pose.position.y = float(k), y
                publisher.publish(goal)
            time.sleep(0.02)
        # all 10 reliable and (best effort may drop) up to 10 more, on disk or the deadline
        loop.peer.spin_until(lambda: count_on_disk(bag / 'bag_0.mcap', '/goal_pose') >= 20,
                             10.0)
    finally:
        code = finish(process, signal.SIGINT)
    log = (tmp_path / 'rec.log').read_text()
    assert code == 0, log
    assert 'resubscribing' in log
    messages, connections = decoded_with_rosbags(bag)
    assert set(connections) == {'/goal_pose'}
    got = [(m.pose.position.y, m.pose.position.x) for _, m in messages['/goal_pose']]
    assert [x for y, x in got if y == 1.0] == [float(k) for k in range(10)]
    assert len([x for y, x in got if y == 2.0]) >= 9


@pytest.mark.ros
def test_refuses_to_overwrite_an_existing_bag(tmp_path):
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'keep.txt').write_text('precious')
    process = start_recorder(bag, log_path=tmp_path / 'recorder.log')
    assert process.wait(timeout=20) == 2
    assert 'exists already' in (tmp_path / 'recorder.log').read_text()
    assert sorted(p.name for p in bag.iterdir()) == ['keep.txt']


@pytest.mark.ros
@pytest.mark.parametrize('ros_args, reason', [
    (('-p', 'flush_period:=100.0'), 'flush_period'),
    (('-p', "topics:=['bad name']"), 'topics'),
    (('-p', 'topics:=[]'), 'topics'),
], ids=['flush_period', 'topic_name', 'no_topics'])
def test_refuses_bad_parameters(tmp_path, ros_args, reason):
    process = start_recorder(tmp_path / 'bag', *ros_args, log_path=tmp_path / 'recorder.log')
    assert process.wait(timeout=20) == 2
    log = (tmp_path / 'recorder.log').read_text()
    assert reason in log and 'Traceback' not in log
    assert not (tmp_path / 'bag').exists()


def test_bag_writer_flush_is_a_recovery_point(tmp_path):
    """Offline: a copy of the file taken after flush() (what a kill leaves) holds its messages."""
    definition, type_hash = MessageDefinitions().lookup('std_msgs/msg/String')
    string = TYPESTORE.types['std_msgs/msg/String']
    with BagWriter(tmp_path / 'bag') as writer:
        topic = writer.add_topic(TopicDefinition('/chatter', 'std_msgs/msg/String', definition,
                                                 type_hash))
        for k in range(5):
            writer.write(topic, TYPESTORE.serialize_cdr(string(data=f'm{k}'), string.__msgtype__),
                         log_time=100 + k, publish_time=50 + k)
        writer.flush()
        shutil.copy(writer.mcap_path, tmp_path / 'killed.mcap')
        writer.write(topic, TYPESTORE.serialize_cdr(string(data='late'), string.__msgtype__),
                     log_time=200)
        assert writer.flush() and not writer.flush()    # nothing new: no I/O
    recovered = []
    with open(tmp_path / 'killed.mcap', 'rb') as stream:
        reader = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        try:
            for _, _, record, msg in reader.iter_decoded_messages(log_time_order=False):
                recovered.append((msg.data, record.log_time, record.publish_time))
        except EndOfFile:
            pass
    assert recovered == [(f'm{k}', 100 + k, 50 + k) for k in range(5)]
    messages, connections = decoded_with_rosbags(tmp_path / 'bag')
    assert [m.data for _, m in messages['/chatter']] == ['m0', 'm1', 'm2', 'm3', 'm4', 'late']
    assert connections['/chatter'].ext.offered_qos_profiles == []
    with pytest.raises(FileExistsError, match='exists already'):
        BagWriter(tmp_path / 'bag').open()
