"""What the three rclpy nodes share: parameter declaration, QoS, conversion and the main loop.

The only part of ``wais_ros`` that imports rclpy; the algorithm packages never import it.
"""
