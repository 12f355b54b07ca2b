"""
House rules a reader checks in one look, checked here so they stay true.

No import circles between ripf_nav's modules (imports inside functions included: a lazy import
hides a circle, it does not remove it), no module over 400 lines without a reason in its
docstring, and no matplotlib backend switch at import.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'ripf_nav'
LIMIT = 400


def module_name(path):
    """Return the dotted module name of ``path`` under the package."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imported_modules(path, modules):
    """Return the ripf_nav modules ``path`` imports (any depth in the file), as known names."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f'{node.module}.{alias.name}' for alias in node.names]
        for name in names:
            while name and name not in modules:
                name = name.rpartition('.')[0]
            if name.startswith('ripf_nav.'):
                found.add(name)
    return found


def import_graph():
    """Return ``{module: set of ripf_nav modules it imports}`` (package __init__ edges dropped)."""
    paths = {module_name(p): p for p in PACKAGE.rglob('*.py')}
    graph = {}
    for name, path in paths.items():
        targets = imported_modules(path, paths)
        # importing a.b.c runs a and a.b first; those edges are not the module's own choice
        graph[name] = {t for t in targets if t != name and not name.startswith(t + '.')}
    return graph


def find_cycle(graph):
    """Return one import cycle as a list of modules, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = 'open'
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 'open':
                return stack[stack.index(target):] + [target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_no_import_circles():
    graph = import_graph()
    assert len(graph) > 40
    assert find_cycle(graph) is None, ' -> '.join(find_cycle(graph))


def test_the_cycle_finder_finds_a_circle():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': set()}) is None


@pytest.mark.parametrize('path', sorted(PACKAGE.rglob('*.py')), ids=lambda p: module_name(p))
def test_long_modules_say_why(path):
    lines = path.read_text().count('\n')
    if lines > LIMIT:
        doc = ast.get_docstring(ast.parse(path.read_text())) or ''
        assert f'{LIMIT} lines because' in doc, (
            f'{module_name(path)} has {lines} lines and its docstring does not say why '
            f'("... {LIMIT} lines because ...")')


def test_no_backend_switch_at_import():
    offenders = [module_name(p) for p in PACKAGE.rglob('*.py')
                 if 'matplotlib.use(' in p.read_text()]
    assert offenders == []
