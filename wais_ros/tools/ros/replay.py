"""``wais replay``: publish a rosbag2 recording's topics as recorded, with ``/clock``.

Like ``ros2 bag play``: the recorded CDR bytes are published as they are, paced by the
recording's timestamps (``rate`` times real time), with ``/clock`` for ``use_sim_time``. Each
message is deserialised first (~50 us): one whose bytes are damaged is left out and counted
(the middleware would drop it at each subscriber without a word).

``/clock`` goes out at a fixed rate (``clock_hz``), as ``ros2 bag play --clock`` does, and not
with every message: each ``/clock`` message wakes every ``use_sim_time`` node's executor, which
costs an rclpy node 0.5-1 ms of CPU, so its rate is most of what idle nodes spend (100 Hz plus
one per message cost our three nodes ~0.2 cores together; 20 Hz ~0.04).
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock

from wais_ros.core.bags.io import read_raw, topics_of
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.ros.kit import message_class
from wais_ros.core.ros.qos import STREAM
from wais_ros.core.time import NS_PER_S, ns_to_sec_nanosec
from wais_ros.core.topics import Root

#: default ``/clock`` rate: sim time in 50 ms steps, plenty for 1 Hz report timers
CLOCK_HZ = 20.0


@dataclass
class ReplayOptions:
    """What ``wais replay`` does; see its ``--help``."""

    rate: float = 1.0
    loop: bool = False
    start_s: float = 0.0
    duration_s: float | None = None
    topics: list[str] | None = None
    remap: dict[str, str] = field(default_factory=dict)
    clock_hz: float = CLOCK_HZ
    wait_for: list[str] = field(default_factory=list)
    wait_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        """Refuse values that cannot be played, before anything starts."""
        checks = [
            (
                self.rate > 0 and math.isfinite(self.rate),
                f"--rate must be positive, got {self.rate}",
            ),
            (
                self.clock_hz >= 0 and math.isfinite(self.clock_hz),
                f"--clock must be >= 0 Hz (0: off), got {self.clock_hz}",
            ),
            (
                self.start_s >= 0 and math.isfinite(self.start_s),
                f"--start must be >= 0 s, got {self.start_s}",
            ),
            (
                self.duration_s is None or self.duration_s > 0,
                f"--duration must be positive, got {self.duration_s}",
            ),
            (
                self.wait_timeout_s > 0,
                f"the wait timeout must be positive, got {self.wait_timeout_s}",
            ),
        ]
        for ok, message in checks:
            if not ok:
                raise WaisError(message)


class Replayer:
    """Publishes one recording's messages on time; one publisher per topic."""

    def __init__(self, node: Node, bag: Path, options: ReplayOptions) -> None:
        self.node, self.bag, self.options = node, bag, options
        types = topics_of(bag)
        wanted = options.topics or sorted(types)
        missing = [t for t in wanted if t not in types]
        if missing:
            raise WaisError(f"{bag} has no topic {', '.join(missing)}")
        self.topics = wanted
        self.publishers = {topic: self._publisher(types[topic], topic) for topic in wanted}
        self.clock = node.create_publisher(Clock, Root.CLOCK, STREAM) if options.clock_hz else None
        self.published = 0
        self.damaged = Counters("wais_replay")  # messages whose bytes do not deserialise

    def _publisher(self, msgtype: str, topic: str) -> Publisher:
        name = self.options.remap.get(topic, topic)
        try:
            return self.node.create_publisher(message_class(msgtype), name, STREAM)
        except InvalidTopicNameException as exc:
            reason = str(exc).splitlines()[0]
            raise WaisError(f"cannot publish {topic} as {name!r}: {reason}") from None

    def wait_for_subscribers(self) -> None:
        """Block until each ``wait_for`` topic has a subscriber (or time out with an error)."""
        deadline = time.monotonic() + self.options.wait_timeout_s
        for topic in self.options.wait_for:
            publisher = self.publishers.get(topic)
            if publisher is None:
                raise WaisError(f"--wait-for {topic}: not a replayed topic")
            while publisher.get_subscription_count() == 0:
                if time.monotonic() > deadline:
                    raise WaisError(
                        f"no subscriber on {topic} after {self.options.wait_timeout_s} s"
                    )
                time.sleep(0.05)

    def wait_for_acknowledgements(self, timeout_s: float = 10.0) -> None:
        """Let reliable subscribers take the last messages before the publishers go away."""
        deadline = time.monotonic() + timeout_s
        clock = [] if self.clock is None else [self.clock]  # its last stamp: the end of the play
        for publisher in [*self.publishers.values(), *clock]:
            remaining = max(0.0, deadline - time.monotonic())
            publisher.wait_for_all_acked(Duration(seconds=remaining))

    def _publish_clock(self, stamp_ns: int) -> None:
        if self.clock is not None:
            sec, nanosec = ns_to_sec_nanosec(stamp_ns)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = sec, nanosec
            self.clock.publish(msg)

    def play_once(self) -> None:
        """Publish every message once, paced by its recorded timestamp."""
        rate, start_offset = self.options.rate, round(self.options.start_s * NS_PER_S)
        duration = self.options.duration_s
        end = None if duration is None else round(duration * NS_PER_S)
        clock_period = 1.0 / self.options.clock_hz if self.options.clock_hz else None
        first = last = None
        wall0 = time.monotonic()
        next_clock = wall0
        for topic, _, stamp, raw in read_raw(self.bag, self.topics, self.damaged):
            if first is None:
                first = stamp + start_offset
            if stamp < first:
                continue
            if end is not None and stamp - first > end:
                break
            due = wall0 + (stamp - first) / NS_PER_S / rate
            while True:
                now = time.monotonic()
                if clock_period is not None and now >= next_clock:
                    sim_now = first + round((now - wall0) * rate * NS_PER_S)
                    self._publish_clock(min(sim_now, stamp))
                    next_clock += clock_period
                    if next_clock <= now:  # fell behind: no burst to catch up
                        next_clock = now + clock_period
                if now >= due:
                    break
                wake = due if clock_period is None else min(due, next_clock)
                time.sleep(wake - now)
            self.publishers[topic].publish(raw)
            self.published += 1
            last = stamp
        if last is not None:
            self._publish_clock(last)  # sim time reaches the last message played


def replay(bag: str | Path, options: ReplayOptions, log: Callable[[str], None] = print) -> int:
    """Run a replay to the end (or forever with ``loop``); exit status 0."""
    rclpy.init(args=[])
    node = rclpy.create_node("wais_replay")
    try:
        player = Replayer(node, Path(bag), options)
        player.wait_for_subscribers()
        log(f"replaying {len(player.topics)} topics of {bag} at {options.rate}x")
        while True:
            player.play_once()
            if not options.loop:
                break
        player.wait_for_acknowledgements()
        damaged = player.damaged.dropped()
        left = ", ".join(f"{k}={v}" for k, v in damaged.items())
        log(f"replayed {player.published} messages" + f"; left out: {left}" * bool(damaged))
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.utilities.try_shutdown()
    return 0
