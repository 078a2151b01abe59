"""
Launch the terrain_soil node with the Stryker-on-CL parameters.

    ros2 launch terrain_soil terrain_soil.launch.py
    ros2 launch terrain_soil terrain_soil.launch.py params_file:=/path/my.yaml use_sim_time:=true

``params_file`` defaults to ``<share>/terrain_soil/config/stryker_cl.yaml``; set
``use_sim_time:=true`` when a simulator or ``ros2 bag play --clock`` publishes /clock.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    """Describe the terrain_soil node, with its parameters file and use_sim_time as arguments."""
    default_params = PathJoinSubstitution(
        [FindPackageShare('terrain_soil'), 'config', 'stryker_cl.yaml']
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'params_file',
                default_value=default_params,
                description='ROS 2 parameters file of the terrain_soil node',
            ),
            DeclareLaunchArgument(
                'use_sim_time',
                default_value='false',
                description='Follow /clock (simulator or bag) instead of the system clock',
            ),
            Node(
                package='terrain_soil',
                executable='terrain_soil_node',
                name='terrain_soil',
                output='screen',
                emulate_tty=True,
                parameters=[
                    LaunchConfiguration('params_file'),
                    {
                        'use_sim_time': ParameterValue(
                            LaunchConfiguration('use_sim_time'), value_type=bool
                        )
                    },
                ],
            ),
        ]
    )
