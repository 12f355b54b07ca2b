"""
``ros2 launch ripf_nav sim_demo.launch.py``: simulated Burger, RI-APF planner and recorder.

The sim (``sim_robot_node``) owns simulated time (``/clock``) when ``use_sim_time`` is true,
publishes the scenario's obstacles and, as soon as the planner subscribes, its goal on
``goal_pose``; the planner (``planner_node``) drives the sim on ``cmd_vel``; the recorder
(``recorder_node``, with ``record``) writes every topic of the loop to ``bag``.

Arguments: ``scenario``, ``method``, ``pose_source``, ``frame_id``, ``record``, ``bag``,
``use_scan``, ``use_sim_time``, ``namespace``, ``log_level`` (``ros2 launch ripf_nav
sim_demo.launch.py --show-args``).  ``use_scan`` switches on the planner's LaserScan input
(``scan``).  A scenario's ``params`` (planner overrides) are not applied here: ``ripf-nav
demo`` applies them.

``pose_source`` is the planner's (``pose``: motion capture; ``odometry``: ``odom``; ``amcl``:
``odom`` corrected by ``amcl_pose``) and ``frame_id`` the loop's frame, which must be the
source's: ``world`` with ``pose``, ``odom`` with ``odometry``, ``map`` with ``amcl`` (a launch
file of plain arguments cannot derive one from the other).  ``frame_id`` is the planner's
``frame_id`` and the sim's ``scenario_frame``: the obstacles and the goal go out in it (in
``odom`` seen from the start pose, where the odometry starts), and so does ``amcl_pose``, which
the sim always publishes here (the planner subscribes it only with ``amcl``).  The sim's
``pose`` (the truth) stays in ``world``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    """Declare the arguments and the three nodes."""
    scenario = LaunchConfiguration('scenario')
    method = LaunchConfiguration('method')
    pose_source = LaunchConfiguration('pose_source')
    frame_id = LaunchConfiguration('frame_id')
    record = LaunchConfiguration('record')
    bag = LaunchConfiguration('bag')
    use_sim_time = LaunchConfiguration('use_sim_time')
    namespace = LaunchConfiguration('namespace')
    log_level = LaunchConfiguration('log_level')
    ros_arguments = ['--log-level', log_level]

    return LaunchDescription([
        DeclareLaunchArgument(
            'scenario', default_value='fixed_local_minima',
            description='Shipped scenario name or path to a scenario YAML: start, goal, '
                        'obstacles'),
        DeclareLaunchArgument(
            'method', default_value='ri-apf',
            description='Planner method: tapf, rt-apf, ri-apf, i-apf, ri-apf-plus'),
        DeclareLaunchArgument(
            'pose_source', default_value='pose', choices=['pose', 'odometry', 'amcl'],
            description="Planner's pose: pose (the sim's motion capture), odometry (odom, the "
                        "sim's wheel odometry) or amcl (odom corrected by the sim's amcl_pose); "
                        'give frame_id to match'),
        DeclareLaunchArgument(
            'frame_id', default_value='world', choices=['world', 'odom', 'map'],
            description="The loop's frame, the pose_source's: world (pose), odom (odometry) or "
                        "map (amcl); the planner's frame_id and the frame of the sim's "
                        'obstacles, goal and amcl_pose'),
        DeclareLaunchArgument(
            'record', default_value='true', choices=['true', 'false'],
            description='Record the loop to a rosbag2 (MCAP) directory'),
        DeclareLaunchArgument(
            'bag', default_value='',
            description='Bag directory to create (empty: bags/ripf_<timestamp> in the '
                        'working directory); an existing directory is never overwritten'),
        DeclareLaunchArgument(
            'use_scan', default_value='false', choices=['true', 'false'],
            description='Planner also takes obstacles from scan (LaserScan)'),
        DeclareLaunchArgument(
            'use_sim_time', default_value='true', choices=['true', 'false'],
            description='The sim publishes /clock and every node runs on simulated time'),
        DeclareLaunchArgument(
            'namespace', default_value='',
            description='Namespace of every node and topic (e.g. robot1); /clock stays global'),
        DeclareLaunchArgument(
            'log_level', default_value='info',
            description='Log level of every node: debug, info, warn, error, fatal'),

        Node(
            package='ripf_nav', executable='sim_robot_node', name='ripf_sim_robot',
            namespace=namespace, output='screen', ros_arguments=ros_arguments,
            parameters=[{
                'scenario': ParameterValue(scenario, value_type=str),
                'publish_clock': ParameterValue(use_sim_time, value_type=bool),
                'publish_goal': True,
                'scenario_frame': ParameterValue(frame_id, value_type=str),
                'publish_amcl_pose': True,
            }]),
        Node(
            package='ripf_nav', executable='planner_node', name='ripf_planner',
            namespace=namespace, output='screen', ros_arguments=ros_arguments,
            parameters=[{
                'method': ParameterValue(method, value_type=str),
                'pose_source': ParameterValue(pose_source, value_type=str),
                'frame_id': ParameterValue(frame_id, value_type=str),
                'use_scan': ParameterValue(LaunchConfiguration('use_scan'), value_type=bool),
                'use_sim_time': ParameterValue(use_sim_time, value_type=bool),
            }]),
        Node(
            package='ripf_nav', executable='recorder_node', name='ripf_recorder',
            namespace=namespace, output='screen', ros_arguments=ros_arguments,
            condition=IfCondition(record),
            parameters=[{
                'output': ParameterValue(bag, value_type=str),
                'use_sim_time': ParameterValue(use_sim_time, value_type=bool),
            }]),
    ])
