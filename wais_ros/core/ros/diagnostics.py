"""A node's counters on ``/diagnostics`` once a second, and in the log without flooding it.

The log says each drop cause once, as a WARNING when it first appears, then one INFO summary
line every ``summary_period`` while the counts change: ``bench.live`` used to show
``wifi_graph_node dropped: low_confidence=2`` every second. ``/diagnostics`` carries every
count at 1 Hz for whoever watches (``rqt_robot_monitor``, Foxglove, a test). A node with its
own reading of the counts (csi_node: "no packets received", "set chip to ...") has each kind of
WARN or ERROR message said once too (numbers aside).
"""

import re
import sys
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from wais_ros.core import topics
from wais_ros.core.counters import DROPPED, Level, summary_line
from wais_ros.core.ros.qos import DIAGNOSTICS, PUBLISHER_EVENTS

PUBLISH_PERIOD_S = 1.0

#: ``(counts, previous counts) -> (level, message)``: a node's own reading of its counters
Diagnose = Callable[[dict[str, int], dict[str, int]], tuple[Level, str]]


def drops_since(counts: dict[str, int], previous: dict[str, int]) -> tuple[Level, str]:
    """The default reading: WARN while inputs are being dropped, naming the reasons."""
    new = {
        k.removeprefix(DROPPED): v - previous.get(k, 0)
        for k, v in counts.items()
        if k.startswith(DROPPED) and v > previous.get(k, 0)
    }
    if not new:
        return Level.OK, "ok"
    return Level.WARN, "dropped " + ", ".join(f"{k}={v}" for k, v in sorted(new.items()))


class CounterReporter:
    """Publishes a room's counts on ``/diagnostics`` and logs them as the module says.

    ``snapshot`` returns the counts (``Counters.snapshot``, or a locked copy when another
    thread counts); ``diagnose`` turns them into the status level and message.
    """

    def __init__(
        self,
        node: Node,
        room: str,
        snapshot: Callable[[], dict[str, int]],
        summary_period: float,
        hardware_id: str = "",
        diagnose: Diagnose | None = None,
    ) -> None:
        self.node, self.room, self.snapshot = node, room, snapshot
        self.diagnose = diagnose or drops_since
        #: the default reading only repeats the drop causes: its messages are not logged
        self.say_status = diagnose is not None
        self.hardware_id = hardware_id
        self.name = node.get_fully_qualified_name().lstrip("/")
        self.publisher = node.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS, event_callbacks=PUBLISHER_EVENTS
        )
        self._previous: dict[str, int] = {}
        self._announced: set[str] = set()
        self._said: set[str] = set()
        self._summarised: dict[str, int] = {}
        node.create_timer(PUBLISH_PERIOD_S, self.publish)
        if summary_period > 0.0:
            node.create_timer(summary_period, self.log_summary)

    def publish(self) -> None:
        """One ``/diagnostics`` status; a warning for each drop cause not seen before."""
        logger = self.node.get_logger()
        counts = self.snapshot()
        for key in counts:
            if key.startswith(DROPPED) and key not in self._announced:
                self._announced.add(key)
                reason = key.removeprefix(DROPPED)
                logger.warning(
                    f"{self.room}: dropping inputs: {reason} (said once; see /diagnostics)"
                )
        level, message = self.diagnose(counts, self._previous)
        self._previous = counts
        kind = re.sub(r"\d+", "#", message)
        if self.say_status and level > Level.OK and kind not in self._said:
            self._said.add(kind)
            if level >= Level.ERROR:
                logger.error(message)
            else:
                logger.warning(message)
        status = DiagnosticStatus(
            level=bytes([int(level)]),
            name=self.name,
            message=message,
            hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in counts.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)

    def log_summary(self) -> None:
        """The counts in one INFO line, if they changed since the last one."""
        counts = self.snapshot()
        if counts != self._summarised:
            self._summarised = counts
            self.node.get_logger().info(summary_line(self.room, counts))

    def close(self) -> None:
        """The final counts, on stderr: at shutdown (SIGINT) the ROS context, and with it
        ``/rosout``, may be gone already."""
        print(summary_line(self.room, self.snapshot()), file=sys.stderr, flush=True)
