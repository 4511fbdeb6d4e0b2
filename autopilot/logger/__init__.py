"""Onboard logs: the DataFlash encoder (``dataflash``) and the numbered ``.bin`` files the
daemon writes through the IO worker (``binlog``). The logging parameters are here, where the
vehicle's parameter set collects them (``binlog`` needs the vehicle)."""

from autopilot.params import ParamSpec

__all__ = ["PARAMS"]

PARAMS = (
    ParamSpec("LOG_DISARMED", 0, 0, 1, "", "log while disarmed", integer=True),
    ParamSpec("LOG_FILE_DSRMROT", 0, 0, 1, "", "close the log at disarm (a new log at the next arming)", integer=True),
    ParamSpec("LOG_MAX_FILES", 500, 2, 500, "", "numbered logs kept; the oldest are removed", integer=True),
    ParamSpec(
        "LOG_FILE_MB_FREE", 500, 10, 1000, "MB", "free space kept: the oldest logs are removed below it", integer=True
    ),
)
