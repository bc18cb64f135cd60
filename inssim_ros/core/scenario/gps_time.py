"""Start times: parsing, and GPS week / seconds of week (for the text exports filters read).

GPS time runs ahead of UTC by the leap seconds inserted since 1980-01-06 (:data:`LEAP_SECONDS`, 18 since
2017-01-01, the last one announced); a start time before 1980-01-06 is refused.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

DEFAULT_START_TIME = "2025-01-01T00:00:00Z"
# Start times accepted: the GPS era, up to 2100 (GPS week and seconds of week are defined from 1980-01-06; the
# leap-second table ends in 2017 and is assumed to hold afterwards).
GPS_ERA_END = "2100-01-01T00:00:00Z"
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
        seconds = float(text)
    except ValueError:
        pass
    else:
        if not math.isfinite(seconds):
            raise ValueError(f"expected a finite number of seconds since 1970, got {text!r}")
        return round(seconds * 1e9)
    try:
        moment = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"expected seconds since 1970 or an ISO 8601 time such as {DEFAULT_START_TIME}, "
                         f"got {text!r}") from None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return round(moment.timestamp() * 1e9)


def check_gps_era(start_unix_ns: int) -> int:
    """``start_unix_ns`` if it is in [1980-01-06, 2100-01-01), else ValueError saying so."""
    end_ns = parse_start_time_ns(GPS_ERA_END)
    if not GPS_EPOCH_UNIX_S * 1_000_000_000 <= start_unix_ns < end_ns:
        when = datetime.fromtimestamp(start_unix_ns / 1e9, UTC).isoformat() if abs(start_unix_ns) < 2e20 else (
            f"{start_unix_ns / 1e9:.6g} s since 1970")
        raise ValueError(f"{when} is outside the GPS era this simulator covers (1980-01-06 to {GPS_ERA_END[:10]}: "
                         "GPS week and seconds of week start at 1980-01-06)")
    return start_unix_ns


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
