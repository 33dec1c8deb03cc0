"""``wais record``: write live topics to a rosbag2 recording, losslessly (like ros2 bag record).

Subscriptions take the wire bytes (``raw=True``) and write them as they are; RELIABLE +
KEEP_ALL so that nothing is dropped while the writer keeps up. Message types are discovered from
the ROS graph; topics that appear later are picked up when they do.
"""

import signal
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from wais_ros.core.bags.io import BagWriter
from wais_ros.core.errors import WaisError
from wais_ros.core.ros.kit import message_class
from wais_ros.core.ros.qos import STREAM


class Recorder:
    """Subscribes to the asked topics as they appear and writes what they carry."""

    def __init__(
        self, node: Node, writer: BagWriter, topics: list[str], log: Callable[[str], None]
    ) -> None:
        self.node, self.writer, self.log = node, writer, log
        self.pending = list(topics)
        self.unmatched: dict[str, Any] = {}
        self.last_message = time.monotonic()
        # On the steady clock: under use_sim_time a ROS-time timer waits for /clock, so topics
        # would be found only once a replay runs, and its first messages missed.
        node.create_timer(0.2, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def discover(self) -> None:
        """Subscribe to each asked topic once the graph knows its type."""
        known = dict(self.node.get_topic_names_and_types())
        for topic in list(self.pending):
            types = known.get(topic)
            if not types:
                continue
            msgtype = types[0]
            self.unmatched[topic] = self.node.create_subscription(
                message_class(msgtype),
                topic,
                partial(self.write, topic, msgtype),
                STREAM,
                raw=True,
            )
            self.pending.remove(topic)
        # Say so only once a publisher is matched: what it publishes from then on is recorded.
        for topic, subscription in list(self.unmatched.items()):
            if subscription.get_publisher_count() > 0:
                del self.unmatched[topic]
                self.log(f"subscribed to {topic}")

    def write(self, topic: str, msgtype: str, raw: bytes) -> None:
        self.last_message = time.monotonic()
        self.writer.write_raw(topic, msgtype, self.node.get_clock().now().nanoseconds, raw)


def record(
    out: str | Path,
    topics: list[str],
    storage: str = "mcap",
    duration_s: float | None = None,
    use_sim_time: bool = False,
    log: Callable[[str], None] = print,
    idle_s: float | None = None,
) -> int:
    """Record until SIGINT/SIGTERM/SIGHUP, ``duration_s``, or ``idle_s`` without a message
    once one came.

    The recording is closed properly then. A write that fails (a full disk) stops the recording
    with a WaisError; what was written before stays, marked unfinished, for ``wais recover``.
    A killed recorder leaves the same.
    """
    writer = BagWriter(out, storage, keep_partial=True)  # an existing output: refused first
    rclpy.init(args=[])
    overrides = [Parameter("use_sim_time", value=True)] if use_sim_time else []
    node = rclpy.create_node("wais_record", parameter_overrides=overrides)
    previous = signal.signal(signal.SIGHUP, _interrupt)  # a closed terminal: finish, as Ctrl-C
    try:
        with writer:
            recorder = Recorder(node, writer, topics, log)
            end = None if duration_s is None else time.monotonic() + duration_s
            try:
                log(f"recording {', '.join(topics)} to {out}")
                while rclpy.utilities.ok() and (end is None or time.monotonic() < end):
                    rclpy.spin_once(node, timeout_sec=0.1)
                    quiet = time.monotonic() - recorder.last_message
                    if idle_s is not None and writer.counts and quiet > idle_s:
                        log(f"no message for {idle_s:g} s: stopping")
                        break
            except (KeyboardInterrupt, ExternalShutdownException):
                pass
            if recorder.pending:
                log(f"never seen: {', '.join(recorder.pending)}")
    except WaisError as exc:
        if not writer.path.exists():  # it could not even be started
            raise
        kept = sum(writer.counts.values())
        raise WaisError(f"{exc}; {kept} messages before it: `wais recover {out}`") from exc
    finally:
        signal.signal(signal.SIGHUP, previous)
        node.destroy_node()
        rclpy.utilities.try_shutdown()
    counts = ", ".join(f"{t}={n}" for t, n in sorted(writer.counts.items())) or "nothing"
    log(f"recorded {counts}")
    return 0


def _interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt
