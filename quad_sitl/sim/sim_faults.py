"""The SIM_ parameters that act on a running simulation at once, as in ArduPilot SITL.

Read again whenever one of them changes (``PARAM_GROUP``, ParamStore.subscribe_group), so a
PARAM_SET from a ground station, a scenario ``set_param`` step and a scenario fault all take the
same path:

- SIM_RC_FAIL (SITL.cpp): 1 = the flight controller gets no RC pulses (every channel 0, the
  radio failsafe's "no signal"), 2 = every channel at 1500 us. The radio itself (the
  Simulation's ``rc_channels``) keeps its values and comes back when the fault clears.
- SIM_ENGINE_FAIL / SIM_ENGINE_MUL (AP_HAL_SITL/SITL_State.cpp, ``_simulator_servos``): the
  servo output of index SIM_ENGINE_FAIL (0 = SERVO1 = motor 1) reaches its ESC as
  (PWM - 1000) x MUL + 1000; the flight controller still outputs (and reports) the unscaled PWM.
- SIM_WIND_SPD / SIM_WIND_DIR / SIM_WIND_TURB with the height profile SIM_WIND_T (0: speed x
  sqrt(h / SIM_WIND_T_ALT) below SIM_WIND_T_ALT, 1: none, 2: + (h - SIM_WIND_T_ALT) x
  SIM_WIND_T_COEF; never negative; the same ``_simulator_servos``) drive the plant's ``wind``
  effect (effects/wind.py; the turbulence is its Gauss-Markov process with SIM_WIND_TURB as standard
  deviation, no gusts), one of its own added when the wind first blows (a vehicle file's wind
  stays and adds to it). Wind pushes only through a drag effect: a vehicle without one gets
  ``rotor_drag`` at its library default (sysid.md) then.
- SIM_SHOVE_X/Y/Z (m/s/s) and SIM_TWIST_X/Y/Z (rad/s/s), body frame, for SIM_SHOVE_TIME /
  SIM_TWIST_TIME ms from the tick they are seen, then that TIME is set back to 0
  (SIM_Aircraft.cpp add_shove_forces / add_twist_forces). They act as a force m a and a moment
  I alpha on the rigid body, so the IMU feels the shove as ArduPilot's does.
- SIM_BATT_VOLTAGE (full pack, V) and SIM_BATT_CAP_AH (0 = the vehicle file's) re-size the
  simulated pack at its present state of charge; at its default (12.6 V, 0 Ah) the vehicle
  file's pack stands (the thesis pack is 3 x 4.2 V, 2.6 Ah).
SIM_GPS_DISABLE and the sensor noises are read by the sensors (sensors.py) the same way.
"""

from __future__ import annotations

import math
import random

from mavlink_defs.params import group
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import Effect

RC_NO_PULSES = [0] * 16
RC_NEUTRAL = [1500] * 16
DRAG_EFFECTS = ("rotor_drag", "parasitic_drag")
PARAM_GROUP = group("SIM_RC_FAIL", "SIM_ENGINE_", "SIM_WIND_", "SIM_BATT_", "SIM_SHOVE_", "SIM_TWIST_")
WIND_PROFILE_SQRT, WIND_PROFILE_NONE, WIND_PROFILE_LINEAR = 0, 1, 2


def wind_at_height(speed_m_s: float, height_m: float, profile: int, ref_alt_m: float, coef: float) -> float:
    """SIM_WIND_SPD at a height above home under the SIM_WIND_T profile (never negative)."""
    if profile == WIND_PROFILE_SQRT:
        if height_m < ref_alt_m:
            speed_m_s *= math.sqrt(max(height_m / ref_alt_m, 0.0))
    elif profile == WIND_PROFILE_LINEAR:
        speed_m_s += (height_m - ref_alt_m) * coef
    return max(speed_m_s, 0.0)


class Push(Effect):
    """The SIM_SHOVE / SIM_TWIST disturbance: a body-frame force and moment while it lasts
    (a test input, not a physical effect of the vehicle: not in the effect REGISTRY)."""

    name = "sim_push"
    doc = "F = m (SIM_SHOVE_X/Y/Z), M = I (SIM_TWIST_X/Y/Z) while their TIME runs"

    def reset(self):
        self.accel = (0.0, 0.0, 0.0)
        self.alpha = (0.0, 0.0, 0.0)

    def wrench(self, s):
        m = s.mass_kg
        (ax, ay, az), (px, py, pz) = self.accel, self.alpha
        return (m * ax, m * ay, m * az, s.ixx * px, s.iyy * py, s.izz * pz)


class SimFaults:
    """Owned by the Simulation: what the FC reads of the radio, what the ESCs get, the wind."""

    def __init__(self, params, plant, seed: int):
        self.params = params
        self.plant = plant
        self._rng = random.Random(seed)
        self.wind_effect = None         # the wind effect SIM_WIND_* drive, once they blew
        battery = plant.battery
        self._pack_file = (battery.cells * battery.cell_full_v, battery.capacity_as / 3.6)
        self._pack = self._pack_file
        self.push = None                # the SIM_SHOVE / SIM_TWIST wrench, once one was set
        self._push_end_us = {"SIM_SHOVE": None, "SIM_TWIST": None}
        self.refresh()
        params.subscribe_group(PARAM_GROUP, self.refresh)

    def refresh(self) -> None:
        p = self.params
        self.rc_fail = int(p.get("SIM_RC_FAIL"))
        mul, index = float(p.get("SIM_ENGINE_MUL")), int(p.get("SIM_ENGINE_FAIL"))
        self.engine = (index, mul) if mul != 1.0 and 0 <= index < 4 else None
        self._wind = (float(p.get("SIM_WIND_SPD")), float(p.get("SIM_WIND_DIR")), float(p.get("SIM_WIND_TURB")),
                      int(p.get("SIM_WIND_T")), float(p.get("SIM_WIND_T_ALT")), float(p.get("SIM_WIND_T_COEF")))
        if self.wind_effect is None and (self._wind[0] > 0.0 or self._wind[2] > 0.0):
            self._add_wind()
        self._set_pack(float(p.get("SIM_BATT_VOLTAGE")), float(p.get("SIM_BATT_CAP_AH")))
        self._push_time_ms = {k: int(p.get(k + "_TIME")) for k in self._push_end_us}
        self._push_vec = {k: tuple(float(p.get(f"{k}_{ax}")) for ax in "XYZ") for k in self._push_end_us}
        if self.push is None and any(self._push_time_ms.values()):
            self.push = Push()
            self.plant.add_effect(self.push)
        # nothing to do between the FC and the physics (the tick's usual case)
        self.quiet = not self.rc_fail and self.engine is None and self.wind_effect is None and self.push is None

    def _set_pack(self, full_v: float, capacity_ah: float) -> None:
        spec = self.params.spec("SIM_BATT_VOLTAGE")
        pack = (self._pack_file[0] if full_v == spec.default or full_v <= 0.0 else full_v,
                self._pack_file[1] if capacity_ah <= 0.0 else capacity_ah * 1000.0)
        if pack != self._pack:
            self._pack = pack
            self.plant.battery.set_pack(*pack)

    def _add_wind(self) -> None:
        plant = self.plant
        if not any(plant.effect(name) for name in DRAG_EFFECTS):
            plant.add_effect(REGISTRY["rotor_drag"]())
        self.wind_effect = REGISTRY["wind"](rng=self._rng, speed_m_s=0.0, turb_m_s=0.0, gust_m_s=0.0)
        plant.add_effect(self.wind_effect)

    # --- per tick --------------------------------------------------------------------------
    def rc_seen_by_fc(self, radio: list) -> list:
        return RC_NO_PULSES if self.rc_fail == 1 else RC_NEUTRAL if self.rc_fail == 2 else radio

    def esc_pwm(self, pwm: list) -> list:
        index, mul = self.engine
        out = list(pwm)
        out[index] = (out[index] - 1000.0) * mul + 1000.0
        return out

    def update_push(self, time_us: int) -> None:
        """Start, hold or end the shove and the twist (their TIME counts from when first seen)."""
        on = {}
        for key, end in self._push_end_us.items():
            t_ms = self._push_time_ms[key]
            if t_ms <= 0:
                self._push_end_us[key] = None
            elif end is None:
                self._push_end_us[key] = time_us + t_ms * 1000
            elif time_us >= end:
                self._push_end_us[key] = None
                self.params.set(key + "_TIME", 0, source="sim")   # as SITL: the shove is over
                t_ms = 0
            on[key] = self._push_vec[key] if t_ms > 0 else (0.0, 0.0, 0.0)
        self.push.accel, self.push.alpha = on["SIM_SHOVE"], on["SIM_TWIST"]

    def update_wind(self) -> None:
        """The wind at the vehicle's height, set on the plant's wind effect before the physics."""
        wind = self.wind_effect
        speed, direction, turb, profile, ref_alt, coef = self._wind
        wind.speed_m_s = wind_at_height(speed, -self.plant.snap.pd, profile, ref_alt, coef)
        wind.direction_deg = direction
        wind.turb_m_s = turb
