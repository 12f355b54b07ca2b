"""
ROS-free below the edge: ``core/`` and ``io/`` import no rclpy or message package.

The offline tools (``replay``, ``bag info``, ``bag reindex``) run with rclpy absent too.

Each check runs in a fresh interpreter whose ``sys.meta_path`` starts with a finder that raises
ImportError for ``rclpy``, ``rclpy.*`` and any module whose name (or top-level package) ends in
``_msgs``, as on a machine without ROS.  The finder is shown to work first (importing rclpy and
``ripf_nav.ros.conversions`` fails under it), so a pass is not vacuous.  Oracles: mcap's seeking
reader for the repaired bag (outside the blocked process), the message package's own Marker
constants for :mod:`ripf_nav.io.messages`.
"""

import json
import os
from pathlib import Path
import subprocess
import sys

from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[1]
REFERENCE_BAG = REPO / 'bags' / 'fixed_local_minima_ri_apf'

BLOCK = """
import importlib.abc
import sys


def blocked(name):
    top = name.split('.')[0]
    return top == 'rclpy' or top.endswith('_msgs') or name.endswith('_msgs')


class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ImportError(f'{name} is blocked (no ROS here)')
        return None


sys.meta_path.insert(0, NoRos())
"""


def run_blocked(body: str, tmp_path: Path) -> dict:
    """Run ``BLOCK + body`` in a fresh interpreter; the JSON its last stdout line prints."""
    script = tmp_path / 'no_ros.py'
    script.write_text(BLOCK + body)
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            env=dict(os.environ), timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_core_and_io_import_no_rclpy_or_message_package(tmp_path):
    out = run_blocked("""
import importlib
import json
import pkgutil

refused = []
for name in ('rclpy', 'rclpy.node', 'geometry_msgs.msg', 'ripf_nav.ros.conversions'):
    try:
        importlib.import_module(name)
    except ImportError:
        refused.append(name)
import ripf_nav.core
import ripf_nav.io
imported = []
for package in (ripf_nav.core, ripf_nav.io):
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):
        importlib.import_module(info.name)
        imported.append(info.name)
print(json.dumps({'refused': refused, 'imported': imported,
                  'loaded': sorted(m for m in sys.modules if blocked(m))}))
""", tmp_path)
    assert out['refused'] == ['rclpy', 'rclpy.node', 'geometry_msgs.msg',
                              'ripf_nav.ros.conversions']
    for module in ('ripf_nav.core.session', 'ripf_nav.core.planning.scalar_kernel',
                   'ripf_nav.io.cdr',
                   'ripf_nav.io.messages', 'ripf_nav.io.bag.reader', 'ripf_nav.io.bag.scan',
                   'ripf_nav.io.bag.info', 'ripf_nav.io.bag.reindex', 'ripf_nav.io.bag.writer',
                   'ripf_nav.io.bag.trajectory', 'ripf_nav.io.config'):
        assert module in out['imported']
    assert out['loaded'] == []


def test_offline_replay_and_bag_info_reindex_run_without_rclpy(tmp_path):
    """
    Run ``replay``, ``bag info`` and ``bag reindex`` without rclpy.

    ``ripf-nav replay BAG --check`` on a reference bag, and ``bag info`` / ``bag reindex`` on
    the footer-less bag a killed writer leaves (written here with BagWriter and rosbags'
    serialiser, copied after a flush, before close).
    """
    out = run_blocked(f"""
import contextlib
import io
import json
import shutil
from pathlib import Path

from rosbags.typesys import Stores, get_typestore

from ripf_nav.cli.main import main
from ripf_nav.io.bag import BagWriter, MessageDefinitions, TopicDefinition


def cli(*argv):
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(io.StringIO()):
        code = main([str(a) for a in argv])
    return code, json.loads(stdout.getvalue())


results = {{}}
results['replay'] = cli('replay', {str(REFERENCE_BAG)!r}, '--check', '--json')

store = get_typestore(Stores.ROS2_JAZZY)
Twist, Vector3 = store.types['geometry_msgs/msg/Twist'], store.types['geometry_msgs/msg/Vector3']
msgtype = 'geometry_msgs/msg/Twist'
with BagWriter(Path('rec')) as writer:
    topic = writer.add_topic(TopicDefinition('/cmd_vel', msgtype,
                                             *MessageDefinitions().lookup(msgtype)))
    for k in range(30):
        twist = Twist(linear=Vector3(x=0.01 * k, y=0.0, z=0.0),
                      angular=Vector3(x=0.0, y=0.0, z=0.0))
        writer.write(topic, bytes(store.serialize_cdr(twist, msgtype)), 10**9 + k * 10**7)
        if k == 19:
            writer.flush()
            shutil.copytree('rec', 'killed')
results['info'] = cli('bag', 'info', 'killed', '--json')
results['reindex'] = cli('bag', 'reindex', 'killed', '--json')
results['info_after'] = cli('bag', 'info', 'killed', '--json')
results['loaded'] = sorted(m for m in sys.modules if blocked(m))
print(json.dumps(results))
""", tmp_path)
    assert out['loaded'] == []
    code, replayed = out['replay']
    assert code == 0 and replayed['ok'] is True
    assert replayed['commands_matched'] == replayed['commands_recorded'] == 3481

    code, info = out['info']
    assert code == 0
    assert {d['kind'] for d in info['damage']} == {'missing_metadata', 'missing_footer'}
    assert info['messages'] == 20 and info['files'][0]['footer'] is False
    code, repaired = out['reindex']
    assert code == 0 and repaired['changed'] and repaired['files'][0]['action'] == 'rewritten'
    code, after = out['info_after']
    assert code == 0 and after['damage'] == [] and after['messages'] == 20

    mcap_file = tmp_path / 'killed' / 'rec_0.mcap'           # the library reads it now
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert times == [10**9 + k * 10**7 for k in range(20)]


def test_marker_constants_are_the_message_packages():
    from visualization_msgs.msg import Marker

    from ripf_nav.io import messages
    assert (messages.MARKER_ADD, messages.MARKER_SPHERE, messages.MARKER_CYLINDER) == (
        Marker.ADD, Marker.SPHERE, Marker.CYLINDER)
