"""QoS profiles chosen on purpose, one place for all nodes and tools.

Data streams are RELIABLE + KEEP_ALL: unthrottled replay loses messages with KEEP_LAST(depth),
while RELIABLE + KEEP_ALL on both ends delivered 10,000 of 10,000 (FACTS.md section 1). A
subscriber that keeps up therefore loses nothing. Maps are latched (TRANSIENT_LOCAL, last one).
"""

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
