"""Declare a node's config dataclass as ROS parameters, with defaults and descriptions.

The node's overrides (``-p``, ``--params-file``) go through the same check as ``wais run``'s
params file (:func:`wais_ros.core.config.config_from_mapping`) before anything is declared: an
int where a float is expected (``fixed_lag: 60``) is taken as that float instead of crashing
rclpy's typed declaration, and a name the node does not declare is an error instead of being
ignored (rclpy drops undeclared overrides without a word), as is a params file section that
misspells a node's name.
"""

import array
import sys
from pathlib import Path
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from wais_ros.core.config import (
    ParameterSpec,
    check_params_file,
    config_from_mapping,
    parameter_specs,
    paths_beside_files,
)

T = TypeVar("T")

_SCALAR_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_ARRAY_TYPES = {
    bool: (ParameterType.PARAMETER_BOOL_ARRAY, Parameter.Type.BOOL_ARRAY),
    int: (ParameterType.PARAMETER_INTEGER_ARRAY, Parameter.Type.INTEGER_ARRAY),
    float: (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    str: (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}

#: parameters rclpy itself reads from the overrides (besides those the node declared already)
_ROS_PREFIXES = ("qos_overrides.",)


def _declare(node: Node, spec: ParameterSpec, value: Any) -> None:
    if spec.kind is list:
        assert spec.item is not None, "param() gives every list parameter its item type"
        ros_type, unset = _ARRAY_TYPES[spec.item]
        descriptor = ParameterDescriptor(description=spec.description, type=ros_type)
        # An empty list cannot carry its type to rclpy: declare it typed and unset instead.
        node.declare_parameter(
            spec.name, value if value else unset, descriptor, ignore_override=True
        )
        return
    descriptor = ParameterDescriptor(description=spec.description, type=_SCALAR_TYPES[spec.kind])
    node.declare_parameter(spec.name, value, descriptor, ignore_override=True)


def _plain(value: Any) -> Any:
    """An override's value in the types a params file gives ``wais run`` (lists, not arrays)."""
    return list(value) if isinstance(value, array.array | tuple) else value


def node_overrides(node: Node) -> dict[str, Any]:
    """The ``-p``/``--params-file`` values meant for the node's own parameters.

    rclpy keeps them in ``Node._parameter_overrides`` (no public accessor); those of the
    parameters it declared itself (``use_sim_time``, ...) and QoS overrides are left out.
    """
    overrides = node._parameter_overrides
    return {
        name: _plain(p.value)
        for name, p in overrides.items()
        if not node.has_parameter(name) and not name.startswith(_ROS_PREFIXES)
    }


def params_files(argv: list[str]) -> list[str]:
    """The ``--params-file`` arguments of a node's command line."""
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--params-file"]


def declare_config(node: Node, cls: type[T]) -> T:
    """Check the node's overrides, declare every field of ``cls`` and return the values in effect.

    ConfigError (the node exits 2 with one line) for an unknown name, a value of a wrong type, or
    a params file section that misspells a node of the suite.
    """
    files: list[str | Path] = list(params_files(sys.argv))
    for file in files:  # a misspelled node section would leave a node at defaults
        check_params_file(file)
    overrides = node_overrides(node)
    overrides |= paths_beside_files(cls, files, node.get_name(), overrides)
    for spec in parameter_specs(cls):
        # rclpy reads an empty YAML list (``anchors: []``) as a value of no type: None
        if spec.kind is list and spec.name in overrides and overrides[spec.name] is None:
            overrides[spec.name] = []
    config = config_from_mapping(cls, overrides)
    for spec in parameter_specs(cls):
        _declare(node, spec, getattr(config, spec.name))
    return config
