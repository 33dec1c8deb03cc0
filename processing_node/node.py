"""processing_node: turns ``/csi`` into ``/bearing`` and ``/bearing/quality``.

QoS RELIABLE + KEEP_ALL on both sides (``wais_ros.core.ros.qos.STREAM``): a node that keeps up loses
no frame. All logic is in :class:`processing_node.estimator.BearingEstimator`, the object
``wais run`` calls too; this node only converts messages and logs the counters once a second.
"""

from rclpy.node import Node
from rf_msgs.msg import Bearing, BearingQuality, Wifi

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from wais_ros.core.messages import bearing_msg, bearing_quality_msg, frame_from_wifi
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import run_node

REPORT_PERIOD_S = 1.0


class ProcessingNode(Node):
    """Wires ``/csi`` to the bearing estimator and ``/bearing``."""

    def __init__(self) -> None:
        super().__init__("processing_node")
        self.config = declare_config(self, ProcessingConfig)
        logger = self.get_logger()
        self.estimator = BearingEstimator(self.config, log=logger.warning)
        self.kit = RclpyKit()
        self.bearings = self.create_publisher(
            Bearing, self.config.bearing_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.qualities = self.create_publisher(
            BearingQuality, self.config.quality_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.create_subscription(Wifi, self.config.csi_topic, self._on_csi, STREAM)
        self.create_timer(REPORT_PERIOD_S, self._report)
        logger.info(
            f"processing_node: algo={self.config.algo}, {self.config.csi_topic} -> "
            f"{self.config.bearing_topic} + {self.config.quality_topic}"
        )

    def _on_csi(self, msg: Wifi) -> None:
        try:
            frame = frame_from_wifi(msg)
        except ValueError:
            self.estimator.counters.drop("malformed_wifi")
            return
        for b in self.estimator.add(frame):
            self.bearings.publish(bearing_msg(self.kit, b))
            self.qualities.publish(bearing_quality_msg(self.kit, b))

    def _report(self) -> None:
        self.estimator.counters.report_new_drops(self.get_logger().warning)

    def close(self) -> None:
        self.get_logger().info(self.estimator.counters.summary())


def main() -> int:
    return run_node(ProcessingNode)
