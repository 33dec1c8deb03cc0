"""The csi_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from wais_ros.core import topics
from wais_ros.core.config import param
from wais_ros.core.counters import ReportingConfig


@dataclass
class CsiConfig(ReportingConfig):
    """Where CSI comes from and how frames are assembled."""

    source: str = param("udp", "CSI source: 'udp' (Nexmon UDP stream), 'pcap' or 'bag'")
    bind_address: str = param("0.0.0.0", "udp: address to bind the Nexmon CSI socket to")
    port: int = param(5500, "udp: UDP port Nexmon sends CSI to")
    path: str = param("", "pcap/bag: the capture file or recording to replay")
    rate: float = param(1.0, "pcap/bag: replay speed relative to the recorded time; 0 = fast")
    loop: bool = param(False, "pcap/bag: start again at the end")
    chip: str = param("bcm4366c0", "radio chip: bcm4366c0, bcm43455c0, bcm4358 or bcm4339")
    rx_id: str = param("wais", "radio name written to Wifi.rx_id (compensation file prefix)")
    frame_id: str = param("wifi_radio", "frame of the radio, written to Wifi.header.frame_id")
    mac_allowlist: list[str] = param(
        [], "only frames from these transmitter MACs (empty = all)", str
    )
    channels: list[int] = param([], "only frames on these centre channels (empty = all)", int)
    frame_timeout: float = param(0.05, "seconds to wait for the rest of a frame's packets")
    max_transmitters: int = param(
        4096, "transmitters whose state is kept; the least recently heard beyond is forgotten"
    )
    topic: str = param(topics.CSI, "topic the frames are published on")
