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

# Hypothesis profiles, loaded here (before any test module builds its @settings, which take the
# loaded profile as their parent).  ``ci``, the default: derandomised (the examples are a
# function of the test, so a run cannot turn red on examples no earlier run drew; a failure is
# re-run as it was), no deadline (a loaded machine is slow, not wrong), no example database, the
# reproduction blob printed; each test keeps the max_examples it asks for.  ``fuzz``
# (``HYPOTHESIS_PROFILE=fuzz``, ``make fuzz``): random examples, the database on (a failure found
# is replayed first next time), no deadline, and FUZZ_EXAMPLES_FACTOR times each test's
# max_examples (pytest_collection_modifyitems below).  Select the tests with ``-m hypothesis``
# (Hypothesis's pytest plugin marks every @given test so).
import hypothesis  # noqa: E402 -- after the environment above, before any test module

FUZZ_EXAMPLES_FACTOR = 10
hypothesis.settings.register_profile(
    'ci', hypothesis.settings.get_profile('ci'), derandomize=True, deadline=None,
    database=None, print_blob=True)
hypothesis.settings.register_profile(
    'fuzz', derandomize=False, deadline=None, print_blob=True,
    max_examples=100 * FUZZ_EXAMPLES_FACTOR,
    suppress_health_check=[hypothesis.HealthCheck.too_slow])
HYPOTHESIS_PROFILE = os.environ.get('HYPOTHESIS_PROFILE', 'ci')
hypothesis.settings.load_profile(HYPOTHESIS_PROFILE)


def pytest_collection_modifyitems(config, items):
    """
    Under the ``fuzz`` profile, run FUZZ_EXAMPLES_FACTOR times each test's own max_examples.

    A test's ``@settings(max_examples=N)`` overrides any profile, so the profile alone cannot
    give a test more examples; its settings object (Hypothesis keeps it on the test function as
    ``_hypothesis_internal_use_settings``) is replaced by a child with N x the factor.  A test
    without ``@settings`` has the profile itself there (100 x the factor).
    """
    if HYPOTHESIS_PROFILE != 'fuzz':
        return
    scaled = set()
    for item in items:
        test = getattr(item, 'obj', None)
        own = getattr(test, '_hypothesis_internal_use_settings', None)
        if (not getattr(test, 'is_hypothesis_test', False) or own is None
                or own is hypothesis.settings.default or id(test) in scaled):
            continue             # not Hypothesis, or no @settings: the profile's count already
        scaled.add(id(test))
        test._hypothesis_internal_use_settings = hypothesis.settings(
            own, max_examples=own.max_examples * FUZZ_EXAMPLES_FACTOR, deadline=None,
            derandomize=False)
