"""wifi_graph_node: fuses ``odom``, ``bearing`` and (``use_uwb``) ``uwb/range`` into
``wais/odometry`` and the AP map.

Thin: messages in, :class:`~wifi_graph_node.graph.WifiGraph` calls, messages out. Outputs:
``wais/odometry`` (one per ``odom`` message), ``/tf`` (``map`` -> ``odom``), ``wais/path``
and ``wais/access_points`` (after each keyframe), ``wais/access_points/markers`` (APs with
their 2-sigma uncertainty ellipsoids, for RViz and Foxglove), with ``use_uwb_walls``
``uwb/walls`` (the walls the graph maps); service ``~/save_map``. Names
are relative (``wais_ros.core.topics``): ``-r __ns:=/robot1`` runs a second robot beside the
first. The path and the maps are latched, so a viewer opened late gets them at once.
"""

import sys
from pathlib import Path as FilePath

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rf_msgs.msg import AccessPointMap, Bearing, BearingQuality, UwbRange, WallMap
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from wais_ros.core import messages, topics
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import AccessPointEstimate, OdometrySample, mac_to_str
from wais_ros.core.ros.diagnostics import CounterReporter
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.logging import LoggingBridge
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import LATCHED, PUBLISHER_EVENTS, STREAM
from wais_ros.core.ros.run import run_node
from wais_ros.core.time import jump_back_ns, stamp_to_ns
from wais_ros.core.uwb import range_from_msg
from wais_ros.core.walls import wall_map_msg
from wifi_graph_node.ap_map import save_ap_map_somewhere, uncertainty_ellipsoid
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.pairing import BearingPairer
from wifi_graph_node.range_only import RandomWalkOdometry

#: seconds between two looks for another wifi_graph_node publishing on /tf
OTHER_GRAPH_CHECK_S = 5.0


def ap_markers(frame_id: str, stamp: Time, aps: list[AccessPointEstimate]) -> MarkerArray:
    """An ellipsoid (2 sigma) and a MAC label per AP."""
    markers = [Marker(action=Marker.DELETEALL)]
    for i, ap in enumerate(aps):
        diameters, q = uncertainty_ellipsoid(ap.covariance)
        x, y, z = (float(v) for v in ap.position)
        pose = Pose(
            position=Point(x=x, y=y, z=z),
            orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        markers.append(
            Marker(
                ns="access_points",
                id=i,
                type=Marker.SPHERE,
                action=Marker.ADD,
                pose=pose,
                scale=Vector3(
                    **{k: max(float(d), 0.05) for k, d in zip("xyz", diameters, strict=True)}
                ),
                color=ColorRGBA(r=0.1, g=0.5, b=1.0, a=0.4),
                lifetime=Duration(),
            )
        )
        label = Pose(position=Point(x=x, y=y, z=z + 0.3), orientation=Quaternion(w=1.0))
        markers.append(
            Marker(
                ns="access_point_labels",
                id=i,
                type=Marker.TEXT_VIEW_FACING,
                action=Marker.ADD,
                pose=label,
                scale=Vector3(z=0.3),
                color=ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0),
                text=f"{mac_to_str(ap.txmac)} ({ap.n_bearings})",
            )
        )
    for m in markers:
        m.header.frame_id = frame_id
        m.header.stamp = stamp
    return MarkerArray(markers=markers)


class WifiGraphNode(Node):
    """Wires odometry and bearings to the Wi-Fi graph and its outputs."""

    def __init__(self) -> None:
        super().__init__("wifi_graph_node")
        self.log_bridge = LoggingBridge(self, "wifi_graph_node")
        self.config = declare_config(self, GraphConfig)
        self._start_graph()
        self.kit = RclpyKit()
        self.reporter = CounterReporter(
            self,
            self.graph.counters.room,
            lambda: self.graph.counters.snapshot(),  # the graph of the moment (see _restart)
            self.config.summary_period,
        )
        self._restarts = 0
        self._last_odom_ns: int | None = None
        self._other_tf_said = False
        self.create_timer(OTHER_GRAPH_CHECK_S, self._check_other_graphs)
        self.odometry_pub = self.create_publisher(
            Odometry, topics.WAIS_ODOMETRY, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.path_pub = self.create_publisher(
            Path, topics.WAIS_PATH, LATCHED, event_callbacks=PUBLISHER_EVENTS
        )
        self.aps_pub = self.create_publisher(
            AccessPointMap, topics.ACCESS_POINTS, LATCHED, event_callbacks=PUBLISHER_EVENTS
        )
        self.markers_pub = self.create_publisher(
            MarkerArray, topics.ACCESS_POINT_MARKERS, LATCHED, event_callbacks=PUBLISHER_EVENTS
        )
        self.tf_pub = self.create_publisher(
            TFMessage, topics.TF, STREAM, event_callbacks=PUBLISHER_EVENTS
        )
        self.walls_pub = (  # use_uwb_walls: the graph's walls, beside uwb_node's
            self.create_publisher(
                WallMap, topics.UWB_WALLS, LATCHED, event_callbacks=PUBLISHER_EVENTS
            )
            if self.config.use_uwb_walls
            else None
        )
        bearing = self.create_subscription(
            Bearing, self.config.bearing_topic, self.on_bearing, STREAM
        )
        self.create_subscription(
            BearingQuality, self.config.bearing_quality_topic, self.on_quality, STREAM
        )
        if self.config.use_uwb:
            ranges = self.create_subscription(
                UwbRange, self.config.uwb_range_topic, self.on_range, STREAM
            )
        if self.config.range_only:  # validate() checked use_uwb
            moves = f"{ranges.topic_name} (range_only: no odometry, a random walk)"
        else:
            odom = self.create_subscription(
                Odometry, self.config.odom_topic, self.on_odometry, STREAM
            )
            moves = odom.topic_name
        self.create_service(Trigger, "~/save_map", self.on_save_map)
        self.get_logger().info(
            f"wifi_graph_node: {moves} + {bearing.topic_name} -> "
            f"{self.odometry_pub.topic_name} in '{self.config.map_frame}'"
        )

    def _start_graph(self) -> None:
        self.graph = WifiGraph(self.config)
        #: range_only: the stand-in odometry at each range's stamp (as wais run does)
        self.walk = RandomWalkOdometry(self.config) if self.config.range_only else None
        self.pairer = BearingPairer(
            self.config.bearing_sigma,
            round(self.config.bearing_delay * 0.5e9),
            self.graph.counters,
        )
        self._keyframes_published = 0

    def _restart(self, back_ns: int) -> None:
        """Odometry went back in time (``wais replay --loop``, a clock reset): start a new
        graph, from the AP map learnt so far when ``ap_map_file`` is set, instead of dropping
        every later message as backwards."""
        self._restarts += 1
        where = ""
        aps = self.graph.access_points()
        if self.config.ap_map_file and aps:
            try:
                self.graph.save_map(self.config.ap_map_file)
                where = f", from the AP map saved to {self.config.ap_map_file}"
            except OSError as exc:
                where = f" (the AP map could not be saved: {exc.strerror or exc})"
        self.get_logger().warning(
            f"odometry stamps jumped back {back_ns / 1e9:.1f} s (a replay looping, a clock "
            f"reset?): the graph starts again{where}"
        )
        self._start_graph()
        self.graph.counters.count("restarts_on_time_jump", self._restarts)

    def _check_other_graphs(self) -> None:
        """Warn once when another wifi_graph_node publishes on /tf in this domain: with the same
        frames, two ``map -> odom`` transforms fight over the robot's place."""
        if self._other_tf_said:
            return
        mine = self.get_name()
        graphs = [
            f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in self.get_publishers_info_by_topic(topics.TF)
            if i.node_name == mine
        ]
        if self.get_fully_qualified_name() in graphs:
            graphs.remove(self.get_fully_qualified_name())  # our own publisher
        if graphs:
            self._other_tf_said = True
            self.get_logger().warning(
                f"another {mine} ({', '.join(sorted(graphs))}) publishes on {topics.TF} too: with "
                f"the same frames ('{self.config.map_frame}' -> '{self.config.odom_frame}') the "
                "two transforms fight; give each robot its own map_frame/odom_frame or its own "
                "ROS_DOMAIN_ID (said once)"
            )

    def on_bearing(self, msg: Bearing) -> None:
        try:
            b = messages.bearing_from_msg(msg)
        except ValueError:
            self.graph.counters.drop("bearing_without_aoa")
            return
        for paired in self.pairer.add_bearing(b):
            self.graph.add_bearing(paired)

    def on_quality(self, msg: BearingQuality) -> None:
        quality = messages.quality_from_msg(msg)
        for paired in self.pairer.add_quality(
            stamp_to_ns(msg.header.stamp), bytes(msg.txmac), quality, str(msg.header.frame_id)
        ):
            self.graph.add_bearing(paired)

    def on_range(self, msg: UwbRange) -> None:
        try:
            r = range_from_msg(msg)
        except ValueError:
            self.graph.counters.drop("malformed_range")
            return
        if self.walk is not None and (back_ns := jump_back_ns(r.stamp_ns, self._last_odom_ns)):
            self._restart(back_ns)  # before the range, which belongs to the new graph
            self._last_odom_ns = None
        self.graph.add_range(r)
        if self.walk is not None:
            o = self.walk.at(r.stamp_ns)
            if o is not None:
                self.on_odometry_sample(o, msg.header.stamp)

    def on_odometry(self, msg: Odometry) -> None:
        self.on_odometry_sample(messages.odometry_from_msg(msg), msg.header.stamp)

    def on_odometry_sample(self, o: OdometrySample, stamp: Time) -> None:
        """One odometry message (or, range_only, the walk's stand-in at a range)."""
        if back_ns := jump_back_ns(o.stamp_ns, self._last_odom_ns):
            self._restart(back_ns)
        self._last_odom_ns = o.stamp_ns
        for b in self.pairer.flush(o.stamp_ns):
            self.graph.add_bearing(b)
        corrected = self.graph.add_odometry(o)
        if corrected is None:
            return
        self.odometry_pub.publish(messages.odometry_msg(self.kit, corrected))
        self.tf_pub.publish(messages.tf_msg(self.kit, [self.graph.map_to_odom(o.stamp_ns)]))
        if len(self.graph.update_times_s) != self._keyframes_published:
            self._keyframes_published = len(self.graph.update_times_s)
            self.publish_map(o.stamp_ns, stamp)

    def publish_map(self, stamp_ns: int, stamp: Time) -> None:
        frame = self.config.map_frame
        self.path_pub.publish(messages.path_msg(self.kit, stamp_ns, frame, self.graph.path()))
        aps = self.graph.access_points()
        self.aps_pub.publish(messages.ap_map_msg(self.kit, stamp_ns, frame, aps))
        self.markers_pub.publish(ap_markers(frame, stamp, aps))
        walls = self.graph.uwb_walls()
        if self.walls_pub is not None and walls:
            self.walls_pub.publish(wall_map_msg(self.kit, stamp_ns, frame, walls))

    def on_save_map(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self.config.ap_map_file:
            response.success, response.message = False, "parameter 'ap_map_file' is empty"
            return response
        try:
            self.graph.save_map(self.config.ap_map_file)
        except OSError as exc:  # answer with the cause; the node and its map live on
            response.success = False
            response.message = f"cannot write {self.config.ap_map_file}: {exc.strerror or exc}"
            self.get_logger().error(f"~/save_map: {response.message}")
            return response
        response.success, response.message = True, f"saved to {self.config.ap_map_file}"
        return response

    def close(self) -> None:
        """Save the AP map (``run_node`` calls this on shutdown)."""
        self.reporter.close()
        aps = self.graph.access_points()
        if self.config.ap_map_file and aps:
            # stderr, not the logger: at SIGINT the ROS context may be gone already
            wanted = FilePath(self.config.ap_map_file)
            try:
                saved = save_ap_map_somewhere(wanted, aps, self.config.map_frame)
            except WaisError as exc:
                print(f"wifi_graph_node: {exc}", file=sys.stderr, flush=True)
            else:
                where = "" if saved == wanted else f" ({wanted} could not be written)"
                print(f"wifi_graph_node: AP map saved to {saved}{where}", file=sys.stderr)
        self.log_bridge.close()


def main() -> int:
    return run_node(WifiGraphNode)
