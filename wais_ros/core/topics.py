"""Every topic name of the suite, in one place.

The nodes create their publishers and subscriptions with these RELATIVE names, so that
``--ros-args -r __ns:=/robot1`` runs a second robot on the same DDS domain: in the root
namespace ``"wais/odometry"`` resolves to ``/wais/odometry`` (the names docs/INTERFACE.md lists),
under ``/robot1`` to ``/robot1/wais/odometry``. A bag records resolved names, so the offline
tools (``wais run``, ``wais eval``, replay, record) use :func:`absolute`: the root namespace.

``/tf``, ``/diagnostics`` and ``/clock`` stay absolute on purpose: tf2, the diagnostic
aggregator and ROS time use the global names whatever the namespace (a second robot keeps its
frames apart by their names, e.g. ``map_frame``, or remaps ``/tf``).
"""

#: CSI frames (``rf_msgs/Wifi``), csi_node -> processing_node
CSI = "csi"
#: bearings (``rf_msgs/Bearing``, WiROS), processing_node -> wifi_graph_node
BEARING = "bearing"
#: each bearing's companion (``rf_msgs/BearingQuality``)
BEARING_QUALITY = "bearing/quality"
#: bearings as the WAIS dataset's ROS 1 bags name them (``wais ingest`` renames them ``bearing``)
AOA = "aoa"
#: the robot's own odometry (``nav_msgs/Odometry``, VIO/LIO/wheels)
ODOM = "odom"
#: the drift-corrected odometry (``nav_msgs/Odometry`` in ``map``), one per ``odom`` message
WAIS_ODOMETRY = "wais/odometry"
#: the keyframe path (``nav_msgs/Path``), latched
WAIS_PATH = "wais/path"
#: the batch optimum of the whole run (``nav_msgs/Path``), offline only
WAIS_BATCH_PATH = "wais/batch/path"
#: the AP map (``rf_msgs/AccessPointMap``), latched
ACCESS_POINTS = "wais/access_points"
#: the AP map as RViz/Foxglove ellipsoids (``visualization_msgs/MarkerArray``), latched
ACCESS_POINT_MARKERS = "wais/access_points/markers"
#: ground-truth poses of a simulation or a motion-capture system (``nav_msgs/Odometry``)
GROUND_TRUTH = "ground_truth"
#: ground-truth AP positions (``rf_msgs/AccessPointMap``)
GROUND_TRUTH_ACCESS_POINTS = "ground_truth/access_points"
#: UWB channel impulse responses (``rf_msgs/UwbCir``), uwb_node or a recording
UWB_CIR = "uwb/cir"
#: UWB two-way ranges with their reflections (``rf_msgs/UwbRange``), uwb_node -> wifi_graph_node
UWB_RANGE = "uwb/range"
#: the UWB tag's tracked pose (``nav_msgs/Odometry`` in ``map``), uwb_node
UWB_POSE = "uwb/pose"
#: the same tag fixed-lag smoothed (``nav_msgs/Odometry`` in ``map``), uwb_node with
#: ``track_smooth_lag_s`` > 0: each pose ``lag`` to ``2 lag`` behind the newest range
UWB_POSE_SMOOTHED = "uwb/pose_smoothed"
#: the walls mapped from UWB reflections (``rf_msgs/WallMap``)
UWB_WALLS = "uwb/walls"
#: the true reflecting walls of a simulation (``rf_msgs/WallMap``)
GROUND_TRUTH_WALLS = "ground_truth/walls"

#: transforms (``tf2_msgs/TFMessage``): absolute, tf2's global topic
TF = "/tf"
#: node health (``diagnostic_msgs/DiagnosticArray``): absolute, the aggregator's global topic
DIAGNOSTICS = "/diagnostics"
#: a recording's time (``rosgraph_msgs/Clock``) from ``wais replay``: absolute, as ROS requires
CLOCK = "/clock"


def absolute(name: str) -> str:
    """``name`` resolved in the root namespace, as a bag recorded there names it."""
    return name if name.startswith("/") else f"/{name}"


class Root:
    """Every name above resolved in the root namespace: the topics of a recording made there.

    The offline tools (``wais run``, ``wais eval``, ``wais calibrate``, the simulator) read and
    write recordings, so they use these: ``Root.WAIS_ODOMETRY == "/wais/odometry"``.
    """

    CSI = absolute(CSI)
    BEARING = absolute(BEARING)
    BEARING_QUALITY = absolute(BEARING_QUALITY)
    AOA = absolute(AOA)
    ODOM = absolute(ODOM)
    WAIS_ODOMETRY = absolute(WAIS_ODOMETRY)
    WAIS_PATH = absolute(WAIS_PATH)
    WAIS_BATCH_PATH = absolute(WAIS_BATCH_PATH)
    ACCESS_POINTS = absolute(ACCESS_POINTS)
    ACCESS_POINT_MARKERS = absolute(ACCESS_POINT_MARKERS)
    GROUND_TRUTH = absolute(GROUND_TRUTH)
    GROUND_TRUTH_ACCESS_POINTS = absolute(GROUND_TRUTH_ACCESS_POINTS)
    UWB_CIR = absolute(UWB_CIR)
    UWB_RANGE = absolute(UWB_RANGE)
    UWB_POSE = absolute(UWB_POSE)
    UWB_POSE_SMOOTHED = absolute(UWB_POSE_SMOOTHED)
    UWB_WALLS = absolute(UWB_WALLS)
    GROUND_TRUTH_WALLS = absolute(GROUND_TRUTH_WALLS)
    TF = TF
    DIAGNOSTICS = DIAGNOSTICS
    CLOCK = CLOCK
