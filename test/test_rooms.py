"""
The rooms of ripf_nav.core: which room may import which, held as a matrix and enforced.

A room is a sub-package of ``ripf_nav.core`` (planning, control, perception, safety,
simulation); ``schema``, ``params`` and ``session`` sit at the top, each its own node.  The
matrix below is the allowed imports (room -> rooms it may import), read from every import in
the file, lazy ones inside functions included.  The matrix has no cycle, so neither has the
code that obeys it.
"""

from pathlib import Path

from import_checks import find_cycle, imported_names, module_paths
import pytest

CORE = Path(__file__).resolve().parents[1] / 'ripf_nav' / 'core'

#: Room (or top-level module) -> the rooms (or top-level modules) it may import.
ALLOWED = {
    'schema': set(),
    'params': {'schema'},
    'planning': {'params'},
    # the closed loop carries the planner's CycleResult to the controller
    'control': {'schema', 'params', 'planning'},
    'perception': {'schema', 'params'},
    # the passive-safety filter (next issue) reads the perception room's tracks
    'safety': {'params', 'planning', 'perception'},
    'simulation': {'schema', 'params', 'planning', 'control', 'perception', 'safety'},
    'session': {'params', 'planning', 'perception', 'safety'},
}
#: Edges the matrix allows ahead of the code that will use them (a reason each).
RESERVED = {('safety', 'planning'): 'the goal-approach limit may use the progress measure',
            ('safety', 'perception'): 'the passive-safety filter reads tracks'}


def room_of(module):
    """Return the room (or top-level module) of a dotted ``ripf_nav.core`` module name."""
    parts = module.split('.')
    assert parts[:2] == ['ripf_nav', 'core'] and len(parts) >= 3, module
    return parts[2]


def core_modules():
    """Return ``{dotted name: path}`` of every module under ripf_nav/core."""
    return module_paths(CORE, CORE.parents[1])


def core_imports(path):
    """Return the ``ripf_nav.core.X`` rooms ``path`` imports, at any depth of the file."""
    found = set()
    for name in imported_names(path):
        if name.startswith('ripf_nav.core.'):
            found.add(room_of(name))
        elif name.startswith('ripf_nav.') and not name.startswith('ripf_nav.core'):
            found.add(name)   # anything outside core: never allowed
    return found


def edges():
    """Return ``{(room, imported room): [modules that import it]}`` over ripf_nav.core."""
    out = {}
    for module, path in core_modules().items():
        if module == 'ripf_nav.core':
            continue
        room = room_of(module)
        for target in core_imports(path) - {room}:
            out.setdefault((room, target), []).append(module)
    return out


def test_every_core_module_is_in_a_known_room():
    rooms = {room_of(m) for m in core_modules() if m != 'ripf_nav.core'}
    assert rooms == set(ALLOWED)
    # the top level holds only the three modules; everything else lives in a room (a package)
    top = {p.stem for p in CORE.glob('*.py')} - {'__init__'}
    assert top == {'schema', 'params', 'session'}
    for room in ALLOWED.keys() - top:
        assert (CORE / room / '__init__.py').is_file(), room
        assert len(list((CORE / room).glob('*.py'))) >= 2, room


def test_rooms_import_only_what_the_matrix_allows():
    found = edges()
    assert len(found) >= 10   # the walk saw the real imports
    broken = {f'{a} -> {b}': sorted(mods) for (a, b), mods in found.items()
              if b not in ALLOWED[a]}
    assert broken == {}


def test_the_matrix_is_acyclic_and_tight():
    assert find_cycle(ALLOWED) is None, ' -> '.join(find_cycle(ALLOWED))
    used = set(edges())
    allowed = {(a, b) for a, targets in ALLOWED.items() for b in targets}
    # every allowed edge is used, or reserved with a reason; an unused one is stale
    assert allowed - used - set(RESERVED) == set()
    assert set(RESERVED) <= allowed


def test_the_cycle_finder_and_the_import_reader_see_a_break(tmp_path):
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert find_cycle(ALLOWED | {'params': {'schema', 'planning'}}) is not None
    module = tmp_path / 'm.py'
    module.write_text('def f():\n    from ripf_nav.core.simulation.world import World\n'
                      '    import ripf_nav.ros.qos\n')
    assert core_imports(module) == {'simulation', 'ripf_nav.ros.qos'}


@pytest.mark.parametrize('path', sorted(CORE.rglob('*.py')), ids=lambda p: p.stem)
def test_no_core_module_over_600_lines(path):
    assert path.read_text().count('\n') <= 600


def readme_layout():
    """Return the lines of README's Layout block under ``ripf_nav/core/``."""
    text = (CORE.parents[1] / 'README.md').read_text()
    block = text.split('## Layout', 1)[1].split('```')[1]
    lines = block.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith('ripf_nav/core/'))
    rest = lines[first + 1:]
    end = next(i for i, line in enumerate(rest) if line and not line.startswith(' '))
    return rest[:end]


def test_readme_layout_names_every_core_module_and_no_other():
    import re
    listed, room = set(), None
    for line in readme_layout():
        entry = line.strip().split('  ')[0]
        if line.startswith('  ') and not line.startswith('    ') and entry.endswith('/'):
            room = entry.rstrip('/')
            continue
        where = room if line.startswith('    ') else None
        for name in re.findall(r'([a-z_]+)\.py', entry):
            listed.add(f'{where}/{name}' if where else name)
    on_disk = {str(p.relative_to(CORE).with_suffix('')) for p in CORE.rglob('*.py')
               if p.stem != '__init__'}
    assert len(on_disk) > 20
    assert listed == on_disk
