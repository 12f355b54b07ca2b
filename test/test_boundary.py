"""The ROS boundary: ripf_nav.core imports no rclpy, no message package and no matplotlib."""

import json
import os
import subprocess
import sys


def test_core_imports_no_ros_and_no_plotting():
    code = (
        'import importlib, json, pkgutil, sys\n'
        'import ripf_nav.core\n'
        'for mod in pkgutil.walk_packages(ripf_nav.core.__path__, "ripf_nav.core."):\n'
        '    importlib.import_module(mod.name)\n'
        'import ripf_nav.cli.main\n'
        'print(json.dumps(sorted(sys.modules)))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=dict(os.environ), check=True).stdout
    loaded = json.loads(out.strip().splitlines()[-1])
    forbidden = [m for m in loaded if m.split('.')[0] in ('rclpy', 'matplotlib', 'rosidl_parser')
                 or m.split('.')[0].endswith('_msgs')]
    assert forbidden == []
    assert 'ripf_nav.core.planning.batched_kernel' in loaded and 'numpy' in loaded
    # the walk reached every room's modules, not only the top level
    assert {'ripf_nav.core.simulation.bench_runs', 'ripf_nav.core.perception.obstacle_tracks',
            'ripf_nav.core.safety.guard', 'ripf_nav.core.control.velocity_tracking'} <= set(loaded)
