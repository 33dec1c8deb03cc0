"""CSI ingest: Nexmon radio sources, decoding and frame assembly (no rclpy here).

``csi_node.node`` is the thin rclpy node over this package.
"""
