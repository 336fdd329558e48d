"""One agent on one robot of a real team (ROS 2 Jazzy install).

ros2 launch coopsearch_agent agent.launch.py agent_id:=2 mission_file:=/abs/path/mission.yaml
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    agent_id = LaunchConfiguration('agent_id')
    return LaunchDescription(
        [
            DeclareLaunchArgument('agent_id', description='1-based id of this robot'),
            DeclareLaunchArgument('mission_file', description='absolute path of the mission YAML'),
            Node(
                package='coopsearch_agent',
                executable='agent_node',
                name='agent',
                output='screen',
                namespace=['agent_', agent_id],
                # launch_ros parses substituted parameter values as YAML, so '2' becomes an integer
                parameters=[
                    {'agent_id': agent_id, 'mission_file': LaunchConfiguration('mission_file')}
                ],
            ),
        ]
    )
