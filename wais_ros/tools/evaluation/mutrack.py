"""The muTrack 2022 captures: AP-side bearings of phones at surveyed spots, and where the phone is.

Data: ``shared/data/wifi/mutrack-2022`` (github yanbozhang003/muTrack, MIT, Yanbo Zhang; its
SOURCE.md). Three bcm4366c0 APs on the walls of a 7.00 x 10.58 m room capture phones on rx cores
0, 1 and 3 of a 5.75 cm linear array (2.4 GHz channel 6, 20 MHz). WAIS's ``useAPAngles``: the
array is on the AP, the bearing is of the client, in the AP's radio frame.

The AP's radio frame follows from the upstream ground-truth formulas: AP2 and AP3 use
``atan(dy / dx)``, AP5 ``atan(-dx / dy)``, i.e. the bearing from the array's broadside, which
points into the room: +x of the radio is room -x for AP2 (yaw pi), room +x for AP3 (yaw 0) and
room +y for AP5 (yaw pi/2); the array lies along the radio's y axis.

Phone D1 transmits as ``F0:79:E8:2A:F2:33`` in the raw captures: the upstream reader renames
that MAC to the iPhone's listed ones (``csiProcess3.m``), so the ``proc_trace1`` files say
``7A:A6:1E:29:88:17``. Those files hold, per frame, the CSI of cores 0, 1, 3 (rows in that order)
on subcarriers -27..-2, 2..27, stamped with the capture time of the frame's last (core 3) packet:
csiread's values of the same packets (see tests/csi/test_mutrack_capture.py).
"""

import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.pcap import PcapReader
from csi_node.sources import capture_frames
from processing_node.calibration import PhaseCalibrator
from processing_node.compensation import save_compensation
from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from wais_ros.core.geometry import wrap_angle
from wais_ros.core.measurements import CsiFrame, mac_from_str
from wais_ros.core.subcarriers import used_subcarriers

#: AP -> (x, y, yaw of the radio frame in the room), metres and radians
APS: dict[str, tuple[float, float, float]] = {
    "AP2": (3.5, -3.45, np.pi),
    "AP3": (-3.5, 0.0, 0.0),
    "AP5": (0.0, -5.29, np.pi / 2),
}
#: the phones' MACs as the raw captures carry them (D1: see the module docstring)
PHONES = {
    "D1": "F0:79:E8:2A:F2:33",
    "D2": "6C:B7:49:05:3E:F4",
    "D3": "B0:E5:ED:66:44:2F",
    "D4": "40:4E:36:5C:0F:62",
}
SPACING_M = 0.0575
#: the spots of D1 with the authors' per-client CSI (proc_trace1), and with raw captures
PROCESSED_SPOTS = (1, 3, 6, 9, 12, 16)
CAPTURED_SPOTS = (3, 6)
#: the receive cores of the captures, in the order of the authors' rows
CORES = (0, 1, 3)
#: the authors' subcarriers (their rows' 52 columns)
AUTHORS_SUBCARRIERS = np.r_[-27:-1, 2:28]
N_RAW_20MHZ = 64
CHANNEL = 6


@dataclass
class Spot:
    """The frames of one phone at one surveyed spot as one AP received them."""

    ap: str
    phone: str
    spot: int
    frames: list[CsiFrame]
    #: the phone's true bearing in the AP's radio frame, radians
    truth: float


def ground_truth(root: Path, trace: int = 1) -> dict[str, np.ndarray]:
    """``{phone: (16, 2) x, y}`` of the survey (room frame, metres)."""
    data = scipy.io.loadmat(root / "groundtruth" / f"groundtruth_tr{trace}.mat")
    out = {}
    for phone in PHONES:
        cell = data[f"Gtruth_{phone}"][0, 0]
        out[phone] = np.column_stack([cell["x"].ravel(), cell["y"].ravel()])
    return out


def true_bearing(ap: str, xy: np.ndarray) -> float:
    """Bearing of a room point in the AP's radio frame (radians)."""
    x, y, yaw = APS[ap]
    return float(wrap_angle(np.arctan2(xy[1] - y, xy[0] - x) - yaw))


def room_bearing(ap: str, aoa: float) -> float:
    """A radio-frame bearing of ``ap`` as a room direction (radians)."""
    return float(wrap_angle(aoa + APS[ap][2]))


def ula_positions(order: Iterable[int]) -> list[float]:
    """``rx_position`` of the array along the radio's y axis: antenna ``i`` (CSI row
    ``rx_chains[i]``) at slot ``order[i]`` (0, 1, 2 = y of -1, 0, +1 spacings)."""
    flat = []
    for slot in order:
        flat += [0.0, (slot - 1) * SPACING_M]
    return flat


def authors_frames(path: Path, txmac: str = PHONES["D1"], rx_id: str = "wais") -> list[CsiFrame]:
    """The frames of one ``proc_trace1`` file in csi_node's layout (64 raw bins, rows = cores)."""
    cells = scipy.io.loadmat(path)["CSI_subcell"]
    mac = mac_from_str(txmac)
    bins = AUTHORS_SUBCARRIERS + N_RAW_20MHZ // 2
    frames = []
    for i in range(cells.shape[0]):
        entry = cells[i, 0]
        rows = entry["CSI"][0, 0][:, 0, :]
        header = entry["tstamp"][0, 0]["Unix"][0, 0]
        sec, usec = (int(header[k][0, 0].item()) for k in ("ts_sec", "ts_usec"))
        csi = np.zeros((N_RAW_20MHZ, 4, 4), dtype=np.complex128, order="F")
        for row, core in enumerate(CORES):
            csi[bins, core, 0] = rows[row]
        frames.append(CsiFrame(sec * 10**9 + usec * 1000, mac, CHANNEL, 20, csi, 0, rx_id=rx_id))
    return frames


def capture_phone_frames(path: Path, rx_id: str = "wais") -> dict[str, list[CsiFrame]]:
    """``{phone: frames}`` of one raw capture, decoded and assembled by csi_node."""
    ingest = CsiIngest(CsiConfig(source="pcap", path=str(path), rx_id=rx_id))
    by_mac: dict[bytes, list[CsiFrame]] = {}
    for frame in capture_frames(PcapReader(path, 5500, ingest.counters), ingest):
        by_mac.setdefault(frame.txmac, []).append(frame)
    return {phone: by_mac.get(mac_from_str(mac), []) for phone, mac in PHONES.items()}


def processed_spots(root: Path, ap: str) -> list[Spot]:
    """D1 at every spot of ``proc_trace1`` as ``ap`` received it."""
    truth = ground_truth(root)["D1"]
    return [
        Spot(
            ap,
            "D1",
            spot,
            authors_frames(root / "proc_trace1" / f"D1_CSI_2G_20M_{ap}_tr1_loc{spot}.mat"),
            true_bearing(ap, truth[spot - 1]),
        )
        for spot in PROCESSED_SPOTS
    ]


def captured_spots(root: Path, ap: str, spot: int) -> list[Spot]:
    """Every phone of one raw capture (the four stood at their spot ``spot`` together)."""
    truth = ground_truth(root)
    frames = capture_phone_frames(root / "raw_trace1" / f"CSI_2G_20M_{ap}_tr1_loc{spot}.pcap")
    return [
        Spot(ap, phone, spot, frames[phone], true_bearing(ap, truth[phone][spot - 1]))
        for phone in PHONES
        if frames[phone]
    ]


def mutrack_config(order: Iterable[int], **overrides: Any) -> ProcessingConfig:
    """The processing parameters of the dataset: the ULA (searched over its front half plane),
    cores 0, 1, 3 as its antennas, no RSSI gate (the Nexmon payload carries none)."""
    return replace(
        ProcessingConfig(
            rx_position=ula_positions(order),
            rx_chains=list(CORES),
            rssi_threshold=-200.0,
            search_min_deg=-90.0,
            search_max_deg=90.0,
            min_confidence=0.0,  # every window: a spot's median judges them
        ),
        **overrides,
    )


def spot_bearing(frames: list[CsiFrame], config: ProcessingConfig) -> float:
    """The median of the window bearings of one spot (radians), NaN without any."""
    estimator = BearingEstimator(config)
    aoas = [b.aoa for b in estimator.add_batch(frames)]
    return float(np.median(aoas)) if aoas else float("nan")


def calibration_phasors(spot: Spot, config: ProcessingConfig) -> np.ndarray:
    """The compensation (WiROS format) that makes ``spot`` look like its true bearing."""
    calibrator = PhaseCalibrator(config)
    for frame in spot.frames:
        calibrator.add(frame, spot.truth)
    (result,) = calibrator.solve(min_packets=10)
    return result.phasors


def authors_phasors(root: Path, ap: str, sign: int, rx_chains: Iterable[int]) -> np.ndarray:
    """The upstream ``calib/`` offsets as compensation: ``exp(sign * j * offset)`` per antenna
    (the upstream code multiplies by ``exp(-j offset)``: sign -1), constant over subcarriers."""
    data = scipy.io.loadmat(root / "calib" / f"spotFi_fastcalib_20M_2G_{ap}_tr1.mat")
    offset = {0: 0.0, 1: data["pha_diff_rx12"][0, 0], 3: data["pha_diff_rx13"][0, 0]}
    per_antenna = np.exp(sign * 1j * np.array([offset[c] for c in rx_chains]))
    return np.tile(per_antenna, (used_subcarriers(20).size, 1))[:, :, None]


def bearings_with(
    spots: list[Spot], config: ProcessingConfig, phasors: np.ndarray | None
) -> np.ndarray:
    """Each spot's bearing (radians) with ``phasors`` as the radio's compensation (None: none)."""
    if phasors is None:
        return np.array([spot_bearing(s.frames, config) for s in spots])
    with tempfile.TemporaryDirectory() as folder:
        rx_ids = {f.rx_id for s in spots for f in s.frames}
        for rx_id in rx_ids:
            save_compensation(folder, rx_id, CHANNEL, phasors)
        calibrated = replace(config, compensation_dir=folder)
        return np.array([spot_bearing(s.frames, calibrated) for s in spots])


def errors_deg(measured: np.ndarray, spots: list[Spot]) -> np.ndarray:
    """Absolute bearing errors in degrees."""
    truth = np.array([s.truth for s in spots])
    errors: np.ndarray = np.degrees(np.abs(wrap_angle(measured - truth)))
    return errors


def leave_others_out(spots: list[Spot], config: ProcessingConfig) -> dict[int, np.ndarray]:
    """``{i: errors (deg) of every other spot}`` with the compensation calibrated on spot i
    (never tested on the spot it was calibrated on)."""
    out = {}
    for i, spot in enumerate(spots):
        measured = bearings_with(spots, config, calibration_phasors(spot, config))
        errors = errors_deg(measured, spots)
        out[i] = np.delete(errors, i)
    return out


def intersect_bearings(
    aps: list[str], aoas: list[float], huber_m: float = 0.3, iterations: int = 20
) -> np.ndarray:
    """The room point nearest to the APs' bearing lines (least squares, Huber-weighted on the
    perpendicular distances, so one wild bearing of three does not drag the point far)."""
    origins = np.array([APS[ap][:2] for ap in aps])
    directions = np.array([room_bearing(ap, a) for ap, a in zip(aps, aoas, strict=True)])
    normals = np.column_stack([-np.sin(directions), np.cos(directions)])
    offsets = np.sum(normals * origins, axis=1)
    weights = np.ones(len(aps))
    point = np.zeros(2)
    for _ in range(iterations):
        lhs = (normals * weights[:, None]).T @ normals
        point = np.linalg.solve(lhs, (normals * weights[:, None]).T @ offsets)
        distance = np.abs(normals @ point - offsets)
        weights = np.where(distance <= huber_m, 1.0, huber_m / np.maximum(distance, 1e-12))
    return point


#: the convention found from the data (see the README and config/datasets/mutrack/): the cores
#: in their order along the array, core 0 at +y, core 3 at -y; the upstream calibration applied
#: as the upstream code does, ``exp(-j offset)``
ANTENNA_SLOTS = (2, 1, 0)
AUTHORS_SIGN = -1


@dataclass
class ApReport:
    """One AP's bearing errors (degrees) over D1's spots, each way of calibrating."""

    ap: str
    truth_deg: np.ndarray
    uncalibrated_deg: np.ndarray
    authors_deg: np.ndarray
    #: own calibration on one spot, tested on the others: every (calibration, test) pair
    one_spot_deg: np.ndarray
    #: the bearings with the authors' calibration (radians), for the position fix
    authors_aoa: np.ndarray


#: the bearing algorithms compared: the spatial-only default, and the joint AoA-ToF one
ALGOS = ("pcab", "ula_tof")


def evaluate_ap(root: Path, ap: str, algo: str = "pcab") -> ApReport:
    """The bearing errors of D1 at the six processed spots as ``ap`` measured them."""
    spots = processed_spots(root, ap)
    config = mutrack_config(ANTENNA_SLOTS, algo=algo)
    uncalibrated = bearings_with(spots, config, None)
    authors = bearings_with(spots, config, authors_phasors(root, ap, AUTHORS_SIGN, CORES))
    one_spot = np.concatenate(list(leave_others_out(spots, config).values()))
    return ApReport(
        ap,
        np.degrees([s.truth for s in spots]),
        errors_deg(uncalibrated, spots),
        errors_deg(authors, spots),
        one_spot,
        authors,
    )


def same_capture_deg(root: Path, ap: str) -> np.ndarray:
    """Calibrated on one phone, tested on the other phones of the same capture (the four stood
    at their spots together, so the radio is the same): every (calibration, test) pair, deg."""
    config = mutrack_config(ANTENNA_SLOTS)
    pairs = [
        leave_others_out(captured_spots(root, ap, spot), config).values() for spot in CAPTURED_SPOTS
    ]
    return np.concatenate([e for errors in pairs for e in errors])


def position_errors(root: Path, aoas: dict[str, np.ndarray]) -> np.ndarray:
    """D1's position error (metres) at each processed spot: the APs' bearings (``{ap: radians
    per spot}``) intersected."""
    truth = ground_truth(root)["D1"]
    aps = list(aoas)
    errors = []
    for k, spot in enumerate(PROCESSED_SPOTS):
        point = intersect_bearings(aps, [float(aoas[ap][k]) for ap in aps])
        errors.append(float(np.linalg.norm(point - truth[spot - 1])))
    return np.array(errors)


def plane_wave_residuals_deg(spot: Spot) -> np.ndarray:
    """The phase of cores 1 and 3 against core 0 (summed over packets and subcarriers) minus
    that of a single plane wave from the surveyed bearing, degrees: what a receiver's constant
    chain offsets would leave the same for every transmitter, and multipath makes differ."""
    bins = AUTHORS_SUBCARRIERS + N_RAW_20MHZ // 2
    csi = np.array([f.csi[bins][:, list(CORES), 0] for f in spot.frames])
    slots = np.array(ANTENNA_SLOTS, dtype=float) - 1.0
    freq = (2407.0 + 5.0 * CHANNEL) * 1e6
    plane = 2.0 * np.pi * freq / 299_792_458.0 * slots * SPACING_M * np.sin(spot.truth)
    lag = np.sum(csi[:, :, 1:] * csi[:, :, :1].conj(), axis=(0, 1))
    residuals: np.ndarray = np.degrees(wrap_angle(np.angle(lag) - (plane[1:] - plane[0])))
    return residuals


def circular_spread_deg(residuals_deg: np.ndarray) -> np.ndarray:
    """Circular standard deviation over the rows (transmitters), per column, degrees."""
    length = np.abs(np.mean(np.exp(1j * np.radians(residuals_deg)), axis=0))
    spread: np.ndarray = np.degrees(np.sqrt(-2.0 * np.log(np.maximum(length, 1e-12))))
    return spread


def offset_check(root: Path, ap: str) -> tuple[np.ndarray, np.ndarray]:
    """Is it a per-capture offset of the receiver chains? The spread (deg, cores 1 and 3) of the
    plane-wave residuals over the four phones of one capture (mean over the two raw captures),
    and over D1's six captures. Equal spreads: the offset is per transmitter and spot, not per
    capture (a chain offset would give 0 within a capture)."""
    within = [
        circular_spread_deg(
            np.array([plane_wave_residuals_deg(s) for s in captured_spots(root, ap, c)])
        )
        for c in CAPTURED_SPOTS
    ]
    across = circular_spread_deg(
        np.array([plane_wave_residuals_deg(s) for s in processed_spots(root, ap)])
    )
    return np.mean(within, axis=0), across
