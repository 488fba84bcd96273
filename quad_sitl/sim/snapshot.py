"""PlantSnapshot: the state an effect sees, as plain attributes.

In the simulation every attribute is a float (or a list of 4 floats per rotor); the
analysis tools fill the same attributes with numpy arrays (one row per log sample).
"""

from __future__ import annotations

from quad_sitl import jit
from quad_sitl.sim import battery, plant_jit
from quad_sitl.sim.effects.base import FLOAT_MATH
from quad_sitl.sim.motors import rotor_geometry


_PER_ROTOR = ("pwm_us", "omega_cmd_rad_s", "omega_rad_s", "thrust_n", "torque_nm")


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

    _DERIVED = ()              # read-only in a subclass that derives them

    def __init__(self):
        self.xp = FLOAT_MATH
        for name in PlantSnapshot.__slots__[1:]:
            if name in _PER_ROTOR:
                setattr(self, name, [0.0, 0.0, 0.0, 0.0])
            elif name not in self._DERIVED:
                setattr(self, name, 0.0)
        self.on_ground = True
        self.r11 = self.r22 = self.r33 = 1.0

    def set_vehicle(self, v) -> None:
        """The constants of the vehicle ``v`` (quad_sitl.vehicle.Vehicle) and its rotor geometry."""
        self.mass_kg, self.ixx, self.iyy, self.izz = v.mass_kg, v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2
        self.arm_length_m, self.radius_m = v.arm_length_m, v.radius_m
        self.thrust_coeff, self.torque_coeff, self.rotor_inertia = v.thrust_coeff, v.torque_coeff, v.inertia_kgm2
        self.gravity, self.air_density = v.gravity_m_s2, v.air_density_kg_m3
        self.rotor_x_m, self.rotor_y_m, self.spin_dir = rotor_geometry(v.frame, v.arm_length_m)


def _scalar(i):
    if jit.available():                  # a float64 array: .item() hands a Python float
        def get(self):
            return self._o.item(i)
    else:                                # a list of Python floats (QUAD_SITL_NO_JIT=1)
        def get(self):
            return self._o[i]

    def put(self, value):
        self._o[i] = value
    return property(get, put)


def _pack_scalar(i):
    """A value of the battery's state array (read-only: the battery owns it)."""
    return property(lambda self: float(self._b[i]))


def _rotor_list(i):
    if jit.available():
        def get(self):
            return self._o[i:i + 4].tolist()
    else:
        def get(self):
            return self._o[i:i + 4]

    def put(self, values):
        self._o[i:i + 4] = values
    return property(get, put)


class LiveSnapshot(PlantSnapshot):
    """The plant's snapshot: the truth the plant kernel writes (plant_jit's ``out`` layout) and
    the battery's state are read from their arrays when someone asks (the sensors, the logger at
    its rate, telemetry), not copied into attributes every tick. The Python substeps write the
    same array through the same names, so both paths keep one state."""

    __slots__ = ("_o", "_b")
    _DERIVED = ("height_agl_m", "voltage_v", "current_a")

    def __init__(self, out, pack):
        self._o, self._b = out, pack
        super().__init__()

    voltage_v = _pack_scalar(battery.VOLTAGE_V)
    current_a = _pack_scalar(battery.CURRENT_A)

    @property
    def height_agl_m(self):
        return -self.pd

    on_ground = property(lambda self: bool(self._o[plant_jit.O_ON_GROUND] != 0.0),
                         lambda self, v: self._o.__setitem__(plant_jit.O_ON_GROUND, 1.0 if v else 0.0))
    t_s = _scalar(plant_jit.O_T)
    pwm_us = _rotor_list(plant_jit.O_PWM)
    omega_cmd_rad_s = _rotor_list(plant_jit.O_CMD)
    omega_rad_s = _rotor_list(plant_jit.O_OMEGA)
    thrust_n = _rotor_list(plant_jit.O_THRUST)
    torque_nm = _rotor_list(plant_jit.O_TORQUE)


for _i, _name in enumerate(("pn", "pe", "pd", "vn", "ve", "vd")):
    setattr(LiveSnapshot, _name, _scalar(plant_jit.O_BODY + _i))
for _i, _name in enumerate(("p", "q", "r")):
    setattr(LiveSnapshot, _name, _scalar(plant_jit.O_BODY + 10 + _i))
for _i, _name in enumerate(("r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33")):
    setattr(LiveSnapshot, _name, _scalar(plant_jit.O_ROT + _i))
for _i, _name in enumerate(("u", "v", "w", "ua", "va", "wa")):
    setattr(LiveSnapshot, _name, _scalar(plant_jit.O_UVW + _i))
