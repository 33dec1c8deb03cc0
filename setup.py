"""The package's metadata and what it installs, for pip and for colcon alike.

Here rather than in pyproject.toml's ``[project]``, because colcon's ament_python build reads
setup.py the old way: it reads the arguments back with ``ast.literal_eval`` (a SpecifierSet from
``requires-python`` breaks it), builds with the environment's own setuptools (68 in a ROS 2 Jazzy
install on Ubuntu 24.04, which rejects a PEP 639 ``license`` string) and, for
``--symlink-install``, runs this file in its build folder, where pyproject.toml is not.
``data_files`` are what a colcon install needs beside the Python packages: the package marker in
the ament index, package.xml, the hook that puts ``lib/wais_ros`` on PATH (see colcon.pkg), the
params, RViz and launch files.
"""

from glob import glob
from pathlib import Path

from setuptools import find_namespace_packages, setup

setup(
    name="wais-ros",
    version="0.1.0",
    description=(
        "Wi-Fi access points as SLAM landmarks for ROS 2 Jazzy: CSI ingest, PCAB bearings and"
        " a GTSAM iSAM2 Wi-Fi graph (WAIS)"
    ),
    long_description=Path(__file__).resolve().with_name("README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="MIT",
    python_requires=">=3.11",
    # Pinned to versions seen to work together on CPython 3.11 (gtsam 4.2 segfaults with NumPy 2).
    # package.xml names each by its rosdep key (tests/test_colcon.py checks).
    install_requires=[
        "ros-jazzy-rclpy[fastrtps]==7.1.6",
        "ros-jazzy-common-interfaces==5.3.6",
        "gtsam==4.3.0",
        "numpy==2.4.6",
        "scipy==1.17.1",
        "rosbags==0.11.9",
        "mcap==1.6.0",
        "mcap-ros2-support==0.6.0",
        "matplotlib==3.11.2",
        "tqdm==4.70.1",
        "PyYAML==6.0.4",
        "pyserial==3.5",
    ],
    extras_require={
        "dev": [
            "pytest==9.2.0",
            "ruff==0.17.7",
            "csiread==1.4.1",
            "mypy==2.4.1",
            "types-PyYAML==6.0.12.20261206",
        ],
    },
    entry_points={
        "console_scripts": [
            "wais = wais_ros.tools.cli.main:main",
            "csi_node = wais_ros.tools.ros.entry:csi_node",
            "processing_node = wais_ros.tools.ros.entry:processing_node",
            "wifi_graph_node = wais_ros.tools.ros.entry:wifi_graph_node",
            "uwb_node = wais_ros.tools.ros.entry:uwb_node",
        ],
    },
    packages=find_namespace_packages(
        include=["wais_ros*", "csi_node*", "processing_node*", "wifi_graph_node*", "uwb_node*"]
    ),
    package_data={"wais_ros": ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/wais_ros"]),
        ("share/wais_ros", ["package.xml"]),
        ("share/wais_ros/hook", ["resource/lib_path.dsv"]),
        ("share/wais_ros/config", glob("config/*.yaml") + glob("config/*.rviz")),
        ("share/wais_ros/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/wais_ros/config/datasets/mutrack", glob("config/datasets/mutrack/*.yaml")),
        (
            "share/wais_ros/config/datasets/mutrack/compensation",
            glob("config/datasets/mutrack/compensation/*.npy"),
        ),
        ("share/wais_ros/launch", glob("launch/*.launch.py")),
    ],
)
