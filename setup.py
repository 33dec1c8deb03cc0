"""Shim for colcon's ament_python build in a full ROS 2 install; pip reads pyproject.toml.

It only adds what ament needs beside the Python packages: the package marker in the ament
index, package.xml and the default params files.
"""

from glob import glob

from setuptools import setup

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/wais_ros"]),
        ("share/wais_ros", ["package.xml"]),
        ("share/wais_ros/config", glob("config/*.yaml")),
        ("share/wais_ros/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/wais_ros/launch", glob("launch/*.launch.py")),
    ]
)
