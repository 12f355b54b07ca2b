"""Shared test helpers: which modules a fresh interpreter loads; what a source file imports."""

import ast
import json
import os
from pathlib import Path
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


def module_name(path, root):
    """Return the dotted module name of the file ``path`` under the import root ``root``."""
    parts = list(Path(path).relative_to(root).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def module_paths(package, root):
    """Return ``{dotted name: path}`` of every module under the folder ``package``."""
    return {module_name(path, root): path for path in Path(package).rglob('*.py')}


def imported_names(path):
    """
    Return the absolute names the file ``path`` imports, at any depth (lazy imports too).

    ``import a.b`` gives ``a.b``; ``from a import b`` gives ``a`` and ``a.b`` (``b`` may be a
    module or a name in ``a``); relative imports are left out.
    """
    names = []
    for node in ast.walk(ast.parse(Path(path).read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names += [node.module] + [f'{node.module}.{alias.name}' for alias in node.names]
    return names


def find_cycle(graph):
    """Return one cycle of ``{node: set of nodes}`` as a list, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 'open':
                return stack[stack.index(target):] + [target]
            if target not in state:
                found = visit(target)
                if found:
                    return found
        stack.pop()
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None
