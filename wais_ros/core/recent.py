"""The most recently heard transmitters, to bound per-transmitter state.

A node keeps a little state per transmitter MAC (csi_node: how many packets its frames have,
its ap_id; processing_node: its window of frames). The MACs are the air's choice, not ours: a
crowded street or randomised probe requests bring new ones without end, and state that is
never forgotten grows without bound (60k random MACs: 1.8 kB each, never evicted). A
:class:`RecentKeys` names the least recently heard key to forget once there are too many.
"""

from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)


class RecentKeys(Generic[K]):
    """The ``capacity`` most recently touched keys, least recent first."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self._keys: OrderedDict[K, None] = OrderedDict()

    def touch(self, key: K) -> K | None:
        """Mark ``key`` as just heard; the key to forget when that makes one too many."""
        keys = self._keys
        if key in keys:
            keys.move_to_end(key)
            return None
        keys[key] = None
        if len(keys) > self.capacity:
            return keys.popitem(last=False)[0]
        return None

    def __len__(self) -> int:
        return len(self._keys)
