"""RC input calibration, channel map and options (RC_Channel, RCMapper)."""

from mavlink_defs.params.param import Param as P

GROUP = "RC input"

_ROLE = {1: "roll", 2: "pitch", 3: "throttle", 4: "yaw"}
_DZ = {1: 20, 2: 20, 3: 30, 4: 20}  # ArduCopter radio.cpp default dead zones


def _channel(n: int) -> tuple:
    role = _ROLE.get(n, "auxiliary")
    trim = 1100 if n == 3 else 1500  # throttle trim sits at the bottom of the stick
    return (
        P(f"RC{n}_MIN", "INT16", 1100, 800, 2200, "PWM", f"RC{n} ({role}) minimum PWM"),
        P(f"RC{n}_TRIM", "INT16", trim, 800, 2200, "PWM", f"RC{n} ({role}) centre/trim PWM"),
        P(f"RC{n}_MAX", "INT16", 1900, 800, 2200, "PWM", f"RC{n} ({role}) maximum PWM"),
        P(f"RC{n}_REVERSED", "INT8", 0, 0, 1, "", f"RC{n} reversed"),
        P(f"RC{n}_DZ", "INT16", _DZ.get(n, 0), 0, 200, "PWM", f"RC{n} dead zone around trim"),
        P(f"RC{n}_OPTION", "INT16", 0, 0, 400, "",
          f"RC{n} auxiliary function (e.g. 7 = save WP, 41 = arm/disarm); 0 = none. No auxiliary function is "
          "emulated yet", screen=True),
    )


PARAMS = sum((_channel(n) for n in range(1, 17)), ()) + (
    P("RC_OPTIONS", "INT32", 32, 0, 65535, "", "RC options bitmask: 32 = arming check on throttle low"),
    P("RC_OVERRIDE_TIME", "FLOAT", 3.0, -1.0, 120.0, "s", "how long an RC_CHANNELS_OVERRIDE holds without a refresh; -1 = forever"),
    P("RC_PROTOCOLS", "INT32", 1, 0, 1048575, "",
      "RC input protocols bitmask (the simulated receiver is MAVLink/SITL RC either way)", screen=True),
    P("RC_SPEED", "INT16", 490, 50, 490, "Hz", "ESC update rate (the simulated ESCs follow every 400 Hz tick)",
      screen=True),
    P("RC_FS_TIMEOUT", "FLOAT", 1.0, 0.5, 10.0, "s", "RC input silence before the radio failsafe"),
    P("RCMAP_ROLL", "INT8", 1, 1, 16, "", "input channel for roll", reboot=True),
    P("RCMAP_PITCH", "INT8", 2, 1, 16, "", "input channel for pitch", reboot=True),
    P("RCMAP_THROTTLE", "INT8", 3, 1, 16, "", "input channel for throttle", reboot=True),
    P("RCMAP_YAW", "INT8", 4, 1, 16, "", "input channel for yaw", reboot=True),
)
