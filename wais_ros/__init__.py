"""wais-ros: Wi-Fi access points as SLAM landmarks (the WAIS method) for ROS 2 Jazzy.

This package holds what the three nodes share (message conversion, configuration, bags, time)
and the tools over them (the ``wais`` command, the simulator, the offline runner, evaluation).
"""

__version__ = "0.1.0"
