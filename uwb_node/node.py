"""uwb_node: publishes ``rf_msgs/UwbCir`` on ``uwb/cir`` and ``rf_msgs/UwbRange`` on ``uwb/range``,
the tracked tag (``nav_msgs/Odometry``, map -> ``frame_id``) on ``uwb/pose``, with
``track_smooth_lag_s`` > 0 the fixed-lag smoothed tag (the same message, stamped with the
smoothed states; ``lag`` to ``2 lag`` behind, the rest when the source ends or the node stops)
on ``uwb/pose_smoothed``, and the mapped walls (``rf_msgs/WallMap``, latched) on ``uwb/walls``.

QoS of both: RELIABLE + KEEP_ALL (``wais_ros.core.ros.qos.STREAM``), as ``csi``. The source
(a DWM1001 over serial, a DecaRanging log, a recording) runs in its own thread; every range
gets its sigma and reflections from its CIR (``uwb_node.ingest``), then goes to the back end
(``uwb_node.backend``: LS fixes, the Kalman filter, the wall mapper). The counters go to
``/diagnostics`` once a second and to the log as ``wais_ros.core.ros.diagnostics`` says. A
serial source that gives no line in a second is WARN "no ranges received" (csi_node's rule for
its socket; said once in the log, counted as ``seconds_without_input``). A message the
middleware cannot take is a counted drop (``publish_failed``); a source that dies (a serial port
unplugged) ends the node with status 1 (``wais_ros.core.ros.run.NodeThread``).
"""

import sys
import threading
import time
from threading import Event

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rf_msgs.msg import UwbCir, UwbRange, WallMap

from uwb_node.backend import UwbBackEnd, pose_msg, wall_map_msg
from uwb_node.config import UwbConfig
from uwb_node.ingest import UwbIngest
from uwb_node.localiser import TagPose
from uwb_node.sources import SHELL_START_S, Measurement, open_source
from wais_ros.core.counters import DROPPED, Counters, Level
from wais_ros.core.ros.diagnostics import PUBLISH_PERIOD_S, CounterReporter, drops_since
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.logging import LoggingBridge
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import LATCHED, PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import NodeThread, publish_or_drop, run_node
from wais_ros.core.uwb import UwbCirSample, uwb_cir_msg, uwb_range_msg

#: what a serial port gives, whole reports or not: none of them in a second is "no ranges"
SERIAL_INPUT = ("lec_lines", DROPPED + "bad_lec_line", DROPPED + "overlong_line")


class UwbNode(Node):
    """Wires the configured UWB source to the ``uwb/cir`` and ``uwb/range`` publishers."""

    def __init__(self) -> None:
        super().__init__("uwb_node")
        self.log_bridge = LoggingBridge(self, "uwb_node")
        self.config = declare_config(self, UwbConfig)
        self.ingest = UwbIngest(self.config)
        self.kit = RclpyKit()
        self.cir_publisher = self.create_publisher(
            UwbCir, self.config.cir_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.range_publisher = self.create_publisher(
            UwbRange, self.config.range_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.pose_publisher = self.create_publisher(
            Odometry, self.config.pose_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.walls_publisher = self.create_publisher(
            WallMap, self.config.walls_topic, LATCHED, event_callbacks=PUBLISHER_EVENTS
        )
        smoothing = self.config.track_smooth_lag_s > 0
        self.smoothed_publisher = (
            self.create_publisher(
                Odometry, self.config.pose_smoothed_topic, STREAM, event_callbacks=PUBLISHER_EVENTS
            )
            if smoothing
            else None
        )
        self._backend_lock = threading.Lock()
        self.backend_counters = Counters("uwb_node")
        self.backend = UwbBackEnd(
            self.config, self.ingest.anchors, self.config.tag_pose[2], self.backend_counters
        )
        self.reporter = CounterReporter(
            self,
            self.ingest.counters.room,
            self._snapshot,
            self.config.summary_period,
            diagnose=self._diagnose,
        )
        self.source = open_source(self.config, self.ingest, self._now_ns)
        #: the module reports once the source has opened its shell: no "no ranges" before
        self._reports_due = time.monotonic() + SHELL_START_S + PUBLISH_PERIOD_S
        self._thread = NodeThread(self, "uwb_source", self._run)
        self._thread.start()
        where = self.config.port if self.config.source == "serial" else self.config.path
        self.get_logger().info(
            f"uwb_node: {self.config.source} {where}, publishing on "
            f"{self.range_publisher.topic_name}, {self.cir_publisher.topic_name}, "
            f"{self.pose_publisher.topic_name} and {self.walls_publisher.topic_name}"
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _snapshot(self) -> dict[str, int]:
        with self._backend_lock:
            backend = self.backend_counters.snapshot()
        return {**self.ingest.snapshot(), **backend}

    def _diagnose(self, counts: dict[str, int], previous: dict[str, int]) -> tuple[Level, str]:
        """The drops since ``previous`` (a second ago); WARN when a serial port gave nothing."""
        quiet = all(counts.get(k, 0) == previous.get(k, 0) for k in SERIAL_INPUT)
        if self.config.source == "serial" and quiet and time.monotonic() > self._reports_due:
            self.ingest.count("seconds_without_input")
            return Level.WARN, (
                f"no ranges received: is the DWM1001 on {self.config.port} on, and sending at "
                f"{self.config.baudrate} baud?"
            )
        return drops_since(counts, previous)

    def _publish(self, items: list[Measurement]) -> None:
        drop, c = self.ingest.drop, self.config
        for item in items:
            if isinstance(item, UwbCirSample):
                publish_or_drop(self.cir_publisher, uwb_cir_msg(self.kit, item), drop)
                continue
            publish_or_drop(self.range_publisher, uwb_range_msg(self.kit, item), drop)
            with self._backend_lock:
                out = self.backend.range(item)
            for pose in out.poses:
                msg = pose_msg(self.kit, pose, c.map_frame, c.frame_id)
                publish_or_drop(self.pose_publisher, msg, drop)
            self._publish_smoothed(out.smoothed)
            if out.walls is not None:
                msg = wall_map_msg(self.kit, item.stamp_ns, c.map_frame, out.walls)
                publish_or_drop(self.walls_publisher, msg, drop)

    def _publish_smoothed(self, poses: list[TagPose]) -> None:
        if self.smoothed_publisher is None:
            return
        c = self.config
        for pose in poses:
            msg = pose_msg(self.kit, pose, c.map_frame, c.frame_id)
            publish_or_drop(self.smoothed_publisher, msg, self.ingest.drop)

    def _run(self, stop: Event) -> None:
        self.source.run(self._publish, stop)
        if not stop.is_set():  # stopped: the ROS context may be gone already
            self.get_logger().info(f"uwb_node: {self.config.source} finished")
            self._end_track()

    def _end_track(self) -> None:
        """The ranges ended: the smoothed poses still held go out (once: then none are left)."""
        with self._backend_lock:
            poses = self.backend.end()
        self._publish_smoothed(poses)

    def close(self) -> None:
        """Stop the source thread (called by ``run_node`` on shutdown); the smoothed poses
        still held go out while ROS can carry them (after SIGINT it cannot: they are lost)."""
        self._thread.stop()
        if self.context.ok():
            self._end_track()
        # The ROS context may be shut down already (SIGINT): plain stderr, not /rosout.
        print(self.ingest.counters.summary(), file=sys.stderr, flush=True)
        print(self.backend_counters.summary(), file=sys.stderr, flush=True)
        self.log_bridge.close()


def main() -> int:
    return run_node(UwbNode)
