"""All physics substeps of one control tick in one compiled call (Plant.advance).

The same pipeline as Plant.set_pwm + Plant.step for a plant whose effects all have compiled
forms (see effects/base.py): the ESC map, motor lag, rotor gains (battery sag, thrust/torque
scale), base rotor model and wrench, the drag effects' wrench (drag_force), RK4, ground contact with the gear's touchdown pulse and
the snapshot's derived values. Every formula is the plain function Plant.step calls, compiled
here: the effects' (lag_step, rotor_gain), sim.motors' (ESC map, rotor model and wrench),
rigid_body's (RK4, rotation, attitude conversions) and gear's, so nothing is written twice.
Plant.step (Python hooks) is the general path; tests/test_plant_jit.py checks the two agree
bit for bit.

``k`` is the plant kernel's constants and inner state (layout below); ``out`` is the truth the
plant publishes (its LiveSnapshot reads it on demand) and the state the kernel carries from tick
to tick (ground contact, touchdown speed, shaft energy and battery time not yet settled, t_s).
"""

from __future__ import annotations

import numpy as np

from quad_sitl import jit
from quad_sitl.sim import battery as _battery, gear as _gear, motors as _motors, rigid_body as _rb
from quad_sitl.sim.effects.base import drag_force as _drag_force_py
from quad_sitl.sim.effects.motor_lag import lag_step as _lag_step_py

MAX_GAINS = 4
MAX_DRAG = 2

# --- layout of k -------------------------------------------------------------------------
BODY = 0                     # 13 body states (RigidBody's array is a view of k[0:13])
KT, KQ = 13, 14              # rotor thrust and torque coefficients
GEO = 15                     # rotor x, y (m) and spin direction, 4 each (motors.rotor_wrench)
MASS, GRAV, IXX, IYY, IZZ = 27, 28, 29, 30, 31
LAG_ON, LAG_STARTED, ALPHA, LAG = 32, 33, 34, 35    # LAG: 4 filtered rotor speeds
N_GAINS, GAINS = 39, 40      # GAINS: (k_thrust, k_torque) per rotor-gain effect, in order
ESC = GAINS + 2 * MAX_GAINS  # pwm_min_us, inv_range, cmd_min, inv_live, expo, omega_max
GEAR, GEAR_TC = ESC + 6, ESC + 9  # gear reservoir (3, m/s, body) and gear_settle_s (gear.py)
N_DRAG, DRAG = GEAR_TC + 1, GEAR_TC + 2  # DRAG: (c_lin, c_xy, c_z) per drag effect, in order
EFFICIENCY = DRAG + 3 * MAX_DRAG  # shaft to electrical power (the battery draw)
K_SIZE = EFFICIENCY + 1

# --- layout of out -----------------------------------------------------------------------
O_BODY, O_ROT, O_UVW, O_AIR = 0, 13, 22, 25        # state, r11..r33, u v w, ua va wa
O_OMEGA, O_THRUST, O_TORQUE = 28, 32, 36
O_SF, O_WRENCH = 40, 43                            # specific force, body wrench
O_ON_GROUND, O_TOUCHDOWN, O_ENERGY, O_BATT_DT, O_T = 49, 50, 51, 52, 53
O_CMD = 54                                         # ESC rotor-speed commands
O_PWM = 58                                         # the latched motor PWM (whole us)
OUT_SIZE = 62

PACK_AT = OUT_SIZE + K_SIZE                        # the plant's buffer: out, k, the battery's state
BUFFER_SIZE = PACK_AT + _battery.STATE_SIZE

_lag_step = jit.kernel(_lag_step_py)
_drag_force = jit.kernel(_drag_force_py)
_esc_omega_cmd = jit.kernel(_motors.esc_omega_cmd)
_rotor_thrust_torque = jit.kernel(_motors.rotor_thrust_torque)
_rotor_wrench = jit.kernel(_motors.rotor_wrench)
_body_rotation_uvw = jit.kernel(_rb.body_rotation_uvw)
_euler_from_quat = jit.kernel(_rb.euler_from_quat)
_quat_from_euler = jit.kernel(_rb.quat_from_euler)
_touchdown_dv = jit.kernel(_gear.touchdown_dv)
_pulse_alpha = jit.kernel(_gear.pulse_alpha)
_drain = jit.kernel(_gear.drain)
_ground_holds = jit.kernel(_gear.ground_holds)


def new_k():
    k = np.zeros(K_SIZE)
    k[BODY + 6] = 1.0
    return k


def new_out():
    """The plant's published truth: a float64 array for the kernel, a list of Python floats
    without numba (the Python substeps write it; no numpy scalar reaches the FC). The array is
    the head of one buffer (``out.base``) that goes on with room for the kernel's k (``k_after``)
    and the battery's state (``pack_after``): the compiled plant passes the kernel that one
    buffer (``advance_buffer``), and the sensors read it, one array to unbox a call."""
    if not jit.available():
        return jit.new_state(OUT_SIZE)
    buf = np.zeros(BUFFER_SIZE)
    return buf[:OUT_SIZE]


def k_after(out):
    """The k that follows ``out`` (from new_out) in its buffer, initialised as new_k's."""
    k = out.base[OUT_SIZE:PACK_AT]
    k[:] = new_k()
    return k


def pack_after(out):
    """The battery state's place in ``out``'s buffer (battery.Battery's ``state``), or None
    without numba (the battery keeps its own list)."""
    return out.base[PACK_AT:] if jit.available() else None


def _rotation_to(k, out):
    """r11..r33 and body velocity u, v, w of the current state into out (as _sync_snapshot)."""
    r = _body_rotation_uvw(k[6], k[7], k[8], k[9], k[3], k[4], k[5])
    for i in range(9):
        out[O_ROT + i] = r[i]
    out[O_UVW], out[O_UVW + 1], out[O_UVW + 2] = r[9], r[10], r[11]


_rotation_to = jit.kernel(_rotation_to)


def _advance(k, out, pack, dt, steps, pwm0, pwm1, pwm2, pwm3):
    """Latch the PWM (rounded to whole us, into out[O_PWM]), ``steps`` (> 0) substeps of dt with it
    held, then the battery ``pack`` draws their mean shaft power (battery.pack_update); see
    Plant.set_pwm, Plant.step and Plant.update_battery. The rotor speeds, thrusts and torques
    of each substep are worked in ``out`` itself: nothing is allocated per call."""
    pwm0, pwm1, pwm2, pwm3 = float(round(pwm0)), float(round(pwm1)), float(round(pwm2)), float(round(pwm3))
    out[O_PWM], out[O_PWM + 1], out[O_PWM + 2], out[O_PWM + 3] = pwm0, pwm1, pwm2, pwm3
    on_ground, touchdown, t_s = out[O_ON_GROUND], out[O_TOUCHDOWN], out[O_T]
    energy, batt_dt = out[O_ENERGY], out[O_BATT_DT]
    kt, kq = k[KT], k[KQ]
    m, g = k[MASS], k[GRAV]
    e = ESC
    cmd = (_esc_omega_cmd(pwm0, k[e], k[e + 1], k[e + 2], k[e + 3], k[e + 4], k[e + 5]),
           _esc_omega_cmd(pwm1, k[e], k[e + 1], k[e + 2], k[e + 3], k[e + 4], k[e + 5]),
           _esc_omega_cmd(pwm2, k[e], k[e + 1], k[e + 2], k[e + 3], k[e + 4], k[e + 5]),
           _esc_omega_cmd(pwm3, k[e], k[e + 1], k[e + 2], k[e + 3], k[e + 4], k[e + 5]))
    n_gains = int(k[N_GAINS])
    n_drag = int(k[N_DRAG])
    w, thrust, torque = O_OMEGA, O_THRUST, O_TORQUE       # where each rotor's values live in out
    fx = fy = fz = mx = my = mz = sfx = sfy = sfz = 0.0
    _rotation_to(k, out)
    for _ in range(steps):
        # 1-2. rotor speed: ESC command, then the lag (its first step starts at the command)
        if k[LAG_ON] != 0.0 and k[LAG_STARTED] != 0.0:
            a = k[ALPHA]
            for i in range(4):
                wi = _lag_step(k[LAG + i], cmd[i], a)
                k[LAG + i] = wi
                out[w + i] = wi
        else:
            for i in range(4):
                out[w + i] = cmd[i]
                k[LAG + i] = cmd[i]
            if k[LAG_ON] != 0.0:
                k[LAG_STARTED] = 1.0
        # 3-4. base rotor model, then the rotor gains in effect order
        for i in range(4):
            out[thrust + i], out[torque + i] = _rotor_thrust_torque(kt, kq, out[w + i])
        for j in range(n_gains):
            gt, gq = k[GAINS + 2 * j], k[GAINS + 2 * j + 1]
            for i in range(4):
                out[thrust + i] = out[thrust + i] * gt
                out[torque + i] = out[torque + i] * gq
        # 5. no wind: air-relative velocity is the ground velocity before the step
        out[O_AIR], out[O_AIR + 1], out[O_AIR + 2] = out[O_UVW], out[O_UVW + 1], out[O_UVW + 2]
        # 6. base wrench
        fz, mx, my, mz = _rotor_wrench(out[thrust], out[thrust + 1], out[thrust + 2], out[thrust + 3],
                                       out[torque], out[torque + 1], out[torque + 2], out[torque + 3], k, GEO)
        fx = fy = 0.0
        w_sum = out[w] + out[w + 1] + out[w + 2] + out[w + 3]
        for j in range(n_drag):          # the drag effects' wrenches, in effect order
            d = DRAG + 3 * j
            a, b, c = _drag_force(k[d], k[d + 1], k[d + 2], w_sum, out[O_AIR], out[O_AIR + 1], out[O_AIR + 2])
            fx += a
            fy += b
            fz += c
            mx += 0.0
            my += 0.0
            mz += 0.0
        # 7. rigid body, ground contact (with the attitude before the step, as Plant.step)
        _rb.rk4_step(k, dt, fx, fy, fz, mx, my, mz, 1.0 / m, g, k[IXX], k[IYY], k[IZZ])
        sfx, sfy, sfz = fx / m, fy / m, fz / m
        if k[2] >= 0.0:
            if _ground_holds(k[5], out[O_ROT + 6], out[O_ROT + 7], out[O_ROT + 8], fx, fy, fz, m, g):
                yaw = _euler_from_quat(k[6], k[7], k[8], k[9])[2]
                if on_ground == 0.0:
                    touchdown = k[5]
                    d0, d1, d2 = _touchdown_dv(k[3], k[4], k[5], yaw)
                    k[GEAR], k[GEAR + 1], k[GEAR + 2] = k[GEAR] + d0, k[GEAR + 1] + d1, k[GEAR + 2] + d2
                q0, q1, q2, q3 = _quat_from_euler(0.0, 0.0, yaw)
                k[2] = 0.0
                k[3] = k[4] = k[5] = 0.0
                k[6], k[7], k[8], k[9] = q0, q1, q2, q3
                k[10] = k[11] = k[12] = 0.0
                on_ground = 1.0
                sfx, sfy, sfz = 0.0, 0.0, -g
            else:
                on_ground = 0.0
        else:
            on_ground = 0.0
        if k[GEAR] != 0.0 or k[GEAR + 1] != 0.0 or k[GEAR + 2] != 0.0:
            a = _pulse_alpha(dt, k[GEAR_TC])
            ax, ay, az, dx, dy, dz = _drain(k[GEAR], k[GEAR + 1], k[GEAR + 2], a, dt)
            sfx, sfy, sfz = sfx + ax, sfy + ay, sfz + az
            k[GEAR], k[GEAR + 1], k[GEAR + 2] = dx, dy, dz
        energy += (out[torque] * out[w] + out[torque + 1] * out[w + 1] + out[torque + 2] * out[w + 2]
                   + out[torque + 3] * out[w + 3]) * dt
        batt_dt += dt
        t_s += dt
        _rotation_to(k, out)
    for i in range(13):
        out[O_BODY + i] = k[BODY + i]
    for i in range(4):
        out[O_CMD + i] = cmd[i]
    out[O_SF], out[O_SF + 1], out[O_SF + 2] = sfx, sfy, sfz
    out[O_WRENCH], out[O_WRENCH + 1], out[O_WRENCH + 2] = fx, fy, fz
    out[O_WRENCH + 3], out[O_WRENCH + 4], out[O_WRENCH + 5] = mx, my, mz
    out[O_ON_GROUND], out[O_TOUCHDOWN], out[O_T] = on_ground, touchdown, t_s
    _battery.pack_update(pack, energy / batt_dt, k[EFFICIENCY], batt_dt)
    out[O_ENERGY] = out[O_BATT_DT] = 0.0


advance = jit.kernel(_advance)


def _advance_buffer(buf, dt, steps, pwm0, pwm1, pwm2, pwm3):
    """advance on one buffer: out, k, then the battery's pack (new_out, k_after, pack_after)."""
    advance(buf[OUT_SIZE:PACK_AT], buf[:OUT_SIZE], buf[PACK_AT:], dt, steps, pwm0, pwm1, pwm2, pwm3)


advance_buffer = jit.kernel(_advance_buffer)


def _esc_omega_cmd_all(pwm_us, out, pwm_min_us, inv_range, cmd_min, inv_live, expo, omega_max):
    """The ESC map (sim.motors.esc_omega_cmd) of each PWM of a flat array, into ``out``: the
    model tools run a log's motor outputs through the plant's own formula."""
    for i in range(pwm_us.shape[0]):
        out[i] = _esc_omega_cmd(pwm_us[i], pwm_min_us, inv_range, cmd_min, inv_live, expo, omega_max)


esc_omega_cmd_all = jit.kernel(_esc_omega_cmd_all)
