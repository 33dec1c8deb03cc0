"""The rosbags :class:`~wais_ros.core.messages.MessageKit`: messages as rosbags dataclasses."""

from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from wais_ros.core.bags.types import ros2_typestore


class RosbagsKit:
    """Builds rosbags messages of a typestore (Jazzy plus rf_msgs by default)."""

    def __init__(self, store: Typestore | None = None) -> None:
        self.store = store or ros2_typestore()

    def new(self, msgtype: str, **fields: Any) -> Any:
        return self.store.types[msgtype](**fields)

    def u8(self, data: bytes) -> np.ndarray:
        return np.frombuffer(bytes(data), dtype=np.uint8).copy()

    def i32(self, values: Any) -> np.ndarray:
        return np.asarray(values, dtype=np.int32)

    def f64(self, values: Any) -> np.ndarray:
        return np.asarray(values, dtype=np.float64)

    def f64_fixed(self, values: Any) -> np.ndarray:
        return np.asarray(values, dtype=np.float64)
