"""Reading and writing recordings (rosbag2 mcap/sqlite3 and ROS 1 bags) with rosbags.

The rf_msgs types are registered from the interface package's own ``.msg`` files, the one source
of truth shared with the rosidl build.
"""

from wais_ros.core.bags.types import ros1_typestore, ros2_typestore

__all__ = ["ros1_typestore", "ros2_typestore"]
