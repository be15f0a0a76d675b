"""The tool's mapping of onboard time to UTC (plain Python), for the plots' time axis, the health panel
and the summary.

The alarm table, the history, the command log and the event log stamp each entry with the UTC the tool
saw it (``AlarmModel.utc``: the wall clock live, the recording's capture time in replay). The same clock
maps any onboard time: the latest heartbeat (status packet, 1 Hz in every phase) came at a known UTC
and carries its onboard time, so UTC = that UTC + (t - its onboard time). It is as right as the
heartbeat's transit (milliseconds on one network), and follows the session shown: a rover restart
clears the heartbeat, and the next one of the new boot anchors the mapping again.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

from gse.models.ground import GroundModel


def utc_offset_s(ground: GroundModel) -> float:
    """UTC (epoch s) minus onboard time (s) in the session shown; NaN before its first heartbeat."""
    st = ground.status
    if not st:
        return math.nan
    t_s, rx_s = float(st.get("t_s", math.nan)), float(st.get("rx_s", math.nan))
    if not (math.isfinite(t_s) and math.isfinite(rx_s)):
        return math.nan
    return ground.alarms.utc() - ground.now() + rx_s - t_s


def utc_of(ground: GroundModel, t_s: float) -> float:
    """The UTC (epoch s) of onboard time t_s in the session shown (NaN when unknown)."""
    return t_s + utc_offset_s(ground)


def clock_text(utc_s: float, spacing_s: float = 1.0) -> str:
    """UTC as HH:MM:SS, with as many decimals as a tick spacing of spacing_s needs (up to ms); '' for
    none."""
    if not math.isfinite(utc_s):
        return ""
    decimals = 0 if spacing_s >= 1.0 else min(3, math.ceil(-math.log10(max(spacing_s, 1e-3)) - 1e-9))
    stamp = datetime.fromtimestamp(utc_s, tz=UTC)
    text = stamp.strftime("%H:%M:%S")
    if decimals:
        text += "." + f"{stamp.microsecond:06d}"[:decimals]
    return text


def date_text(utc_s: float) -> str:
    """The UTC date (YYYY-MM-DD) of utc_s; '' for none."""
    return datetime.fromtimestamp(utc_s, tz=UTC).strftime("%Y-%m-%d") if math.isfinite(utc_s) else ""
