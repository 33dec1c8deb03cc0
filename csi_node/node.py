"""csi_node: publishes time-stamped ``rf_msgs/Wifi`` frames on ``csi`` (``/csi`` at the root).

QoS of ``csi``: RELIABLE + KEEP_ALL (``wais_ros.core.ros.qos.STREAM``), so a subscriber that keeps
up loses no frame even in a burst or a fast replay; KEEP_LAST(depth) was seen to lose messages
under unthrottled replay (docs/FACTS.md s.1). The source runs in its own thread; the counters go to
``/diagnostics`` once a second with the radio's health in words (``csi_node.health``), and to the
log as ``wais_ros.core.ros.diagnostics`` says: each problem once, a summary every 30 s.
"""

from threading import Event

from rclpy.node import Node
from rf_msgs.msg import Wifi

from csi_node.config import CsiConfig
from csi_node.health import diagnose
from csi_node.ingest import CsiIngest
from csi_node.sources import UdpSource, open_source
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.messages import wifi_from_frame
from wais_ros.core.ros.diagnostics import CounterReporter
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.logging import LoggingBridge
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import NodeThread, publish_or_drop, run_node


class CsiNode(Node):
    """Wires the configured CSI source to the ``/csi`` publisher."""

    def __init__(self) -> None:
        super().__init__("csi_node")
        self.log_bridge = LoggingBridge(self, "csi_node")
        self.config = declare_config(self, CsiConfig)
        self.ingest = CsiIngest(self.config)
        self.kit = RclpyKit()
        self.publisher = self.create_publisher(
            Wifi, self.config.topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        source = self.config.source
        self.reporter = CounterReporter(
            self,
            self.ingest.counters.room,
            self._snapshot,
            self.config.summary_period,
            self.config.rx_id,
            lambda counts, previous: diagnose(counts, previous, source),
        )
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.source = open_source(self.config, self.ingest, self._now_ns, use_sim_time)
        self._thread = NodeThread(self, "csi_source", self._run)
        self._thread.start()
        where = self.config.path or f"{self.config.bind_address}:{self.config.port}"
        self.get_logger().info(
            f"csi_node: {self.config.source} {where}, chip {self.config.chip}, "
            f"publishing on {self.publisher.topic_name}"
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _snapshot(self) -> dict[str, int]:
        """The ingest's counts and, for UDP, the datagrams the kernel dropped on the socket."""
        counts = self.ingest.snapshot()
        kernel = self.source.kernel_drops() if isinstance(self.source, UdpSource) else None
        if kernel:
            counts["dropped/kernel_socket"] = kernel
        return counts

    def _drop(self, reason: str) -> None:
        with self.ingest.lock:
            self.ingest.counters.drop(reason)

    def _publish(self, frames: list[CsiFrame]) -> None:
        for frame in frames:
            publish_or_drop(self.publisher, wifi_from_frame(self.kit, frame), self._drop)

    def _run(self, stop: Event) -> None:
        self.source.run(self._publish, stop)
        if not stop.is_set():
            self.get_logger().info(f"csi_node: {self.config.source} finished")

    def close(self) -> None:
        """Stop the source thread (called by ``run_node`` on shutdown)."""
        self._thread.stop()
        self.reporter.close()
        self.log_bridge.close()


def main() -> int:
    return run_node(CsiNode)
