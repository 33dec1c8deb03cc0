"""csi_node: publishes time-stamped ``rf_msgs/Wifi`` frames on ``/csi``.

QoS of ``/csi``: RELIABLE + KEEP_ALL (``wais_ros.core.ros.qos.STREAM``), so a subscriber that keeps
up loses no frame even in a burst or a fast replay; KEEP_LAST(depth) was seen to lose messages
under unthrottled replay (FACTS.md s.1). The source runs in its own thread; the counters go to
``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``) and the log once a second.
"""

import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rf_msgs.msg import Wifi

from csi_node.config import CsiConfig
from csi_node.health import Level, diagnose
from csi_node.ingest import CsiIngest
from csi_node.sources import open_source
from wais_ros.core.measurements import CsiFrame
from wais_ros.core.messages import wifi_from_frame
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import run_node

REPORT_PERIOD_S = 1.0
LOG_PERIOD_S = 10.0


class CsiNode(Node):
    """Wires the configured CSI source to the ``/csi`` publisher."""

    def __init__(self) -> None:
        super().__init__("csi_node")
        self.config = declare_config(self, CsiConfig)
        self.ingest = CsiIngest(self.config)
        self.kit = RclpyKit()
        self.publisher = self.create_publisher(
            Wifi, self.config.topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.diagnostics = self.create_publisher(
            DiagnosticArray, "/diagnostics", 10, event_callbacks=PUBLISHER_EVENTS
        )
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.source = open_source(self.config, self.ingest, self._now_ns, use_sim_time)
        self._reported: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="csi_source", daemon=True)
        self._thread.start()
        self.create_timer(REPORT_PERIOD_S, self._report)
        where = self.config.path or f"{self.config.bind_address}:{self.config.port}"
        self.get_logger().info(
            f"csi_node: {self.config.source} {where}, chip {self.config.chip}, "
            f"publishing on {self.publisher.topic_name}"
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _publish(self, frames: list[CsiFrame]) -> None:
        for frame in frames:
            self.publisher.publish(wifi_from_frame(self.kit, frame))

    def _run(self) -> None:
        try:
            self.source.run(self._publish, self._stop)
            self.get_logger().info(f"csi_node: {self.config.source} finished")
        except Exception as exc:  # the thread must report, not vanish
            self.get_logger().error(f"csi_node: source stopped: {exc}")

    def _report(self) -> None:
        counts = self.ingest.snapshot()
        level, message = diagnose(counts, self._reported, self.config.source)
        self._reported = counts
        status = DiagnosticStatus(
            level=bytes([int(level)]),
            name=f"{self.get_name()}: csi",
            message=message,
            hardware_id=self.config.rx_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in counts.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics.publish(array)
        # Said once, then every LOG_PERIOD_S while it lasts: a misconfigured radio is obvious
        # at once without flooding the log.
        if level == Level.ERROR:
            self.get_logger().error(message, throttle_duration_sec=LOG_PERIOD_S)
        elif level == Level.WARN:
            self.get_logger().warning(message, throttle_duration_sec=LOG_PERIOD_S)

    def close(self) -> None:
        """Stop the source thread (called by ``run_node`` on shutdown)."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        # The ROS context may be shut down already (SIGINT): plain stderr, not /rosout.
        print(self.ingest.counters.summary(), file=sys.stderr, flush=True)


def main() -> int:
    return run_node(CsiNode)
