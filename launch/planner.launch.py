"""
``ros2 launch ripf_nav planner.launch.py``: the RI-APF planner for a real Turtlebot3 Burger.

The planner (``planner_node``) takes the robot's pose from motion capture on ``pose_topic``
(best effort), goals on ``goal_pose`` (RViz's 2D Goal Pose), obstacles on ``obstacles`` (or
from ``scenario``), and drives ``cmd_vel`` (TwistStamped with ``stamped``, as the Jazzy
Turtlebot3 bringup expects).  Its parameters come from ``params_file`` (default: the shipped
``config/planner.yaml``, the paper's Table 3); with a ``namespace``, give the file a ``/**:``
block, since a ``ripf_planner:`` block only matches the node in the root namespace.

Arguments: ``pose_topic``, ``stamped``, ``params_file``, ``scenario``, ``use_scan``,
``use_sim_time``, ``namespace``, ``log_level``.  ``use_scan`` switches on the planner's
LaserScan input (``scan``, frame ``scan_frame_id`` of the params file).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    """Declare the arguments and the planner node."""
    log_level = LaunchConfiguration('log_level')

    return LaunchDescription([
        DeclareLaunchArgument(
            'pose_topic', default_value='pose',
            description='PoseStamped of the robot from motion capture (remaps pose), e.g. '
                        '/vrpn_mocap/burger/pose'),
        DeclareLaunchArgument(
            'stamped', default_value='true', choices=['true', 'false'],
            description='Publish TwistStamped on cmd_vel (Jazzy Turtlebot3 bringup); false: '
                        'Twist'),
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution(
                [FindPackageShare('ripf_nav'), 'config', 'planner.yaml']),
            description='Planner parameter YAML (ripf_planner: or /**: ros__parameters:)'),
        DeclareLaunchArgument(
            'scenario', default_value='',
            description='Optional scenario (shipped name or YAML path) whose obstacles the '
                        'planner uses; empty: obstacles only from the obstacles topic'),
        DeclareLaunchArgument(
            'use_scan', default_value='false', choices=['true', 'false'],
            description='Planner also takes obstacles from scan (LaserScan)'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='false', choices=['true', 'false'],
            description='Run on /clock instead of the system clock'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='Namespace of the node and its topics (e.g. tb3_0)'),
        DeclareLaunchArgument(
            'log_level', default_value='info',
            description='Log level: debug, info, warn, error, fatal'),

        Node(
            package='ripf_nav', executable='planner_node', name='ripf_planner',
            namespace=LaunchConfiguration('namespace'), output='screen',
            ros_arguments=['--log-level', log_level],
            remappings=[('pose', LaunchConfiguration('pose_topic'))],
            parameters=[
                LaunchConfiguration('params_file'),
                {
                    'enable_stamped_cmd_vel': ParameterValue(
                        LaunchConfiguration('stamped'), value_type=bool),
                    'scenario': ParameterValue(LaunchConfiguration('scenario'), value_type=str),
                    'use_scan': ParameterValue(LaunchConfiguration('use_scan'), value_type=bool),
                    'use_sim_time': ParameterValue(
                        LaunchConfiguration('use_sim_time'), value_type=bool),
                },
            ]),
    ])
