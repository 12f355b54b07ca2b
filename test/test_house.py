"""
House rules a reader checks in one look, checked here so they stay true.

No import circles between ripf_nav's modules (imports inside functions included: a lazy import
hides a circle, it does not remove it), no module over 400 lines without a reason in its
docstring, and no matplotlib backend switch at import.
"""

import ast
from pathlib import Path

from import_checks import find_cycle, imported_names, module_name, module_paths
import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'ripf_nav'
LIMIT = 400


def name_of(path):
    """Return the dotted module name of ``path`` under the package."""
    return module_name(path, PACKAGE.parent)


def imported_modules(path, modules):
    """Return the ripf_nav modules ``path`` imports (any depth in the file), as known names."""
    found = set()
    for name in imported_names(path):
        while name and name not in modules:
            name = name.rpartition('.')[0]
        if name.startswith('ripf_nav.'):
            found.add(name)
    return found


def import_graph():
    """Return ``{module: set of ripf_nav modules it imports}`` (package __init__ edges dropped)."""
    paths = module_paths(PACKAGE, PACKAGE.parent)
    graph = {}
    for name, path in paths.items():
        targets = imported_modules(path, paths)
        # importing a.b.c runs a and a.b first; those edges are not the module's own choice
        graph[name] = {t for t in targets if t != name and not name.startswith(t + '.')}
    return graph


def test_no_import_circles():
    graph = import_graph()
    assert len(graph) > 40
    assert find_cycle(graph) is None, ' -> '.join(find_cycle(graph))


def test_the_cycle_finder_finds_a_circle():
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle({'a': {'b'}, 'b': set()}) is None


@pytest.mark.parametrize('path', sorted(PACKAGE.rglob('*.py')), ids=lambda p: name_of(p))
def test_long_modules_say_why(path):
    lines = path.read_text().count('\n')
    if lines > LIMIT:
        doc = ast.get_docstring(ast.parse(path.read_text())) or ''
        assert f'{LIMIT} lines because' in doc, (
            f'{name_of(path)} has {lines} lines and its docstring does not say why '
            f'("... {LIMIT} lines because ...")')


def test_no_backend_switch_at_import():
    offenders = [name_of(p) for p in PACKAGE.rglob('*.py')
                 if 'matplotlib.use(' in p.read_text()]
    assert offenders == []


def test_the_readme_opens_with_the_ward_demos_picture():
    """Check that README opens with the ward demo's figure; with its animation <= 1 MB."""
    repo = PACKAGE.parent
    text = (repo / 'README.md').read_text()
    first = text.split('\n', 1)[1].lstrip()          # after the title
    assert first.startswith('![') and '(doc/ward_demo.png)' in first.split('\n\n', 1)[0]
    assert '(doc/ward_demo.gif)' in text
    files = [repo / 'doc' / 'ward_demo.png', repo / 'doc' / 'ward_demo.gif']
    assert files[0].read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert files[1].read_bytes()[:6] in (b'GIF87a', b'GIF89a')
    assert sum(f.stat().st_size for f in files) <= 1_000_000
    assert 'readme-figure:' in (repo / 'Makefile').read_text()
