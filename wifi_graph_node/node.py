"""wifi_graph_node: fuses ``/odom`` and ``/bearing`` into ``/wais/odometry`` and the AP map.

Thin: messages in, :class:`~wifi_graph_node.graph.WifiGraph` calls, messages out. Outputs:
``/wais/odometry`` (one per ``/odom`` message), ``/tf`` (``map`` -> ``odom``), ``/wais/path``
and ``/wais/access_points`` (after each keyframe), ``/wais/access_points/markers`` (APs with
their 2-sigma uncertainty ellipsoids, for RViz and Foxglove); service ``~/save_map``.
"""

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rf_msgs.msg import AccessPointMap, Bearing, BearingQuality
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from wais_ros.core import messages
from wais_ros.core.measurements import AccessPointEstimate, mac_to_str
from wais_ros.core.ros.kit import RclpyKit
from wais_ros.core.ros.parameters import declare_config
from wais_ros.core.ros.qos import PUBLISHER_EVENTS
from wais_ros.core.ros.run import run_node
from wais_ros.core.time import stamp_to_ns
from wifi_graph_node.ap_map import uncertainty_ellipsoid
from wifi_graph_node.config import GraphConfig
from wifi_graph_node.graph import WifiGraph
from wifi_graph_node.pairing import BearingPairer

#: lossless both ways (FACTS.md section 1): a recorder of /wais/odometry misses nothing
RELIABLE_ALL = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
#: the path and the AP map are snapshots: only the latest matter
LATEST = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10
)


def ap_markers(frame_id: str, stamp, aps: list[AccessPointEstimate]) -> MarkerArray:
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
        self.config = declare_config(self, GraphConfig)
        log = self.get_logger().info
        self.graph = WifiGraph(self.config, log=log)
        self.kit = RclpyKit()
        self.pairer = BearingPairer(
            self.config.bearing_sigma,
            round(self.config.bearing_delay * 0.5e9),
            self.graph.counters,
        )
        publish = {"event_callbacks": PUBLISHER_EVENTS}
        self.odometry_pub = self.create_publisher(
            Odometry, "/wais/odometry", RELIABLE_ALL, **publish
        )
        self.path_pub = self.create_publisher(Path, "/wais/path", LATEST, **publish)
        self.aps_pub = self.create_publisher(
            AccessPointMap, "/wais/access_points", LATEST, **publish
        )
        self.markers_pub = self.create_publisher(
            MarkerArray, "/wais/access_points/markers", LATEST, **publish
        )
        self.tf_pub = self.create_publisher(TFMessage, "/tf", RELIABLE_ALL, **publish)
        self.create_subscription(Odometry, self.config.odom_topic, self.on_odometry, RELIABLE_ALL)
        self.create_subscription(Bearing, self.config.bearing_topic, self.on_bearing, RELIABLE_ALL)
        self.create_subscription(
            BearingQuality, self.config.bearing_quality_topic, self.on_quality, RELIABLE_ALL
        )
        self.create_service(Trigger, "~/save_map", self.on_save_map)
        self.create_timer(1.0, lambda: self.graph.counters.report_new_drops(log))
        self._keyframes_published = 0
        log(
            f"wifi_graph_node: {self.config.odom_topic} + {self.config.bearing_topic} -> "
            f"/wais/odometry in '{self.config.map_frame}'"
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
            stamp_to_ns(msg.header.stamp), bytes(msg.txmac), quality
        ):
            self.graph.add_bearing(paired)

    def on_odometry(self, msg: Odometry) -> None:
        o = messages.odometry_from_msg(msg)
        for b in self.pairer.flush(o.stamp_ns):
            self.graph.add_bearing(b)
        corrected = self.graph.add_odometry(o)
        if corrected is None:
            return
        self.odometry_pub.publish(messages.odometry_msg(self.kit, corrected))
        self.tf_pub.publish(messages.tf_msg(self.kit, [self.graph.map_to_odom(o.stamp_ns)]))
        if len(self.graph.update_times_s) != self._keyframes_published:
            self._keyframes_published = len(self.graph.update_times_s)
            self.publish_map(o.stamp_ns, msg.header.stamp)

    def publish_map(self, stamp_ns: int, stamp) -> None:
        frame = self.config.map_frame
        self.path_pub.publish(messages.path_msg(self.kit, stamp_ns, frame, self.graph.path()))
        aps = self.graph.access_points()
        self.aps_pub.publish(messages.ap_map_msg(self.kit, stamp_ns, frame, aps))
        self.markers_pub.publish(ap_markers(frame, stamp, aps))

    def on_save_map(self, request, response):
        if not self.config.ap_map_file:
            response.success, response.message = False, "parameter 'ap_map_file' is empty"
            return response
        self.graph.save_map(self.config.ap_map_file)
        response.success, response.message = True, f"saved to {self.config.ap_map_file}"
        return response

    def close(self) -> None:
        """Save the AP map (``run_node`` calls this on shutdown)."""
        self.get_logger().info(self.graph.counters.summary())
        if self.config.ap_map_file and self.graph.access_points():
            self.graph.save_map(self.config.ap_map_file)


def main() -> int:
    return run_node(WifiGraphNode)
