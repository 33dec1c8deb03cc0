"""``wais run``: the whole pipeline offline, in one process, deterministic.

The same algorithm objects as the nodes (``BearingEstimator``, ``WifiGraph``) are called in the
recording's time order, exactly as the nodes call them from their callbacks, so the offline and
online paths give the same answer. Recorded bearings are used when a recording has no CSI.
"""

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from processing_node.config import ProcessingConfig
from processing_node.estimator import BearingEstimator
from wais_ros.core import topics
from wais_ros.core.bags.io import BagWriter, read_messages, recording_fingerprint, topics_of
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.config import load_config
from wais_ros.core.counters import Counters
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import BearingMeasurement, CsiFrame, OdometrySample
from wais_ros.core.messages import (
    ap_map_msg,
    bearing_from_msg,
    bearing_msg,
    bearing_quality_msg,
    frame_from_wifi,
    odometry_from_msg,
    odometry_msg,
    path_msg,
    tf_msg,
)
from wais_ros.core.time import NS_PER_S
from wais_ros.core.topics import Root
from wais_ros.core.uwb import UwbRangeMeasurement
from wais_ros.core.walls import WALL_MAP, wall_map_msg
from wais_ros.tools.outputs import write_text_output
from wais_ros.tools.uwb_run import UwbChain
from wifi_graph_node.batch import batch_optimum
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.range_only import RandomWalkOdometry

#: How often (recording time) the smoothed path and the AP map are written.
SNAPSHOT_PERIOD_NS = 5 * NS_PER_S
#: CSI frames are handed to the estimator in chunks this long (recording time): the same
#: bearings as one by one (``add_batch``), for less CPU. Far below the graph's bearing_delay, so
#: every bearing still reaches the graph before its deadline, as it does online.
CSI_CHUNK_NS = NS_PER_S // 4
SUMMARY_FILE = "run.json"


@dataclass
class RunSummary:
    """What a run did and what it cost; written as ``OUT/run.json``."""

    frames: int = 0
    bearings: int = 0
    odometry: int = 0
    corrected: int = 0
    recording_s: float = 0.0
    wall_s: float = 0.0
    bearing_cpu_s: float = 0.0
    graph_cpu_s: float = 0.0
    batch_cpu_s: float = 0.0
    #: the topic the bearings came from: CSI computed here, or recorded bearings
    bearings_from: str = Root.CSI
    hop_s: float = 0.5
    #: ranges written to /uwb/range (with their CIR's paths when the recording has CIRs)
    uwb_ranges: int = 0
    counters: dict[str, dict[str, int]] = field(default_factory=dict)
    #: the input recording's :func:`recording_fingerprint` (wais eval checks its reference)
    input_fingerprint: str = ""
    #: the robot placed by UWB ranges alone (no odometry read): wais eval reports no
    #: orientation error, as nothing observed the yaw
    range_only: bool = False

    @property
    def speedup(self) -> float:
        """How many times faster than real time the run went."""
        return self.recording_s / self.wall_s if self.wall_s > 0 else float("inf")


class _Outputs:
    """Writes the pipeline's outputs in the topics and types the nodes publish."""

    def __init__(self, writer: BagWriter, graph_config: GraphConfig) -> None:
        self.writer, self.kit, self.config = writer, RosbagsKit(), graph_config

    def bearing(self, b: BearingMeasurement) -> None:
        self.writer.write(Root.BEARING, "rf_msgs/msg/Bearing", b.stamp_ns, bearing_msg(self.kit, b))
        quality = bearing_quality_msg(self.kit, b)
        self.writer.write(Root.BEARING_QUALITY, "rf_msgs/msg/BearingQuality", b.stamp_ns, quality)

    def corrected(self, graph: WifiGraph, corrected: OdometrySample, stamp_ns: int) -> None:
        self.writer.write(
            Root.WAIS_ODOMETRY, "nav_msgs/msg/Odometry", stamp_ns, odometry_msg(self.kit, corrected)
        )
        tf = tf_msg(self.kit, [graph.map_to_odom(stamp_ns)])
        self.writer.write(Root.TF, "tf2_msgs/msg/TFMessage", stamp_ns, tf)

    def batch(self, graph: WifiGraph, stamp_ns: int) -> None:
        """The batch optimum over the whole graph, for comparison (not a real-time output)."""
        result = batch_optimum(graph)
        path = path_msg(self.kit, stamp_ns, self.config.map_frame, result.path)
        self.writer.write(Root.WAIS_BATCH_PATH, "nav_msgs/msg/Path", stamp_ns, path)

    def snapshot(self, graph: WifiGraph, stamp_ns: int) -> None:
        frame = self.config.map_frame
        self.writer.write(
            Root.WAIS_PATH,
            "nav_msgs/msg/Path",
            stamp_ns,
            path_msg(self.kit, stamp_ns, frame, graph.path()),
        )
        aps = ap_map_msg(self.kit, stamp_ns, frame, graph.access_points())
        self.writer.write(Root.ACCESS_POINTS, "rf_msgs/msg/AccessPointMap", stamp_ns, aps)
        walls = graph.uwb_walls()  # use_uwb_walls: the graph's, beside uwb_node's
        if walls:
            msg = wall_map_msg(self.kit, stamp_ns, frame, walls)
            self.writer.write(Root.UWB_WALLS, WALL_MAP, stamp_ns, msg)


class _ChunkedEstimator:
    """The estimator, handed CSI frames in :data:`CSI_CHUNK_NS` chunks; counts its CPU."""

    def __init__(self, estimator: BearingEstimator) -> None:
        self.estimator = estimator
        self.chunk: list[CsiFrame] = []
        self.cpu_s = 0.0

    def due(self, stamp_ns: int) -> bool:
        """Whether a message at ``stamp_ns`` closes the chunk gathered so far."""
        return bool(self.chunk) and stamp_ns - self.chunk[0].stamp_ns >= CSI_CHUNK_NS

    def add(self, msg: Any) -> bool:
        """Take a ``Wifi`` message into the chunk; False (and a counted drop) if malformed."""
        try:
            self.chunk.append(frame_from_wifi(msg))
        except ValueError:
            self.estimator.counters.drop("malformed_wifi")
            return False
        return True

    def flush(self) -> list[BearingMeasurement]:
        """The bearings of the chunk's frames (the same as ``add`` one by one would give)."""
        t0 = time.process_time()
        bearings = self.estimator.add_batch(self.chunk)
        self.cpu_s += time.process_time() - t0
        self.chunk.clear()
        return bearings


class _Chain:
    """The estimator and the graph, fed one recorded message at a time, as the nodes are."""

    def __init__(self, estimator: BearingEstimator, graph: WifiGraph, outputs: _Outputs) -> None:
        self.csi_chunks, self.graph, self.outputs = _ChunkedEstimator(estimator), graph, outputs
        self.summary = RunSummary(hop_s=estimator.config.hop_s)
        #: False for a recording without odometry: bearings are written, nothing is fused
        self.fuse = True
        #: range-only: the stand-in odometry at each range's stamp (``range_only``)
        self.walk: RandomWalkOdometry | None = None
        self.next_snapshot: int | None = None

    def odometry(self, msg: Any) -> None:
        self.odometry_sample(odometry_from_msg(msg))

    def odometry_sample(self, o: OdometrySample | None) -> None:
        """One odometry message (recorded, or range-only's stand-in; None: none)."""
        if o is None:
            return
        self.summary.odometry += 1
        t0 = time.process_time()
        corrected = self.graph.add_odometry(o)
        self.summary.graph_cpu_s += time.process_time() - t0
        if corrected is None:
            return
        self.summary.corrected += 1
        self.outputs.corrected(self.graph, corrected, corrected.stamp_ns)
        if self.next_snapshot is None or corrected.stamp_ns >= self.next_snapshot:
            self.outputs.snapshot(self.graph, corrected.stamp_ns)
            self.next_snapshot = corrected.stamp_ns + SNAPSHOT_PERIOD_NS

    def uwb_range(self, r: UwbRangeMeasurement | None) -> None:
        """A range uwb_node's chain made (None: a CIR, or a dropped range) into the graph."""
        if r is None:
            return
        t0 = time.process_time()
        self.graph.add_range(r)
        self.summary.graph_cpu_s += time.process_time() - t0
        if self.walk is not None:  # as the node does with range_only
            self.odometry_sample(self.walk.at(r.stamp_ns))

    def csi(self, msg: Any) -> None:
        self.summary.frames += 1
        self.csi_chunks.add(msg)

    def recorded_bearing(self, msg: Any) -> None:
        try:
            self.bearings([bearing_from_msg(msg)], write=False)
        except ValueError:
            self.graph.counters.drop("malformed_bearing")

    def flush_if_due(self, stamp_ns: int) -> None:
        if self.csi_chunks.due(stamp_ns):
            self.flush()

    def flush(self) -> None:
        self.bearings(self.csi_chunks.flush(), write=True)
        self.summary.bearing_cpu_s = self.csi_chunks.cpu_s

    def bearings(self, bearings: list[BearingMeasurement], write: bool) -> None:
        for b in bearings:
            self.summary.bearings += 1
            if write:
                self.outputs.bearing(b)
            if not self.fuse:
                continue
            t0 = time.process_time()
            self.graph.add_bearing(b)
            self.summary.graph_cpu_s += time.process_time() - t0


def run_pipeline(
    bag: str | Path,
    params: str | Path | None,
    out: str | Path,
    storage: str = "mcap",
    progress: bool = True,
    batch: bool = True,
    log: Callable[[str], None] = print,
) -> RunSummary:
    """Run bearings and the Wi-Fi graph over a recording; write the outputs to ``out``.

    With ``batch``, the Levenberg-Marquardt optimum of the final graph is written too
    (``/wais/batch/path``), as the bar the real-time estimate is measured against.
    """
    processing_config = load_config(ProcessingConfig, params, "processing_node")
    graph_config = load_config(GraphConfig, params, "wifi_graph_node")
    # the batch optimum needs every factor, wais eval the whole smoothed path; the real-time
    # estimate is the same either way
    graph_config = replace(graph_config, batch_history=batch, path_max_poses=0)
    available = topics_of(bag)
    # a recording names its topics resolved in the root namespace
    csi_topic = topics.absolute(processing_config.csi_topic)
    odom_topic = topics.absolute(graph_config.odom_topic)
    has_uwb = "/uwb/range" in available
    # range-only as the node does it (range_only), or on a recording of ranges alone
    range_only = graph_config.range_only or (odom_topic not in available and has_uwb)
    if range_only and not has_uwb:
        raise WaisError(f"{bag} has no UWB ranges on /uwb/range: nothing for range_only")
    if range_only:
        why = "range_only" if graph_config.range_only else "no odometry"
        log(f"{bag}: UWB ranges alone ({why}), a random walk between keyframes")
    fuse = range_only or odom_topic in available
    if not fuse:
        if csi_topic not in available:
            raise WaisError(
                f"{bag} has no odometry on {odom_topic} and no CSI on {csi_topic} "
                f"(it has: {', '.join(available)})"
            )
        log(f"{bag} has no odometry on {odom_topic}: bearings only (/bearing), no graph")
    recorded = (topics.absolute(graph_config.bearing_topic), Root.AOA)
    bearing_topics = [t for t in recorded if t in available]
    if csi_topic in available:
        bearing_input = csi_topic
    elif bearing_topics:
        bearing_input = bearing_topics[0]
        log(f"{bag} has no {csi_topic}: using its recorded bearings on {bearing_input}")
    elif has_uwb:
        bearing_input = ""
        log(f"{bag} has no Wi-Fi: UWB ranges and odometry only")
    else:
        raise WaisError(f"{bag} has neither CSI on {csi_topic} nor bearings nor UWB ranges")

    estimator = BearingEstimator(processing_config)
    graph = WifiGraph(graph_config)
    wall0 = time.perf_counter()
    first = last = None
    with BagWriter(out, storage) as writer:
        outputs = _Outputs(writer, graph_config)
        chain = _Chain(estimator, graph, outputs)
        chain.fuse = fuse
        chain.walk = RandomWalkOdometry(graph_config) if range_only else None
        summary = chain.summary
        summary.bearings_from = bearing_input
        summary.range_only = range_only
        uwb = UwbChain(params, bag, writer) if has_uwb else None
        uwb_topics = uwb.topics if uwb is not None else []
        odometry = [] if range_only else [odom_topic]
        wanted = [t for t in (bearing_input, *odometry, *uwb_topics) if t in available]
        damaged = Counters("recording")  # messages whose bytes do not deserialise
        messages = read_messages(bag, wanted, damaged)
        for m in tqdm(messages, desc="wais run", unit="msg", disable=not progress):
            first = m.stamp_ns if first is None else first
            last = m.stamp_ns
            chain.flush_if_due(m.stamp_ns)
            if m.topic == odom_topic:
                chain.odometry(m.msg)
            elif uwb is not None and m.topic in uwb_topics:
                chain.uwb_range(uwb.message(m.topic, m.msg))
            elif m.topic == csi_topic:
                chain.csi(m.msg)
            else:
                chain.recorded_bearing(m.msg)
        chain.flush()
        if uwb is not None and last is not None:
            uwb.finish(last)
        if last is not None and fuse:
            outputs.snapshot(graph, last)
        summary.wall_s = time.perf_counter() - wall0  # the real-time pipeline, without the batch
        if last is not None and batch and fuse:
            t0 = time.process_time()
            outputs.batch(graph, last)
            summary.batch_cpu_s = time.process_time() - t0
    summary.recording_s = 0.0 if first is None else (last - first) / NS_PER_S
    summary.counters = {
        "processing_node": estimator.counters.snapshot(),
        "wifi_graph_node": graph.counters.snapshot(),
    }
    if damaged.snapshot():
        summary.counters["recording"] = damaged.snapshot()
    if uwb is not None:
        summary.uwb_ranges = uwb.ranges
        summary.counters["uwb_node"] = uwb.ingest.snapshot()
    summary.input_fingerprint = recording_fingerprint(bag)
    write_text_output(
        Path(out) / SUMMARY_FILE, json.dumps(asdict(summary), indent=2) + "\n", "run summary"
    )
    return summary


def estimate_bearings(
    bag: str | Path, config: ProcessingConfig, duration_s: float | None = None
) -> tuple[list[BearingMeasurement], float, int]:
    """Bearings alone from a recording's CSI (its first ``duration_s``): bearings, CPU s, frames.

    For comparing bearing algorithms on the same CSI without running the graph; frames are
    handed over in the same chunks as in :func:`run_pipeline`.
    """
    chunks = _ChunkedEstimator(BearingEstimator(config))
    bearings: list[BearingMeasurement] = []
    frames, first = 0, None
    for m in read_messages(bag, [topics.absolute(config.csi_topic)]):
        first = m.stamp_ns if first is None else first
        if duration_s is not None and m.stamp_ns - first > duration_s * NS_PER_S:
            break
        if chunks.due(m.stamp_ns):
            bearings.extend(chunks.flush())
        frames += chunks.add(m.msg)
    bearings.extend(chunks.flush())
    return bearings, chunks.cpu_s, frames


def read_summary(out: str | Path) -> RunSummary | None:
    """The summary a run wrote, if any."""
    path = Path(out) / SUMMARY_FILE
    if not path.exists():
        return None
    try:
        return RunSummary(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError) as exc:
        raise WaisError(f"{path} is not the summary of a run: {exc}") from None
