"""wais-ros: Wi-Fi access points as SLAM landmarks (the WAIS method) for ROS 2 Jazzy.

This package holds what the three nodes share (message conversion, configuration, bags, time)
and the tools over them (the ``wais`` command, the simulator, the offline runner, evaluation).
"""

import os

# The suite's linear algebra is on tiny matrices (4x4 covariances, small GTSAM blocks), where
# OpenBLAS threads cost about 3x in synchronisation; one thread per process, unless the user says
# otherwise. Set before numpy is first imported by any of the suite's entry points.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
