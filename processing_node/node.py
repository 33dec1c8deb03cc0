"""processing_node: turns ``csi`` into ``bearing`` and ``bearing/quality``.

QoS RELIABLE + KEEP_ALL on both sides (``wais_ros.core.ros.qos.STREAM``): a node that keeps up
loses no frame. All logic is in :class:`processing_node.estimator.BearingEstimator`, the object
``wais run`` calls too; this node only converts messages, forwards the estimator's log records
to its own logger and reports the counters (``wais_ros.core.ros.diagnostics``). Topic names are
relative: ``-r __ns:=/robot1`` puts them under ``/robot1``.
"""

from rclpy.node import Node
from rf_msgs.msg import Bearing, BearingQuality, Wifi

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from wais_ros.core.messages import bearing_msg, bearing_quality_msg, frame_from_wifi
from wais_ros.core.ros.diagnostics import CounterReporter
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.logging import LoggingBridge
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import run_node


class ProcessingNode(Node):
    """Wires ``csi`` to the bearing estimator and ``bearing``."""

    def __init__(self) -> None:
        super().__init__("processing_node")
        self.log_bridge = LoggingBridge(self, "processing_node")
        self.config = declare_config(self, ProcessingConfig)
        self.estimator = BearingEstimator(self.config)
        counters = self.estimator.counters
        self.reporter = CounterReporter(
            self, counters.room, counters.snapshot, self.config.summary_period
        )
        self.kit = RclpyKit()
        self.bearings = self.create_publisher(
            Bearing, self.config.bearing_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.qualities = self.create_publisher(
            BearingQuality, self.config.quality_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        csi = self.create_subscription(Wifi, self.config.csi_topic, self._on_csi, STREAM)
        self.get_logger().info(
            f"processing_node: algo={self.config.algo}, {csi.topic_name} -> "
            f"{self.bearings.topic_name} + {self.qualities.topic_name}"
        )

    def _on_csi(self, msg: Wifi) -> None:
        try:
            frame = frame_from_wifi(msg)
        except ValueError:
            self.estimator.counters.drop("malformed_wifi")
            return
        for b in self.estimator.add(frame):
            # The quality first: a graph that takes the bearing finds its companion waiting
            # instead of racing the odometry for it (wifi_graph_node/pairing.py).
            self.qualities.publish(bearing_quality_msg(self.kit, b))
            self.bearings.publish(bearing_msg(self.kit, b))

    def close(self) -> None:
        """The final counts in the log (``run_node`` calls this on shutdown)."""
        self.reporter.close()
        self.log_bridge.close()


def main() -> int:
    return run_node(ProcessingNode)
