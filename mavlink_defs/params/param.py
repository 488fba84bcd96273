"""One parameter declaration, and the ArduPilot type tables it refers to.

Types are ArduPilot's AP_Param storage types. On the wire every value travels as a C
float cast (PARAM_VALUE.param_value); only the type code says how to read it.
"""

from __future__ import annotations

from typing import NamedTuple


class Param(NamedTuple):
    name: str        # ArduCopter 4.x name, <= 16 chars
    type: str        # 'INT8' | 'INT16' | 'INT32' | 'FLOAT'
    default: float
    lo: float        # accepted range (ArduPilot's @Range is advisory; ours is enforced)
    hi: float
    units: str       # '' when unitless
    doc: str
    reboot: bool = False  # takes effect only after a restart
    # published so a ground station's setup screen works; the emulator keeps the value and acts
    # on nothing else (docs/params.md marks these rows)
    screen: bool = False
    # shown only while this parameter (an ENABLE) is not 0: ArduPilot's AP_PARAM_FLAG_ENABLE group
    enabled_by: str = ""


# MAV_PARAM_TYPE codes (common.xml) used by ArduPilot's mav_param_type().
MAV_TYPE = {"INT8": 2, "INT16": 4, "INT32": 6, "FLOAT": 9}

# Type nibble in MAVFTP @PARAM/param.pck (AP_Filesystem_Param.cpp) and its byte size.
PCK_TYPE = {"INT8": 1, "INT16": 2, "INT32": 3, "FLOAT": 4}
SIZE = {"INT8": 1, "INT16": 2, "INT32": 4, "FLOAT": 4}

# C storage range of the integer types (AP_Param::set_float clamps to these).
INT_RANGE = {
    "INT8": (-128, 127),
    "INT16": (-32768, 32767),
    "INT32": (-2147483648, 2147483647),
}

NAME_MAX = 16  # AP_MAX_NAME_SIZE
