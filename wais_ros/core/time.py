"""Time is a ROS stamp in integer nanoseconds until maths needs seconds (docs/ARCHITECTURE.md)."""

from typing import Any

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time`` (rclpy or rosbags message alike)."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_sec_nanosec(ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of a stamp in nanoseconds, as ``builtin_interfaces/Time`` holds it."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


def ns_to_s(ns: int) -> float:
    """Seconds as a float, for the maths."""
    return ns / NS_PER_S


def s_to_ns(seconds: float) -> int:
    """Nanoseconds of a time in seconds, rounded to the nearest nanosecond."""
    return round(seconds * NS_PER_S)


#: a stamp this much older than the latest of its stream is a jump back in time (``wais replay
#: --loop`` under ``use_sim_time``, a wall clock stepped back), not a late message: the receiver
#: starts that stream afresh and says so, instead of dropping everything after as backwards
TIME_JUMP_NS = 5 * NS_PER_S


def jump_back_ns(stamp_ns: int, latest_ns: int | None) -> int:
    """How far ``stamp_ns`` jumped back in time from ``latest_ns``: 0 when it did not (a late
    message within ``TIME_JUMP_NS``, or nothing seen yet: ``latest_ns`` None)."""
    if latest_ns is None or stamp_ns >= latest_ns - TIME_JUMP_NS:
        return 0
    return latest_ns - stamp_ns
