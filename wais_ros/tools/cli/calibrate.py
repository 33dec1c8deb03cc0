"""``wais calibrate BAG --params YAML --out DIR``: WiROS compensation files from a recording.

The paper's way (the WAIS paper, Section 5.2): a recording of the robot moving near a
transmitter at a known position, with the robot's true poses on ``/ground_truth`` and the AP
positions on ``/ground_truth/access_points`` (or ``--ap MAC=x,y,z``). The simple WiROS way:
``--static-bearing DEG``, a static capture with the transmitter at a known bearing of the radio.
Writes ``DIR/{rx_id}-{chan}.npy`` for ``compensation_dir`` and reports how well the result
explains the data, and the PCAB bearing error on the recording before and after.
"""

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wais_ros.core import topics
from wais_ros.core.errors import WaisError
from wais_ros.tools.cli import Subparsers
from wais_ros.tools.outputs import output_dir

if TYPE_CHECKING:
    from processing_node.calibration import CalibrationResult
    from processing_node.config import ProcessingConfig
    from wais_ros.core.measurements import CsiFrame

#: the true bearings (radians) of frames or bearings: anything with ``stamp_ns`` and ``txmac``
TruthOf = Callable[[list[Any]], np.ndarray]


def register(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="phase compensation files from a calibration recording",
        description="Estimate the radio's per-antenna, per-subcarrier phase offsets from CSI at "
        "known bearings and write WiROS compensation files DIR/{rx_id}-{chan}.npy.",
    )
    p.add_argument("bag", help="calibration recording (/csi, and /ground_truth unless static)")
    p.add_argument("--params", help="params file (rx_position, chip_quirks, radio_pose, ...)")
    p.add_argument("--out", required=True, help="folder to write the compensation files to")
    p.add_argument(
        "--ap",
        action="append",
        default=[],
        metavar="MAC=x,y,z",
        help="an AP's position in map by hand (repeatable; overrides the recording's)",
    )
    p.add_argument(
        "--static-bearing",
        type=float,
        metavar="DEG",
        help="WiROS way: every frame comes from this bearing (radio frame, degrees)",
    )
    p.add_argument("--mac", help="with --static-bearing: the transmitter (default: the busiest)")
    p.set_defaults(func=run)


def _parse_ap(text: str) -> tuple[bytes, np.ndarray]:
    from wais_ros.core.measurements import mac_from_str

    try:
        mac, _, xyz = text.partition("=")
        values = [float(v) for v in xyz.split(",")]
        if len(values) not in (2, 3):
            raise ValueError
        return mac_from_str(mac), np.array([*values, 0.0][:3])
    except ValueError:
        raise WaisError(f"--ap must look like aa:bb:cc:dd:ee:ff=x,y,z, got {text!r}") from None


@dataclass
class CalibrationReport:
    """What ``wais calibrate`` wrote and how well it fits the recording."""

    results: "list[CalibrationResult]" = field(default_factory=list)
    paths: list[Path] = field(default_factory=list)
    #: PCAB median bearing error over the recording without and with the new compensation
    before_deg: float = float("nan")
    after_deg: float = float("nan")


def run(args: argparse.Namespace) -> int:
    from processing_node.config import ProcessingConfig
    from wais_ros.core.config import load_config, read_params_file

    config = load_config(ProcessingConfig, args.params, "processing_node")
    radio_pose = [0.0] * 6
    if args.params:
        graph = read_params_file(args.params, "wifi_graph_node")
        radio_pose = list(graph.get("radio_pose", radio_pose))
    report = calibrate_recording(
        args.bag,
        config,
        radio_pose,
        args.out,
        dict(_parse_ap(a) for a in args.ap),
        args.static_bearing,
        args.mac,
    )
    for r, path in zip(report.results, report.paths, strict=True):
        print(
            f"{path}: {r.n_packets} packets, {r.bw} MHz; unexplained power "
            f"{r.residual_raw:.3f} raw -> {r.residual_coarse:.3f} coarse (SVD) -> "
            f"{r.residual_fine:.3f} fine (LM)"
        )
    print(
        f"PCAB bearing error on this recording: median {report.before_deg:.1f} deg -> "
        f"{report.after_deg:.1f} deg"
    )
    return 0


def calibrate_recording(
    bag: str | Path,
    config: "ProcessingConfig",
    radio_pose: list[float],
    out: str | Path,
    by_hand: dict[bytes, np.ndarray] | None = None,
    static_bearing_deg: float | None = None,
    mac: str | None = None,
    log: Callable[[str], None] = print,
) -> CalibrationReport:
    """Compensation files for every radio and channel of a calibration recording (see the
    module docstring); ``by_hand`` maps AP MACs to positions that override the recording's."""
    from processing_node.calibration import PhaseCalibrator
    from processing_node.compensation import compensation_path, save_compensation
    from wais_ros.core.measurements import mac_from_str, mac_to_str

    frames = _read_frames(str(bag), topics.absolute(config.csi_topic), log)
    if static_bearing_deg is not None:
        txmac = mac_from_str(mac) if mac else _busiest(frames)
        frames = [f for f in frames if f.txmac == txmac]
        static = np.radians(static_bearing_deg)

        def static_truth(items: list[Any]) -> np.ndarray:
            return np.full(len(items), static)

        truth_of: TruthOf = static_truth

        log(f"static capture: {len(frames)} frames of {mac_to_str(txmac)}")
    else:
        truth_of = _truth(str(bag), by_hand or {}, radio_pose)
    truth = truth_of(frames)
    keep = np.isfinite(truth)
    if not keep.all():
        log(f"{np.count_nonzero(~keep)} frames without a true bearing skipped")
        frames = [f for f, k in zip(frames, keep, strict=True) if k]
        truth = truth[keep]
    calibrator = PhaseCalibrator(config)
    for frame, bearing in zip(frames, truth, strict=True):
        calibrator.add(frame, float(bearing))
    report = CalibrationReport(results=calibrator.solve())
    if not report.results:
        raise WaisError(f"no usable frames in {bag}: {calibrator.counters.summary()}")
    output_dir(out, "compensation files")
    for r in report.results:
        try:
            report.paths.append(save_compensation(out, r.rx_id, r.chan, r.phasors))
        except OSError as exc:  # a full disk: no half-written file left to be loaded later
            compensation_path(out, r.rx_id, r.chan).unlink(missing_ok=True)
            raise WaisError(f"cannot write compensation files into {out}: {exc}") from None
    report.before_deg = _median_error(frames, truth_of, config)
    report.after_deg = _median_error(frames, truth_of, replace(config, compensation_dir=str(out)))
    return report


def _read_frames(bag: str, topic: str, log: Callable[[str], None]) -> "list[CsiFrame]":
    from wais_ros.core.bags.io import read_messages
    from wais_ros.core.messages import frame_from_wifi

    frames, malformed = [], 0
    for m in read_messages(bag, [topic]):
        try:
            frames.append(frame_from_wifi(m.msg))
        except ValueError:
            malformed += 1
    if malformed:
        log(f"{malformed} malformed frames skipped")
    if not frames:
        raise WaisError(f"{bag} has no CSI frames on {topic}")
    return frames


def _busiest(frames: "list[CsiFrame]") -> bytes:
    macs, counts = np.unique([f.txmac for f in frames], return_counts=True)
    return bytes(macs[int(np.argmax(counts))])


def _truth(bag: str, by_hand: dict[bytes, np.ndarray], radio_pose: list[float]) -> TruthOf:
    """True bearing (radians) of anything with ``stamp_ns`` and ``txmac``, from the recording's
    ground truth (NaN outside it or for an AP of unknown position)."""
    from wais_ros.core.bags.io import read_messages, topics_of
    from wais_ros.core.measurements import AccessPointEstimate
    from wais_ros.core.messages import aps_from_map, odometry_from_msg
    from wais_ros.core.trajectory import PoseTrajectory
    from wais_ros.tools.evaluation.bearings import true_bearings

    topics = topics_of(bag)
    if "/ground_truth" not in topics:
        raise WaisError(f"{bag} has no /ground_truth: give --static-bearing for a static capture")
    poses, aps = [], {}
    wanted = [t for t in ("/ground_truth", "/ground_truth/access_points") if t in topics]
    for m in read_messages(bag, wanted):
        if m.topic == "/ground_truth":
            poses.append(odometry_from_msg(m.msg))
        else:
            aps.update({ap.txmac: ap.position for ap in aps_from_map(m.msg)})
    aps.update(by_hand)
    if not aps:
        raise WaisError(f"{bag} has no /ground_truth/access_points: give --ap MAC=x,y,z")
    track = PoseTrajectory.from_samples(poses)
    known = [AccessPointEstimate(mac, pos) for mac, pos in aps.items()]

    def truth_of(items: list[Any]) -> np.ndarray:
        return true_bearings(items, track, known, radio_pose)

    return truth_of


def _median_error(frames: "list[CsiFrame]", truth_of: TruthOf, config: "ProcessingConfig") -> float:
    """PCAB's median bearing error over the recording (degrees)."""
    from processing_node.estimator import BearingEstimator

    estimator = BearingEstimator(replace(config, algo="pcab"))
    bearings = [b for frame in frames for b in estimator.add(frame)]
    if not bearings:
        return float("nan")
    measured = np.array([b.aoa for b in bearings])
    errors = np.abs(np.angle(np.exp(1j * (measured - truth_of(bearings)))))
    return float(np.degrees(np.nanmedian(errors)))
