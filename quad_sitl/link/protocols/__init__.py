"""Registry of MAVLink protocol units (see base.py for the interface).

Order matters only when two units handle the same message type: all of them are called, in
this order. Each unit is one module with one class; a module that is not there yet is simply
not imported. To add a unit: create ``protocols/<name>.py`` and append one import line and one
REGISTRY entry below (other engineers append theirs: params, commands, log_transfer, ftp,
mission, rc_override).
"""

from __future__ import annotations

from quad_sitl.link.protocols.heartbeat import Heartbeat
from quad_sitl.link.protocols.identity import Identity
from quad_sitl.link.protocols.streams import Streams
from quad_sitl.link.protocols.timesync import Timesync
from quad_sitl.link.protocols.setup_signing import SetupSigning

REGISTRY: list[type] = [
    Heartbeat,
    Identity,
    Timesync,
    Streams,
    SetupSigning,
]

# --- other units: append an import and a REGISTRY.append(...) line per module -------------
from quad_sitl.link.protocols.log_transfer import LogTransfer  # noqa: E402
REGISTRY.append(LogTransfer)
from quad_sitl.link.protocols.ftp import Ftp  # noqa: E402
REGISTRY.append(Ftp)
from quad_sitl.link.protocols.params import Params  # noqa: E402
REGISTRY.append(Params)
from quad_sitl.link.protocols.commands import Commands  # noqa: E402
REGISTRY.append(Commands)
from quad_sitl.link.protocols.rc_override import RcOverride  # noqa: E402
REGISTRY.append(RcOverride)
from quad_sitl.link.protocols.mission import Mission  # noqa: E402
REGISTRY.append(Mission)
from quad_sitl.link.protocols.gcs_failsafe import GcsFailsafe  # noqa: E402
REGISTRY.append(GcsFailsafe)
from quad_sitl.link.protocols.offboard import Offboard  # noqa: E402
REGISTRY.append(Offboard)
from quad_sitl.link.protocols.terrain import Terrain  # noqa: E402
REGISTRY.append(Terrain)
from quad_sitl.link.protocols.calibration import Calibration  # noqa: E402
REGISTRY.append(Calibration)
