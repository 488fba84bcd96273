"""Golden trace of the flight controller: guards "no behaviour change" while the FC is optimised.

Three fixed-seed closed-loop flights (quad_sitl.loop.Simulation(seed=7), no logger):
  alt_hold  boot 3 s, ALT_HOLD, arm, climb, roll/pitch doublets, yaw turns, combined sticks,
            parameter changes in flight (cached gains must refresh), descent, LAND to disarm
  manual    non-default params (rate slew limiter, battery compensation, PD limit, mode switch):
            STABILIZE with rudder arming, ACRO rate doublets, ALT_HOLD via the RC mode switch,
            descent to the ground and rudder disarm
  nav       the position modes: LOITER with stick moves and braking, GUIDED hold, a goto and a
            velocity command, LAND with position hold to disarm

Every tick we hash what the FC hands out: the 4 PWMs, all of ``fc.telemetry`` (PID infos
included), the estimator outputs, the FC state flags and its message/event queues
(``repr`` of the floats: bit-exact). The reference (tests/data/fc_golden_trace.json) keeps:
  * a sha256 per second of flight and of the whole flight (exact),
  * a 2-hex-digit digest of every tick's FC inputs (sensor frame, RC) and outputs, only to
    locate the first divergent tick and to tell an FC change (outputs diverge first) from a
    change upstream in the plant/sensors/loop (inputs diverge first: regenerate the reference),
  * a 5 Hz subsample of readable values, compared at 1e-9 relative so a failure says what moved.

The FC optimisations are meant to be bit-exact, so the exact hash is asserted (EXACT). Regenerate
(only after a deliberate behaviour change, or a plant/sensor change upstream of the FC):
    python tests/test_fc_golden.py --regen
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import zlib
from pathlib import Path

import pytest

from quad_sitl.loop import Simulation
from quad_sitl.sim.sensors import FIELDS

REF_PATH = Path(__file__).parent / "data" / "fc_golden_trace.json"
EXACT = True
REL_TOL = 1e-9
SAMPLE_EVERY = 80            # ticks (5 Hz)
TICKS_PER_BLOCK = 400        # one block hash per second
PID_FIELDS = ("target", "actual", "error", "P", "I", "D", "FF", "DFF", "Dmod", "slew_rate", "flags")
EST_FIELDS = ("roll", "pitch", "yaw", "q0", "q1", "q2", "q3", "gyro_x", "gyro_y", "gyro_z",
              "pn", "pe", "pd", "vn", "ve", "vd", "alt_m", "climb_m_s", "healthy", "gps_ok",
              "lat_deg", "lon_deg", "accel_ef_z")
SAMPLE_FIELDS = ("time_s", "pwm1", "pwm2", "pwm3", "pwm4", "alt_m", "roll", "pitch", "yaw",
                 "thr_out", "rate_tar_x", "rate_tar_y", "rate_tar_z", "des_alt_m", "accz_I",
                 "mode", "armed")


class Recorder:
    """Wraps ``fc.update`` (instance attribute) and digests inputs and outputs of every tick."""

    def __init__(self, sim: Simulation):
        self.sim = sim
        fc = sim.fc
        self._update = fc.update
        fc.update = self.update
        tel = fc.telemetry
        self._tel_names = type(tel).FIELDS
        self.total = hashlib.sha256()
        self.block = hashlib.sha256()
        self.blocks: list[str] = []
        self.tick_in: list[str] = []
        self.tick_out: list[str] = []
        self.samples: list[list] = []
        self.n = 0

    def update(self, time_us, frame, rc_channels):
        inputs = repr((time_us, tuple(getattr(frame, n) for n in FIELDS), tuple(rc_channels)))
        pwm = self._update(time_us, frame, rc_channels)
        fc = self.sim.fc
        tel, est, m = fc.telemetry, fc.est, fc.motors
        pids = tuple(tuple(getattr(p, n) for n in PID_FIELDS)
                     for p in (tel.pid_roll, tel.pid_pitch, tel.pid_yaw, tel.pid_accz))
        out = repr((tuple(pwm), tuple(getattr(tel, n) for n in self._tel_names), pids,
                    tuple(getattr(est, n) for n in EST_FIELDS),
                    (fc.armed, fc.mode_num, fc.land_complete, fc.land_complete_maybe, fc.auto_armed,
                     fc.failsafe_radio, fc.failsafe_battery, m.spool_state, m.limit_roll_pitch,
                     m.limit_yaw, m.limit_throttle_lower, m.limit_throttle_upper),
                    tuple(fc.messages), tuple(fc.events), tuple(fc.mode_changes), tuple(fc.errors),
                    tuple(fc.arm_records))).encode()
        self.total.update(out)
        self.block.update(out)
        self.tick_in.append(f"{zlib.crc32(inputs.encode()) & 0xFF:02x}")
        self.tick_out.append(f"{zlib.crc32(out) & 0xFF:02x}")
        if self.n % SAMPLE_EVERY == 0:
            vals = (time_us * 1e-6, *pwm, est.alt_m, est.roll, est.pitch, est.yaw, tel.thr_out,
                    tel.rate_tar_x, tel.rate_tar_y, tel.rate_tar_z, tel.des_alt_m, tel.pid_accz.I,
                    fc.mode_num, int(fc.armed))
            self.samples.append([float(f"{float(v):.12g}") for v in vals])
        self.n += 1
        if self.n % TICKS_PER_BLOCK == 0:
            self._close_block()
        return pwm

    def _close_block(self):
        self.blocks.append(self.block.hexdigest()[:16])
        self.block = hashlib.sha256()

    def result(self) -> dict:
        if self.n % TICKS_PER_BLOCK:
            self._close_block()
        return {"ticks": self.n, "sha256": self.total.hexdigest(), "block_sha256": self.blocks,
                "tick_digest_in": "".join(self.tick_in), "tick_digest_out": "".join(self.tick_out),
                "sample_every": SAMPLE_EVERY, "sample_fields": list(SAMPLE_FIELDS),
                "samples": self.samples}


def _sticks(sim, roll=1500, pitch=1500, thr=None, yaw=1500):
    sim.set_rc(1, roll)
    sim.set_rc(2, pitch)
    sim.set_rc(4, yaw)
    if thr is not None:
        sim.set_rc(3, thr)


def fly_alt_hold() -> tuple[dict, dict]:
    sim = Simulation(seed=7)
    rec = Recorder(sim)
    sim.run_for(3.0)                                   # boot: estimator, gyro cal, mode switch
    assert sim.set_mode("ALT_HOLD")[0]
    ok, why = sim.arm()
    assert ok, why
    sim.run_for(0.5)
    _sticks(sim, thr=1800)                             # take off and climb
    sim.run_for(3.5)
    _sticks(sim, thr=1500)
    sim.run_for(1.5)
    top = sim.fc.est.alt_m
    for ch, a, b in ((1, 1700, 1300), (2, 1300, 1700)):  # roll, pitch doublets
        sim.set_rc(ch, a)
        sim.run_for(1.0)
        sim.set_rc(ch, b)
        sim.run_for(1.0)
        sim.set_rc(ch, 1500)
        sim.run_for(1.0)
    sim.params.set("ATC_RAT_PIT_P", 0.15)              # in-flight gain changes: caches refresh
    sim.params.set("PSC_ACCZ_P", 0.35)
    _sticks(sim, yaw=1850)                             # yaw turns
    sim.run_for(2.0)
    _sticks(sim, yaw=1200)
    sim.run_for(1.5)
    _sticks(sim)
    sim.run_for(0.5)
    _sticks(sim, roll=1600, thr=1700, yaw=1650)        # combined climb, lean and turn
    sim.run_for(2.0)
    _sticks(sim, pitch=1400, thr=1300)
    sim.run_for(2.0)
    sim.params.set("INAV_TC_Z", 4.0)
    _sticks(sim, thr=1150)                             # descend
    sim.run_for(2.5)
    _sticks(sim, thr=1500)
    sim.run_for(0.5)
    assert sim.set_mode("LAND")[0]
    landed = sim.run_until(lambda s: not s.fc.armed, 25.0)
    sim.run_for(0.5)
    return rec.result(), {"top_alt_m": top, "disarmed_by_land": landed}


def fly_manual() -> tuple[dict, dict]:
    sim = Simulation(seed=7)
    for k, v in (("ATC_RAT_RLL_SMAX", 40.0), ("ATC_RAT_YAW_PDMX", 0.3), ("MOT_BAT_VOLT_MAX", 12.6),
                 ("MOT_BAT_VOLT_MIN", 10.0), ("FLTMODE2", 2), ("PILOT_Y_EXPO", 0.3)):
        sim.params.set(k, v)
    rec = Recorder(sim)
    sim.set_rc(3, 1100)
    sim.run_for(3.0)
    _sticks(sim, thr=1100, yaw=1900)                   # rudder arming (STABILIZE)
    sim.run_for(2.5)
    armed = sim.fc.armed
    _sticks(sim, thr=1650)
    sim.run_for(1.5)
    _sticks(sim, thr=1515, roll=1650)
    sim.run_for(0.8)
    _sticks(sim, thr=1515, roll=1350, pitch=1600)
    sim.run_for(0.8)
    _sticks(sim, thr=1515)
    sim.run_for(1.0)
    assert sim.set_mode("ACRO")[0]
    for ch, a, b in ((1, 1600, 1400), (2, 1400, 1600), (4, 1700, 1300)):
        sim.set_rc(ch, a)
        sim.run_for(0.4)
        sim.set_rc(ch, b)
        sim.run_for(0.4)
        sim.set_rc(ch, 1500)
        sim.run_for(0.6)
    assert sim.set_mode("STABILIZE")[0]
    sim.run_for(1.0)
    sim.set_rc(3, 1500)
    sim.set_rc(5, 1300)                                # mode switch position 2 -> FLTMODE2 = ALT_HOLD
    sim.run_for(1.5)
    mode = sim.fc.mode_name
    _sticks(sim, thr=1100)                             # descend to the ground
    sim.run_until(lambda s: s.fc.land_complete, 20.0)
    sim.run_for(1.0)
    _sticks(sim, thr=1100, yaw=1100)                   # rudder disarm
    sim.run_for(2.5)
    return rec.result(), {"rudder_armed": armed, "switch_mode": mode, "disarmed": not sim.fc.armed}


def fly_nav() -> tuple[dict, dict]:
    sim = Simulation(seed=7)
    rec = Recorder(sim)
    sim.run_for(3.0)
    assert sim.set_mode("ALT_HOLD")[0]
    ok, why = sim.arm()
    assert ok, why
    _sticks(sim, thr=1800)                             # take off and climb
    sim.run_for(3.0)
    _sticks(sim, thr=1500)
    sim.run_for(0.5)
    assert sim.set_mode("LOITER")[0]
    _sticks(sim, roll=1750, thr=1600)                  # lean, climb, then brake and hold
    sim.run_for(2.0)
    _sticks(sim, pitch=1300, yaw=1650)
    sim.run_for(1.5)
    _sticks(sim)
    sim.run_for(2.5)
    fc = sim.fc
    assert sim.set_mode("GUIDED")[0]                   # hold at the stopping point
    sim.run_for(1.0)
    assert fc.mode.set_destination_ned(fc, fc.est.pn + 6.0, fc.est.pe - 4.0, -fc.est.alt_m - 1.0)
    sim.run_for(5.0)
    assert fc.mode.set_velocity_ned(fc, -1.0, 1.5, 0.5)
    sim.run_for(2.0)
    top = fc.est.alt_m
    assert sim.set_mode("LAND")[0]
    landed = sim.run_until(lambda s: not s.fc.armed, 30.0)
    sim.run_for(0.5)
    return rec.result(), {"top_alt_m": top, "disarmed_by_land": landed}


FLIGHTS = {"alt_hold": fly_alt_hold, "manual": fly_manual, "nav": fly_nav}


def _first_diff(a: str, b: str) -> int | None:
    """First tick index where two 2-char-per-tick digest strings differ (None: equal)."""
    for i in range(0, min(len(a), len(b)), 2):
        if a[i:i + 2] != b[i:i + 2]:
            return i // 2
    return None if len(a) == len(b) else min(len(a), len(b)) // 2


def _sample_mismatches(ref: dict, got: dict) -> list[str]:
    out = []
    for row_ref, row_got in zip(ref["samples"], got["samples"]):
        for name, x, y in zip(ref["sample_fields"], row_ref, row_got):
            if not math.isclose(x, y, rel_tol=REL_TOL, abs_tol=1e-12):
                out.append(f"t={row_ref[0]:.4f}s {name}: ref {x!r} got {y!r}")
    return out


def _reference() -> dict:
    if not REF_PATH.exists():
        pytest.fail(f"{REF_PATH} missing: generate it with python tests/test_fc_golden.py --regen")
    return json.loads(REF_PATH.read_text())


@pytest.mark.parametrize("name", sorted(FLIGHTS))
def test_fc_golden_trace(name):
    data = _reference()
    ref, ref_facts = data["flights"][name], data["facts"][name]
    got, facts = FLIGHTS[name]()
    first_in = _first_diff(ref["tick_digest_in"], got["tick_digest_in"])
    first_out = _first_diff(ref["tick_digest_out"], got["tick_digest_out"])
    mism = _sample_mismatches(ref, got)
    if first_in is not None and (first_out is None or first_in <= first_out):
        pytest.fail(f"{name}: the FC's inputs (sensor frame / RC) changed first, at tick {first_in} "
                    f"(t = {first_in * 0.0025:.4f} s): the plant, sensors or loop changed upstream of "
                    f"the FC. Check the FC alone (tools/bench_fc.py --check <rev>), then regenerate: "
                    f"python tests/test_fc_golden.py --regen. First sample differences: {mism[:5]}")
    assert got["ticks"] == ref["ticks"], f"{name}: flight length changed ({facts} vs {ref_facts})"
    assert not mism, f"{name}: {len(mism)} sampled values moved beyond {REL_TOL} rel; first: {mism[:8]}"
    if EXACT:
        if got["sha256"] != ref["sha256"]:
            blk = next(i for i, (a, b) in enumerate(zip(ref["block_sha256"], got["block_sha256"]))
                       if a != b)
            pytest.fail(f"{name}: FC outputs not bit-identical from tick {first_out} "
                        f"(t = {(first_out or 0) * 0.0025:.4f} s, block {blk}); sampled values "
                        f"agree to {REL_TOL}")
    assert facts == pytest.approx(ref_facts)


def _rand_q(rng):
    q = [rng.gauss(0.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q))
    return tuple(x / n for x in q)


def test_inlined_kernels_match_the_helper_compositions():
    """The 400 Hz kernels written out for speed give bit-identical results to the helper
    functions they replace (random inputs, limits on and off)."""
    import random

    from quad_sitl.fc import control_math as cm

    rng = random.Random(11)
    for i in range(4000):
        # thrust_heading_split == the quaternion-helper composition of thrust_vector_rotation_angles
        target, body = _rand_q(rng), _rand_q(rng)
        if i % 7 == 0:
            body = target
        got = cm.thrust_heading_split(target, body)
        t0, t1, t2, t3 = target
        b0, b1, b2, b3 = body
        tv = (-2.0 * (t1 * t3 + t0 * t2), -2.0 * (t2 * t3 - t0 * t1), -(1.0 - 2.0 * (t1 * t1 + t2 * t2)))
        bv = (-2.0 * (b1 * b3 + b0 * b2), -2.0 * (b2 * b3 - b0 * b1), -(1.0 - 2.0 * (b1 * b1 + b2 * b2)))
        c = -bv[2]
        ta = math.acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)
        cx, cy, cz = bv[1] * tv[2] - bv[2] * tv[1], bv[2] * tv[0] - bv[0] * tv[2], bv[0] * tv[1] - bv[1] * tv[0]
        d = bv[0] * tv[0] + bv[1] * tv[1] + bv[2] * tv[2]
        ea = math.acos(-1.0 if d < -1.0 else 1.0 if d > 1.0 else d)
        n = math.sqrt(cx * cx + cy * cy + cz * cz)
        if n == 0.0 or ea == 0.0:
            corr, ex, ey = cm.Q_IDENTITY, 0.0, 0.0
        else:
            ax, ay, az = cm.q_inv_rotate(body, cx / n, cy / n, cz / n)
            corr = cm.q_from_axis_angle(ax, ay, az, ea)
            ex, ey = ax * ea, ay * ea
        rot = cm.q_inv_mul(body, target)
        ez = cm.q_to_rotation_vector(cm.q_inv_mul(corr, rot))[2]
        assert repr(got) == repr((corr, ex, ey, ez, ta, ea, *rot)), i
        # shape_euler_angles_yaw_rate == euler_accel_limit + input shaping + rate conversions
        er, ep = rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)
        roll, pitch, yaw_rate = rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-3, 3)
        rate = (rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-3, 3))
        acc = (rng.choice((0.0, 19.2, 3.0)), rng.choice((19.2, 8.0)), rng.choice((4.7, 0.0, 1.0)))
        tc, ytc = rng.choice((0.15, 0.0, 0.005)), rng.choice((0.0, 0.2))
        rmax = rng.choice(((0.0, 0.0, 0.0), (3.0, 2.0, 1.0), (0.0, 2.5, 0.0)))
        dt = 0.0025
        got = cm.shape_euler_angles_yaw_rate(roll, pitch, yaw_rate, er, ep, rate, acc, tc, ytc, rmax, dt)
        ax, ay, az = cm.euler_accel_limit(er, ep, *acc)
        kp = 1.0 / max(tc, 0.01)       # input_shaping_angle: sqrt controller on the error, then the slew
        erx = cm.input_shaping_ang_vel(rate[0], 0.0 + cm.sqrt_controller(cm.wrap_pi(roll - er), kp, ax, dt), ax, dt)
        ery = cm.input_shaping_ang_vel(rate[1], 0.0 + cm.sqrt_controller(cm.wrap_pi(pitch - ep), kp, ay, dt), ay, dt)
        erz = cm.input_shaping_ang_vel(rate[2], yaw_rate, az, dt, ytc)
        w = cm.ang_vel_limit(*cm.euler_rate_to_ang_vel(er, ep, erx, ery, erz), *rmax)
        e = cm.ang_vel_to_euler_rate(er, ep, *w)
        assert repr(got) == repr((w, e if e is not None else (erx, ery, erz))), i


def test_cached_lean_angles_match_rc_input_to_roll_pitch():
    import random

    from quad_sitl.fc.rc_input import RcInput, rc_input_to_roll_pitch
    from quad_sitl.params.store import ParamStore

    rng = random.Random(5)
    rc = RcInput(ParamStore())
    rc.read([1500, 1500, 1500, 1500] + [1000] * 12, 0.0025, False)
    for i in range(3000):
        if i % 4 == 0:       # new sticks (else: the same sticks with a new limit, as in ALT_HOLD)
            rc.read([rng.choice((1500, rng.randint(1000, 2000))), rng.choice((1500, rng.randint(1000, 2000))),
                     1500, 1500] + [1000] * 12, 0.0025, False)
        amax, alim = math.radians(rng.uniform(10.0, 90.0)), math.radians(rng.uniform(0.0, 90.0))
        want = rc_input_to_roll_pitch(rc.roll, rc.pitch, math.degrees(amax), math.degrees(alim))
        assert repr(rc.get_pilot_desired_lean_angles(amax, alim)) == repr(want), i


def regenerate() -> None:
    data = {"format": 1, "note": __doc__.split("\n")[0], "flights": {}, "facts": {}}
    for name, fly in FLIGHTS.items():
        data["flights"][name], data["facts"][name] = fly()
        print(name, data["flights"][name]["ticks"], "ticks", data["facts"][name])
    REF_PATH.parent.mkdir(parents=True, exist_ok=True)
    REF_PATH.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    print("wrote", REF_PATH, REF_PATH.stat().st_size, "bytes")


if __name__ == "__main__":
    if "--regen" in sys.argv:
        regenerate()
    else:
        print(__doc__)
