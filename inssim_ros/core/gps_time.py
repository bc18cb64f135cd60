"""Start times: parsing, and GPS week / seconds of week (for the text exports filters read).

GPS time runs ahead of UTC by the leap seconds inserted since 1980-01-06 (:data:`LEAP_SECONDS`, 18 since
2017-01-01, the last one announced); a start time before 1980-01-06 is refused.
"""

from __future__ import annotations

from datetime import UTC, datetime

DEFAULT_START_TIME = "2025-01-01T00:00:00Z"
GPS_EPOCH_UNIX_S = 315_964_800  # 1980-01-06T00:00:00Z
SECONDS_PER_WEEK = 604_800
# (UTC date from which it applies, GPS - UTC in s)
LEAP_SECONDS = (("1981-07-01", 1), ("1982-07-01", 2), ("1983-07-01", 3), ("1985-07-01", 4), ("1988-01-01", 5),
                ("1990-01-01", 6), ("1991-01-01", 7), ("1992-07-01", 8), ("1993-07-01", 9), ("1994-07-01", 10),
                ("1996-01-01", 11), ("1997-07-01", 12), ("1999-01-01", 13), ("2006-01-01", 14), ("2009-01-01", 15),
                ("2012-07-01", 16), ("2015-07-01", 17), ("2017-01-01", 18))


def parse_start_time_ns(text: str) -> int:
    """Seconds since 1970 (a number) or an ISO 8601 time (UTC unless it says otherwise), as Unix nanoseconds;
    ValueError with the accepted forms otherwise."""
    try:
        return round(float(text) * 1e9)
    except ValueError:
        pass
    try:
        moment = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"expected seconds since 1970 or an ISO 8601 time such as {DEFAULT_START_TIME}, "
                         f"got {text!r}") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return round(moment.timestamp() * 1e9)


def gps_minus_utc_s(unix_s: float) -> int:
    """Leap seconds between GPS time and UTC at a Unix time."""
    offset = 0
    for date, seconds in LEAP_SECONDS:
        if unix_s >= datetime.fromisoformat(date).replace(tzinfo=UTC).timestamp():
            offset = seconds
    return offset


def gps_week_and_start_sow(start_unix_ns: int) -> tuple[int, float]:
    """GPS week and seconds of week of a start time (UTC, Unix ns); ValueError before the GPS epoch."""
    unix_s = start_unix_ns / 1e9
    gps_s = unix_s - GPS_EPOCH_UNIX_S + gps_minus_utc_s(unix_s)
    if gps_s < 0:
        raise ValueError("the start time is before the GPS epoch (1980-01-06)")
    week = int(gps_s // SECONDS_PER_WEEK)
    return week, gps_s - week * SECONDS_PER_WEEK
