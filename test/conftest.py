"""
Test-wide safety: DDS stays on loopback and each run uses a domain id of its own.

Set here, before any test imports rclpy, so that a bare ``pytest`` is safe.
"""

import os
from pathlib import Path
import sys

# benchmarks/ (not installed) holds load and soak drivers that the load tests reuse; subprocesses
# that run them as modules find them through PYTHONPATH.
REPO_ROOT = str(Path(__file__).resolve().parents[1])
if REPO_ROOT not in sys.path:
    sys.path.insert(0, REPO_ROOT)
os.environ['PYTHONPATH'] = os.pathsep.join(
    [REPO_ROOT] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p])

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('MPLBACKEND', 'Agg')
