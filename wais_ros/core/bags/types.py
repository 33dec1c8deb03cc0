"""Typestores with the suite's messages, registered from the installed ``.msg`` files."""

import importlib.util
import os
from functools import cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rosbags.interfaces.typing import Typesdict
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from wais_ros.core.errors import WaisError

#: The bearing message of ROS 1 WAIS/WiROS recordings: the fields of ``Bearing`` under this name.
ROS1_BEARING = "rf_msgs/msg/Aoa"


def package_share(package: str) -> Path:
    """An interface package's ``share`` folder, found without importing it.

    A sourced ROS install names its prefixes in AMENT_PREFIX_PATH; an environment made from PyPI
    wheels does not set it, and has the prefix four levels above the package's Python module.
    """
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            return Path(get_package_share_directory(package))
        except PackageNotFoundError:
            pass
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise WaisError(f"interface package '{package}' is not installed (run make setup)")
    return Path(spec.origin).resolve().parents[4] / "share" / package


def msg_files(package: str) -> list[Path]:
    """The ``.msg`` files an interface package installed beside its generated code."""
    files = sorted((package_share(package) / "msg").glob("*.msg"))
    if not files:
        raise WaisError(f"no .msg files found for '{package}' (run make setup)")
    return files


def _rf_msgs_types() -> Typesdict:
    types: Typesdict = {}
    for path in msg_files("rf_msgs"):
        types.update(get_types_from_msg(path.read_text(), f"rf_msgs/msg/{path.stem}"))
    return types


@cache
def ros2_typestore() -> Typestore:
    """Jazzy's standard types plus rf_msgs, for rosbag2 recordings."""
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(_rf_msgs_types())
    return store


@cache
def ros1_typestore() -> Typestore:
    """ROS 1 Noetic's standard types plus rf_msgs (and ``Aoa``), for WAIS ``.bag`` recordings."""
    store = get_typestore(Stores.ROS1_NOETIC)
    types = _rf_msgs_types()
    types[ROS1_BEARING] = types["rf_msgs/msg/Bearing"]
    store.register(types)
    return store
