"""
Test-wide safety: DDS stays on loopback and each run uses a domain id of its own.

Set here, before any test imports rclpy, so that a bare ``pytest`` is safe.
"""

import os
from pathlib import Path
import signal
import sys

# benchmarks/ (not installed) holds load and soak drivers that the load tests reuse; subprocesses
# that run them as modules find them through PYTHONPATH.
REPO_ROOT = str(Path(__file__).resolve().parents[1])
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)
os.environ['PYTHONPATH'] = os.pathsep.join(
    [REPO_ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p])

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def _claim_domain_id() -> int:
    """
    Claim a ROS domain id no other test run on this machine holds (an flock per id).

    The lock file stays open (and locked) for the life of this pytest process, so concurrent
    runs never share a domain; the ids 1-100 are tried starting from one derived from the pid.
    """
    import fcntl
    import tempfile
    folder = Path(tempfile.gettempdir()) / 'ripf_nav_test_domains'
    folder.mkdir(exist_ok=True)
    for offset in range(100):
        domain = 1 + (os.getpid() + offset) % 100
        handle = open(folder / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _DOMAIN_LOCKS.append(handle)
        return domain
    raise RuntimeError(f'every ROS domain id 1-100 is held by another test run ({folder})')


_DOMAIN_LOCKS = []
os.environ['ROS_DOMAIN_ID'] = str(_claim_domain_id())
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('MPLBACKEND', 'Agg')

# A suite started in the background by a non-interactive shell (`make test &`, some CI runners)
# inherits SIGINT ignored, and every process it starts would inherit that too: the tests that
# stop a node, a player or a sweep with SIGINT (Ctrl-C) would then wait for the kill instead.
# Python's own handler here makes the children start with the default disposition.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
