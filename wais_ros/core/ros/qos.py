"""QoS profiles chosen on purpose, the one place for all nodes and tools.

Data streams are RELIABLE + KEEP_ALL: unthrottled replay loses messages with KEEP_LAST(depth),
while RELIABLE + KEEP_ALL on both ends delivered 10,000 of 10,000 (docs/FACTS.md section 1). A
subscriber that keeps up therefore loses nothing. Maps (the path, the AP map and its markers)
are latched: TRANSIENT_LOCAL, the last one kept, so that an RViz or Foxglove opened late gets
the current map at once. A volatile subscriber (``STREAM``, e.g. the recorder) still matches a
latched publisher; it just gets no history.
"""

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: ``/diagnostics``: the profile diagnostic_updater and the aggregator use (depth 10, volatile)
DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Event callbacks of our publishers: none. rclpy's defaults add two waitables per publisher
#: (incompatible QoS / type warnings) that its executor rebuilds into the wait set on every
#: message: a node shaped like wifi_graph_node spent 1.2 ms of CPU per callback, 0.9 without.
#: A subscriber asking for an incompatible QoS still reports it on its own side, and our
#: subscriptions keep their default warnings for publishers that cannot reach them.
PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
