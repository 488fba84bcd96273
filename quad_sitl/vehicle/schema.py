"""The vehicle file schema, declared once: section, key, units, allowed range, doc.

The loader validates against it and the docs are generated from it.
"""

from __future__ import annotations

from typing import NamedTuple


class Field(NamedTuple):
    section: str
    key: str
    units: str
    lo: float
    hi: float
    doc: str
    integer: bool = False
    default: float | None = None     # used when a file omits the key; None = required


FIELDS: tuple[Field, ...] = (
    Field("frame", "mass_kg", "kg", 0.05, 50.0, "take-off mass"),
    Field("frame", "arm_length_m", "m", 0.02, 2.0, "centre to motor axis"),
    Field("frame", "ixx_kgm2", "kg.m^2", 1e-6, 10.0, "roll moment of inertia"),
    Field("frame", "iyy_kgm2", "kg.m^2", 1e-6, 10.0, "pitch moment of inertia"),
    Field("frame", "izz_kgm2", "kg.m^2", 1e-6, 10.0, "yaw moment of inertia"),
    Field("frame", "gear_settle_s", "s", 0.001, 0.5,
          "landing gear: time constant over which the IMU feels a touchdown's velocity change", default=0.02),
    Field("rotor", "radius_m", "m", 0.01, 1.0, "propeller radius"),
    Field("rotor", "thrust_coeff", "N/(rad/s)^2", 1e-9, 1e-2, "k_T in T = k_T * omega^2"),
    Field("rotor", "torque_coeff", "N.m/(rad/s)^2", 1e-11, 1e-3, "k_Q in Q = k_Q * omega^2"),
    Field("rotor", "inertia_kgm2", "kg.m^2", 0.0, 1e-2, "rotor+prop inertia about the shaft"),
    Field("motor", "kv_rpm_per_v", "rpm/V", 10.0, 10000.0, "motor velocity constant"),
    Field("motor", "omega_max_rad_s", "rad/s", 10.0, 10000.0, "loaded speed at full command and reference voltage"),
    Field("motor", "thrust_expo", "-", 0.0, 1.0, "thrust curve: T/Tmax = (1-e)*c + e*c^2"),
    Field("motor", "cmd_min", "-", 0.0, 0.5, "ESC command fraction where thrust starts"),
    Field("motor", "pwm_min_us", "us", 800.0, 1500.0, "ESC calibrated minimum"),
    Field("motor", "pwm_max_us", "us", 1500.0, 2200.0, "ESC calibrated maximum"),
    Field("motor", "efficiency", "-", 0.1, 1.0, "shaft power / electrical power"),
    Field("motor", "current_max_a", "A", 1.0, 500.0, "ESC current rating"),
    Field("battery", "cells", "-", 1, 14, "series LiPo cells", True),
    Field("battery", "capacity_mah", "mAh", 50.0, 100000.0, "rated capacity"),
    Field("battery", "cell_full_v", "V", 3.0, 4.5, "resting cell voltage at 100 %"),
    Field("battery", "cell_empty_v", "V", 2.5, 4.0, "resting cell voltage at 0 %"),
    Field("battery", "internal_resistance_ohm", "ohm", 0.0, 1.0, "pack internal resistance"),
    Field("battery", "initial_soc", "-", 0.0, 1.0, "state of charge at start"),
    Field("environment", "air_density_kg_m3", "kg/m^3", 0.5, 1.5, "air density"),
    Field("environment", "gravity_m_s2", "m/s^2", 9.0, 10.0, "gravity"),
    Field("environment", "home_lat_deg", "deg", -90.0, 90.0, "home latitude"),
    Field("environment", "home_lon_deg", "deg", -180.0, 180.0, "home longitude"),
    Field("environment", "home_alt_m", "m", -500.0, 9000.0, "home altitude AMSL"),
)

FRAMES = ("quad_x", "quad_plus")
TOP_LEVEL_KEYS = ("name", "description", "frame_layout", "effects") + tuple(sorted({f.section for f in FIELDS}))
