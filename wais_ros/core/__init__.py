"""The ground floor: what the nodes share (configuration, measurements, messages, time, bags,
counters, the rclpy helpers). Nothing here imports a node package or ``wais_ros.tools``."""
