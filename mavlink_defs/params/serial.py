"""Serial ports SERIALn_ (AP_SerialManager). Screen-only: the emulator's links are set by
``quad-sitl run --master/--out``, not by these; they are published so a ground station's
serial-port screen shows the SITL port map (values as ArduPilot 4.5.7 SITL publishes them)."""

from mavlink_defs.params.param import Param as P

GROUP = "Serial ports (SERIALn_)"

# (port, protocol, baud/1000): SITL's map: 0 = console MAVLink2 115200, 1..2 telemetry MAVLink2
# 57600, 3..4 GPS 230400, 5..7 none
_PORTS = ((0, 2, 115), (1, 2, 57), (2, 2, 57), (3, 5, 230), (4, 5, 230), (5, -1, 57), (6, -1, 57), (7, -1, 57))
_PROTO = "protocol: -1 = none, 1 = MAVLink1, 2 = MAVLink2, 5 = GPS, 23 = RCIN ..."


def _port(n: int, protocol: int, baud: int) -> tuple:
    rows = (P(f"SERIAL{n}_PROTOCOL", "INT8", protocol, -1, 50, "", f"serial {n} {_PROTO}", screen=True),
            P(f"SERIAL{n}_BAUD", "INT32", baud, 1, 12500000, "", f"serial {n} baud rate / 1000 (57 = 57600)",
              screen=True))
    if n == 0:   # SERIAL0 has no OPTIONS in 4.5.7
        return rows[::-1]   # ArduPilot lists SERIAL0_BAUD first
    return rows + (P(f"SERIAL{n}_OPTIONS", "INT16", 0, 0, 32767, "", f"serial {n} options bitmask", screen=True),)


PARAMS = sum((_port(*row) for row in _PORTS), ())
