"""The Wi-Fi factor graph: odometry + bearings -> corrected poses and an AP map (no rclpy here).

``wifi_graph_node.node`` is the thin rclpy node over this package.
"""
