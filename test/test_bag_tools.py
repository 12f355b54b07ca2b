"""
``ripf-nav bag info|reindex|play`` on real bags, over real DDS (no mocks).

Bags are written with :class:`ripf_nav.io.bag.BagWriter` from messages serialised by rclpy, or by
the recorder node as a process (then SIGKILLed). Oracles are independent of the code under test:
mcap's own ``NonSeekingReader`` for what a damaged file holds, rosbags' ``Reader`` and mcap's
seeking ``make_reader`` for a repaired bag, rclpy subscribers in their own Context for playback.
The commands run as ``python -m ripf_nav.cli bag ...`` (:data:`CLI`, the ``ripf-nav`` entry point)
in a fresh interpreter, so the copy of ripf_nav on ``PYTHONPATH`` is the one tested.
"""

import json
import os
from pathlib import Path
import shutil
import signal
import statistics
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped, Twist
from helpers import messages_on_disk, read_with_mcap, read_with_rosbags
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition
from ripf_nav.ros.qos import COMMAND_QOS, POSE_QOS
from ros_helpers import cylinder_markers, Peer
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.typesys import get_typestore, Stores
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray
import yaml

REPO = Path(__file__).resolve().parents[1]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000     # first log time of the synthetic bags [ns]
POSE_COUNT = 50
POSE_DT = 20_000_000               # 50 Hz [ns]
CMD_EVERY = 5                      # a Twist every 5th pose (10 Hz)
FLUSH_EVERY = 10                   # poses per flush (recovery point)
KILL_AFTER = 30                    # the footer-less copy is taken after this many poses
INFINITE = QosTime(9223372036, 854775807)


def offered(reliability, durability, depth):
    return Qos(QosHistory.KEEP_LAST, depth, reliability, durability, INFINITE, INFINITE,
               QosLiveliness.AUTOMATIC, INFINITE, False)


TOPICS = {   # name: (type, message class, offered QoS)
    '/obstacles': ('visualization_msgs/msg/MarkerArray',
                   offered(QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL, 1)),
    '/pose': ('geometry_msgs/msg/PoseStamped',
              offered(QosReliability.BEST_EFFORT, QosDurability.VOLATILE, 5)),
    '/cmd_vel': ('geometry_msgs/msg/Twist',
                 offered(QosReliability.RELIABLE, QosDurability.VOLATILE, 10)),
}


def obstacles_message():
    return cylinder_markers([(1.0, 2.0, 0.3), (-1.5, 0.5, 0.25)])


def write_bag(path, killed_copy=None, compression='zstd', same_bytes_as=()):
    """
    Write the synthetic loop bag; ``killed_copy``: a copy of it after KILL_AFTER poses.

    ``same_bytes_as``: what an earlier call returned, to write the same bytes again (rclpy
    leaves CDR alignment padding uninitialised: two serialisations of a message may differ).
    Return the list of (topic, log_time, cdr) written, in write order.
    """
    definitions = MessageDefinitions()
    earlier = {(name, log_time): data for name, log_time, data in same_bytes_as}
    written = []
    with BagWriter(path, compression=compression) as writer:
        ids = {}
        for name, (msgtype, qos) in TOPICS.items():
            ids[name] = writer.add_topic(TopicDefinition(
                name, msgtype, *definitions.lookup(msgtype), offered_qos=(qos,)))

        def write(name, msg, log_time):
            data = earlier.get((name, log_time)) or serialize_message(msg)
            writer.write(ids[name], data, log_time, log_time - 1000)
            written.append((name, log_time, data))

        write('/obstacles', obstacles_message(), T0)
        for k in range(POSE_COUNT):
            log_time = T0 + 10_000_000 + k * POSE_DT
            pose = PoseStamped()
            pose.header.frame_id = 'world'
            pose.pose.position.x = 0.01 * k
            pose.pose.orientation.w = 1.0
            write('/pose', pose, log_time)
            if k % CMD_EVERY == 0:
                cmd = Twist()
                cmd.linear.x = 0.001 * k
                write('/cmd_vel', cmd, log_time + 1_000_000)
            if (k + 1) % FLUSH_EVERY == 0:
                writer.flush()
            if killed_copy is not None and k + 1 == KILL_AFTER:
                shutil.copytree(path, killed_copy)
    return written


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """
    Write the module's bags: good, footerless, truncated and plain.

    good: a closed bag (zstd chunks); footerless: the copy a SIGKILL after a flush leaves;
    truncated: the good bag with its MCAP cut inside its third chunk (metadata.yaml still
    there); plain: the same messages in uncompressed chunks, for damage to records inside them.
    """
    root = tmp_path_factory.mktemp('bags')
    written = write_bag(root / 'good', killed_copy=root / 'footerless')
    assert write_bag(root / 'plain', compression='none', same_bytes_as=written) == written
    shutil.copytree(root / 'good', root / 'truncated')
    mcap = root / 'truncated' / 'truncated_0.mcap'
    os.replace(root / 'truncated' / 'good_0.mcap', mcap)
    third = chunk_indexes(mcap)[2]
    with open(mcap, 'r+b') as stream:
        stream.truncate(third.chunk_start_offset + third.chunk_length // 2)
    meta = root / 'truncated' / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('good_0.mcap', 'truncated_0.mcap'))
    os.replace(root / 'footerless' / 'good_0.mcap', root / 'footerless' / 'footerless_0.mcap')
    return root, written


def fresh(bags, name, tmp_path):
    """Return a private copy of one of the module's bags (reindex changes bags in place)."""
    root, _ = bags
    shutil.copytree(root / name, tmp_path / name)
    return tmp_path / name


#: ``ripf-nav bag``: the console script's entry point in a fresh interpreter.
CLI = [sys.executable, '-m', 'ripf_nav.cli', 'bag']


def bag_cli(*args, timeout=60):
    return subprocess.run([*CLI, *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))


def counts(messages):
    out = {}
    for topic, *_ in messages:
        out[topic] = out.get(topic, 0) + 1
    return out


# --- reader --------------------------------------------------------------------------------
PING_DEFINITION = 'string text\nint32 n\n'


def write_unordered_bag(path, killed_copy):
    """
    Write a bag of two topics whose log times interleave across chunks.

    The interleaving is that of a late-arriving stream; one topic is of a type no type store
    knows; returns [(log_time, topic, text)] as written.
    """
    store = get_typestore(Stores.EMPTY)
    from rosbags.typesys import get_types_from_msg
    store.register(get_types_from_msg(PING_DEFINITION, 'ripf_test_msgs/msg/Ping'))
    ping = store.types['ripf_test_msgs/msg/Ping']
    definition, type_hash = MessageDefinitions().lookup('std_msgs/msg/String')
    string = TYPESTORE.types['std_msgs/msg/String']
    written = []
    with BagWriter(path) as writer:
        a = writer.add_topic(TopicDefinition('/a', 'std_msgs/msg/String', definition, type_hash))
        b = writer.add_topic(TopicDefinition('/b', 'ripf_test_msgs/msg/Ping', PING_DEFINITION,
                                             'RIHS01_' + '0' * 64))
        for chunk in range(3):
            for k in range(4):                    # /a at 0, 10, 20 ... ms, in order
                t = T0 + (chunk * 4 + k) * 10_000_000
                writer.write(a, TYPESTORE.serialize_cdr(string(data=f'a{t}'), string.__msgtype__),
                             t)
                written.append((t, '/a', f'a{t}'))
            t = T0 + chunk * 40_000_000 - 5_000_000   # /b: written late, stamped earlier
            writer.write(b, store.serialize_cdr(ping(text=f'b{t}', n=chunk), ping.__msgtype__), t)
            written.append((t, '/b', f'b{t}'))
            writer.flush()
        shutil.copytree(path, killed_copy)
    return written


def test_reader_yields_log_time_order_decoded_from_intact_and_damaged_files(tmp_path):
    from ripf_nav.io.bag.reader import BagReader
    written = write_unordered_bag(tmp_path / 'bag', tmp_path / 'killed')
    expected = sorted(written, key=lambda w: w[0])
    assert expected != written
    for name, damage in (('bag', set()), ('killed', {'missing_metadata', 'missing_footer'})):
        reader = BagReader(tmp_path / name)
        connections = {c.topic: c for c in reader.connections}
        assert {d.kind for d in reader.damage} == damage
        assert connections['/b'].definition == PING_DEFINITION
        got = [(m.log_time, m.connection.topic, reader.deserialize(m).data
                if m.connection.topic == '/a' else reader.deserialize(m).text)
               for m in reader.messages()]
        assert got == expected, name
        only_b = [reader.deserialize(m).n for m in reader.messages(['/b'])]
        assert only_b == [0, 1, 2]
    bare = BagReader(tmp_path / 'bag' / 'bag_0.mcap')          # a bare MCAP file reads too
    assert [m.log_time for m in bare.messages()] == [w[0] for w in expected]


# --- info ------------------------------------------------------------------------------------
def test_info_of_a_good_bag(bags):
    root, written = bags
    result = bag_cli('info', root / 'good', '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert 'Topic information:' in result.stderr and 'Damage:            none' in result.stderr
    assert report['damage'] == [] and report['metadata_yaml'] is True
    assert report['files'][0]['footer'] is True
    assert report['messages'] == len(written) == 1 + POSE_COUNT + POSE_COUNT // CMD_EVERY
    assert report['start_ns'] == T0 and report['end_ns'] == max(t for _, t, _ in written)
    assert report['duration_s'] == pytest.approx((report['end_ns'] - T0) * 1e-9)
    topics = {t['name']: t for t in report['topics']}
    assert {n: (t['type'], t['count']) for n, t in topics.items()} == {
        n: (TOPICS[n][0], c) for n, c in counts(written).items()}
    assert topics['/pose']['rate_hz'] == pytest.approx(1e9 / POSE_DT)
    assert topics['/cmd_vel']['rate_hz'] == pytest.approx(1e9 / (CMD_EVERY * POSE_DT))
    assert topics['/obstacles']['rate_hz'] is None                   # one message
    qos = {n: [(q['reliability'], q['durability'], q['depth']) for q in t['offered_qos']]
           for n, t in topics.items()}
    assert qos == {'/obstacles': [('reliable', 'transient_local', 1)],
                   '/pose': [('best_effort', 'volatile', 5)],
                   '/cmd_vel': [('reliable', 'volatile', 10)]}
    human = bag_cli('info', root / 'good')                          # without --json: stdout
    assert human.returncode == 0 and human.stdout.startswith('Files:')


@pytest.mark.parametrize('name, kinds', [
    ('footerless', {'missing_metadata', 'missing_footer'}),
    ('truncated', {'truncated', 'metadata_mismatch'}),
])
def test_info_reports_damage_and_what_streaming_recovers(bags, name, kinds):
    root, written = bags
    bag = root / name
    result = bag_cli('info', bag, '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert {d['kind'] for d in report['damage']} == kinds
    assert report['files'][0]['footer'] is False
    oracle = messages_on_disk(bag / f'{name}_0.mcap')
    assert 0 < len(oracle) < len(written)
    assert oracle == written[:len(oracle)]                      # a prefix, byte for byte
    assert report['messages'] == len(oracle)
    assert {t['name']: t['count'] for t in report['topics']} == counts(oracle)
    if name == 'footerless':                                    # everything up to the flush
        assert len(oracle) == 1 + KILL_AFTER + KILL_AFTER // CMD_EVERY
    assert [q['durability'] for t in report['topics'] if t['name'] == '/obstacles'
            for q in t['offered_qos']] == ['transient_local']   # QoS from channel metadata


def chunk_indexes(mcap_path):
    """Return mcap's chunk indexes of a file, in file order."""
    with open(mcap_path, 'rb') as stream:
        return sorted(make_reader(stream).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def test_info_skips_a_chunk_that_fails_its_crc_and_reads_on(bags, tmp_path):
    root, written = bags
    bag = fresh(bags, 'good', tmp_path)
    mcap = bag / 'good_0.mcap'
    data = bytearray(mcap.read_bytes())
    second = chunk_indexes(mcap)[1]                     # poses 10-19, commands 10 and 15
    assert second.compression == 'zstd'
    data[second.chunk_start_offset + 9 + 24] ^= 0xFF    # its uncompressed_crc, one byte flipped
    mcap.write_bytes(bytes(data))
    report = json.loads(bag_cli('info', bag, '--json').stdout)
    assert {d['kind'] for d in report['damage']} == {'crc_mismatch', 'metadata_mismatch'}
    lost = FLUSH_EVERY + FLUSH_EVERY // CMD_EVERY       # that chunk's poses and commands
    assert report['messages'] == len(written) - lost
    assert {t['name']: t['count'] for t in report['topics']}['/pose'] == POSE_COUNT - 10


def chunk_layout(mcap_path):
    """
    Return the chunk layout of an uncompressed MCAP file.

    [(chunk start offset, [(inner record offset, opcode)], start_ns, end_ns)], from mcap's
    summary and the MCAP record layout.
    """
    data = mcap_path.read_bytes()
    out = []
    for index in chunk_indexes(mcap_path):
        assert index.compression == ''
        at = index.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 8   # head, times, size, crc,
        end = index.chunk_start_offset + index.chunk_length           # '' , records length
        inner = []
        while at < end:
            inner.append((at, data[at]))
            at += 9 + int.from_bytes(data[at + 1:at + 9], 'little')
        out.append((index.chunk_start_offset, inner, index.message_start_time,
                    index.message_end_time))
    return out


@pytest.mark.parametrize('damage', ['zero_opcode', 'inner_overrun', 'magic_missing'])
def test_info_names_corruption_and_recovers_what_precedes_it(bags, tmp_path, damage):
    """
    Check that info names each corruption and recovers the messages it can.

    The damage beyond a clean cut, in a bag of uncompressed chunks: a chunk's opcode zeroed
    (mcap's stream reader skips a record it does not know, as the MCAP spec says: that chunk's
    messages are lost, which the statistics show), a message inside a chunk whose length
    overruns the chunk (the rest of that chunk is lost, later chunks are read), the trailing
    magic missing (everything is read).
    """
    root, written = bags
    bag = fresh(bags, 'plain', tmp_path)
    mcap = bag / 'plain_0.mcap'
    data = bytearray(mcap.read_bytes())
    oracle = messages_on_disk(mcap)                       # intact: every message, file order
    assert len(oracle) == len(written)
    chunks = chunk_layout(mcap)
    assert len(chunks) == POSE_COUNT // FLUSH_EVERY

    def in_chunk(k, log_time):
        return chunks[k][2] <= log_time <= chunks[k][3]

    if damage == 'zero_opcode':                           # the third chunk's record head
        data[chunks[2][0]] = 0
        expected = [m for m in oracle if not in_chunk(2, m[1])]
        damage_found = {('metadata_mismatch', f'the MCAP statistics count {len(oracle)} '
                         f'messages, {len(expected)} were read')}
    elif damage == 'inner_overrun':                       # the third record of chunk 2
        start, inner, *_ = chunks[1]
        at, opcode = inner[2]
        assert opcode == 0x05                             # a message
        data[at + 1:at + 9] = (2**40).to_bytes(8, 'little')
        data[start + 9 + 24:start + 9 + 28] = bytes(4)    # CRC 0: not checked
        lost = [m for m in oracle if in_chunk(1, m[1])][2:]
        expected = [m for m in oracle if m not in lost]
        damage_found = {('corrupt', f'chunk at byte {start}: a record overruns the chunk; '
                         'the rest of that chunk is skipped')}
    else:
        del data[-8:]
        expected = oracle
        damage_found = {('corrupt', 'the footer is not followed by the MCAP magic')}
    mcap.write_bytes(bytes(data))
    result = bag_cli('info', bag, '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    file_damage = {(d['kind'], d['detail']) for d in report['damage'] if d['file'] == mcap.name}
    assert file_damage == damage_found
    assert (len(expected) < len(written)) == (damage != 'magic_missing')
    assert report['messages'] == report['files'][0]['messages'] == len(expected)
    assert {t['name']: t['count'] for t in report['topics']} == counts(expected)

    from ripf_nav.io.bag.reader import BagReader                  # what replay and play read
    reader = BagReader(bag)
    if damage == 'magic_missing':                     # no footer: scanned, as bag info does
        got = [(m.connection.topic, m.log_time, m.data) for m in reader.messages()]
        assert got == sorted(expected, key=lambda m: m[1])
        assert 'corrupt' in {d.kind for d in reader.damage}
    elif damage == 'zero_opcode':                     # read from the index, which is intact
        got = [(m.connection.topic, m.log_time, m.data) for m in reader.messages()]
        assert got == sorted(oracle, key=lambda m: m[1])
    else:                                             # a chunk without CRC lies: counts tell
        with pytest.raises(McapError, match='the summary counts'):
            list(reader.messages())


def test_scanner_reads_what_mcaps_stream_reader_reads_from_the_reference_bags():
    from ripf_nav.io.bag.scan import McapScan
    reference_bags = sorted((REPO / 'bags').glob('*/metadata.yaml'))
    assert len(reference_bags) >= 5
    for bag in reference_bags:
        (mcap,) = bag.parent.glob('*.mcap')
        scan = McapScan(mcap)
        ours = [(scan.channels[m.channel_id].topic, m.log_time, m.data)
                for m in scan.records() if isinstance(m, Message)]
        assert ours == messages_on_disk(mcap) and len(ours) > 10_000
        assert scan.damage == [] and scan.footer is not None
        assert scan.statistics.message_count == len(ours)


@pytest.mark.parametrize('case', ['garbage_dir', 'garbage_file', 'magic_then_garbage',
                                  'empty_dir', 'missing'])
def test_info_refuses_unreadable_input_in_one_line(tmp_path, case):
    target = tmp_path / case
    if case == 'garbage_dir':
        target.mkdir()
        (target / 'garbage_dir_0.mcap').write_bytes(os.urandom(4096))
    elif case == 'garbage_file':
        target = tmp_path / 'garbage.mcap'
        target.write_bytes(b'this is not a bag\n' * 100)
    elif case == 'magic_then_garbage':
        target = tmp_path / 'magic.mcap'
        target.write_bytes(b'\x89MCAP0\r\n' + os.urandom(4096))
    elif case == 'empty_dir':
        target.mkdir()
    for command in ('info', 'reindex', 'play'):
        if command == 'reindex' and target.suffix:
            continue
        result = bag_cli(command, target, '--json' if command != 'play' else '--loop')
        assert result.returncode == 2, (command, result.stderr)
        assert result.stdout == ''
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f'ripf-nav bag {command}: error: ')
        assert str(target.name) in lines[0]


# --- reindex ---------------------------------------------------------------------------------
def mcap_messages(path):
    """``(summary, [(topic, log_time, data)])``: mcap's seeking reader, CRCs checked."""
    summary, messages = read_with_mcap(path)
    return summary, [(topic, m.log_time, m.data) for topic, m, _ in messages]


@pytest.mark.parametrize('name', ['footerless', 'truncated'])
def test_reindex_repairs_a_bag_for_rosbags_and_mcap(bags, tmp_path, name):
    bag = fresh(bags, name, tmp_path)
    mcap = bag / f'{name}_0.mcap'
    damaged = mcap.read_bytes()
    oracle = messages_on_disk(mcap)
    with pytest.raises(Exception):                     # as found: rosbags cannot open it
        read_with_rosbags(bag) if name == 'footerless' else mcap_messages(mcap)

    result = bag_cli('reindex', bag, '--json')
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report['changed'] and report['files'][0]['action'] == 'rewritten'
    assert (bag / f'{name}_0.mcap.orig').read_bytes() == damaged          # backup, untouched
    assert report['messages'] == len(oracle)

    connections, messages = read_with_rosbags(bag)
    assert sorted(messages, key=lambda m: m[1]) == sorted(oracle, key=lambda m: m[1])
    for topic, (msgtype, _) in TOPICS.items():
        assert connections[topic].msgtype == msgtype
    assert connections['/obstacles'].ext.offered_qos_profiles[0].durability == \
        QosDurability.TRANSIENT_LOCAL
    assert connections['/pose'].ext.offered_qos_profiles[0].reliability == \
        QosReliability.BEST_EFFORT
    summary, in_file_order = mcap_messages(mcap)
    assert in_file_order == oracle
    assert summary.statistics.message_count == len(oracle)
    assert {r.name for r in make_reader(open(mcap, 'rb')).iter_metadata()} == {'rosbag2'}

    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [mcap.name]
    assert info['message_count'] == len(oracle)
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {n: t['message_count'] for n, t in topics.items()} == counts(oracle)
    assert topics['/cmd_vel']['topic_metadata']['offered_qos_profiles'][0]['depth'] == 10
    assert topics['/pose']['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    assert (bag / 'metadata.yaml.orig').exists() == (name == 'truncated')

    again = bag_cli('info', bag, '--json')                  # intact now; a second reindex
    assert json.loads(again.stdout)['damage'] == []         # finds nothing to do
    second = bag_cli('reindex', bag)
    assert second.returncode == 0 and 'nothing to do' in second.stdout


def test_reindex_never_overwrites_a_backup(bags, tmp_path):
    bag = fresh(bags, 'footerless', tmp_path)
    (bag / 'footerless_0.mcap.orig').write_bytes(b'an older backup')
    before = sorted((p.name, p.read_bytes()) for p in bag.iterdir())
    result = bag_cli('reindex', bag)
    assert result.returncode == 2
    assert 'backup exists already' in result.stderr and 'Traceback' not in result.stderr
    assert sorted((p.name, p.read_bytes()) for p in bag.iterdir()) == before


# --- a SIGKILLed recorder --------------------------------------------------------------------
@pytest.mark.ros
def test_bag_of_a_killed_recorder_reads_reindexes_and_plays_back(tmp_path):
    bag = tmp_path / 'rec'
    peer = Peer('bag_tools_recorder_peer')
    log = open(tmp_path / 'recorder.log', 'w')
    process = subprocess.Popen(
        [sys.executable, '-m', 'ripf_nav.ros.recorder', '--ros-args', '-p', f'output:={bag}',
         '-p', 'flush_period:=0.2', '-p', 'topics:=[pose, cmd_vel]'],
        env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT)
    log.close()
    try:
        pose_pub = peer.node.create_publisher(PoseStamped, 'pose', POSE_QOS)
        cmd_pub = peer.node.create_publisher(Twist, 'cmd_vel', COMMAND_QOS)
        assert peer.wait_matched((pose_pub, cmd_pub))
        for k in range(60):                                   # 1.2 s at 50 Hz (the stimulus)
            pose = PoseStamped()
            pose.pose.position.x = float(k)
            pose_pub.publish(pose)
            if k % 5 == 0:
                cmd = Twist()
                cmd.linear.x = float(k)
                cmd_pub.publish(cmd)
            time.sleep(0.02)

        def flushed():
            """Count what a reader of the file sees now (a chunk being written may cut it)."""
            try:
                return counts(messages_on_disk(bag / 'rec_0.mcap'))
            except (OSError, ValueError, EOFError):
                return {}

        # kill once the file shows every (reliable) command: a flush observed, not slept on
        assert peer.spin_until(lambda: flushed().get('/cmd_vel') == 12, 20.0), (
            flushed(), (tmp_path / 'recorder.log').read_text())
        before_kill = flushed()
        process.kill()
        assert process.wait(timeout=10) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert not (bag / 'metadata.yaml').exists()
    oracle = messages_on_disk(bag / 'rec_0.mcap')
    # the kill took nothing the file already held
    assert counts(oracle).get('/cmd_vel') == 12, (tmp_path / 'recorder.log').read_text()
    assert counts(oracle).get('/pose', 0) >= before_kill.get('/pose', 0) > 0, before_kill

    info = bag_cli('info', bag, '--json')
    assert info.returncode == 0, info.stderr
    report = json.loads(info.stdout)
    assert {d['kind'] for d in report['damage']} == {'missing_metadata', 'missing_footer'}
    assert {t['name']: t['count'] for t in report['topics']} == counts(oracle)
    qos = {t['name']: t['offered_qos'][0] for t in report['topics']}
    assert qos['/pose']['reliability'] == 'best_effort'
    assert qos['/cmd_vel']['reliability'] == 'reliable'
    for topic in report['topics']:                 # (count - 1) / span of the oracle's times
        times = [t for name, t, _ in oracle if name == topic['name']]
        assert len(times) >= 12 and topic['rate_hz'] == pytest.approx(
            (len(times) - 1) / ((max(times) - min(times)) * 1e-9), rel=1e-6), topic

    assert bag_cli('reindex', bag).returncode == 0
    _, messages = read_with_rosbags(bag)
    assert sorted(messages, key=lambda m: m[1]) == sorted(oracle, key=lambda m: m[1])

    # ... and plays back: the reliable /cmd_vel arrives complete, in order, with its QoS.
    received = []
    peer.node.create_subscription(Twist, 'cmd_vel', lambda m: received.append(m.linear.x),
                                  QoSProfile(depth=100))
    player = start_play(tmp_path, bag, '--rate', '4', '--topics', 'cmd_vel', '--delay', '0.3',
                        '--wait-for-subscribers')
    code, output = wait_play(peer, player)
    peer.close()
    assert code == 0, output
    assert received == [float(k) for k in range(0, 60, 5)]


# --- play ------------------------------------------------------------------------------------
def start_play(tmp_path, bag, *args):
    log_path = tmp_path / f'play_{time.monotonic_ns()}.log'
    log = open(log_path, 'w')
    try:
        process = subprocess.Popen([*CLI, 'play', str(bag), *map(str, args)],
                                   env=dict(os.environ), stdout=log,
                                   stderr=subprocess.STDOUT)
    finally:
        log.close()
    process.log_path = log_path
    return process


def wait_play(peer, process, timeout=30.0, until=None):
    """Spin the test's node while the player runs; its exit code and output."""
    try:
        peer.spin_until(lambda: process.poll() is not None or (until is not None and until()),
                        timeout)
        if process.poll() is None and until is None:
            process.kill()
        process.wait(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    peer.spin_for(0.1)
    return process.returncode, process.log_path.read_text()


class Listener:
    """Subscriptions of the test: arrival times on the monotonic clock, values."""

    def __init__(self, peer):
        self.peer = peer
        self.poses, self.cmds, self.clocks, self.obstacles = [], [], [], []
        self.obstacles_volatile, self.late_matched = [], 0
        self.late_volatile = None
        node = peer.node
        volatile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                              reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)
        node.create_subscription(PoseStamped, '/pose', self.on_pose, volatile)
        node.create_subscription(Twist, '/cmd_vel', lambda m: self.cmds.append(m.linear.x),
                                 QoSProfile(depth=100))
        node.create_subscription(Clock, '/clock', lambda m: self.clocks.append(
            m.clock.sec * 10**9 + m.clock.nanosec), volatile)

    def on_pose(self, msg):
        self.poses.append((time.monotonic(), msg.pose.position.x, self.last_clock()))
        if self.late_volatile is not None:        # the player's /obstacles publisher, matched
            self.late_matched = max(self.late_matched, self.late_volatile.get_publisher_count())

    def last_clock(self):
        return self.clocks[-1] if self.clocks else None

    def subscribe_obstacles_late(self):
        """Subscribe to /obstacles twice: transient local (gets the latched list) and volatile."""
        def markers(m):
            return [(o.pose.position.x, o.scale.x) for o in m.markers]

        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.peer.node.create_subscription(
            MarkerArray, '/obstacles', lambda m: self.obstacles.append(markers(m)), latched)
        self.late_volatile = self.peer.node.create_subscription(
            MarkerArray, '/obstacles', lambda m: self.obstacles_volatile.append(markers(m)),
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE))


def timing_errors(arrivals, rate):
    """Arrival time of pose k minus its schedule (anchored at the median offset) [s]."""
    times = [t for t, _, _ in arrivals]
    expected = [k * POSE_DT * 1e-9 / rate for k in range(len(times))]
    anchor = statistics.median(t - e for t, e in zip(times, expected))
    return [t - e - anchor for t, e in zip(times, expected)]


@pytest.mark.ros
@pytest.mark.alone
def test_play_timing_qos_latching_and_clock(bags, tmp_path):
    root, written = bags
    peer = Peer('bag_tools_play_peer')
    listener = Listener(peer)
    rate = 0.5                                              # 1 s recorded -> ~2 s played
    player = start_play(tmp_path, root / 'good', '--rate', rate, '--clock', '200',
                        '--delay', '0.3', '--wait-for-subscribers', '/pose', 'cmd_vel', '/clock')
    qos = {}

    def first_pose():
        if listener.poses and not qos:
            for name in TOPICS:
                qos[name] = [(p.qos_profile.reliability, p.qos_profile.durability)
                             for p in peer.node.get_publishers_info_by_topic(name)]
            listener.subscribe_obstacles_late()             # after /obstacles was published
        return bool(qos)

    peer.spin_until(lambda: first_pose() or player.poll() is not None, 20.0)
    code, output = wait_play(peer, player)
    peer.close()
    assert code == 0, output
    assert 'played' in output and 'Traceback' not in output

    assert [x for _, x, _ in listener.poses] == [0.01 * k for k in range(POSE_COUNT)]
    assert listener.cmds == [0.001 * k for k in range(0, POSE_COUNT, CMD_EVERY)]
    # Transient local: of two subscribers created after the first pose, both matched with the
    # player, the latched one got the list and the volatile one nothing: it was published at
    # its recorded time, before either existed, and reached the first from the history.
    assert listener.late_matched == 1
    assert listener.obstacles == [[(1.0, 0.6), (-1.5, 0.5)]]
    assert listener.obstacles_volatile == []
    assert qos == {'/obstacles': [(ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)],
                   '/pose': [(ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)],
                   '/cmd_vel': [(ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)]}

    # Timing: recorded 20 ms spacing / rate 0.5 = 40 ms; generous for a loaded 2-core machine.
    times = [t for t, _, _ in listener.poses]
    span = times[-1] - times[0]
    recorded_span = (POSE_COUNT - 1) * POSE_DT * 1e-9 / rate
    gaps = [b - a for a, b in zip(times, times[1:])]
    errors = timing_errors(listener.poses, rate)
    print(f'play rate {rate}: span {span:.4f} s (expected {recorded_span:.4f}), median gap '
          f'{statistics.median(gaps) * 1e3:.2f} ms, max |error| '
          f'{max(map(abs, errors)) * 1e3:.1f} ms, p90 |error| '
          f'{sorted(map(abs, errors))[int(0.9 * len(errors))] * 1e3:.1f} ms')
    assert span == pytest.approx(recorded_span, rel=0.10, abs=0.05)
    assert statistics.median(gaps) == pytest.approx(POSE_DT * 1e-9 / rate, rel=0.25)
    assert sorted(map(abs, errors))[int(0.9 * len(errors))] < 0.030

    # /clock: the recorded log time, advancing at `rate`, never backwards.
    clocks = listener.clocks
    assert len(clocks) >= 100, len(clocks)                  # 200 Hz for ~2 s
    assert clocks == sorted(clocks)
    assert T0 <= clocks[0] and clocks[-1] <= max(t for _, t, _ in written) + 50_000_000
    for k, (_, _, clock) in enumerate(listener.poses):      # clock when pose k arrived
        if clock is not None and k > 0:
            pose_time = T0 + 10_000_000 + k * POSE_DT
            assert abs(clock - pose_time) < 40_000_000, (k, clock - pose_time)


@pytest.mark.ros
def test_play_faster_with_a_topic_filter(bags, tmp_path):
    root, _ = bags
    peer = Peer('bag_tools_filter_peer')
    listener = Listener(peer)
    rate = 4.0                                               # 1 s recorded -> 0.25 s
    player = start_play(tmp_path, root / 'good', '--rate', rate, '--topics', '/pose',
                        '--delay', '0.3', '--wait-for-subscribers')
    code, output = wait_play(peer, player)
    # the player may exit before its last pose has reached a loaded listener (CI: 0.49 missing)
    peer.spin_until(lambda: len(listener.poses) >= POSE_COUNT, 5.0)
    peer.close()
    assert code == 0, output
    assert [x for _, x, _ in listener.poses] == [0.01 * k for k in range(POSE_COUNT)]
    assert listener.cmds == [] and listener.clocks == []
    times = [t for t, _, _ in listener.poses]
    # arrival times on a loaded machine: the first or last poses can arrive late and together
    # (CI at cc0257c beside the replay tests: first to last 0.208 s for 0.245), so the rate is
    # read between the poses at 20 % and 80 % of the run; a rate ignored (0.98 s) or none (as
    # fast as possible) is still far outside
    low, high = POSE_COUNT // 5, POSE_COUNT - 1 - POSE_COUNT // 5
    span = (times[high] - times[low]) / (high - low) * (POSE_COUNT - 1)
    recorded_span = (POSE_COUNT - 1) * POSE_DT * 1e-9 / rate
    print(f'play rate {rate}: span {span:.4f} s (expected {recorded_span:.4f})')
    assert span == pytest.approx(recorded_span, rel=0.25, abs=0.03)


@pytest.mark.ros
def test_play_loops_until_sigint_and_exits_0(bags, tmp_path):
    root, _ = bags
    peer = Peer('bag_tools_loop_peer')
    listener = Listener(peer)
    player = start_play(tmp_path, root / 'good', '--rate', 4, '--loop', '--topics', 'cmd_vel',
                        '--delay', '0.3', '--wait-for-subscribers')
    per_pass = POSE_COUNT // CMD_EVERY
    looped = peer.spin_until(lambda: len(listener.cmds) >= 2 * per_pass + 1
                             or player.poll() is not None, 20.0)
    assert looped and player.poll() is None, player.log_path.read_text()
    player.send_signal(signal.SIGINT)
    code, output = wait_play(peer, player)
    peer.close()
    assert code == 0, output
    assert 'stopped after' in output and 'Traceback' not in output
    one_pass = [0.001 * k for k in range(0, POSE_COUNT, CMD_EVERY)]
    assert listener.cmds[:2 * per_pass] == one_pass * 2


def test_play_rejects_bad_arguments(bags):
    root, _ = bags
    for args, reason in ((('--rate', '0'), '--rate'), (('--topics', '/nope'), '/nope'),
                         (('--topics', '/pose', '--wait-for-subscribers', '/cmd_vel'),
                          '--wait-for-subscribers')):
        result = bag_cli('play', root / 'good', *args)
        assert result.returncode == 2
        assert reason in result.stderr and 'Traceback' not in result.stderr
