"""Emulator plant, sensor and fault-injection parameters.

Names follow ArduPilot SITL (libraries/SITL/SITL.cpp) where an equivalent exists. Sensor
noise defaults are MPU6000-class numbers instead of SITL's zeros, so logs look like a real
flight: accel noise density 400 ug/sqrt(Hz) over ~260 Hz is ~0.06 m/s/s per sample, gyro
0.005 deg/s/sqrt(Hz) is ~0.08 deg/s.
"""

from mavlink_defs.params.param import Param as P

GROUP = "Simulation: plant, sensors, environment and faults (SIM_)"


def _xyz(prefix: str, default: float, lo: float, hi: float, units: str, what: str) -> tuple:
    return tuple(P(f"{prefix}_{ax}", "FLOAT", default, lo, hi, units, f"{what}, {ax} axis") for ax in "XYZ")


PARAMS = (
    P("SIM_RATE_HZ", "INT16", 1200, 400, 2000, "Hz", "physics step rate; one that is not a multiple of the 400 Hz loop runs the steps due in each tick (1000 Hz: 2, 3, 2, 3)", reboot=True),
    P("SIM_SPEEDUP", "FLOAT", 1.0, 0.01, 10000.0, "", "wall-clock pacing target of quad-sitl run, followed at once when set (--speedup wins at start, as SITL's); 1 = real time; headless scenarios run unpaced"),
    # IMU
    P("SIM_ACC1_RND", "FLOAT", 0.05, 0.0, 10.0, "m/s/s", "accelerometer white noise per sample (1 sigma)"),
    P("SIM_GYR1_RND", "FLOAT", 0.1, 0.0, 50.0, "deg/s", "gyro white noise per sample (1 sigma)"),
) + _xyz("SIM_ACC1_BIAS", 0.0, -5.0, 5.0, "m/s/s", "accelerometer bias") \
  + _xyz("SIM_GYR1_BIAS", 0.0, -0.5, 0.5, "rad/s", "gyro bias") \
  + tuple(P(f"SIM_VIB_FREQ_{ax}", "FLOAT", 0.0, 0.0, 1000.0, "Hz",
            f"fixed-frequency accelerometer vibration, {ax} axis (amplitude scales with SIM_ACC1_RND); 0 = off")
          for ax in "XYZ") + (
    P("SIM_VIB_MOT_MAX", "FLOAT", 0.0, 0.0, 1000.0, "Hz", "motor-speed vibration frequency at full throttle; 0 = off"),
    P("SIM_VIB_MOT_MULT", "FLOAT", 1.0, 0.0, 10.0, "", "amplitude multiplier of the motor-speed vibration"),
    # barometer, GPS, compass
    P("SIM_BARO_RND", "FLOAT", 0.1, 0.0, 10.0, "m", "barometer altitude white noise (1 sigma)"),
    P("SIM_BARO_DRIFT", "FLOAT", 0.0, -1.0, 1.0, "m/s", "barometer altitude drift rate"),
    P("SIM_GPS_DISABLE", "INT8", 0, 0, 1, "", "1 = GPS reports no fix"),
    P("SIM_GPS_HZ", "INT8", 5, 1, 20, "Hz", "GPS fix rate"),
    P("SIM_GPS_LAG_MS", "INT16", 100, 0, 1000, "ms", "GPS latency"),
    P("SIM_GPS_NUMSATS", "INT8", 10, 0, 30, "", "satellites reported"),
    P("SIM_GPS_NOISE", "FLOAT", 0.3, 0.0, 10.0, "m", "GPS position error, 1 sigma; it wanders slowly like a real receiver (SITL: white, default 0)"),
    P("SIM_GPS_GLITCH_X", "FLOAT", 0.0, -1.0, 1.0, "deg", "GPS latitude glitch offset"),
    P("SIM_GPS_GLITCH_Y", "FLOAT", 0.0, -1.0, 1.0, "deg", "GPS longitude glitch offset"),
    P("SIM_GPS_GLITCH_Z", "FLOAT", 0.0, -1000.0, 1000.0, "m", "GPS altitude glitch offset"),
    P("SIM_MAG_RND", "FLOAT", 0.0, 0.0, 100.0, "mGauss", "compass white noise per sample (1 sigma)"),
    # battery
    P("SIM_BATT_VOLTAGE", "FLOAT", 12.6, 0.0, 60.0, "V", "fully charged pack voltage"),
    P("SIM_BATT_CAP_AH", "FLOAT", 0.0, 0.0, 100.0, "Ah", "simulated pack capacity; 0 = from the vehicle file"),
    # wind
    P("SIM_WIND_SPD", "FLOAT", 0.0, 0.0, 50.0, "m/s", "mean wind speed at SIM_WIND_T_ALT and above (pushes through the drag effects; a vehicle without one gets rotor_drag)"),
    P("SIM_WIND_DIR", "FLOAT", 180.0, 0.0, 360.0, "deg", "direction the wind comes from"),
    P("SIM_WIND_TURB", "FLOAT", 0.0, 0.0, 20.0, "m/s", "turbulence standard deviation (the wind effect's Gauss-Markov process, 1 s correlation time; SITL: a filtered random walk)"),
    P("SIM_WIND_T", "INT8", 0, 0, 2, "", "wind profile with height: 0 = speed x sqrt(h / SIM_WIND_T_ALT) below SIM_WIND_T_ALT, 1 = none, 2 = + (h - SIM_WIND_T_ALT) x SIM_WIND_T_COEF"),
    P("SIM_WIND_T_ALT", "FLOAT", 60.0, 0.0, 1000.0, "m", "height at which the profile reaches SIM_WIND_SPD"),
    P("SIM_WIND_T_COEF", "FLOAT", 0.01, 0.0, 1.0, "", "linear wind-profile coefficient (SIM_WIND_T 2), m/s per m"),
    # faults and disturbances
    P("SIM_ENGINE_FAIL", "INT8", 0, 0, 15, "", "servo output index (0 = SERVO1 = motor 1) whose ESC gets its PWM scaled by SIM_ENGINE_MUL; 4..15 drive no motor"),
    P("SIM_ENGINE_MUL", "FLOAT", 1.0, 0.0, 2.0, "", "failed-motor multiplier: the ESC gets (PWM - 1000) x MUL + 1000, the FC still reports its own PWM"),
    P("SIM_RC_FAIL", "INT8", 0, 0, 2, "", "RC failure: 0 = none, 1 = no pulses reach the FC (radio failsafe), 2 = every channel at 1500 us"),
) + _xyz("SIM_SHOVE", 0.0, -100.0, 100.0, "m/s/s", "shove acceleration (body frame)") + (
    P("SIM_SHOVE_TIME", "INT32", 0, 0, 60000, "ms", "shove duration; setting it starts the shove"),
) + _xyz("SIM_TWIST", 0.0, -100.0, 100.0, "rad/s/s", "twist angular acceleration (body frame)") + (
    P("SIM_TWIST_TIME", "INT32", 0, 0, 60000, "ms", "twist duration; setting it starts the twist"),
)
