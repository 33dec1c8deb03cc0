"""The wifi_graph_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from wais_ros.config import param


@dataclass
class GraphConfig:
    """How odometry and bearings become the Wi-Fi graph."""

    radio_pose: list = param(
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "x, y, z, roll, pitch, yaw of the radio frame in base_link (metres, radians)",
        float,
    )
    map_frame: str = param("map", "global frame the corrected poses and the AP map are in")
    odom_frame: str = param("odom", "frame of the incoming odometry")
    base_frame: str = param("base_link", "robot body frame")
    odom_topic: str = param("/odom", "topic of the incoming odometry")
    bearing_topic: str = param("/bearing", "topic of the incoming bearings")
