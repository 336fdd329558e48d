"""The wheeled-robot (WMR) node on one real robot (ROS 2 Jazzy install).

ros2 launch coopsearch_agent wmr.launch.py robot_id:=2
ros2 launch coopsearch_agent wmr.launch.py robot_id:=2 \
    cmd_vel:=/diff_drive_controller/cmd_vel odom:=/diff_drive_controller/odom

The node runs in /agent_<robot_id> and reads the parameters of config/wmr_params.yaml (or
params_file:=...); cmd_vel and odom remap its topics onto the base's.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    robot_id = LaunchConfiguration('robot_id')
    return LaunchDescription(
        [
            DeclareLaunchArgument('robot_id', description='1-based id of this robot'),
            DeclareLaunchArgument(
                'params_file',
                default_value=PathJoinSubstitution(
                    [FindPackageShare('coopsearch_agent'), 'config', 'wmr_params.yaml']
                ),
                description='parameters of the node (limits, period, mode, QoS)',
            ),
            DeclareLaunchArgument(
                'cmd_vel', default_value='cmd_vel', description="the base's velocity command"
            ),
            DeclareLaunchArgument(
                'odom', default_value='odom', description="the base's (or mocap's) odometry"
            ),
            DeclareLaunchArgument(
                'use_sim_time', default_value='false', description='follow /clock'
            ),
            Node(
                package='coopsearch_agent',
                executable='wmr_node',
                name='wmr',
                output='screen',
                namespace=['agent_', robot_id],
                parameters=[
                    LaunchConfiguration('params_file'),
                    {'use_sim_time': LaunchConfiguration('use_sim_time')},
                ],
                remappings=[
                    ('cmd_vel', LaunchConfiguration('cmd_vel')),
                    ('odom', LaunchConfiguration('odom')),
                ],
            ),
        ]
    )
