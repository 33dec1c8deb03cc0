"""ROS 2 launch file for a full ROS 2 install (colcon-built): the three nodes, one params file.

    ros2 launch wais_ros wais.launch.py params_file:=/path/to/wais.yaml

(PyPI environments have no ``ros2 launch``: use ``wais launch --params FILE`` there.)
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    default_params = Path(get_package_share_directory("wais_ros")) / "config" / "wais.yaml"
    params = LaunchConfiguration("params_file")
    return LaunchDescription(
        [
            DeclareLaunchArgument("params_file", default_value=str(default_params)),
            *(
                Node(package="wais_ros", executable=name, name=name, parameters=[params])
                for name in ("csi_node", "processing_node", "wifi_graph_node")
            ),
        ]
    )
