"""What the rclpy nodes share: parameters, QoS, message conversion, logging, diagnostics, main loop.

The only part of ``wais_ros.core`` that imports rclpy; the algorithm packages never import it.
"""
