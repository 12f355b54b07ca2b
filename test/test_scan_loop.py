"""
The loop over DDS with the planner seeing only the LiDAR (issue 11, Measure).

``ripf-nav demo --obstacles scan`` runs sim, planner (``use_scan``, its ``obstacles`` topic
unconnected) and recorder as processes; the robot must reach the goal on ``crossing`` (a person
walks across its path) without touching anything.  Collisions are judged from the bag, read
with mcap-ros2-support: each recorded pose against every obstacle where the sim's ``obstacles``
message (10 Hz, its header stamp) put it then, interpolated in time, with the Burger's
footprint radius (``benchmarks/scan_demos.py``, which also runs ``fixed_local_minima``: 35-60 s
of wall time, out of CI since issue 17; ``plan --obstacles scan`` covers that map offline).
"""

import json

from benchmarks.scan_demos import min_clearance, recorded
from helpers import run_cli
import numpy as np
from ripf_nav.io.bag.reader import BagReader


def test_scan_only_planner_crosses_the_room_without_touching_the_walker(tmp_path):
    result = run_cli('demo', '--scenario', 'crossing', '--obstacles', 'scan', '--out',
                     tmp_path / 'demo', '--speed', '3', '--json', timeout=400)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout)
    assert report['outcome'] == 'success', report
    log = (tmp_path / 'demo' / 'planner_node.log').read_text()
    assert 'use_scan' in (tmp_path / 'demo' / 'planner_params.yaml').read_text()
    assert 'Traceback' not in log
    poses, lists = recorded(report['bag'])
    assert len(poses) > 1000 and lists
    person = np.array([obstacles['obstacles/0'][:2] for _, obstacles in lists])
    assert np.ptp(person[:, 1]) > 2.0          # the person did walk across the room
    clearance = min_clearance(poses, lists)
    assert clearance > 0.0, clearance
    # the planner says which scans it took (~/scan_taken: their headers, and the pose each
    # came after), for bag replay
    from pathlib import Path
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    (mcap_file,) = list(Path(report['bag']).glob('*.mcap'))
    stamps = {'/scan': [], '/ripf_planner/scan_taken': []}
    pose_stamps, afters = set(), []
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=[*stamps, '/pose']):
            if channel.topic == '/pose':
                pose_stamps.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
                continue
            stamps[channel.topic].append((msg.header.stamp.sec, msg.header.stamp.nanosec))
            if channel.topic != '/scan':
                assert msg.source == 'pose'
                afters.append((msg.time_ref.sec, msg.time_ref.nanosec))
    scans, taken = stamps['/scan'], stamps['/ripf_planner/scan_taken']
    # ~/scan_taken is latched (TAKEN_QOS): the bag names every scan the planner took, from its
    # first, however late the recorder matched it; replay feeds exactly those (it fed every
    # scan logged before the first named one before: the planner, started after the recorder,
    # had not seen them, and its tracks began later than the replay's)
    qos = {c.topic: c.offered_qos for c in BagReader(report['bag']).connections}
    assert [p['durability'] for p in qos['/ripf_planner/scan_taken']] == ['transient_local']
    fed = {stamp for stamp in scans if stamp in taken}
    # the planner starts once the recorder subscribed to /scan; it may still match it later
    taken = {stamp for stamp in taken if stamp >= min(scans)}
    assert len(scans) > 50 and taken <= set(scans)
    # each taken after a pose the sim sent, within a float round trip (read by a second
    # library; best effort: the recorder may lack a pose the planner had; from the bag's first
    # pose: the planner takes scans before the recorder has matched /pose)
    known = np.array(sorted(s + n * 1e-9 for s, n in pose_stamps))
    later = np.array([s + n * 1e-9 for s, n in afters if (s, n) != (0, 0)])
    later = later[later >= known[0]]
    index = np.searchsorted(known, later)
    nearest = np.minimum(np.abs(known[np.clip(index, 0, len(known) - 1)] - later),
                         np.abs(known[np.clip(index - 1, 0, len(known) - 1)] - later))
    assert len(later) > 50 and np.mean(nearest < 1e-6) >= 0.9, nearest.max()
    # most, not all: best effort (a loaded CI run: 161 of 181 at --speed 3)
    assert len(taken) >= 0.5 * len(scans), (len(taken), len(scans))
    # and replay feeds those, no other (a scan the planner lost never reached it)
    replayed = run_cli('replay', report['bag'], '--check', '--json', timeout=300)
    assert json.loads(replayed.stdout)['inputs']['scan'] == len(fed), replayed.stderr[-500:]
    # and the bag proves the run, every command reproduced: the planner names the scans and
    # the poses it took (~/scan_taken latched, ~/pose_taken), the de-skew rests on the poses
    # bracketing each beam only, and a scan from before its first pose is refused (0 of 5
    # such bags replayed before; beside two busy loops 2 of 7 before ~/pose_taken, 5 of 5 after)
    assert replayed.returncode == 0, replayed.stdout[-1500:]
    named = {(c.topic, len(c.offered_qos)) for c in BagReader(report['bag']).connections}
    assert ('/ripf_planner/pose_taken', 1) in named


def test_the_ward_deployment_demo_keeps_clear_of_people_and_its_bag_replays(tmp_path):
    # issue 18, item 6: CI runs one ward demo of benchmarks/scan_demos.py (LiDAR only, the
    # sim's dynamics model, the filter on); a short one: 15 s simulated among the nurse, the
    # carer and the visitor. The ward does not succeed under the shipped bound (REPRODUCTION.md),
    # so what is checked is what passive safety promises: no contact while moving, by the sim's
    # own check of the true positions and by the bag read with a second library; and the bag
    # replays bit for bit, the filter's decisions included
    result = run_cli('demo', '--scenario', 'ward', '--obstacles', 'scan', '--out',
                     tmp_path / 'demo', '--speed', '3', '--timeout', '15', '--json', timeout=400)
    report = json.loads(result.stdout)
    assert report['outcome'] == 'timeout' and result.returncode == 1, result.stderr[-3000:]
    assert report['collision_moving'] is False and report['min_clearance_m'] > 0.0, report
    poses, lists = recorded(report['bag'])
    assert len(poses) > 500 and min_clearance(poses, lists) > 0.0
    from pathlib import Path
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    states = set()
    (mcap_file,) = list(Path(report['bag']).glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, _, _, message in reader.iter_decoded_messages(topics=['/diagnostics']):
            for status in message.status:
                states |= {v.value for v in status.values if v.key == 'safety'}
    assert states and states <= {'free', 'slowed', 'braking', 'yielding'}, states
    replayed = run_cli('replay', report['bag'], '--check', '--json', timeout=300)
    assert replayed.returncode == 0, replayed.stdout[-1500:]
    assert json.loads(replayed.stdout)['commands_matched'] > 100
