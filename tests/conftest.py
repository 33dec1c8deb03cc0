"""Test-session setup: keep DDS on this machine and on a domain of its own.

Set before anything imports rclpy, and inherited by every process a test starts
(docs/FACTS.md section 1: LOCALHOST discovery and a random ROS_DOMAIN_ID per run).
"""

import os
import random

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 100))
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")
