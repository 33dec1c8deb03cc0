"""ROS 2 launch file for a full ROS 2 install (colcon-built): the nodes, one params file.

    ros2 launch wais_ros wais.launch.py params_file:=/path/to/wais.yaml
    ros2 launch wais_ros wais.launch.py params_file:=/path/to/wais.yaml uwb:=true

The three Wi-Fi nodes, and ``uwb_node`` with ``uwb:=true`` (its source in the params file's
``uwb_node:`` section). (PyPI environments have no ``ros2 launch``: use ``wais launch --params
FILE [--uwb]`` there.)
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    default_params = Path(get_package_share_directory("wais_ros")) / "config" / "wais.yaml"
    params = LaunchConfiguration("params_file")
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=str(default_params)),
            DeclareLaunchArgument(
                "uwb", default_value="false", description="start uwb_node too (true/false)"
            ),
            *(
                Node(package="wais_ros", executable=name, name=name, parameters=[params])
                for name in ("csi_node", "processing_node", "wifi_graph_node")
            ),
            Node(
                package="wais_ros",
                executable="uwb_node",
                name="uwb_node",
                parameters=[params],
                condition=IfCondition(LaunchConfiguration("uwb")),
            ),
        ]
    )
