"""Launch a coopsearch mission on a real ROS 2 Jazzy install.

    ros2 launch coopsearch_tools mission.launch.py mission_file:=/abs/path/demo.yaml [record:=true
    bag:=bags/run1]

Starts the simulator and one agent per robot of the mission, each in its own
namespace /agent_<id>, and optionally the recorder.  (The embedded install has
no ``ros2 launch``: ``coopsearch launch`` does the same there.)
"""

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    mission_file = LaunchConfiguration('mission_file').perform(context)
    with open(mission_file) as fh:
        n_agents = int((yaml.safe_load(fh) or {}).get('agents', {}).get('count', 3))
    record = LaunchConfiguration('record').perform(context).lower() in ('1', 'true', 'yes')
    extra = 1 if record else 0
    nodes = [
        Node(
            package='coopsearch_sim',
            executable='sim_node',
            name='sim',
            output='screen',
            parameters=[{'mission_file': mission_file, 'extra_subscribers': extra}],
        )
    ]
    for i in range(1, n_agents + 1):
        nodes.append(
            Node(
                package='coopsearch_agent',
                executable='agent_node',
                name='agent',
                namespace=f'agent_{i}',
                output='screen',
                parameters=[
                    {'agent_id': i, 'mission_file': mission_file, 'extra_subscribers': extra}
                ],
            )
        )
    nodes.append(
        Node(
            package='coopsearch_tools',
            executable='recorder_node',
            name='recorder',
            output='screen',
            condition=IfCondition(LaunchConfiguration('record')),
            parameters=[{'output': LaunchConfiguration('bag'), 'mission_file': mission_file}],
        )
    )
    return nodes


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument('mission_file', description='absolute path of the mission YAML'),
            DeclareLaunchArgument(
                'record', default_value='true', description='record every mission topic'
            ),
            DeclareLaunchArgument(
                'bag', default_value='coopsearch_bag', description='bag folder to create'
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
