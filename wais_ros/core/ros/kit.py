"""The rclpy :class:`~wais_ros.core.messages.MessageKit`: messages as rclpy message objects."""

import array
import importlib
from functools import cache
from typing import Any

import numpy as np


@cache
def message_class(msgtype: str) -> type:
    """The rclpy class of ``pkg/msg/Name``."""
    package, _, name = msgtype.split("/")
    cls: type = getattr(importlib.import_module(f"{package}.msg"), name)
    return cls


class RclpyKit:
    """Builds rclpy messages; arrays in the forms rclpy's generated setters accept fastest."""

    def new(self, msgtype: str, **fields: Any) -> Any:
        return message_class(msgtype)(**fields)

    def u8(self, data: bytes) -> "array.array[int]":
        return array.array("B", bytes(data))

    def i32(self, values: Any) -> "array.array[int]":
        return array.array("i", np.asarray(values, dtype=np.int32).tobytes())

    def f64(self, values: Any) -> "array.array[float]":
        return array.array("d", np.asarray(values, dtype=np.float64).tobytes())

    def f64_fixed(self, values: Any) -> np.ndarray:
        return np.asarray(values, dtype=np.float64)
