"""ArduCopter telemetry stream groups, declared as data (GCS_MAVLink_Parameters.cpp, 4.5).

A GCS asks for groups with REQUEST_DATA_STREAM (MAVProxy: ALL at 4 Hz; Mission Planner and
QGC: each group with its own rate). Each group is driven by one per-link parameter
``SRn_<suffix>`` (n = the link's channel); Copter defaults them all to 0, so a fresh vehicle
streams nothing but HEARTBEAT until it is asked. MAV_CMD_SET_MESSAGE_INTERVAL then overrides
single messages.

Only the messages this emulator can fill are listed (no SCALED_IMU3, GPS2, ...); FENCE_STATUS is
sent only while the fence is enabled.
``RC_CHANNELS_RAW`` is sent only on MAVLink1 links, as ArduPilot does. HOME_POSITION,
GPS_GLOBAL_ORIGIN and EXTENDED_SYS_STATE are in no group (ArduPilot sends them when home is
set, on request, or at a SET_MESSAGE_INTERVAL rate).
"""

from __future__ import annotations

from typing import NamedTuple


class Stream(NamedTuple):
    name: str            # MAV_DATA_STREAM_<name>
    stream_id: int       # MAV_DATA_STREAM enum value (REQUEST_DATA_STREAM.req_stream_id)
    param_suffix: str    # SRn_<suffix>
    messages: tuple[str, ...]


STREAMS: tuple[Stream, ...] = (
    Stream("RAW_SENSORS", 1, "RAW_SENS", ("RAW_IMU", "SCALED_IMU2", "SCALED_PRESSURE")),
    Stream("EXTENDED_STATUS", 2, "EXT_STAT", ("SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT",
                                              "GPS_RAW_INT", "NAV_CONTROLLER_OUTPUT", "FENCE_STATUS")),
    Stream("RC_CHANNELS", 3, "RC_CHAN", ("SERVO_OUTPUT_RAW", "RC_CHANNELS", "RC_CHANNELS_RAW")),
    Stream("RAW_CONTROLLER", 4, "RAW_CTRL", ()),
    Stream("POSITION", 6, "POSITION", ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")),
    Stream("EXTRA1", 10, "EXTRA1", ("ATTITUDE", "SIMSTATE", "AHRS2")),
    Stream("EXTRA2", 11, "EXTRA2", ("VFR_HUD",)),
    Stream("EXTRA3", 12, "EXTRA3", ("AHRS", "SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION")),
    # PARAMS paces PARAM_VALUE during a list download (the params unit owns that); ADSB has nothing.
    Stream("PARAMS", 0xFF01, "PARAMS", ()),
    Stream("ADSB", 0xFF02, "ADSB", ()),
)

MAV_DATA_STREAM_ALL = 0
BY_ID = {s.stream_id: s for s in STREAMS if s.stream_id < 0x100}
BY_NAME = {s.name: s for s in STREAMS}
# REQUEST_DATA_STREAM(ALL) sets every stream except PARAMS (GCS_Param.cpp handle_request_data_stream)
ALL_EXCEPT_PARAMS = tuple(s for s in STREAMS if s.name != "PARAMS")

# Messages only sent on request or by SET_MESSAGE_INTERVAL (never part of a group).
ON_REQUEST = ("HOME_POSITION", "GPS_GLOBAL_ORIGIN", "EXTENDED_SYS_STATE", "AUTOPILOT_VERSION")

# Fixed default intervals (us) independent of the stream params: HEARTBEAT at 1 Hz on every link
# (initialise_message_intervals_from_streamrates).
DEFAULT_INTERVALS_US = {"HEARTBEAT": 1_000_000}

MAX_STREAM_RATE_HZ = 50   # SRn_* @Range 0 50
LINK_CHANNELS = 7         # SR0_ .. SR6_


def sr_param(channel: int, stream: Stream) -> str:
    """The SRn_ parameter of one stream on one link channel (None-safe: channels beyond 6 share SR6)."""
    return f"SR{min(max(channel, 0), LINK_CHANNELS - 1)}_{stream.param_suffix}"


def stream_of(message: str) -> Stream | None:
    for s in STREAMS:
        if message in s.messages:
            return s
    return None
