"""
The shipped views (``config/rviz/*.rviz``, ``config/foxglove_layout.json``) against the nodes.

Oracles: the ROS graph of a real planner and a real sim, started per fixed frame with the
parameters that view is for (topics, types and the publishers' QoS; no hand-copied list), rmw's
own QoS rule (``rclpy.qos.qos_check_compatible``), the messages the nodes send (each stamped in
the view's fixed frame, so no display needs TF), the message classes' fields (Foxglove's plot
paths) and setuptools' own data install.  The display class -> message type table is RViz's
(``rviz_default_plugins/plugins_description.xml``, Jazzy); rviz2 and Foxglove are not run.
"""

import filecmp
import importlib
import json
from pathlib import Path
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
import pytest
from rclpy.duration import Infinite
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, qos_check_compatible,
                       QoSCompatibility, QoSProfile, ReliabilityPolicy)
from ripf_nav.ros import conversions
from ripf_nav.ros.planner_node import PREDICTION_NAMESPACE, SCAN_MARKER_NAMESPACE
from ros_helpers import Peer, start_node, stop_node
import yaml

REPO = Path(__file__).resolve().parents[1]
RVIZ_DIR = REPO / 'config' / 'rviz'
FOXGLOVE_LAYOUT = REPO / 'config' / 'foxglove_layout.json'
FRAMES = ('world', 'odom', 'map')
NODES = ('ripf_planner', 'ripf_sim_robot')
#: rviz_default_plugins/plugins_description.xml: the message type of each display shown here
RVIZ_DISPLAY_TYPES = {
    'rviz_default_plugins/Pose': 'geometry_msgs/msg/PoseStamped',
    'rviz_default_plugins/PoseWithCovariance': 'geometry_msgs/msg/PoseWithCovarianceStamped',
    'rviz_default_plugins/Odometry': 'nav_msgs/msg/Odometry',
    'rviz_default_plugins/Path': 'nav_msgs/msg/Path',
    'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
}
#: drawn in the fixed frame itself, no topic
RVIZ_TOPICLESS_DISPLAYS = {'rviz_default_plugins/Grid'}
#: the 2D Goal Pose tool publishes PoseStamped (rviz_default_plugins/tools/goal_pose)
RVIZ_TOOL_TYPES = {'rviz_default_plugins/SetGoal': 'geometry_msgs/msg/PoseStamped'}
RVIZ_TOPICLESS_TOOLS = {'rviz_default_plugins/Interact', 'rviz_default_plugins/MoveCamera',
                        'rviz_default_plugins/Select', 'rviz_default_plugins/FocusCamera',
                        'rviz_default_plugins/Measure'}
RELIABILITY = {'Reliable': ReliabilityPolicy.RELIABLE,
               'Best Effort': ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {'Volatile': DurabilityPolicy.VOLATILE,
              'Transient Local': DurabilityPolicy.TRANSIENT_LOCAL}
#: the planner's and the sim's parameters for each view, as sim_demo.launch.py gives them
#: (pose_source and frame_id as the view's header says; the sim's scenario_frame: the frame of
#: its obstacles and amcl_pose, where the planner takes them); the world view runs a person
#: (pacing) and scans so every ~/markers namespace is drawn
VIEW_NODES = {
    'world': (['pose_source:=pose', 'frame_id:=world', 'use_scan:=true'],
              ['scenario_frame:=world', 'scenario:=pacing']),
    'odom': (['pose_source:=odometry', 'frame_id:=odom', 'use_scan:=true'],
             ['scenario_frame:=odom']),
    'map': (['pose_source:=amcl', 'frame_id:=map', 'use_scan:=true'],
            ['scenario_frame:=map', 'publish_amcl_pose:=true']),
}
#: where the goal tool clicks: 5 m ahead of the robot's start (the sim's scenario start in
#: world and map, odometry's origin in odom)
GOALS = {'world': (5.0, 2.0), 'odom': (5.0, 0.0), 'map': (5.0, 2.0)}
FOXGLOVE_PANELS = {'3D', 'Plot', 'Tab', 'DiagnosticSummary', 'DiagnosticStatusPanel'}
NUMERIC = {'double', 'float', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64',
           'uint64'}


def get_message(kind):
    """Return the message class of ``nav_msgs/msg/Path`` or ``nav_msgs/Path`` (a field's)."""
    parts = kind.split('/')
    package, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f'{package}.msg'), name)


class UniqueKeyLoader(yaml.SafeLoader):
    """safe_load that refuses a key given twice in one mapping (PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        keys = [self.construct_object(key, deep=deep) for key, _ in node.value]
        assert len(keys) == len(set(keys)), f'{node.start_mark}: a key twice in {keys}'
        return super().construct_mapping(node, deep)


def unique_keys(pairs):
    keys = [key for key, _ in pairs]
    assert len(keys) == len(set(keys)), f'a key twice in {keys}'
    return dict(pairs)


def rviz_config(frame):
    return yaml.load((RVIZ_DIR / f'{frame}.rviz').read_text(), UniqueKeyLoader)


def foxglove_layout():
    return json.loads(FOXGLOVE_LAYOUT.read_text(), object_pairs_hook=unique_keys)


def rviz_displays(config):
    """Every display of ``config``, groups flattened."""
    found = []

    def walk(displays):
        for display in displays or []:
            if display['Class'] == 'rviz_common/Group':
                walk(display.get('Displays'))
            else:
                found.append(display)
    walk(config['Visualization Manager']['Displays'])
    return found


def rviz_qos(topic):
    """Return the QoSProfile of an RViz ``Topic`` property (rviz_common QosProfileProperty)."""
    assert topic['History Policy'] == 'Keep Last', topic
    # liveliness, deadline, lease: RViz leaves rclcpp's defaults, which the rmw puts on the wire
    # as automatic and infinite (as the graph shows them), written out so that
    # qos_check_compatible can say OK rather than "system default: maybe"
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(topic['Depth']),
                      reliability=RELIABILITY[topic['Reliability Policy']],
                      durability=DURABILITY[topic['Durability Policy']],
                      liveliness=LivelinessPolicy.AUTOMATIC, deadline=Infinite,
                      lifespan=Infinite, liveliness_lease_duration=Infinite)


def rviz_endpoints(config):
    """
    Return ``(subscriptions, publications)`` of one RViz config.

    Each ``(display or tool name, topic, message type, QoSProfile)``.  A display or tool of a
    class not known here fails: it may need TF (RobotModel, TF, LaserScan) or a topic no test
    checks.
    """
    subscriptions = []
    for display in rviz_displays(config):
        cls = display['Class']
        assert display['Enabled'] is True, display['Name']
        if cls in RVIZ_TOPICLESS_DISPLAYS:
            assert display.get('Reference Frame', '<Fixed Frame>') == '<Fixed Frame>', display
            continue
        assert cls in RVIZ_DISPLAY_TYPES, f'{display["Name"]}: {cls} is not checked (TF?)'
        subscriptions.append((display['Name'], display['Topic']['Value'],
                              RVIZ_DISPLAY_TYPES[cls], rviz_qos(display['Topic'])))
    publications = []
    for tool in config['Visualization Manager']['Tools']:
        cls = tool['Class']
        if cls in RVIZ_TOPICLESS_TOOLS:
            continue
        assert cls in RVIZ_TOOL_TYPES, f'tool {cls} is not checked'
        publications.append((cls, tool['Topic']['Value'], RVIZ_TOOL_TYPES[cls],
                             rviz_qos(tool['Topic'])))
    return subscriptions, publications


def layout_leaves(node):
    """Return the panel ids of a Foxglove mosaic layout tree."""
    if isinstance(node, str):
        return [node]
    return layout_leaves(node['first']) + layout_leaves(node['second'])


def foxglove_panels(layout):
    """Return every panel id the layout shows, those inside Tab panels included."""
    shown, todo = [], layout_leaves(layout['layout'])
    while todo:
        panel = todo.pop(0)
        shown.append(panel)
        if panel.startswith('Tab!'):
            for tab in layout['configById'][panel]['tabs']:
                todo += layout_leaves(tab['layout'])
    return shown


def three_d_panel(layout, frame):
    panels = [layout['configById'][p] for p in foxglove_panels(layout) if p.startswith('3D!')
              and layout['configById'][p]['followTf'] == frame]
    assert len(panels) == 1, (frame, len(panels))
    return panels[0]


def plot_paths(layout):
    """``{plot panel id: [message path, ...]}``."""
    return {p: [path['value'] for path in layout['configById'][p]['paths']]
            for p in foxglove_panels(layout) if p.startswith('Plot!')}


def field_type(message_class, fields):
    """Return the ROS type of ``message_class``'s field ``fields`` (a list), None if absent."""
    kind = None
    for name in fields:
        if message_class is None:
            return None
        kind = message_class.get_fields_and_field_types().get(name)
        if kind is None:
            return None
        message_class = get_message(kind) if '/' in kind else None
    return kind


def robot_pose_display(subscriptions, publications):
    """Return the one display of a pose not on the goal tool's topic: the robot's."""
    goal_topics = {topic for _, topic, _, _ in publications}
    poses = [s for s in subscriptions if s[1] not in goal_topics
             and s[2] not in ('nav_msgs/msg/Path', 'visualization_msgs/msg/MarkerArray')]
    assert len(poses) == 1, poses
    return poses[0]


def split_path(path):
    topic, _, fields = path.partition('.')
    return topic, fields.split('.') if fields else []


# ------------------------------------------------------------------ the files alone

@pytest.mark.parametrize('frame', FRAMES)
def test_rviz_config_has_the_jazzy_sections_and_its_fixed_frame(frame):
    config = rviz_config(frame)
    assert {'Panels', 'Visualization Manager'} <= set(config)
    manager = config['Visualization Manager']
    assert {'Displays', 'Global Options', 'Tools', 'Views'} <= set(manager)
    assert manager['Global Options']['Fixed Frame'] == frame      # one file per fixed frame
    assert manager['Views']['Current']['Target Frame'] == '<Fixed Frame>'
    subscriptions, publications = rviz_endpoints(config)
    assert [(topic, kind) for _, topic, kind, _ in publications] == [
        ('/goal_pose', 'geometry_msgs/msg/PoseStamped')]
    names = [name for name, *_ in subscriptions]
    assert len(names) == len(set(names)), names


def test_one_rviz_config_per_fixed_frame_and_nothing_else():
    assert sorted(p.name for p in RVIZ_DIR.iterdir()) == sorted(f'{f}.rviz' for f in FRAMES)


def test_foxglove_layout_is_whole():
    layout = foxglove_layout()
    assert {'configById', 'layout', 'globalVariables', 'userNodes', 'playbackConfig'} <= set(
        layout)
    shown = foxglove_panels(layout)
    assert len(shown) == len(set(shown)), shown
    assert sorted(shown) == sorted(layout['configById'])     # no panel missing, none hidden
    assert {p.split('!')[0] for p in shown} <= FOXGLOVE_PANELS
    assert sorted(layout['configById'][p]['followTf'] for p in shown
                  if p.startswith('3D!')) == sorted(FRAMES)
    diagnostics = [p for p in shown if p.startswith('Diagnostic')]
    assert {p.split('!')[0] for p in diagnostics} == {
        'DiagnosticSummary', 'DiagnosticStatusPanel'}
    assert all(layout['configById'][p]['topicToRender'] == '/diagnostics' for p in diagnostics)


def test_foxglove_plots_name_fields_of_twist_and_of_twist_stamped():
    """Each plot has cmd_vel's v or omega once for Twist and once for TwistStamped."""
    plots = plot_paths(foxglove_layout())
    leaves = set()
    for panel, paths in plots.items():
        command = [split_path(p)[1] for p in paths if split_path(p)[0] == '/cmd_vel']
        as_twist = [f for f in command if field_type(Twist, f) == 'double']
        as_stamped = [f for f in command if field_type(TwistStamped, f) == 'double']
        assert len(as_twist) == 1 and len(as_stamped) == 1, (panel, command)
        assert len(command) == 2, (panel, command)      # every cmd_vel path is one of them
        assert as_stamped[0] == ['twist'] + as_twist[0], panel
        leaves.add('.'.join(as_twist[0]))
    assert leaves == {'linear.x', 'angular.z'}          # v and omega


def test_the_views_are_installed_to_share_config(tmp_path):
    """setup.py's data_files (what colcon's ament_python build installs) carry every view."""
    result = subprocess.run([sys.executable, 'setup.py', '-q', 'install_data', '--install-dir',
                             str(tmp_path)], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    share = tmp_path / 'share' / 'ripf_nav'
    views = sorted(RVIZ_DIR.glob('*.rviz')) + [FOXGLOVE_LAYOUT]
    assert len(views) == len(FRAMES) + 1
    for view in views:
        installed = share / view.relative_to(REPO)
        assert installed.is_file(), installed
        assert filecmp.cmp(view, installed, shallow=False), installed


# ------------------------------------------------------------------ against the nodes

def graph_endpoints(peer, topic, publishers):
    infos = (peer.node.get_publishers_info_by_topic(topic) if publishers
             else peer.node.get_subscriptions_info_by_topic(topic))
    return [info for info in infos if info.node_name in NODES]


def compatible(publisher_qos, subscription_qos):
    compatibility, reason = qos_check_compatible(publisher_qos, subscription_qos)
    return compatibility == QoSCompatibility.OK, reason


def check_graph(peer, frame, subscriptions, publications, layout):
    """Every endpoint of the RViz config and the Foxglove layout against the graph."""
    shown = {}
    tools = {topic: (kind, qos) for _, topic, kind, qos in publications}
    for name, topic, kind, qos in subscriptions:
        publishers = graph_endpoints(peer, topic, publishers=True)
        if topic in tools:          # the goal: from the view's own tool (and from the sim)
            assert tools[topic][0] == kind, (frame, name)
            ok, reason = compatible(tools[topic][1], qos)
            assert ok, f"{frame}: {name} does not show the goal tool's goals: {reason}"
        else:
            assert publishers, f'{frame}: {name}: no node publishes {topic}'
        for info in publishers:
            assert info.topic_type == kind, (frame, name, info.node_name, info.topic_type)
            ok, reason = compatible(info.qos_profile, qos)
            assert ok, f'{frame}: {name} does not match {info.node_name}: {reason}'
            # a latched topic (obstacles, amcl_pose) is shown to a view opened after it was sent
            if info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL, (
                    f'{frame}: {name} is volatile: it misses the latched message of '
                    f'{info.node_name}')
        shown[topic] = kind
    for name, topic, kind, qos in publications:
        planner = [i for i in graph_endpoints(peer, topic, publishers=False)
                   if i.node_name == 'ripf_planner']
        assert planner and all(i.topic_type == kind for i in planner), (frame, name, planner)
        for info in planner:
            ok, reason = compatible(qos, info.qos_profile)
            assert ok, f'{frame}: the planner does not take {name}: {reason}'
    goal_topics = {topic for _, topic, _, _ in publications}
    # the robot's pose display shows the planner's own pose input
    name, pose_topic, pose_type, _ = robot_pose_display(subscriptions, publications)
    taken = [i.topic_type for i in graph_endpoints(peer, pose_topic, publishers=False)
             if i.node_name == 'ripf_planner']
    assert taken == [pose_type], f'{frame}: the planner takes no pose from {name}'
    # no visual output of the nodes is left out of the view
    for topic, kinds in peer.node.get_topic_names_and_types():
        visual = {'nav_msgs/msg/Path', 'visualization_msgs/msg/MarkerArray'} & set(kinds)
        if visual and graph_endpoints(peer, topic, publishers=True):
            assert topic in shown, f'{frame}: {topic} ({visual}) is not shown'
    # Foxglove's 3D panel in this frame: the same topics, and it sends goals where RViz does
    panel = three_d_panel(layout, frame)
    assert set(panel['topics']) == set(shown), (frame, sorted(panel['topics']))
    assert panel['publish']['type'] == 'pose' and panel['publish']['poseTopic'] in goal_topics
    # Foxglove's plots: a path on a topic the nodes publish names a numeric field of its type
    for plot, paths in plot_paths(layout).items():
        for path in paths:
            topic, fields = split_path(path)
            types = {i.topic_type for i in graph_endpoints(peer, topic, publishers=True)}
            assert len(types) == 1, (plot, path, types)
            kind = types.pop()
            if topic == '/cmd_vel':             # Twist or TwistStamped: one path for each
                assert kind in ('geometry_msgs/msg/Twist', 'geometry_msgs/msg/TwistStamped')
                continue
            assert field_type(get_message(kind), fields) in NUMERIC, (plot, path, kind)
    for info in graph_endpoints(peer, '/diagnostics', publishers=True):
        assert info.topic_type == 'diagnostic_msgs/msg/DiagnosticArray', info


def frames_of(message):
    """Return the frame ids a message carries: its header's, each pose's, each marker's."""
    if hasattr(message, 'markers'):
        return [m.header.frame_id for m in message.markers]
    frames = [message.header.frame_id]
    if hasattr(message, 'poses'):
        frames += [p.header.frame_id for p in message.poses]
    return frames


@pytest.mark.ros
@pytest.mark.parametrize('frame', FRAMES)
def test_every_display_matches_the_nodes_and_needs_no_tf(frame):
    """
    The view's nodes, started as its header says: every display and the goal tool over DDS.

    Graph: each display's topic is published by the planner or the sim (the goal: by the
    view's own tool) with the display's type and a QoS the display matches; the planner takes
    the goal tool's topic and the pose display's topic; every Path and MarkerArray the nodes
    publish is shown; Foxglove's 3D panel in this frame shows the same topics.  Messages: a
    goal sent as the tool sends it (its QoS, the fixed frame) is accepted; a subscription with
    each display's own QoS receives its topic, every frame id in it is the fixed frame, and the
    ~/markers display lists the namespaces the planner draws.
    """
    config = rviz_config(frame)
    subscriptions, publications = rviz_endpoints(config)
    layout = foxglove_layout()
    (_, goal_topic, goal_kind, goal_qos), = publications
    markers_display = [d for d in rviz_displays(config) if isinstance(d.get('Topic'), dict)
                       and d['Topic']['Value'] == '/ripf_planner/markers']
    assert len(markers_display) == 1, frame
    listed = set(markers_display[0]['Namespaces'] or {})
    pose_topic = robot_pose_display(subscriptions, publications)[1]
    received = {topic: [] for _, topic, _, _ in subscriptions}
    published = set(received) | {split_path(p)[0] for paths in plot_paths(layout).values()
                                 for p in paths} | {'/diagnostics'}
    planner_args, sim_args = VIEW_NODES[frame]
    peer = Peer('view_checker')     # nodes started last: every check above fails before them
    log = peer.watch_log('ripf_planner')
    # the 2D Goal Pose tool as RViz has it: its topic and QoS, the goal in the fixed frame
    goal_tool = peer.node.create_publisher(get_message(goal_kind), goal_topic, goal_qos)
    for _, topic, kind, qos in subscriptions:
        peer.node.create_subscription(get_message(kind), topic, received[topic].append, qos)
    diagnostics = []
    peer.node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    sim = start_node('sim_robot_node', *sum((['-p', a] for a in sim_args), []))
    planner = start_node('planner_node', *sum((['-p', a] for a in planner_args), []))

    def namespaces():
        return {m.ns for a in received['/ripf_planner/markers'] for m in a.markers}

    def undiscovered():
        """Endpoints check_graph reads that are not in the graph yet (discovery takes time)."""
        missing = [f'planner subscription {t}' for t in [pose_topic] + [
            t for _, t, _, _ in publications] if not any(
                i.node_name == 'ripf_planner' for i in graph_endpoints(peer, t, False))]
        return missing + [f'publisher {t}' for t in sorted(published - {goal_topic})
                          if not graph_endpoints(peer, t, True)]

    def accepted():
        return any(line.startswith('goal accepted') for line in log)

    try:
        ready = peer.wait_matched(also=lambda: not undiscovered(), timeout=30.0)
        assert ready, f'{frame}: no node has {undiscovered()}'
        check_graph(peer, frame, subscriptions, publications, layout)
        deadline = time.monotonic() + 20.0      # a goal sent right after matching may be lost
        while not accepted() and time.monotonic() < deadline:
            goal_tool.publish(conversions.pose_to_msg(*GOALS[frame], 0.0, peer.now(), frame))
            peer.spin_until(accepted, 1.0)
        assert accepted(), f'{frame}: the planner took no goal from the tool: {log}'
        # the world view's scans and pacing person make the planner draw every namespace it
        # has: the force arrows (in every message), the scan circles and the predictions
        drawn = {SCAN_MARKER_NAMESPACE, PREDICTION_NAMESPACE} if frame == 'world' else set()
        got = peer.spin_until(lambda: all(received.values()) and namespaces() >= drawn, 40.0)
        states = [s.message for a in diagnostics for s in a.status
                  if s.hardware_id == 'ripf_planner']
        assert got, ({t: len(m) for t, m in received.items()}, sorted(namespaces()), states[-3:],
                     log)
    finally:
        peer.close()
        planner_code, planner_log = stop_node(planner)
        sim_code, sim_log = stop_node(sim)
    assert planner_code == 0 and sim_code == 0, planner_log + sim_log
    for topic, messages in received.items():
        for message in messages:
            assert set(frames_of(message)) == {frame}, (topic, set(frames_of(message)))
    assert namespaces() <= listed, (sorted(namespaces()), sorted(listed))
    if frame == 'world':
        assert namespaces() == listed
        statuses = {(s.name, s.hardware_id) for a in diagnostics for s in a.status}
        for panel in foxglove_panels(layout):
            chosen = layout['configById'][panel]
            if panel.startswith('DiagnosticStatusPanel!'):
                assert (chosen['selectedName'], chosen['selectedHardwareId']) in statuses
