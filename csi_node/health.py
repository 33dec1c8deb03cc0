"""What the counters say about the radio, in words a user acts on (wrong chip, bandwidth, ...).

The node publishes this on ``/diagnostics`` once a second (its reporter's ``diagnose``);
``wais ingest`` prints it at the end.
"""

from wais_ros.core.counters import Level

_HINTS = {
    "bad_magic": "packets without the Nexmon magic: is something else sending to this port?",
    "unknown_chip": "the chip field is no Nexmon chip: not a Nexmon CSI stream?",
    "unknown_chanspec": "chanspec with no known bandwidth or channel: check the radio's chanspec",
    "n_sub_mismatch": "payload size does not match the chanspec's bandwidth: check the bandwidth",
    "truncated": "packets shorter than the Nexmon header",
    "bad_length": "CSI not a whole number of 4-byte words",
    "core_or_stream_out_of_range": "core or stream number above 3",
    "late_packet": "packets of frames already published: raise frame_timeout",
    "mac_not_allowed": "frames from transmitters outside mac_allowlist",
    "channel_not_allowed": "frames on channels outside channels",
    "kernel_socket": "datagrams the kernel dropped, its socket buffer full: the node fell behind",
    "publish_failed": "frames the middleware could not publish (a burst, a slow subscriber)",
}


def diagnose(counts: dict[str, int], previous: dict[str, int], source: str) -> tuple[Level, str]:
    """Level and one-line message for the counts since ``previous`` (an earlier snapshot)."""
    new = {k: v - previous.get(k, 0) for k, v in counts.items() if v - previous.get(k, 0) > 0}
    drops = {k.split("/", 1)[1]: v for k, v in new.items() if k.startswith("dropped/")}
    packets = new.get("packets", 0) + new.get("frames_read", 0)
    if not packets:
        if source == "udp":
            return Level.WARN, "no packets received: is the radio sending to this address/port?"
        return Level.OK, "idle"
    frames = new.get("frames", 0)
    parts = [f"{packets} packets, {frames} frames"]
    if new.get("frames_incomplete"):
        parts.append(f"{new['frames_incomplete']} incomplete")
    for reason, n in sorted(drops.items()):
        if reason.startswith("wrong_chip/"):
            hint = f"packets from a {reason.split('/', 1)[1]}: set chip to it"
        else:
            hint = _HINTS.get(reason, reason)
        parts.append(f"{n} dropped ({hint})")
    if frames == 0:
        return Level.ERROR, "; ".join(parts)
    return (Level.WARN if drops else Level.OK), "; ".join(parts)
