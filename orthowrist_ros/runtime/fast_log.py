"""Log lines through rcutils without rclpy's search for the caller's source line.

rclpy's logger builds a `CallerId` for every line it logs: `inspect.getframeinfo` on the
caller's frame and its parents, which reads the source file and resolves paths
(os.path.realpath). That costs a good part of a 1 kHz period a line, logged or filtered
(tools/profile_refusals.py measures it), so each line a node of the 1 kHz chain logs from a
callback (a safe stop latched, a plan started, the first refusal of a flood) made a late
cycle. `FastLogger` does what rclpy's `log` does once its filters have passed, for a logger
with no filters: the level check, then the same rcutils call with the caller's function, file
and line taken from its frame object (no source read). The line goes wherever rclpy's would
(console, log file, /rosout) with the same fields. Should the rclpy internals it calls be
missing or refuse the call, it logs through the rclpy logger instead (the bounded fallback).
"""

import sys
from typing import Any

from rclpy.logging import LoggingSeverity

try:  # what rclpy.impl.rcutils_logger calls; absent in another rclpy, then the fallback
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    _ENABLED = _rclpy.rclpy_logging_logger_is_enabled_for
    _RCUTILS_LOG = _rclpy.rclpy_logging_rcutils_log
except (ImportError, AttributeError):  # pragma: no cover - rclpy 7.1 has both
    _ENABLED = _RCUTILS_LOG = None

DEBUG, INFO, WARN, ERROR, FATAL = (LoggingSeverity.DEBUG, LoggingSeverity.INFO,
                                   LoggingSeverity.WARN, LoggingSeverity.ERROR,
                                   LoggingSeverity.FATAL)


class FastLogger:
    """An rclpy logger's lines without the caller search: debug, info, warning, error, fatal.

    logger: an rclpy logger (node.get_logger()); its name and level are used as rclpy would.
    skip: frames between the call site to report and this logger's method (a wrapper such as
    LogThrottle passes 1, so that the line names its caller, not itself).
    Every method returns whether the line was logged (False below the logger's level).
    """

    def __init__(self, logger: Any, skip: int = 0) -> None:
        """Log as `logger` (an rclpy RcutilsLogger), reporting the caller `skip` frames up."""
        self.logger = logger
        self.name = logger.name
        self._depth = 2 + int(skip)  # _log <- the level method <- the call site
        self.fallbacks = 0  # lines sent through rclpy's logger instead
        self.failures = 0  # lines neither could log

    def _log(self, severity: LoggingSeverity, text: str) -> bool:
        try:
            if not _ENABLED(self.name, severity):
                return False
            frame = sys._getframe(self._depth)
            code = frame.f_code
            _RCUTILS_LOG(severity, self.name, text, code.co_name, code.co_filename,
                         frame.f_lineno)
            return True
        except Exception:  # rclpy changed, a frame too shallow, a text rcutils refuses
            self.fallbacks += 1
        try:
            return bool(self._fallback(severity, text))
        except Exception:  # a line is never worth a callback: counted, not raised
            self.failures += 1
            return False

    def _fallback(self, severity: LoggingSeverity, text: str) -> bool:
        # rclpy keeps a context per call site that holds the severity of its first line and
        # refuses another one there (ValueError): one call site per severity.
        logger = self.logger
        if severity == DEBUG:
            return logger.log(text, DEBUG)
        if severity == INFO:
            return logger.log(text, INFO)
        if severity == WARN:
            return logger.log(text, WARN)
        if severity == ERROR:
            return logger.log(text, ERROR)
        return logger.log(text, severity)

    def debug(self, text: str) -> bool:
        """Log `text` at DEBUG."""
        return self._log(DEBUG, text)

    def info(self, text: str) -> bool:
        """Log `text` at INFO."""
        return self._log(INFO, text)

    def warning(self, text: str) -> bool:
        """Log `text` at WARN."""
        return self._log(WARN, text)

    warn = warning

    def error(self, text: str) -> bool:
        """Log `text` at ERROR."""
        return self._log(ERROR, text)

    def fatal(self, text: str) -> bool:
        """Log `text` at FATAL."""
        return self._log(FATAL, text)


def logger_of(node: Any) -> FastLogger:
    """Return the node's FastLogger (NodeBase.log), or one on node.get_logger()."""
    log = getattr(node, 'log', None)
    return log if isinstance(log, FastLogger) else FastLogger(node.get_logger())
