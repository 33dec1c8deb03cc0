"""Bearings from CSI: phase calibration, PCAB and its baselines (no rclpy here).

``processing_node.node`` is the thin rclpy node over this package.
"""
