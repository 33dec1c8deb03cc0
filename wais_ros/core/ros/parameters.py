"""Declare a node's config dataclass as ROS parameters, with defaults and descriptions."""

from typing import TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from wais_ros.core.config import ParameterSpec, config_from_mapping, parameter_specs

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


def _declare(node: Node, spec: ParameterSpec) -> object:
    if spec.kind is list:
        ros_type, unset = _ARRAY_TYPES[spec.item]
        descriptor = ParameterDescriptor(description=spec.description, type=ros_type)
        # An empty list cannot carry its type to rclpy: declare it typed and unset instead.
        value = spec.default if spec.default else unset
        declared = node.declare_parameter(spec.name, value, descriptor).value
        return spec.default if declared is None else list(declared)
    descriptor = ParameterDescriptor(description=spec.description, type=_SCALAR_TYPES[spec.kind])
    return node.declare_parameter(spec.name, spec.default, descriptor).value


def declare_config(node: Node, cls: type[T]) -> T:
    """Declare every field of ``cls`` on ``node`` and return the values in effect."""
    values = {spec.name: _declare(node, spec) for spec in parameter_specs(cls)}
    return config_from_mapping(cls, values)
