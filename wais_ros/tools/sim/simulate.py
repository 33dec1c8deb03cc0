"""One simulated recording: the robot drives, the APs send, the radio receives, all is written.

Random streams are spawned from the run seed in a fixed order (motion, odometry, then per AP),
and the run is processed in fixed windows of time, so the same seed writes the same bytes. The
truth (trajectory, AP positions) goes only to ``/ground_truth*``; ``/csi`` and ``/odom`` are
what a real robot would record.
"""

import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from wais_ros.core.array_geometry import antenna_positions
from wais_ros.core.errors import WaisError
from wais_ros.core.geometry import pose_from_xyzrpy, quaternion_from_yaw
from wais_ros.core.measurements import AccessPointEstimate, CsiFrame, OdometrySample, mac_from_str
from wais_ros.core.messages import ap_map_msg, odometry_msg, wifi_from_frame
from wais_ros.core.subcarriers import centre_frequency_hz, subcarrier_frequencies_hz
from wais_ros.core.time import NS_PER_S
from wais_ros.tools.sim.channel import channel_response, propagation_paths
from wais_ros.tools.sim.drift_models import drift_parameters
from wais_ros.tools.sim.floorplan import FloorPlan
from wais_ros.tools.sim.motion import DrivenPath, drive
from wais_ros.tools.sim.odometry import DriftedOdometry, drift
from wais_ros.tools.sim.receiver import Receiver
from wais_ros.tools.sim.recording import open_recording, output_paths, write_params
from wais_ros.tools.sim.scenario import AccessPointSpec, Scenario, load_scenario
from wais_ros.tools.sim.shadowing import ShadowingField
from wais_ros.tools.sim.uwb_link import WALL_MAP, Event, UwbLink, uwb_plan, wall_map_msg

WINDOW_S = 10.0
AP_MAP_PERIOD_S = 1.0
WIFI = "rf_msgs/msg/Wifi"
ODOMETRY = "nav_msgs/msg/Odometry"
AP_MAP = "rf_msgs/msg/AccessPointMap"
#: ``Wifi.fc``, as WiROS fills it from the Nexmon header: the first byte of the 802.11 frame
#: control of the frame the CSI came from; an AP's downlink QoS data frame (type 2, subtype 8).
#: Not a frequency: the centre frequency follows from ``chan`` (docs/FACTS.md section 3).
QOS_DATA_FRAME_CONTROL = 0x88


@dataclass
class SimulationSummary:
    """What a run wrote, for the user and for tests."""

    scenario: str
    seed: int
    path: Path
    params_file: Path
    duration_s: float
    distance_m: float
    #: CSI frames written per AP MAC
    frames_per_ap: dict[str, int]
    #: fraction of each AP's packets sent while walls blocked its direct path
    nlos_fraction_per_ap: dict[str, float]
    #: the same among the frames actually received and written
    nlos_fraction_received_per_ap: dict[str, float]
    odometry_messages: int
    #: median distance between odometry and truth (odometry alone), metres
    odometry_ate_median_m: float
    bytes: int
    generation_s: float
    #: UWB two-way ranges written, and exchanges lost (a frame's first path below threshold)
    uwb_ranges: int = 0
    uwb_lost: int = 0


@dataclass
class RadioMount:
    """The radio's antennas in ``base_link`` (radio_pose applied to rx_position)."""

    antennas_base: np.ndarray  # (M, 3)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "RadioMount":
        local = antenna_positions(list(scenario.radio.rx_position))
        T = pose_from_xyzrpy(list(scenario.radio.radio_pose))
        homogeneous = np.column_stack([local, np.zeros(len(local)), np.ones(len(local))])
        return cls((homogeneous @ T.T)[:, :3])

    def antennas_world(self, xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """``(F, M, 3)`` antenna positions in ``map`` for planar robot poses."""
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        a = self.antennas_base
        x = xy[:, 0:1] + c * a[:, 0] - s * a[:, 1]
        y = xy[:, 1:2] + s * a[:, 0] + c * a[:, 1]
        return np.stack([x, y, np.broadcast_to(a[:, 2], x.shape)], axis=-1)


class _AccessPointLink:
    """Everything about one AP's packets: schedule, shadowing, receiver state."""

    def __init__(
        self,
        index: int,
        ap: AccessPointSpec,
        scenario: Scenario,
        duration_s: float,
        rng: np.random.Generator,
    ) -> None:
        self.index = index
        self.ap = ap
        self.mac = mac_from_str(ap.mac)
        period = 1.0 / ap.packet_rate_hz
        k = np.arange(int(np.floor(duration_s / period)) + 1)
        times = rng.uniform(0.0, period) + k * period + rng.uniform(-0.25, 0.25, len(k)) * period
        keep = (times >= 0.0) & (times < duration_s)
        self.times = times[keep]
        self.seq = k[keep]
        self.shadowing = ShadowingField(
            scenario.channel.shadowing_db, scenario.channel.shadowing_distance_m, rng
        )
        n_rx = len(scenario.radio.rx_position) // 2
        self.receiver = Receiver(scenario.radio, ap.channel, ap.bandwidth, n_rx, rng)
        self.freqs = subcarrier_frequencies_hz(ap.channel, ap.bandwidth)
        self.centre = centre_frequency_hz(ap.channel)
        self.nlos_sent = 0
        self.nlos_received = 0
        self.received = 0


def _odometry_samples(
    start_ns: int, truth: DrivenPath, odom: DriftedOdometry
) -> tuple[list[OdometrySample], list[OdometrySample]]:
    stamps = start_ns + np.round(truth.t * NS_PER_S).astype(np.int64)
    odo, gt = [], []
    for i, stamp in enumerate(stamps):
        cov = np.diag(odom.variance[i])
        odo.append(
            OdometrySample(
                stamp_ns=int(stamp),
                position=np.array([odom.xy[i, 0], odom.xy[i, 1], 0.0]),
                orientation=quaternion_from_yaw(float(odom.yaw[i])),
                covariance=cov,
                frame_id="odom",
                child_frame_id="base_link",
                linear_velocity=np.array([odom.speed[i], odom.lateral_speed[i], 0.0]),
                angular_velocity=np.array([0.0, 0.0, odom.yaw_rate[i]]),
            )
        )
        gt.append(
            OdometrySample(
                stamp_ns=int(stamp),
                position=np.array([truth.xy[i, 0], truth.xy[i, 1], 0.0]),
                orientation=quaternion_from_yaw(float(truth.yaw[i])),
                covariance=np.zeros((6, 6)),
                frame_id="map",
                child_frame_id="base_link",
                linear_velocity=np.array([truth.speed[i], 0.0, 0.0]),
                angular_velocity=np.array([0.0, 0.0, truth.yaw_rate[i]]),
            )
        )
    return odo, gt


def _receive_window(
    link: _AccessPointLink,
    sel: np.ndarray,
    truth: DrivenPath,
    mount: RadioMount,
    plan: FloorPlan,
    scenario: Scenario,
) -> list[tuple[float, int, int, np.ndarray]]:
    """Frames of one AP within a window: ``[(t, seq, rssi, raw csi)]`` of those received."""
    times = link.times[sel]
    if len(times) == 0:
        return []
    xy, yaw = truth.at(times)
    antennas = mount.antennas_world(xy, yaw)
    centre = antennas.mean(axis=1)
    paths = propagation_paths(
        np.array(link.ap.position), centre[:, :2], plan, scenario.channel.reflection_order
    )
    response = channel_response(
        paths,
        antennas,
        link.freqs,
        link.centre,
        link.ap.tx_power_dbm,
        scenario.channel.path_loss_exponent,
        extra_gain_db=link.shadowing(centre[:, :2]),
    )
    rx = link.receiver.receive(response)
    link.nlos_sent += int(paths.nlos.sum())
    link.nlos_received += int((paths.nlos & rx.received).sum())
    link.received += int(rx.received.sum())
    seqs = link.seq[sel]
    return [
        (float(times[i]), int(seqs[i]), int(rx.rssi[i]), rx.raw_csi[i])
        for i in np.flatnonzero(rx.received)
    ]


@dataclass
class _Run:
    """What one run is made of before anything is written."""

    scenario: Scenario
    duration_s: float
    start_ns: int
    truth: DrivenPath
    odometry: list[OdometrySample]
    ground_truth: list[OdometrySample]
    links: list[_AccessPointLink]
    mount: RadioMount
    plan: FloorPlan
    #: the UWB anchors' exchanges with the tag, None without UWB
    uwb: UwbLink | None = None


def _write_recording(
    run: _Run, path: Path, storage: str, ros1: bool, progress: bool
) -> dict[str, int]:
    """Receive and write the run window by window, every topic in stamp order.

    Returns the CSI frames written per AP MAC.
    """
    scenario, links, truth, mount, plan = run.scenario, run.links, run.truth, run.mount, run.plan
    odo_samples, gt_samples = run.odometry, run.ground_truth
    radio = scenario.radio
    duration, start_ns = run.duration_s, run.start_ns
    odo_stamps = np.array([o.stamp_ns for o in odo_samples])
    truth_aps = [
        AccessPointEstimate(txmac=link.mac, position=np.array(link.ap.position), n_bearings=0)
        for link in links
    ]
    writer, kit = open_recording(path, storage, ros1)
    frames_written = dict.fromkeys((link.ap.mac for link in links), 0)
    msg_id = 0
    windows = np.arange(0.0, duration, WINDOW_S)
    make_bar = partial(tqdm, total=round(duration), unit="s", desc=f"wais sim {scenario.name}")
    with writer, make_bar(disable=not progress) as bar:
        for w0 in windows:
            w1 = min(w0 + WINDOW_S, duration + 1e-9)
            events: list[Event] = []
            for link in links:
                sel = (link.times >= w0) & (link.times < w1)
                for t, seq, rssi, raw in _receive_window(link, sel, truth, mount, plan, scenario):
                    stamp = start_ns + round(t * NS_PER_S)
                    events.append((stamp, 2, link.index, "/csi", WIFI, (link, seq, rssi, raw)))
            bounds = [start_ns + round(w0 * NS_PER_S), start_ns + round(w1 * NS_PER_S)]
            lo, hi = np.searchsorted(odo_stamps, bounds)
            for i in range(lo, hi):
                events.append((int(odo_stamps[i]), 0, 0, "/odom", ODOMETRY, odo_samples[i]))
                events.append((int(odo_stamps[i]), 1, 0, "/ground_truth", ODOMETRY, gt_samples[i]))
            for k in np.arange(np.ceil(w0 / AP_MAP_PERIOD_S), np.ceil(w1 / AP_MAP_PERIOD_S)):
                stamp = start_ns + round(k * AP_MAP_PERIOD_S * NS_PER_S)
                if links:
                    events.append((stamp, 3, 0, "/ground_truth/access_points", AP_MAP, None))
                if run.uwb is not None:
                    events.append((stamp, 6, 0, "/ground_truth/walls", WALL_MAP, None))
            if run.uwb is not None:
                events.extend(run.uwb.events(w0, w1, truth, start_ns))
            events.sort(key=lambda e: e[:3])
            for stamp, _, _, topic, msgtype, payload in events:
                if topic == "/csi":
                    link, seq, rssi, raw = payload
                    frame = CsiFrame(
                        stamp_ns=stamp,
                        txmac=link.mac,
                        chan=link.ap.channel,
                        bw=link.ap.bandwidth,
                        csi=raw,
                        rssi=rssi,
                        seq=(seq % 4096) * 16,
                        ap_id=link.index,
                        fc=QOS_DATA_FRAME_CONTROL,
                        rx_id=radio.rx_id,
                        msg_id=msg_id,
                        frame_id=radio.frame_id,
                    )
                    msg_id += 1
                    frames_written[link.ap.mac] += 1
                    msg = wifi_from_frame(kit, frame)
                elif msgtype == ODOMETRY:
                    msg = odometry_msg(kit, payload)
                elif msgtype == WALL_MAP:
                    msg = wall_map_msg(kit, stamp, "map", plan)
                elif topic.startswith("/uwb/"):
                    build, item = payload
                    msg = build(kit, item)
                else:
                    msg = ap_map_msg(kit, stamp, "map", truth_aps)
                writer.write(topic, msgtype, stamp, msg)
            bar.update(round(w1) - round(w0))
    return frames_written


def _uwb_link(
    scenario: Scenario, plan: FloorPlan, duration: float, rng: np.random.Generator
) -> UwbLink | None:
    """The UWB exchanges of the run through the floor plan with UWB's wall losses."""
    spec = scenario.uwb
    if spec is None:
        return None
    materials = [w.material for w in scenario.walls]
    excess = np.array([spec.materials[m].excess_delay_m for m in materials], dtype=np.float64)
    return UwbLink(spec, uwb_plan(spec, plan, materials), excess, duration, rng)


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def simulate(
    scenario: Scenario | str | Path,
    seed: int,
    out: str | Path,
    storage: str = "mcap",
    ros1: bool = False,
    duration_s: float | None = None,
    progress: bool = False,
) -> SimulationSummary:
    """Write the recording of ``scenario`` for run ``seed`` to ``out`` (see docs/INTERFACE.md)."""
    started = time.perf_counter()
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if duration_s is not None and not duration_s > 0:
        raise WaisError(f"--duration must be > 0 seconds, got {duration_s}")
    duration = float(duration_s) if duration_s else scenario.duration_s  # the route loops
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise WaisError(f"--seed must be a non-negative integer, got {seed!r}")
    path, params_path = output_paths(out, ros1)
    if path.exists():
        raise WaisError(f"output already exists: {path}")

    # the UWB stream last, so that adding UWB leaves every other stream as it was
    streams = np.random.SeedSequence(int(seed)).spawn(3 + len(scenario.access_points))
    rng_motion, rng_odom = (np.random.default_rng(s) for s in streams[:2])
    truth = drive(scenario.robot, duration, scenario.odometry.rate_hz, rng_motion)
    odom = drift(
        truth,
        drift_parameters(scenario.odometry.model, scenario.odometry.overrides),
        rng_odom,
    )
    plan = FloorPlan.from_walls(scenario.walls, scenario.materials)
    mount = RadioMount.from_scenario(scenario)
    links = [
        _AccessPointLink(i, ap, scenario, duration, np.random.default_rng(streams[2 + i]))
        for i, ap in enumerate(scenario.access_points)
    ]
    start_ns = round(scenario.start_time_s * NS_PER_S)
    odo_samples, gt_samples = _odometry_samples(start_ns, truth, odom)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        run = _Run(scenario, duration, start_ns, truth, odo_samples, gt_samples, links, mount, plan)
        # UWB ranges while the written ground truth lasts (the windows end before `duration`)
        last = float(truth.t[truth.t < duration][-1])
        run.uwb = _uwb_link(scenario, plan, last, np.random.default_rng(streams[-1]))
        frames_written = _write_recording(run, path, storage, ros1, progress)
        write_params(params_path, scenario, int(seed), path)
    except OSError as exc:
        raise WaisError(f"cannot write {path}: {exc.strerror or exc}") from exc

    err = np.linalg.norm(odom.xy - truth.xy, axis=1)
    return SimulationSummary(
        scenario=scenario.name,
        seed=int(seed),
        path=path,
        params_file=params_path,
        duration_s=float(duration),
        distance_m=truth.distance(),
        frames_per_ap=frames_written,
        nlos_fraction_per_ap={
            link.ap.mac: link.nlos_sent / max(len(link.times), 1) for link in links
        },
        nlos_fraction_received_per_ap={
            link.ap.mac: link.nlos_received / max(link.received, 1) for link in links
        },
        odometry_messages=len(odo_samples),
        odometry_ate_median_m=float(np.median(err)),
        bytes=_size(path) + params_path.stat().st_size,
        generation_s=time.perf_counter() - started,
        uwb_ranges=run.uwb.written if run.uwb else 0,
        uwb_lost=run.uwb.lost if run.uwb else 0,
    )
