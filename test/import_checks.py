"""Shared test helper: which modules a fresh interpreter loads for some imports."""

import json
import os
import subprocess
import sys

_CODE = """
import importlib, json, pkgutil, sys
for name in {modules!r}:
    importlib.import_module(name)
for name in {walk!r}:
    package = importlib.import_module(name)
    for info in pkgutil.walk_packages(package.__path__, name + '.'):
        importlib.import_module(info.name)
print(json.dumps(sorted(sys.modules)))
"""


def modules_loaded_by(modules=(), walk=()):
    """
    Import ``modules``, and every module under the packages ``walk``, in a new interpreter.

    Return the sorted names of ``sys.modules`` afterwards.  The environment is passed whole
    (the ROS wheels need their LD_LIBRARY_PATH).
    """
    code = _CODE.format(modules=tuple(modules), walk=tuple(walk))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=dict(os.environ), check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def forbidden_in(loaded, forbidden):
    """
    Return the names in ``loaded`` whose top-level package is ``forbidden``.

    A pattern ``*_msgs`` matches every message package (``geometry_msgs``, ...).
    """
    def bad(name):
        top = name.split('.')[0]
        return any(top.endswith(p[1:]) if p.startswith('*') else top == p for p in forbidden)
    return [name for name in loaded if bad(name)]
