"""Per-sensor status codes, shared by every package (same values as SensorReadings.msg)."""

from enum import IntEnum


class SensorStatus(IntEnum):
    """Status of one sensor reading; the values are the STATUS_* constants of the message."""

    OK = 0
    OUT_OF_RANGE = 1
    STALE = 2
    DROPOUT = 3
    FAULT = 4
