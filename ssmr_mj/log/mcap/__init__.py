"""MCAP run logs: writing (crash-safe, CRC-checked), reading into numpy, recovering killed runs.

See ``docs/logging.md`` for the topics, schemas, units and metadata.
"""

from ssmr_mj.log.mcap.errors import CorruptLogError, LogFileError, TruncatedLogWarning
from ssmr_mj.log.mcap.reader import LogFile, TopicStats, open_log
from ssmr_mj.log.mcap.recover import RecoveryReport, recover, recover_log
from ssmr_mj.log.mcap.writer import (
    LogLevel,
    RunLogger,
    Transform,
    diverged_status,
    environment_metadata,
    run_metadata,
    to_ns,
    yaw_quat_wxyz,
)

__all__ = [
    "CorruptLogError",
    "LogFile",
    "LogFileError",
    "LogLevel",
    "RecoveryReport",
    "RunLogger",
    "TopicStats",
    "Transform",
    "TruncatedLogWarning",
    "diverged_status",
    "environment_metadata",
    "open_log",
    "recover",
    "recover_log",
    "run_metadata",
    "to_ns",
    "yaw_quat_wxyz",
]
