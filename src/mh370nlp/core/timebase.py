"""Time base: every time in the package is UTC seconds after 2014-03-07T00:00:00Z (float, s).

The log and the papers print clock times without a date; a clock time before 12:00 belongs to 2014-03-08.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime, timedelta

import numpy as np

EPOCH = datetime(2014, 3, 7, tzinfo=UTC)
_CLOCK = re.compile(r"^\s*(\d{1,2}):(\d{2})(?::(\d{2}(?:\.\d+)?))?\s*$")


def parse_utc(text: str) -> float:
    """Parse ``HH:MM[:SS[.fff]]`` (the night of 7/8 March 2014) or a full ISO 8601 UTC time.

    Returns seconds after 2014-03-07T00:00:00Z.  Raises ``ValueError`` on anything else.
    """
    m = _CLOCK.match(text)
    if m:
        h, mi, s = int(m.group(1)), int(m.group(2)), float(m.group(3) or 0.0)
        if h > 23 or mi > 59 or s >= 60.0:
            raise ValueError(f"not a clock time: {text!r}")
        t = h * 3600.0 + mi * 60.0 + s
        return t + 86400.0 if h < 12 else t
    try:
        dt = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"not a UTC time (HH:MM:SS or ISO 8601): {text!r}") from None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return (dt - EPOCH).total_seconds()


def format_utc(t_s: float, *, ms: bool = True) -> str:
    """ISO 8601 UTC string of a time in seconds after the epoch (``2014-03-08T00:19:29.416Z``)."""
    dt = EPOCH + timedelta(seconds=round(float(t_s), 3))
    if ms:
        return dt.strftime("%Y-%m-%dT%H:%M:%S.") + f"{dt.microsecond // 1000:03d}Z"
    return dt.strftime("%Y-%m-%dT%H:%M:%SZ")


def format_clock(t_s: float) -> str:
    """``HH:MM:SS`` clock string (for tables)."""
    dt = EPOCH + timedelta(seconds=round(float(t_s)))
    return dt.strftime("%H:%M:%S")


def datetime64_to_seconds(values) -> np.ndarray:
    """numpy datetime64 array (UTC) to seconds after the epoch."""
    v = np.asarray(values).astype("datetime64[ns]")
    return (v - np.datetime64("2014-03-07T00:00:00", "ns")).astype("int64") / 1e9
