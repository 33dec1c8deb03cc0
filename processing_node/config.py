"""The processing_node parameters (declared by the node, read from params files by the tools)."""

from dataclasses import dataclass

from wais_ros.config import param

# WiROS/WAIS square array of side 19 mm, below half a wavelength (FACTS.md section 3).
SQUARE_ARRAY_19MM = [0.0, 0.0, 0.0, 0.019, -0.019, 0.0, -0.019, 0.019]


@dataclass
class ProcessingConfig:
    """How bearings are estimated from the CSI of each access point."""

    rx_position: list = param(
        SQUARE_ARRAY_19MM, "antenna positions x0,y0,x1,y1,... in metres, radio frame", float
    )
    rssi_threshold: float = param(-65.0, "dBm; frames weaker than this are not used")
    algo: str = param("pcab", "bearing algorithm: pcab, fft, music or spotfi")
    compensation_dir: str = param("", "folder of WiROS {rx_id}-{chan}.npy phase compensation")
    chip_quirks: str = param("none", "'bcm4366c0' applies that chip's empirical corrections")
    csi_topic: str = param("/csi", "topic of the incoming CSI")
    bearing_topic: str = param("/bearing", "topic the bearings are published on")
