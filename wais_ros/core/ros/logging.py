"""Algorithm code logs with :mod:`logging`; a node forwards those records to its rclpy logger.

The algorithm packages import no rclpy, so they log with ``logging.getLogger(__name__)`` at the
severity that fits (a dropped kind of input is a WARNING, a summary INFO). In a node, a
:class:`RclpyHandler` on the package's logger passes each record on to the node's logger at the
same severity, so it reaches the console and ``/rosout`` like the node's own messages, and the
node's ``--log-level`` filters both. Offline (``wais run``), the same records go wherever
:mod:`logging` is configured.
"""

import logging

from rclpy.node import Node


class RclpyHandler(logging.Handler):
    """Forwards :mod:`logging` records to one rclpy logger at the matching severity.

    One call site per severity: rclpy keys its log calls by the calling line and refuses a
    second severity from the same line.
    """

    def __init__(self, node: Node) -> None:
        super().__init__()
        self.logger = node.get_logger()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message, level = self.format(record), record.levelno
            if level >= logging.CRITICAL:
                self.logger.fatal(message)
            elif level >= logging.ERROR:
                self.logger.error(message)
            elif level >= logging.WARNING:
                self.logger.warning(message)
            elif level >= logging.INFO:
                self.logger.info(message)
            else:
                self.logger.debug(message)
        except Exception:  # a log call must never take the node down (logging's own rule)
            self.handleError(record)


class LoggingBridge:
    """An :class:`RclpyHandler` attached to the loggers of some packages, until :meth:`close`.

    The loggers' level follows the node's (``--ros-args --log-level``), so a debug message
    costs nothing unless the node asks for debug output.
    """

    def __init__(self, node: Node, *packages: str) -> None:
        self.handler = RclpyHandler(node)
        level = int(node.get_logger().get_effective_level()) or logging.INFO
        self.loggers = [logging.getLogger(name) for name in packages]
        for logger in self.loggers:
            logger.addHandler(self.handler)
            logger.setLevel(level)

    def close(self) -> None:
        """Detach the handler (the node is going away)."""
        for logger in self.loggers:
            logger.removeHandler(self.handler)
