"""
The launch files, checked without ``launch``/``launch_ros`` (not on PyPI, so not in CI).

Each file is compiled and parsed with ``ast``: its ``DeclareLaunchArgument`` names and
defaults, the ``LaunchConfiguration`` names it reads, and its ``Node(...)`` actions with
``executable=`` and ``parameters=``.  The oracles are independent of the launch files: the
console scripts ``setup.py`` installs, the parameters each node really declares (the node is
built in a private rclpy context and asked), and README.md's launch section, whose table for
each launch file (``| argument | default | meaning |``, after the paragraph naming
``ros2 launch ripf_nav NAME``) is parsed into argument names and defaults and must equal what
the file declares.
"""

import ast
from pathlib import Path
import re

import pytest
import rclpy
from rclpy.parameter import Parameter
from ripf_nav.core.params import PlannerParams
from ripf_nav.core.schema import coerce_field, field_map
from ripf_nav.core.simulation.sim_robot_params import SimParams
from ripf_nav.io.scenarios import load_scenario

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / 'launch'
#: The launch files to check: every one shipped (each must have a README table)
LAUNCH_FILES = sorted(path.name for path in LAUNCH.glob('*.launch.py'))
#: Which core schema validates a node's parameters (beyond their names).
SCHEMAS = {'planner_node': PlannerParams, 'sim_robot_node': SimParams}
ALLOWED_CALLS = {'LaunchDescription', 'DeclareLaunchArgument', 'LaunchConfiguration',
                 'IfCondition', 'PathJoinSubstitution', 'FindPackageShare', 'Node',
                 'ParameterValue'}


def call_name(node):
    func = node.func
    return func.id if isinstance(func, ast.Name) else getattr(func, 'attr', None)


def keyword(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


class LaunchFile:
    """What a launch file declares and starts, read from its syntax tree."""

    def __init__(self, path):
        source = path.read_text()
        compile(source, str(path), 'exec')
        self.tree = ast.parse(source)
        calls = [n for n in ast.walk(self.tree) if isinstance(n, ast.Call)]
        self.calls = {call_name(c) for c in calls}
        #: ``name = Call(...)`` assignments, to see through local variables.
        self.aliases = {n.targets[0].id: n.value for n in ast.walk(self.tree)
                        if isinstance(n, ast.Assign) and len(n.targets) == 1
                        and isinstance(n.targets[0], ast.Name)
                        and isinstance(n.value, ast.Call)}
        self.arguments = {}
        for call in (c for c in calls if call_name(c) == 'DeclareLaunchArgument'):
            name = ast.literal_eval(call.args[0])
            default = keyword(call, 'default_value')
            self.arguments[name] = {
                'default': (ast.literal_eval(default) if isinstance(default, ast.Constant)
                            else default),
                'description': ast.literal_eval(keyword(call, 'description')),
                'choices': (ast.literal_eval(keyword(call, 'choices'))
                            if keyword(call, 'choices') is not None else None)}
        self.configurations = {ast.literal_eval(c.args[0]) for c in calls
                               if call_name(c) == 'LaunchConfiguration'}
        self.nodes = [self.read_node(c) for c in calls if call_name(c) == 'Node']

    @staticmethod
    def read_node(call):
        params = {}
        for item in getattr(keyword(call, 'parameters'), 'elts', []):
            if isinstance(item, ast.Dict):
                for key, value in zip(item.keys, item.values):
                    params[ast.literal_eval(key)] = value
        return {'executable': ast.literal_eval(keyword(call, 'executable')),
                'package': ast.literal_eval(keyword(call, 'package')),
                'name': ast.literal_eval(keyword(call, 'name')), 'parameters': params}


def console_scripts():
    text = (REPO / 'setup.py').read_text()
    start = text.index("'console_scripts': [")
    block = text[start:text.index(']', start)]
    return {line.split('=')[0].strip().strip("'") for line in block.splitlines()[1:]
            if '=' in line}


@pytest.fixture(scope='module')
def declared(tmp_path_factory):
    """Return ``{executable: {parameter name: value}}`` as each node really declares them."""
    from ripf_nav.ros.planner_node import PlannerNode
    from ripf_nav.ros.recorder import Recorder
    from ripf_nav.ros.sim_node import SimRobotNode
    context = rclpy.Context()
    rclpy.init(context=context)
    out = {}
    try:
        bag = str(tmp_path_factory.mktemp('launch') / 'bag')
        for executable, cls, overrides in (
                ('planner_node', PlannerNode, []),
                ('sim_robot_node', SimRobotNode, []),
                ('recorder_node', Recorder, [Parameter('output', value=bag)])):
            node = cls(context=context, parameter_overrides=overrides)
            try:
                out[executable] = {name: param.value
                                   for name, param in node._parameters.items()}
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return out


@pytest.fixture(scope='module', params=LAUNCH_FILES)
def launch_file(request):
    return request.param, LaunchFile(LAUNCH / request.param)


def test_arguments_are_read_and_described(launch_file):
    _, parsed = launch_file
    assert parsed.arguments
    assert parsed.configurations <= set(parsed.arguments), 'reads an undeclared argument'
    for argument, info in parsed.arguments.items():
        assert info['description'].strip(), argument
        if info['choices'] is not None:
            assert info['default'] in info['choices'], argument


def test_only_standard_declarative_actions(launch_file):
    _, parsed = launch_file
    assert parsed.calls <= ALLOWED_CALLS, parsed.calls - ALLOWED_CALLS
    functions = [n.name for n in parsed.tree.body if isinstance(n, ast.FunctionDef)]
    assert functions == ['generate_launch_description']


def test_every_executable_is_an_entry_point_of_this_package(launch_file):
    _, parsed = launch_file
    assert parsed.nodes
    for node in parsed.nodes:
        assert node['package'] == 'ripf_nav'
        assert node['executable'] in console_scripts(), node['executable']


def test_every_parameter_passed_is_declared_by_its_node_with_a_valid_value(launch_file,
                                                                           declared):
    _, parsed = launch_file
    for node in parsed.nodes:
        names = declared[node['executable']]
        schema = SCHEMAS.get(node['executable'])
        for key, value in node['parameters'].items():
            assert key in names, f'{node["executable"]} declares no parameter {key!r}'
            default = names[key]
            if isinstance(value, ast.Constant):                  # a literal: its ROS type
                assert type(value.value) is type(default), (key, value.value, default)
                continue
            assert call_name(value) == 'ParameterValue', key     # typed, not YAML-guessed
            value_type = keyword(value, 'value_type').id
            assert value_type == type(default).__name__, (key, value_type, default)
            (config,) = value.args
            config = parsed.aliases.get(getattr(config, 'id', None), config)
            assert call_name(config) == 'LaunchConfiguration'
            argument = parsed.arguments[ast.literal_eval(config.args[0])]
            text = argument['default']
            if not isinstance(text, str):
                continue
            typed = {'bool': lambda t: {'true': True, 'false': False}[t],
                     'str': str}[value_type](text)
            if schema is not None and key in field_map(schema):   # the default is valid
                coerce_field(key, typed, field_map(schema)[key])
            if key == 'scenario' and typed:
                load_scenario(typed)


def test_use_scan_is_passed_exactly_when_the_planner_declares_it(launch_file, declared):
    _, parsed = launch_file
    assert 'use_scan' in parsed.arguments
    planners = [n for n in parsed.nodes if n['executable'] == 'planner_node']
    passed = any('use_scan' in n['parameters'] for n in planners)
    assert passed == ('use_scan' in declared['planner_node'])


def test_sim_demo_wires_one_loop():
    parsed = LaunchFile(LAUNCH / 'sim_demo.launch.py')
    by_exec = {n['executable']: n for n in parsed.nodes}
    assert set(by_exec) == {'sim_robot_node', 'planner_node', 'recorder_node'}
    sim = by_exec['sim_robot_node']['parameters']
    assert ast.literal_eval(sim['publish_goal']) is True         # self-contained: goal sent
    for executable in ('planner_node', 'recorder_node'):         # one clock for the loop
        assert 'use_sim_time' in by_exec[executable]['parameters']
    assert 'publish_clock' in sim
    assert parsed.arguments['use_sim_time']['default'] == 'true'


def readme_launch_section():
    text = (REPO / 'README.md').read_text()
    headings = list(re.finditer(r'^(#+) .*$', text, flags=re.MULTILINE))
    for index, heading in enumerate(headings):
        if 'launch' in heading.group(0).lower():
            level = len(heading.group(1))
            end = next((h.start() for h in headings[index + 1:]
                        if len(h.group(1)) <= level), len(text))
            return text[heading.start():end]
    return ''


def table_cells(line):
    """Split a markdown table row ``| a | b | c |`` into its stripped cells."""
    assert line.startswith('|') and line.endswith('|'), line
    return [cell.strip() for cell in line[1:-1].split('|')]


def readme_launch_tables(section):
    """
    Return ``{launch file: {argument: default}}`` from the section's argument tables.

    A table is a run of ``|`` lines headed ``argument | default | meaning``; it belongs to the
    one launch file that the text since the previous table names as ``ros2 launch ripf_nav
    NAME.launch.py``.  An argument cell is one backticked name; a default cell is a backticked
    value or ``empty`` (the empty string).
    """
    tables = {}
    before = []
    lines = section.splitlines()
    index = 0
    while index < len(lines):
        if not lines[index].startswith('|'):
            before.append(lines[index])
            index += 1
            continue
        rows = []
        while index < len(lines) and lines[index].startswith('|'):
            rows.append(table_cells(lines[index].rstrip()))
            index += 1
        named = set(re.findall(r'ros2 launch ripf_nav (\S+\.launch\.py)', '\n'.join(before)))
        before = []
        assert rows[0] == ['argument', 'default', 'meaning'], rows[0]
        assert all(set(cell) <= set('-: ') for cell in rows[1]), rows[1]
        assert len(named) == 1, f'the text before the table {rows[0]} names {named}'
        (name,) = named
        assert name not in tables, f'two README tables for {name}'
        table = {}
        for row in rows[2:]:
            assert len(row) == 3 and row[2], row
            argument = re.fullmatch(r'`([A-Za-z_][A-Za-z0-9_]*)`', row[0])
            assert argument, f'{name}: an argument cell is one `name`: {row[0]!r}'
            default = re.fullmatch(r'`([^`]*)`|empty', row[1])
            assert default, f'{name}: a default cell is `value` or empty: {row[1]!r}'
            assert argument.group(1) not in table, f'{name}: {row[0]} listed twice'
            table[argument.group(1)] = default.group(1) or ''
        tables[name] = table
    return tables


def default_text(default):
    """
    Return a declared default as README writes it.

    A literal is itself; ``PathJoinSubstitution([FindPackageShare(P), 'a', 'b'])`` is
    ``share/P/a/b`` (the package's share directory, as colcon installs it).
    """
    if not isinstance(default, ast.AST):
        return default
    if isinstance(default, ast.Call) and call_name(default) == 'FindPackageShare':
        return 'share/' + ast.literal_eval(default.args[0])
    if isinstance(default, ast.Call) and call_name(default) == 'PathJoinSubstitution':
        (parts,) = default.args
        return '/'.join(default_text(part if not isinstance(part, ast.Constant)
                                     else part.value) for part in parts.elts)
    raise AssertionError(f'a default README cannot state: {ast.dump(default)}')


def test_readme_has_one_table_per_launch_file():
    section = readme_launch_section()
    assert section, 'README.md has no section whose heading mentions launch'
    assert LAUNCH_FILES, f'no *.launch.py in {LAUNCH}'
    assert sorted(readme_launch_tables(section)) == LAUNCH_FILES


def test_arguments_and_defaults_are_readmes_table(launch_file):
    name, parsed = launch_file
    table = readme_launch_tables(readme_launch_section())[name]
    declared_defaults = {argument: default_text(info['default'])
                         for argument, info in parsed.arguments.items()}
    assert sorted(declared_defaults) == sorted(table), (
        f'{name}: declared but not in README {sorted(set(declared_defaults) - set(table))}, '
        f'in README but not declared {sorted(set(table) - set(declared_defaults))}')
    for argument, default in declared_defaults.items():
        assert default == table[argument], (name, argument, default, table[argument])
