"""The processing_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from wais_ros.core import topics
from wais_ros.core.config import param
from wais_ros.core.counters import ReportingConfig

# WiROS/WAIS square array of side 19 mm, below half a wavelength (docs/FACTS.md section 3).
SQUARE_ARRAY_19MM = [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]


@dataclass
class ProcessingConfig(ReportingConfig):
    """How bearings are estimated from the CSI of each access point."""

    rx_position: list[float] = param(
        SQUARE_ARRAY_19MM, "antenna positions x0,y0,x1,y1,... in metres, radio frame", float
    )
    rx_chains: list[int] = param(
        [],
        "CSI rows (receive cores) that are the antennas of rx_position, in its order "
        "(e.g. [1, 0, 3]); empty = rows 0, 1, ... as many as rx_position lists",
        int,
    )
    rssi_threshold: float = param(-65.0, "dBm; frames weaker than this are not used")
    algo: str = param("pcab", "bearing algorithm: pcab, fft, music, spotfi or ula_tof")
    compensation_dir: str = param(
        "",
        "folder of WiROS {rx_id}-{chan}.npy phase compensation (relative in a params file: to "
        "that file's folder)",
        file_relative=True,
    )
    chip_quirks: str = param("none", "'bcm4366c0' applies that chip's empirical corrections")
    csi_topic: str = param(topics.CSI, "topic of the incoming CSI")
    bearing_topic: str = param(topics.BEARING, "topic the bearings are published on")
    quality_topic: str = param(
        topics.BEARING_QUALITY, "topic of the BearingQuality companion of each bearing"
    )
    window_s: float = param(1.0, "seconds of an AP's recent CSI per bearing (the paper: 0.5-1)")
    hop_s: float = param(0.5, "seconds between two bearings of one AP")
    min_packets: int = param(3, "packets a window needs before it gives a bearing")
    max_packets: int = param(40, "at most this many recent packets per window (WiROS: 40)")
    max_transmitters: int = param(
        4096, "transmitters whose windows are kept; the least recently heard beyond is forgotten"
    )
    search_min_deg: float = param(
        -180.0, "lowest bearing searched, degrees (the paper: -160; a ULA uses its half plane)"
    )
    search_max_deg: float = param(180.0, "highest bearing searched, degrees (the paper: 160)")
    coarse_step_deg: float = param(2.0, "grid step of the coarse bearing search, degrees")
    fine_step_deg: float = param(0.05, "grid step of the fine search around the best, degrees")
    sigma_min_deg: float = param(3.0, "suggested bearing std at confidence 1, degrees")
    sigma_max_deg: float = param(45.0, "suggested bearing std when no path dominates, degrees")
    min_confidence: float = param(
        0.8,
        "windows whose confidence (largest eigenvalue share) is below this have no dominant "
        "path (typically NLOS) and give no bearing; 0 publishes every window",
    )
    dead_antenna_db: float = param(
        -30.0, "dB below the strongest antenna at which an antenna counts as dead (frame dropped)"
    )
