"""The DWM1001 UART shell's ``lec`` lines: per-anchor two-way ranges and the module's fix.

The shell (DWM1001 Firmware API Guide, command ``lec``: "show measurement and position in CSV
format") prints, once per location update::

    DIST,4,AN0,1151,5.00,8.00,2.25,6.44,AN1,0CA8,0.00,8.00,2.25,6.50,...,POS,2.55,2.01,1.71,98

``DIST``, the anchor count n, then per anchor ``ANk``, its 16-bit ID (hex), its configured
position x, y, z and the measured distance (metres); then, when the module has a fix, ``POS``,
x, y, z and a quality factor (percent). At high update rates the firmware is known to garble
lines (interleaved fields): anything that does not parse exactly is None, counted by the caller.
Plain Python, no pyserial here (``uwb_node.sources`` owns the port).
"""

import math
import re
from dataclasses import dataclass

import numpy as np

#: the shell's prompt, which can precede a report
PROMPT = "dwm>"
#: what puts the UART into shell mode (two Enters within a second) and starts the reports
SHELL_MODE = b"\r\r"
LEC = b"lec\r"
_ID = re.compile(r"^[0-9A-Fa-f]{1,4}$")


@dataclass(frozen=True)
class LecAnchor:
    """One anchor's entry of a ``lec`` report."""

    anchor_id: str
    position: np.ndarray  # the anchor's configured position, metres
    distance_m: float


@dataclass(frozen=True)
class LecReport:
    """One ``lec`` line: the anchors' ranges and the module's own fix (None without one)."""

    anchors: list[LecAnchor]
    position: np.ndarray | None
    quality: int | None


def is_shell_chatter(line: str) -> bool:
    """The shell's prompt or the echo of a command: no report, no damage either."""
    text = line.strip()
    return (text.startswith(PROMPT) and "DIST" not in text) or text == LEC.decode().strip()


def _floats(fields: list[str]) -> list[float] | None:
    try:
        values = [float(v) for v in fields]
    except ValueError:
        return None
    return values if all(math.isfinite(v) for v in values) else None


def parse_lec(line: str) -> LecReport | None:
    """A ``lec`` report, or None when the line is not one exactly (a prompt before it is fine)."""
    text = line.strip()
    if text.startswith(PROMPT):
        text = text[len(PROMPT) :].strip()
    fields = text.split(",")
    if len(fields) < 2 or fields[0] != "DIST" or not fields[1].isdigit():
        return None
    n = int(fields[1])
    end = 2 + 6 * n
    if len(fields) not in (end, end + 5):
        return None
    anchors = []
    for k in range(n):
        group = fields[2 + 6 * k : 8 + 6 * k]
        values = _floats(group[2:])
        if group[0] != f"AN{k}" or not _ID.match(group[1]) or values is None or values[3] < 0:
            return None
        anchors.append(LecAnchor(group[1].upper(), np.array(values[:3]), values[3]))
    if len(fields) == end:
        return LecReport(anchors, None, None)
    pos = fields[end:]
    values = _floats(pos[1:4])
    if pos[0] != "POS" or values is None or not pos[4].isdigit():
        return None
    return LecReport(anchors, np.array(values), int(pos[4]))
