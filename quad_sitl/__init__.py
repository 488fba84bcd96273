"""quad_sitl: a Python MAVLink SITL autopilot emulator for ArduCopter-style quadcopters."""

__version__ = "0.1.0"
FIRMWARE_STRING = "ArduCopter V4.5.7 (quad_sitl %s)" % __version__
