"""
``ros2 launch ripf_nav planner.launch.py``: the RI-APF planner for a real Turtlebot3 Burger.

The planner (``planner_node``) takes the robot's pose from motion capture on ``pose_topic``
(best effort), goals on ``goal_pose`` (RViz's 2D Goal Pose), obstacles on ``obstacles`` (or
from ``scenario``), and drives ``cmd_vel`` (TwistStamped with ``stamped``, as the Jazzy
Turtlebot3 bringup expects).  Its parameters come from ``params_file`` (default: the shipped
``config/planner.yaml``, the paper's Table 3); with a ``namespace``, give the file a ``/**:``
block, since a ``ripf_planner:`` block only matches the node in the root namespace.

Arguments: ``pose_topic``, ``stamped``, ``params_file``, ``scenario``, ``use_scan``,
``pose_source``, ``use_odom_velocity``, ``odom_topic``, ``amcl_pose_topic``, ``use_sim_time``,
``namespace``, ``log_level``.  ``use_scan`` switches on the planner's LaserScan input (``scan``,
frame ``scan_frame_id`` of the params file).

``pose_source`` picks the pose: ``pose`` (motion capture on ``pose_topic``), ``odometry``
(nav_msgs/Odometry on ``odom_topic``, the Turtlebot3 bringup's ``odom``) or ``amcl`` (that
odometry corrected by ``amcl_pose_topic``).  Inputs in another frame than ``frame_id`` are
rejected, and ``frame_id`` comes from ``params_file`` (``world`` in the shipped one): give
``odometry`` a file with ``frame_id: odom`` and ``amcl`` one with ``frame_id: map`` (the planner
warns at start when they differ).  ``use_odom_velocity`` (with ``pose``) takes the safety
filter's measured velocity from ``odom_topic``.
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
            'pose_source', default_value='pose', choices=['pose', 'odometry', 'amcl'],
            description='Where the pose comes from: pose (PoseStamped on pose_topic), odometry '
                        '(Odometry on odom_topic; frame_id odom in params_file) or amcl '
                        '(odometry corrected by amcl_pose_topic; frame_id map)'),
        DeclareLaunchArgument(
            'use_odom_velocity', default_value='false', choices=['true', 'false'],
            description="With pose_source pose: the safety filter's measured velocity from "
                        'odom_topic'),
        DeclareLaunchArgument(
            'odom_topic', default_value='odom',
            description='nav_msgs/Odometry of the robot (remaps odom), e.g. /tb3_0/odom'),
        DeclareLaunchArgument(
            'amcl_pose_topic', default_value='amcl_pose',
            description='PoseWithCovarianceStamped from AMCL (remaps amcl_pose), e.g. '
                        '/amcl_pose'),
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
            remappings=[('pose', LaunchConfiguration('pose_topic')),
                        ('odom', LaunchConfiguration('odom_topic')),
                        ('amcl_pose', LaunchConfiguration('amcl_pose_topic'))],
            parameters=[
                LaunchConfiguration('params_file'),
                {
                    'enable_stamped_cmd_vel': ParameterValue(
                        LaunchConfiguration('stamped'), value_type=bool),
                    'scenario': ParameterValue(LaunchConfiguration('scenario'), value_type=str),
                    'use_scan': ParameterValue(LaunchConfiguration('use_scan'), value_type=bool),
                    'pose_source': ParameterValue(LaunchConfiguration('pose_source'),
                                                  value_type=str),
                    'use_odom_velocity': ParameterValue(LaunchConfiguration('use_odom_velocity'),
                                                        value_type=bool),
                    'use_sim_time': ParameterValue(
                        LaunchConfiguration('use_sim_time'), value_type=bool),
                },
            ]),
    ])
