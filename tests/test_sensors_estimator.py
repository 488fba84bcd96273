"""Sensor suite and estimator: numbers, with the real Plant and vehicle.

The plant is either stepped (constant PWM) or driven kinematically: a truth trajectory is
written into it every tick with ``set_state`` plus the specific force a thrust-only quad
would feel (R^T (a - g)), so the real SensorSuite produces the frames the estimator sees.
"""

from __future__ import annotations

import math

import pytest
from scipy import signal


from quad_sitl.fc import estimator as est_mod
from quad_sitl.fc.estimator import Estimator
from quad_sitl.geo import DEG_PER_M_LAT
from quad_sitl.params.store import ParamStore
from quad_sitl.sim import sensors as sens_mod
from quad_sitl.sim.effects.base import Effect
from quad_sitl.sim.plant import Plant
from quad_sitl.sim.rigid_body import euler_from_quat
from quad_sitl.sim.sensors import SensorSuite, isa_pressure_pa
from quad_sitl.vehicle.loader import load_vehicle

G = 9.80665
DT = 0.0025
VEH = load_vehicle()
HOME = (VEH.home_lat_deg, VEH.home_lon_deg, VEH.home_alt_m)


def Params(**values):
    """A ParamStore with these values set (table defaults for the rest)."""
    p = ParamStore()
    for name, value in values.items():
        p.set(name, value)
    return p


def quiet(**kw):
    """Known noise values, INS filters off unless asked."""
    return Params(**{"SIM_ACC1_RND": 0.05, "SIM_GYR1_RND": 0.1, "SIM_BARO_RND": 0.1, "SIM_GPS_NOISE": 0.0,
                     "SIM_MAG_RND": 1.0, "INS_GYRO_FILTER": 0, "INS_ACCEL_FILTER": 0, **kw})


def std(xs):
    m = sum(xs) / len(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


def mean(xs):
    return sum(xs) / len(xs)


# --- quaternion helpers -----------------------------------------------------------------
def qmul(a, b):
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


def qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


def qangle(a, b):
    """Angle (deg) of the rotation between two attitudes."""
    d = abs(sum(x * y for x, y in zip(a, b)))
    return math.degrees(2.0 * math.acos(min(1.0, d)))


def quat_from_matrix(R):
    (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = R
    q0 = 0.5 * math.sqrt(max(0.0, 1.0 + r11 + r22 + r33))
    q1 = math.copysign(0.5 * math.sqrt(max(0.0, 1.0 + r11 - r22 - r33)), r32 - r23)
    q2 = math.copysign(0.5 * math.sqrt(max(0.0, 1.0 - r11 + r22 - r33)), r13 - r31)
    q3 = math.copysign(0.5 * math.sqrt(max(0.0, 1.0 - r11 - r22 + r33)), r21 - r12)
    return (q0, q1, q2, q3)


def quad_attitude(a_ned, yaw):
    """Attitude of a thrust-only quad with kinematic acceleration a_ned and heading yaw."""
    f = (a_ned[0], a_ned[1], a_ned[2] - G)
    n = math.sqrt(sum(x * x for x in f))
    zb = (-f[0] / n, -f[1] / n, -f[2] / n)
    xc = (math.cos(yaw), math.sin(yaw), 0.0)
    yb = (zb[1] * xc[2] - zb[2] * xc[1], zb[2] * xc[0] - zb[0] * xc[2], zb[0] * xc[1] - zb[1] * xc[0])
    m = math.sqrt(sum(x * x for x in yb))
    yb = tuple(x / m for x in yb)
    xb = (yb[1] * zb[2] - yb[2] * zb[1], yb[2] * zb[0] - yb[0] * zb[2], yb[0] * zb[1] - yb[1] * zb[0])
    return quat_from_matrix(((xb[0], yb[0], zb[0]), (xb[1], yb[1], zb[1]), (xb[2], yb[2], zb[2])))


class Kinematic:
    """Truth pos(t) (NED m) and att(t, a_ned) (quaternion) written into a real Plant."""

    def __init__(self, pos, att, params, seed=1):
        self.pos, self.att = pos, att
        self.plant = Plant(VEH)
        self.suite = SensorSuite(VEH, params, seed)
        self.est = Estimator(params, *HOME)
        self.t_us = 0
        self.pd0 = pos(0.0)[2]  # the baro's ground reference is the start height

    def truth(self, t):
        h = 1e-3
        p0, pp, pm = self.pos(t), self.pos(t + h), self.pos(t - h)
        v = tuple((a - b) / (2 * h) for a, b in zip(pp, pm))
        a = tuple((x - 2 * y + z) / (h * h) for x, y, z in zip(pp, p0, pm))
        return p0, v, a

    def tick(self):
        t = self.t_us * 1e-6
        p, v, a = self.truth(t)
        q = self.att(t, a)
        q1 = self.att(t + DT, self.truth(t + DT)[2])
        dq = qmul(qconj(q), q1)
        if dq[0] < 0.0:
            dq = tuple(-x for x in dq)
        s = math.sqrt(dq[1] ** 2 + dq[2] ** 2 + dq[3] ** 2)
        k = 2.0 * math.atan2(s, dq[0]) / (DT * s) if s > 1e-12 else 2.0 / DT
        roll, pitch, yaw = euler_from_quat(*q)
        pl = self.plant
        pl.set_state(pn=p[0], pe=p[1], pd=p[2], vn=v[0], ve=v[1], vd=v[2], roll=roll, pitch=pitch,
                     yaw=yaw, p=k * dq[1], q=k * dq[2], r=k * dq[3])
        sn = pl.snap
        fn, fe, fd = a[0], a[1], a[2] - G
        pl.specific_force = (sn.r11 * fn + sn.r21 * fe + sn.r31 * fd, sn.r12 * fn + sn.r22 * fe + sn.r32 * fd,
                             sn.r13 * fn + sn.r23 * fe + sn.r33 * fd)
        frame = self.suite.sample(self.t_us, pl)
        self.est.update(frame, DT)
        self.t_us += 2500
        e = self.est
        return dict(
            t=t + DT, att=qangle((e.q0, e.q1, e.q2, e.q3), q1),
            roll=math.degrees(e.roll - euler_from_quat(*q1)[0]),
            pos=max(abs(e.pn - self.pos(t + DT)[0]), abs(e.pe - self.pos(t + DT)[1])),
            alt=abs(e.pd - (self.pos(t + DT)[2] - self.pd0)),
            vel=max(abs(e.vn - self.truth(t + DT)[1][0]), abs(e.ve - self.truth(t + DT)[1][1]),
                    abs(e.vd - self.truth(t + DT)[1][2])),
            climb_err=abs(e.climb_m_s + self.truth(t + DT)[1][2]),
        )

    def run(self, seconds):
        return [self.tick() for _ in range(int(round(seconds / DT)))]


def smooth(t, t0=2.0):
    """0 before t0, then a smooth rise to 1 (zero slope and curvature at t0)."""
    x = max(0.0, t - t0)
    return x ** 3 / (x ** 3 + 8.0)


def level(yaw=0.3):
    return lambda t, a: quad_attitude(a, yaw)


# --- sensor suite -----------------------------------------------------------------------
def run_stepped(seed, n, params=None, pwm=1650.0):
    plant = Plant(VEH)
    suite = SensorSuite(VEH, params if params is not None else quiet(SIM_GPS_NOISE=0.5), seed)
    plant.set_pwm([pwm] * 4)
    out = []
    t = 0
    for _ in range(n):
        out.append(repr(suite.sample(t, plant)))
        for _ in range(3):
            plant.step(1.0 / 1200.0)
        t += 2500
    return out, plant


def test_same_seed_gives_identical_frames_and_other_seeds_differ():
    a, plant = run_stepped(7, 1600)
    b, _ = run_stepped(7, 1600)
    c, _ = run_stepped(8, 1600)
    assert plant.snap.pd < -0.5  # the plant flew: GPS, baro, mag all saw motion
    assert "\n".join(a).encode() == "\n".join(b).encode()
    assert sum(x != y for x, y in zip(a, c)) == len(a)
    assert len(set(a)) == len(a)


def at_rest(params, n, seed=3, roll=0.0, pitch=0.0, yaw=0.0, pd=0.0):
    plant = Plant(VEH)
    plant.set_state(roll=roll, pitch=pitch, yaw=yaw, pd=pd)
    s = plant.snap
    plant.specific_force = (-G * s.r31, -G * s.r32, -G * s.r33)
    suite = SensorSuite(VEH, params, seed)
    frames = [suite.sample(i * 2500, plant).copy() for i in range(n)]
    return frames, suite, plant


def test_imu_white_noise_matches_params_and_rest_reads_minus_g():
    frames, _, _ = at_rest(quiet(SIM_ACC1_RND=0.08, SIM_GYR1_RND=0.3), 4000)
    for ax in "xyz":
        assert std([getattr(f, "acc_" + ax) for f in frames]) == pytest.approx(0.08, rel=0.1)
        assert std([getattr(f, "gyro_" + ax) for f in frames]) == pytest.approx(math.radians(0.3), rel=0.1)
    assert abs(mean([f.acc_z for f in frames]) + G) < 0.05
    assert abs(mean([f.acc_x for f in frames])) < 0.01
    assert all(f.imu_temp_c == pytest.approx(35.0, abs=1.0) for f in frames)


def test_ins_filter_cuts_noise_by_the_butterworth_noise_gain():
    frames, _, _ = at_rest(quiet(SIM_ACC1_RND=0.1, SIM_GYR1_RND=0.5, INS_ACCEL_FILTER=20, INS_GYRO_FILTER=40), 8000)
    b, a = signal.butter(2, 20.0 / 200.0)
    gain20 = math.sqrt(sum(x * x for x in signal.lfilter(b, a, [1.0] + [0.0] * 999)))
    b, a = signal.butter(2, 40.0 / 200.0)
    gain40 = math.sqrt(sum(x * x for x in signal.lfilter(b, a, [1.0] + [0.0] * 999)))
    assert 0.2 < gain20 < 0.4
    assert std([f.acc_y for f in frames[100:]]) == pytest.approx(0.1 * gain20, rel=0.1)
    assert std([f.gyro_y for f in frames[100:]]) == pytest.approx(math.radians(0.5) * gain40, rel=0.1)
    assert abs(mean([f.acc_z for f in frames]) + G) < 0.01  # unity DC gain, started at steady state
    assert abs(frames[0].acc_z + G) < 0.5


def test_imu_bias_params_shift_the_mean():
    p = quiet(SIM_ACC1_BIAS_X=0.3, SIM_ACC1_BIAS_Z=-0.2, SIM_GYR1_BIAS_Y=0.02)
    frames, _, _ = at_rest(p, 2000)
    assert mean([f.acc_x for f in frames]) == pytest.approx(0.3, abs=0.005)
    assert mean([f.acc_z for f in frames]) == pytest.approx(-G - 0.2, abs=0.005)
    assert mean([f.gyro_y for f in frames]) == pytest.approx(0.02, abs=0.0002)
    assert abs(mean([f.gyro_x for f in frames])) < 0.0002


class AddImu(Effect):
    name = "test_add_imu"

    def imu(self, s, acc, gyro):
        acc[0] += 1.0
        gyro[2] += 0.1


def test_imu_effect_hooks_and_sim_vibration_are_added():
    plant = Plant(VEH, effects=[AddImu()])
    suite = SensorSuite(VEH, quiet(), 1)
    frames = [suite.sample(i * 2500, plant).copy() for i in range(800)]
    assert mean([f.acc_x for f in frames]) == pytest.approx(1.0, abs=0.01)
    assert mean([f.gyro_z for f in frames]) == pytest.approx(0.1, abs=0.001)
    # SIM_VIB_FREQ_X: a sine of amplitude SIM_ACC1_RND on x: variance 1.5 x the noise alone
    frames, _, _ = at_rest(quiet(SIM_VIB_FREQ_X=37.0), 4000)
    assert std([f.acc_x for f in frames]) == pytest.approx(0.05 * math.sqrt(1.5), rel=0.08)
    assert std([f.acc_y for f in frames]) == pytest.approx(0.05, rel=0.08)


def test_gps_disabled_reports_no_fix():
    frames, _, _ = at_rest(quiet(SIM_GPS_DISABLE=1), 2000)
    assert not any(f.gps_new for f in frames)
    assert all(f.gps_fix == 0 and f.gps_num_sats == 0 for f in frames)


def test_gps_glitch_offsets_the_reported_position():
    frames, _, _ = at_rest(quiet(SIM_GPS_GLITCH_X=1e-5, SIM_GPS_GLITCH_Y=-2e-5, SIM_GPS_GLITCH_Z=3.0), 400)
    f = [f for f in frames if f.gps_new][-1]
    assert f.gps_lat_deg - HOME[0] == pytest.approx(1e-5, abs=1e-12)
    assert f.gps_lon_deg - HOME[1] == pytest.approx(-2e-5, abs=1e-12)
    assert f.gps_alt_m - HOME[2] == pytest.approx(3.0, abs=1e-9)


def test_sim_vib_mot_max_adds_motor_speed_vibration():
    base, _ = run_stepped(4, 800, quiet())
    vib, _ = run_stepped(4, 800, quiet(SIM_VIB_MOT_MAX=150.0, SIM_VIB_MOT_MULT=2.0))
    get = lambda reprs: [float(r.split("acc_y=")[1].split(",")[0]) for r in reprs[400:]]  # noqa: E731
    assert std(get(vib)) > 1.5 * std(get(base))


@pytest.mark.parametrize("hz,lag_ms", [(5, 100), (10, 250), (4, 0)])
def test_gps_rate_and_lag_measured_on_a_moving_plant(hz, lag_ms):
    plant = Plant(VEH)
    suite = SensorSuite(VEH, quiet(SIM_GPS_HZ=hz, SIM_GPS_LAG_MS=lag_ms), 2)
    speed = 5.0
    fixes = []
    for i in range(4000):  # 10 s
        t = i * 2500
        plant.set_state(pn=speed * t * 1e-6, vn=speed, pd=-20.0)
        f = suite.sample(t, plant)
        if f.gps_new:
            pn = (f.gps_lat_deg - HOME[0]) / DEG_PER_M_LAT
            fixes.append((t, (speed * t * 1e-6 - pn) / speed, f.gps_week, f.gps_week_ms, f.gps_fix, f.gps_alt_m))
    assert len(fixes) == pytest.approx(10 * hz - lag_ms * hz / 1000.0, abs=1)
    gaps = {b[0] - a[0] for a, b in zip(fixes, fixes[1:])}
    assert gaps == {1_000_000 // hz}
    assert all(abs(x[1] * 1000.0 - lag_ms) < 0.01 for x in fixes)
    assert all(x[4] == 3 and x[5] == pytest.approx(HOME[2] + 20.0, abs=1e-6) for x in fixes)
    # GPS time: week 2399 began Sun 2025-12-28; t = 0 is Thu 2026-01-01 00:00 UTC = +18 s GPS
    assert fixes[0][2] == 2399
    assert fixes[0][3] == 4 * 86_400_000 + 18_000 + (fixes[0][0] // 1000 - lag_ms)
    assert {b[3] - a[3] for a, b in zip(fixes, fixes[1:])} == {1000 // hz}


def test_gps_noise_is_a_slow_wander_of_the_configured_size():
    errs, steps = [], []
    for seed in range(12):
        suite = SensorSuite(VEH, quiet(SIM_GPS_NOISE=1.0, SIM_GPS_LAG_MS=0), seed)
        plant = Plant(VEH)
        last = None
        for i in range(300):  # 60 s, one call per fix is enough for the GPS
            f = suite.sample(i * 200_000, plant)
            assert f.gps_new
            e = (f.gps_lat_deg - HOME[0]) / DEG_PER_M_LAT
            errs.append(e)
            if last is not None:
                steps.append(e - last)
            last = e
    assert std(errs) == pytest.approx(1.0, rel=0.25)
    a = math.exp(-0.2 / sens_mod.GPS_NOISE_TAU_S)
    assert std(steps) == pytest.approx(math.sqrt(1 - a * a), rel=0.1)  # ~0.14 m per fix
    assert std(steps) < 0.2 * std(errs)


def test_baro_rate_noise_ground_reference_and_pressure():
    frames, _, _ = at_rest(quiet(SIM_BARO_RND=0.5), 4000)  # 10 s
    new = [f for f in frames if f.baro_new]
    assert len(new) == 500
    assert new[0].baro_alt_m == 0.0
    assert std([f.baro_alt_m for f in new]) == pytest.approx(0.5, rel=0.1)
    assert mean([f.baro_press_pa for f in new]) == pytest.approx(isa_pressure_pa(HOME[2]), abs=3.0)
    assert 90_000 < new[0].baro_press_pa < 95_000  # ~667 m AMSL
    # up 10 m: the altitude follows; pressure drops by rho g h (~11 Pa/m at 667 m)
    plant = Plant(VEH)
    suite = SensorSuite(VEH, quiet(SIM_BARO_RND=0.05), 4)
    f0 = suite.sample(0, plant).copy()
    plant.set_state(pd=-10.0)
    f1 = suite.sample(20000, plant)
    assert f1.baro_alt_m == pytest.approx(10.0, abs=0.3)
    assert (f0.baro_press_pa - f1.baro_press_pa) / 10.0 == pytest.approx(11.0, abs=0.6)
    assert f0.baro_temp_c - f1.baro_temp_c == pytest.approx(0.065, abs=0.01)
    # drift
    frames, _, _ = at_rest(quiet(SIM_BARO_RND=0.0, SIM_BARO_DRIFT=0.1), 4001)
    assert frames[-1].baro_alt_m == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("roll,pitch,yaw", [(0.0, 0.0, 90.0), (30.0, -10.0, -135.0)])
def test_compass_reads_the_earth_field_in_the_body(roll, pitch, yaw):
    r, p, y = (math.radians(v) for v in (roll, pitch, yaw))
    frames, _, _ = at_rest(quiet(SIM_MAG_RND=2.0), 400, roll=r, pitch=p, yaw=y)
    new = frames[::4]
    mx, my, mz = (mean([getattr(f, "mag_" + a) for f in new]) for a in "xyz")
    total = math.sqrt(sum(v * v for v in sens_mod.EARTH_FIELD_G))
    assert math.sqrt(mx * mx + my * my + mz * mz) == pytest.approx(total, rel=0.01)
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    hx = cp * mx + sp * (sr * my + cr * mz)
    hy = cr * my - sr * mz
    heading = math.degrees(math.atan2(-hy, hx) + est_mod.DECLINATION_RAD)
    assert (heading - yaw + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=0.5)
    assert std([f.mag_x for f in new]) == pytest.approx(0.002, rel=0.25)


def test_battery_monitor_integrates_its_measured_current():
    suite = SensorSuite(VEH, quiet(), 5)
    plant = Plant(VEH)
    plant.set_pwm([1500.0] * 4)
    volts = []
    for i in range(4001):
        f = suite.sample(i * 2500, plant)
        volts.append(f.batt_voltage_v - plant.battery.voltage_v)
        for _ in range(3):
            plant.step(1.0 / 1200.0)
    assert plant.battery.current_a > 3.0
    assert f.batt_consumed_mah == pytest.approx(plant.battery.consumed_mah, rel=0.03)
    assert abs(mean(volts)) < 0.01


def test_declination_of_the_estimator_matches_the_simulated_field():
    n, e, _ = sens_mod.EARTH_FIELD_G
    assert est_mod.DECLINATION_RAD == pytest.approx(math.atan2(e, n), abs=1e-9)


# --- estimator -------------------------------------------------------------------------
def test_estimator_at_rest_converges_and_learns_gyro_bias():
    p = Params(SIM_GYR1_BIAS_X=0.02, SIM_GYR1_BIAS_Y=-0.03, SIM_GYR1_BIAS_Z=0.01, SIM_GPS_NOISE=0.0)
    r, pt, y = math.radians(3.0), math.radians(-2.0), math.radians(50.0)
    frames, _, _ = at_rest(p, 4000, roll=r, pitch=pt, yaw=y)
    e = Estimator(p, *HOME)
    healthy_at = None
    for i, f in enumerate(frames):
        e.update(f, DT)
        if e.healthy and healthy_at is None:
            healthy_at = i * DT
    assert abs(math.degrees(e.roll - r)) < 0.5
    assert abs(math.degrees(e.pitch - pt)) < 0.5
    assert abs(math.degrees(e.yaw - y)) < 2.0
    assert abs(e.gyro_x) < 0.003 and abs(e.gyro_y) < 0.003 and abs(e.gyro_z) < 0.003
    assert healthy_at is not None and healthy_at <= 1.1
    assert e.gps_ok
    assert abs(e.pn) < 0.1 and abs(e.vn) < 0.05 and abs(e.alt_m) < 0.3
    assert e.alt_m == -e.pd and e.climb_m_s == -e.vd
    assert e.lat_deg == pytest.approx(HOME[0] + e.pn * DEG_PER_M_LAT, abs=1e-12)


ROLL_YAW = 0.4


def roll_in_pos(t, c=0.3, t0=2.0):
    """Acceleration g tan(20 deg) (1 - exp(-tau/c))^2 from t0 to the right of heading ROLL_YAW,
    height held: a thrust-only quad rolls in smoothly to a sustained 20 deg."""
    tau = max(0.0, t - t0)
    A = G * math.tan(math.radians(20.0))
    e1, e2 = 1.0 - math.exp(-tau / c), 1.0 - math.exp(-2.0 * tau / c)
    x = A * (0.5 * tau * tau - 2.0 * c * (tau - c * e1) + 0.5 * c * (tau - 0.5 * c * e2))
    return (-math.sin(ROLL_YAW) * x, math.cos(ROLL_YAW) * x, -10.0)


def test_estimator_tracks_a_sustained_20_deg_roll_with_gps():
    k = Kinematic(roll_in_pos, lambda t, a: quad_attitude(a, ROLL_YAW), quiet(INS_GYRO_FILTER=20, INS_ACCEL_FILTER=20))
    out = k.run(10.0)
    truth_roll = math.degrees(euler_from_quat(*quad_attitude(k.truth(9.0)[2], ROLL_YAW))[0])
    assert truth_roll == pytest.approx(20.0, abs=0.05)  # the trajectory really is a 20 deg hold
    hold = [o for o in out if o["t"] > 3.5]
    assert max(abs(o["roll"]) for o in hold) < 0.5
    assert max(o["att"] for o in out if o["t"] > 1.0) < 1.0
    assert max(o["vel"] for o in hold) < 0.3


def test_estimator_follows_constant_rate_rotation():
    axis = (0.6, 0.5, 0.62)
    n = math.sqrt(sum(x * x for x in axis))
    axis = tuple(x / n for x in axis)
    w = math.radians(60.0)

    def att(t, a):
        ang = w * min(max(t - 2.0, 0.0), 6.0)
        s = math.sin(ang / 2)
        return (math.cos(ang / 2), axis[0] * s, axis[1] * s, axis[2] * s)

    for filt, bound in ((0, 0.4), (20, 1.2)):  # the 20 Hz INS filter delays the gyro ~11 ms
        k = Kinematic(lambda t: (0.0, 0.0, -5.0), att, quiet(INS_GYRO_FILTER=filt, INS_ACCEL_FILTER=filt))
        out = k.run(11.0)
        assert max(o["att"] for o in out if 2.0 < o["t"] <= 8.0) < bound
        assert max(o["att"] for o in out if o["t"] > 10.0) < 0.5


@pytest.mark.parametrize("gps_disable", [0, 1])
def test_estimator_vertical_climb_at_1_m_s(gps_disable):
    def pos(t):
        x = max(0.0, t - 2.0)
        return (0.0, 0.0, -(x - 2.0 * (1.0 - math.exp(-x / 2.0))))  # climb rate 1 - exp(-x/2)

    k = Kinematic(pos, level(), quiet(SIM_GPS_DISABLE=gps_disable, SIM_BARO_RND=0.1, SIM_GPS_NOISE=0.3))
    out = k.run(30.0)
    late = [o for o in out if o["t"] > 15.0]
    assert k.truth(29.0)[1][2] == pytest.approx(-1.0, abs=1e-4)
    assert max(o["climb_err"] for o in late) < 0.1
    assert max(o["alt"] for o in late) < 0.5
    assert k.est.climb_m_s == pytest.approx(1.0, abs=0.1)


def figure_eight(t):
    s = smooth(t)
    x = max(0.0, t - 2.0)
    return (25.0 * math.sin(0.25 * x) * s, 12.0 * math.sin(0.5 * x) * s, -10.0 - 4.0 * math.sin(0.2 * x) * s)


def _trajectory_errors(delay_ms):
    p = quiet(SIM_GPS_NOISE=0.3, SIM_GPS_LAG_MS=100, GPS_DELAY_MS=delay_ms,
              INS_GYRO_FILTER=20, INS_ACCEL_FILTER=20)
    k = Kinematic(figure_eight, lambda t, a: quad_attitude(a, 0.3 + 0.1 * max(0.0, t - 2.0)), p, seed=11)
    out = k.run(45.0)
    return k, [o for o in out if o["t"] > 5.0]


def test_estimator_follows_a_figure_eight_with_lagged_gps():
    k, out = _trajectory_errors(100)
    speeds = [math.hypot(*k.truth(t)[1][:2]) for t in (10.0, 20.0, 30.0)]
    assert max(speeds) > 5.0  # a real manoeuvre: several m/s and ~2 m/s^2
    assert max(o["pos"] for o in out) < 1.0
    assert max(o["vel"] for o in out) < 0.3
    assert max(o["alt"] for o in out) < 0.6
    assert max(o["att"] for o in out) < 2.0
    # the same flight without lag compensation (1 ms rounds to none) tracks velocity worse
    _, bad = _trajectory_errors(1)
    assert max(o["vel"] for o in bad) > 3.0 * max(o["vel"] for o in out)


def test_with_the_real_param_store_and_a_param_change():
    from quad_sitl.params.store import ParamStore

    store = ParamStore()
    plant = Plant(VEH)
    suite = SensorSuite(VEH, store, 9)
    e = Estimator(store, *HOME)
    n_gps = 0
    for i in range(2400):  # 6 s
        if i == 1200:
            store.set("SIM_GPS_HZ", 10)
        f = suite.sample(i * 2500, plant)
        e.update(f, DT)
        n_gps += f.gps_new and i >= 1240
    assert n_gps == pytest.approx(29, abs=1)  # 10 Hz after the change (was 5 Hz)
    assert e.healthy and e.gps_ok
    assert abs(math.degrees(e.roll)) < 0.5 and abs(math.degrees(e.pitch)) < 0.5
    assert abs(e.alt_m) < 0.5
