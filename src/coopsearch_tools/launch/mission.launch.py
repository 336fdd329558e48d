"""Launch a coopsearch mission on a real ROS 2 Jazzy install.

    ros2 launch coopsearch_tools mission.launch.py mission_file:=/abs/path/demo.yaml [record:=true
    bag:=bags/run1]

Starts the nodes of the mission (the same list ``coopsearch launch`` starts:
``coopsearch_tools.launcher.mission_nodes``): the simulator, one agent per search robot in its
namespace /agent_<id>, and for a chapter 4 mission one service agent per service robot plus a
``wmr_node`` beside each wheeled one; and optionally the recorder.  (The embedded install has no
``ros2 launch``: ``coopsearch launch`` does the same there.)
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_tools.launcher import mission_nodes


def _nodes(context):
    mission_file = LaunchConfiguration('mission_file').perform(context)
    record = LaunchConfiguration('record').perform(context).lower() in ('1', 'true', 'yes')
    bag = LaunchConfiguration('bag').perform(context) if record else None
    mission = resolve(load_mission(mission_file))  # validated before anything starts
    return [
        Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name if not spec.namespace else None,
            namespace=spec.namespace or None,
            output='screen',
            parameters=[spec.params],
        )
        for spec in mission_nodes(mission, mission_file, bag)
    ]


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
