"""The plant: ESC/motors -> rotor forces (base model plus effects) -> rigid body -> ground.

One ``step(dt)`` is one physics substep (1/SIM_RATE_HZ). The ordered pipeline per step:
  1. ESC: PWM -> commanded rotor speed
  2. effect omega hooks (motor lag, motor failure)
  3. base rotor model: T = k_T omega^2, Q = k_Q omega^2
  4. effect rotor hooks (thrust/torque scales, mismatch, ground effect, battery sag)
  5. effect wind hooks -> air-relative body velocity
  6. base wrench (thrust along -z body, arm moments, drag torques) + effect wrenches
  7. rigid-body RK4, ground contact
  8. battery draw (settled once per control tick by ``advance``)

``advance`` runs all substeps of a tick in one compiled call (plant_jit) when numba is
available and every effect has compiled forms (effects/base.py); the same floats as ``step``.
"""

from __future__ import annotations

from quad_sitl import jit
from quad_sitl.sim import gear, plant_jit
from quad_sitl.sim.battery import Battery
from quad_sitl.sim.motors import Esc, rotor_thrust_torque, rotor_wrench
from quad_sitl.sim.rigid_body import RigidBody, body_rotation_uvw, euler_from_quat, quat_from_euler
from quad_sitl.sim.snapshot import LiveSnapshot


class Plant:
    def __init__(self, vehicle, effects=(), compiled: bool | None = None):
        """``compiled``: run ``advance`` in one kernel call (plant_jit) when numba is there
        and every effect has compiled forms (None = whenever possible, False = never)."""
        v = vehicle
        self.vehicle = v
        self.esc = Esc(v.pwm_min_us, v.pwm_max_us, v.cmd_min, v.thrust_expo, v.omega_max_rad_s)
        self.body = RigidBody(v.mass_kg, v.ixx_kgm2, v.iyy_kgm2, v.izz_kgm2, v.gravity_m_s2)
        # the truth the plant publishes (plant_jit's out layout): its snapshot and the IMU
        # kernel read it there, not from per-tick copies. With numba it heads one buffer with
        # the kernel's k and the battery's state (``buffer``, what the per-tick kernels take).
        self.truth = out = plant_jit.new_out()
        self.buffer = out.base if jit.available() else None
        self.battery = Battery(v.cells, v.capacity_mah, v.cell_full_v, v.cell_empty_v,
                               v.internal_resistance_ohm, v.initial_soc, state=plant_jit.pack_after(out))
        self.efficiency = v.efficiency
        s = self.snap = LiveSnapshot(out, self.battery.state)
        s.set_vehicle(v)
        self._geo = s.rotor_x_m + s.rotor_y_m + s.spin_dir      # rotor_wrench's layout
        self.effects = list(effects)
        self._index_hooks()
        self.time_us = 0
        self.specific_force = (0.0, 0.0, -v.gravity_m_s2)
        self.gear_settle_s = v.gear_settle_s
        self._gear_dv = [0.0, 0.0, 0.0]   # velocity the gear still has to take out (gear.py)
        self._in_advance = False
        self._compiled = False
        if compiled is not False:
            self._setup_compiled()
        self._sync_snapshot()

    def _setup_compiled(self) -> None:
        lags = [e for e in self.effects if e.lag_alpha is not None]
        gains = [e for e in self.effects if e.rotor_gain is not None]
        drags = [e for e in self.effects if e.drag_coeffs is not None]
        if (not jit.available() or not all(e.compiled() for e in self.effects)
                or len(lags) > 1 or len(gains) > plant_jit.MAX_GAINS or len(drags) > plant_jit.MAX_DRAG):
            return
        self._compiled = True
        self._lag_effect = lags[0] if lags else None
        self._lag_in_kernel = False      # True: the lag state lives in k, not in the effect
        self._alpha = None
        self._gain_effects = tuple(enumerate(gains))
        self._cmd_stale = False
        self._k = k = plant_jit.k_after(self.truth)
        s = self.snap
        k[plant_jit.KT], k[plant_jit.KQ] = s.thrust_coeff, s.torque_coeff
        k[plant_jit.GEO:plant_jit.GEO + 12] = self._geo
        b = self.body
        k[plant_jit.MASS], k[plant_jit.GRAV] = b.mass_kg, b.gravity
        k[plant_jit.IXX], k[plant_jit.IYY], k[plant_jit.IZZ] = b.ixx, b.iyy, b.izz
        k[plant_jit.LAG_ON] = 1.0 if lags else 0.0
        k[plant_jit.N_GAINS] = len(gains)
        k[plant_jit.N_DRAG] = len(drags)
        self._drag_effects = tuple(enumerate(drags))
        self._drag_last = [None] * len(drags)     # the coefficients last written to k
        esc = self.esc
        k[plant_jit.ESC:plant_jit.ESC + 6] = (esc.pwm_min_us, esc.inv_range, esc.cmd_min, esc.inv_live,
                                              esc.expo, esc.omega_max)
        k[plant_jit.GEAR_TC] = self.gear_settle_s
        k[plant_jit.EFFICIENCY] = self.efficiency
        # the body integrates in place in k[0:13], also when step() runs the Python hooks
        b.integrate_in(k[plant_jit.BODY:plant_jit.BODY + 13])

    # --- set-up -------------------------------------------------------------------
    def set_state(self, pn=0.0, pe=0.0, pd=0.0, vn=0.0, ve=0.0, vd=0.0,
                  roll=0.0, pitch=0.0, yaw=0.0, p=0.0, q=0.0, r=0.0):
        q0, q1, q2, q3 = quat_from_euler(roll, pitch, yaw)
        self.body.state = [pn, pe, pd, vn, ve, vd, q0, q1, q2, q3, p, q, r]
        self.snap.on_ground = pd >= 0.0
        self._gear_store([0.0, 0.0, 0.0])
        self._sync_snapshot()

    def place(self, roll=0.0, pitch=0.0, yaw=0.0) -> None:
        """The vehicle held at rest in this attitude (turned by hand for a sensor calibration):
        the state at rest there and the specific force the IMU feels at rest, R^T (0, 0, -g).
        Call it after every advance (a tick hook): physics alone would let it fall or level it."""
        self.set_state(roll=roll, pitch=pitch, yaw=yaw)
        s, g = self.snap, self.vehicle.gravity_m_s2
        self.specific_force = (-g * s.r31, -g * s.r32, -g * s.r33)

    def set_pwm(self, pwm_us):
        """Latch the motor PWM (whole microseconds, as ArduPilot's outputs); the ESC map is
        evaluated here, once per control tick."""
        s = self.snap
        p0, p1, p2, p3 = pwm_us              # (no list comprehension: 400 Hz)
        s.pwm_us = (float(round(p0)), float(round(p1)), float(round(p2)), float(round(p3)))
        if self._compiled:
            self._cmd_stale = True       # advance's kernel evaluates the ESC map
            return
        esc = self.esc
        s.omega_cmd_rad_s = [esc.omega_cmd(p) for p in s.pwm_us]

    def _index_hooks(self) -> None:
        self._by_hook = {h: [e for e in self.effects if h in e.hooks()] for h in
                         ("omega", "rotor", "wind", "wrench", "imu")}

    def add_effect(self, effect) -> None:
        """Add an effect to a running plant (a SIM_ parameter switched one on). A plant that
        ran compiled goes on in the Python steps, which give the same floats, once the new
        effect has no compiled form."""
        if self._compiled and not effect.compiled():
            if self._lag_in_kernel:
                self._lag_to_effect()
            if self._cmd_stale:
                esc = self.esc
                self.snap.omega_cmd_rad_s = [esc.omega_cmd(p) for p in self.snap.pwm_us]
                self._cmd_stale = False
            self._gear_dv = self._gear_state()
            self._compiled = False      # the body keeps integrating in place in the kernel's array
        self.effects.append(effect)
        self._index_hooks()

    def effect(self, name: str):
        """The plant's effect of that name, or None."""
        return next((e for e in self.effects if e.name == name), None)

    def imu_effects(self):
        return self._by_hook["imu"]

    # --- one physics step -----------------------------------------------------------
    def step(self, dt_s: float) -> None:
        s = self.snap
        if self._compiled:
            if self._cmd_stale:
                esc = self.esc
                s.omega_cmd_rad_s = [esc.omega_cmd(p) for p in s.pwm_us]
                self._cmd_stale = False
            if self._lag_in_kernel:
                self._lag_to_effect()
        s.dt_s = dt_s
        hooks = self._by_hook
        omega = list(s.omega_cmd_rad_s)
        for e in hooks["omega"]:
            e.omega(s, omega, dt_s)
        s.omega_rad_s = omega
        w0, w1, w2, w3 = omega
        kt, kq = s.thrust_coeff, s.torque_coeff
        (t0, q0), (t1, q1), (t2, q2), (t3, q3) = (rotor_thrust_torque(kt, kq, w0), rotor_thrust_torque(kt, kq, w1),
                                                  rotor_thrust_torque(kt, kq, w2), rotor_thrust_torque(kt, kq, w3))
        thrust, torque = [t0, t1, t2, t3], [q0, q1, q2, q3]
        for e in hooks["rotor"]:
            e.rotor(s, thrust, torque)
        s.thrust_n, s.torque_nm = thrust, torque

        wind_fx = hooks["wind"]
        if wind_fx:
            wn = we = wd = 0.0
            for e in wind_fx:
                a, b, c = e.wind(s)
                wn += a
                we += b
                wd += c
            s.wn, s.we, s.wd = wn, we, wd
            rn, re, rd = s.vn - wn, s.ve - we, s.vd - wd
            s.ua = s.r11 * rn + s.r21 * re + s.r31 * rd
            s.va = s.r12 * rn + s.r22 * re + s.r32 * rd
            s.wa = s.r13 * rn + s.r23 * re + s.r33 * rd
        else:
            s.ua, s.va, s.wa = s.u, s.v, s.w

        fz, mx, my, mz = rotor_wrench(*thrust, *torque, self._geo, 0)
        fx = fy = 0.0
        for e in hooks["wrench"]:
            a, b, c, d, f, g = e.wrench(s)
            fx += a
            fy += b
            fz += c
            mx += d
            my += f
            mz += g
        self.wrench = (fx, fy, fz, mx, my, mz)

        st = self.body.step(dt_s, fx, fy, fz, mx, my, mz)
        m = s.mass_kg
        o = self.truth
        o[plant_jit.O_SF], o[plant_jit.O_SF + 1], o[plant_jit.O_SF + 2] = fx / m, fy / m, fz / m
        if st[2] >= 0.0:
            self._ground_contact(st)
        else:
            s.on_ground = False
        dv = self._gear_state()
        if dv[0] != 0.0 or dv[1] != 0.0 or dv[2] != 0.0:
            self._gear_feel(dv, dt_s)

        self._shaft_energy_j += (torque[0] * w0 + torque[1] * w1 + torque[2] * w2 + torque[3] * w3) * dt_s
        self._battery_dt_s += dt_s
        s.t_s += dt_s
        self._sync_snapshot()
        if not self._in_advance:
            self.update_battery()

    def advance(self, dt_s: float, steps: int) -> None:
        """``steps`` physics steps, then one battery update with their mean shaft power.

        The draw is settled once per control tick: the PWM (and so the current) only
        changes at the control rate, and the pack's state moves ~1e-6 per step.
        """
        if self._compiled and steps > 0:
            p0, p1, p2, p3 = self.snap.pwm_us
            self._advance_compiled(dt_s, steps, p0, p1, p2, p3)      # the kernel settles the battery too
            return
        self._in_advance = True
        try:
            for _ in range(steps):
                self.step(dt_s)
        finally:
            self._in_advance = False
        self.update_battery()

    def control_tick(self, pwm_us, dt_s: float, steps: int, time_us: int) -> None:
        """One control tick of the plant: latch the PWM (set_pwm), ``steps`` physics steps
        (advance), and the clock re-anchored at the tick's end ``time_us`` (no float drift
        over long runs). Compiled, it is one kernel call."""
        if self._compiled and steps > 0:
            p0, p1, p2, p3 = pwm_us
            self._advance_compiled(dt_s, steps, p0, p1, p2, p3)
        else:
            self.set_pwm(pwm_us)
            self.advance(dt_s, steps)
        self.time_us = time_us
        self.truth[plant_jit.O_T] = time_us * 1e-6

    def _advance_compiled(self, dt_s: float, steps: int, p0, p1, p2, p3) -> None:
        self._effects_to_kernel(dt_s)
        plant_jit.advance_buffer(self.buffer, dt_s, steps, p0, p1, p2, p3)
        self.body.integrated()
        self._cmd_stale = False
        self.snap.dt_s = dt_s

    def _effects_to_kernel(self, dt_s: float) -> None:
        """The effects' compiled forms for this tick into the kernel's constants (each written
        only when it changed)."""
        k = self._k
        lag = self._lag_effect
        if lag is not None:
            if not self._lag_in_kernel:
                self._lag_to_kernel()
            a = lag.lag_alpha(dt_s)
            if a != self._alpha:
                self._alpha = k[plant_jit.ALPHA] = a
        if self._gain_effects:
            s = self.snap
            for j, e in self._gain_effects:
                k[plant_jit.GAINS + 2 * j], k[plant_jit.GAINS + 2 * j + 1] = e.rotor_gain(s)
        last = self._drag_last
        for j, e in self._drag_effects:
            c = e.drag_coeffs()
            if c != last[j]:
                last[j] = c
                d = plant_jit.DRAG + 3 * j
                k[d], k[d + 1], k[d + 2] = c

    def _lag_to_kernel(self) -> None:
        k, state = self._k, self._lag_effect.state_rad_s
        k[plant_jit.LAG_STARTED] = 0.0 if state is None else 1.0
        if state is not None:
            k[plant_jit.LAG:plant_jit.LAG + 4] = state
        self._lag_in_kernel = True

    def _lag_to_effect(self) -> None:
        k = self._k
        started = k[plant_jit.LAG_STARTED] != 0.0
        self._lag_effect.state_rad_s = k[plant_jit.LAG:plant_jit.LAG + 4].tolist() if started else None
        self._lag_in_kernel = False

    def update_battery(self) -> None:
        dt = self._battery_dt_s
        if dt <= 0.0:
            return
        self.battery.update(self._shaft_energy_j / dt, self.efficiency, dt)
        self._shaft_energy_j = 0.0
        self._battery_dt_s = 0.0

    def _ground_contact(self, st):
        """Rest on flat ground at pd = 0: no sinking, no sliding, level on the gear."""
        s = self.snap
        g = s.gravity
        fx, fy, fz = self.wrench[0], self.wrench[1], self.wrench[2]
        if gear.ground_holds(st[5], s.r31, s.r32, s.r33, fx, fy, fz, s.mass_kg, g):
            _, _, yaw = euler_from_quat(st[6], st[7], st[8], st[9])
            if not s.on_ground:
                self.touchdown_speed_m_s = st[5]
                d0, d1, d2 = gear.touchdown_dv(st[3], st[4], st[5], yaw)
                dv = self._gear_state()
                self._gear_store([dv[0] + d0, dv[1] + d1, dv[2] + d2])
            q0, q1, q2, q3 = quat_from_euler(0.0, 0.0, yaw)
            st[2] = 0.0
            st[3] = st[4] = st[5] = 0.0
            st[6], st[7], st[8], st[9] = q0, q1, q2, q3
            st[10] = st[11] = st[12] = 0.0
            self.body.state = st
            s.on_ground = True
            self.specific_force = (0.0, 0.0, -g)
        else:
            s.on_ground = False

    # --- landing gear (gear.py): the touchdown pulse the IMU feels ------------------------
    def _gear_state(self) -> list:
        return self._k[plant_jit.GEAR:plant_jit.GEAR + 3].tolist() if self._compiled else self._gear_dv

    def _gear_store(self, dv: list) -> None:
        if self._compiled:
            self._k[plant_jit.GEAR:plant_jit.GEAR + 3] = dv
        else:
            self._gear_dv = dv

    def _gear_feel(self, dv: list, dt_s: float) -> None:
        a = gear.pulse_alpha(dt_s, self.gear_settle_s)
        sx, sy, sz = self.specific_force
        ax, ay, az, dx, dy, dz = gear.drain(dv[0], dv[1], dv[2], a, dt_s)
        self.specific_force = (sx + ax, sy + ay, sz + az)
        self._gear_store([dx, dy, dz])

    def _sync_snapshot(self):
        s = self.snap
        pn, pe, pd, vn, ve, vd, q0, q1, q2, q3, p, q, r = self.body.state
        s.pn, s.pe, s.pd, s.vn, s.ve, s.vd = pn, pe, pd, vn, ve, vd
        at = plant_jit.O_BODY + 6      # the attitude quaternion in the published truth, as the kernel's
        self.truth[at:at + 4] = (q0, q1, q2, q3)
        s.p, s.q, s.r = p, q, r
        (s.r11, s.r12, s.r13, s.r21, s.r22, s.r23, s.r31, s.r32, s.r33,
         s.u, s.v, s.w) = body_rotation_uvw(q0, q1, q2, q3, vn, ve, vd)

    # --- what the kernel carries in ``out`` (read and written through these names) --------
    @property
    def specific_force(self) -> tuple:
        """Specific force (m/s^2, body FRD) as an ideal accelerometer at the CG would read."""
        o, i = self.truth, plant_jit.O_SF
        return (float(o[i]), float(o[i + 1]), float(o[i + 2]))

    @specific_force.setter
    def specific_force(self, sf) -> None:
        i = plant_jit.O_SF
        self.truth[i:i + 3] = sf

    @property
    def wrench(self) -> tuple:
        """The body-frame force (N) and moment (N.m) of the last substep."""
        o, i = self.truth, plant_jit.O_WRENCH
        return tuple(float(o[j]) for j in range(i, i + 6))

    @wrench.setter
    def wrench(self, w) -> None:
        i = plant_jit.O_WRENCH
        self.truth[i:i + 6] = w

    touchdown_speed_m_s = property(lambda self: float(self.truth[plant_jit.O_TOUCHDOWN]),
                                   lambda self, v: self.truth.__setitem__(plant_jit.O_TOUCHDOWN, v),
                                   doc="the sink rate (m/s) of the last touchdown")
    _shaft_energy_j = property(lambda self: float(self.truth[plant_jit.O_ENERGY]),
                               lambda self, v: self.truth.__setitem__(plant_jit.O_ENERGY, v))
    _battery_dt_s = property(lambda self: float(self.truth[plant_jit.O_BATT_DT]),
                             lambda self, v: self.truth.__setitem__(plant_jit.O_BATT_DT, v))

    # --- truth accessors for sensors, logger and link -----------------------------------
    def euler(self):
        st = self.body.state
        return euler_from_quat(st[6], st[7], st[8], st[9])

    @property
    def quaternion(self):
        return tuple(self.body.state[6:10])

    @property
    def gyro(self):
        st = self.body.state
        return st[10], st[11], st[12]

    def hover_thrust_fraction(self) -> float:
        """Weight / (4 * max rotor thrust): the thrust demand needed to hover (no effects)."""
        s = self.snap
        t_max = s.thrust_coeff * self.esc.omega_max ** 2
        return s.mass_kg * s.gravity / (4.0 * t_max)
