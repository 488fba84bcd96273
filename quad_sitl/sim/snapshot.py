"""PlantSnapshot: the state an effect sees, as plain attributes.

In the simulation every attribute is a float (or a list of 4 floats per rotor); the
analysis tools fill the same attributes with numpy arrays (one row per log sample).
"""

from __future__ import annotations

from quad_sitl.sim.effects.base import FLOAT_MATH
from quad_sitl.sim.motors import rotor_geometry


class PlantSnapshot:
    __slots__ = (
        "xp", "t_s", "dt_s",
        # position and velocity, NED world frame (m, m/s)
        "pn", "pe", "pd", "vn", "ve", "vd",
        # rotation body(FRD) -> NED, row-major: v_ned = R @ v_body
        "r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33",
        # body-frame ground velocity and air-relative velocity (m/s)
        "u", "v", "w", "ua", "va", "wa",
        # wind, NED (m/s)
        "wn", "we", "wd",
        # body rates FRD (rad/s)
        "p", "q", "r",
        "height_agl_m", "on_ground",
        # per rotor (lists of 4, ArduPilot motor order 1..4)
        "pwm_us", "omega_cmd_rad_s", "omega_rad_s", "thrust_n", "torque_nm",
        "rotor_x_m", "rotor_y_m", "spin_dir",
        # battery (V, A)
        "voltage_v", "current_a",
        # constants of the vehicle
        "mass_kg", "ixx", "iyy", "izz", "arm_length_m", "radius_m", "thrust_coeff",
        "torque_coeff", "rotor_inertia", "gravity", "air_density",
    )

    def __init__(self):
        self.xp = FLOAT_MATH
        for name in self.__slots__[1:]:
            setattr(self, name, 0.0)
        self.on_ground = True
        self.r11 = self.r22 = self.r33 = 1.0
        for name in ("pwm_us", "omega_cmd_rad_s", "omega_rad_s", "thrust_n", "torque_nm"):
            setattr(self, name, [0.0, 0.0, 0.0, 0.0])

    def set_vehicle(self, v) -> None:
        """The constants of the vehicle ``v`` (quad_sitl.vehicle.Vehicle) and its rotor geometry."""
        self.mass_kg, self.ixx, self.iyy, self.izz = v.mass_kg, v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2
        self.arm_length_m, self.radius_m = v.arm_length_m, v.radius_m
        self.thrust_coeff, self.torque_coeff, self.rotor_inertia = v.thrust_coeff, v.torque_coeff, v.inertia_kgm2
        self.gravity, self.air_density = v.gravity_m_s2, v.air_density_kg_m3
        self.rotor_x_m, self.rotor_y_m, self.spin_dir = rotor_geometry(v.frame, v.arm_length_m)
