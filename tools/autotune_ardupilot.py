#!/usr/bin/env python3
"""ArduCopter 4.5.7's own AUTOTUNE on the thesis frame, for comparison with ours.

Runs ../shared/ardupilot-sitl/arducopter with thesis_f450.json (X frame) and the thesis Table
3.2 gains (converted to 4.x names as quad_sitl's convert32 does), takes off in GUIDED, holds
ALT_HOLD with the throttle at mid through RC_CHANNELS_OVERRIDE, runs AUTOTUNE on the axes asked
for until "AutoTune: Success", lands in AUTOTUNE and disarms (which saves the gains), then prints
the gains before and after. Every STATUSTEXT goes to --texts.

usage: tools/autotune_ardupilot.py [--axes 1] [--speedup 10] [--instance 11] [--texts FILE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pymavlink import mavutil  # noqa: E402

from quad_sitl.params.convert32 import convert_table  # noqa: E402

ARDU = REPO.parent / "shared" / "ardupilot-sitl"
THESIS_TABLE_3_2 = {"RATE_RLL_P": 0.164, "RATE_RLL_I": 0.05, "RATE_RLL_D": 0.004, "RATE_PIT_P": 0.164,
                    "RATE_PIT_I": 0.085, "RATE_PIT_D": 0.0045, "RATE_YAW_P": 0.2, "RATE_YAW_I": 0.002,
                    "RATE_YAW_D": 0.0}
GAINS = ("ATC_RAT_RLL_P", "ATC_RAT_RLL_I", "ATC_RAT_RLL_D", "ATC_ANG_RLL_P", "ATC_ACCEL_R_MAX",
         "ATC_RAT_PIT_P", "ATC_RAT_PIT_I", "ATC_RAT_PIT_D", "ATC_ANG_PIT_P", "ATC_ACCEL_P_MAX",
         "ATC_RAT_YAW_P", "ATC_RAT_YAW_I", "ATC_RAT_YAW_FLTE", "ATC_ANG_YAW_P", "ATC_ACCEL_Y_MAX")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--axes", type=int, default=1, help="AUTOTUNE_AXES bitmask (default 1: roll)")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--instance", type=int, default=11)
    ap.add_argument("--timeout", type=float, default=3000.0, help="wall-clock limit, s")
    ap.add_argument("--texts", type=Path, help="write every STATUSTEXT here")
    args = ap.parse_args()
    exe = ARDU / "arducopter"
    if not exe.exists():
        print(f"error: {exe}: not found (the ArduPilot SITL reference)", file=sys.stderr)
        return 2
    wd = Path(tempfile.mkdtemp(prefix="ap_autotune_"))
    shutil.copy(ARDU / "thesis_f450.json", wd / "frame.json")
    extra = {"FRAME_TYPE": 1, "AUTOTUNE_AXES": args.axes, **convert_table(THESIS_TABLE_3_2)}
    (wd / "extra.parm").write_text("".join(f"{k} {v}\n" for k, v in extra.items()))
    cmd = [str(exe), "--model", "x:frame.json", "--speedup", str(args.speedup), f"-I{args.instance}",
           "--home", "-35.363261,149.165230,584,353", "--defaults", f"{ARDU / 'copter.parm'},extra.parm", "-w"]
    proc = subprocess.Popen(cmd, cwd=wd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    texts: list[str] = []
    try:
        return fly(args, proc, texts, 5760 + 10 * args.instance)
    finally:
        proc.terminate()
        proc.wait(10)
        if args.texts:
            args.texts.write_text("\n".join(texts) + "\n")
        shutil.rmtree(wd, ignore_errors=True)


def fly(args, proc, texts, port) -> int:
    ML = mavutil.mavlink
    t_end = time.time() + args.timeout
    m = None
    while m is None and time.time() < t_end:
        try:
            m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, autoreconnect=False)
            if not m.wait_heartbeat(timeout=5):
                m = None
        except OSError:
            m, _ = None, time.sleep(0.5)
    m.mav.request_data_stream_send(m.target_system, m.target_component, ML.MAV_DATA_STREAM_ALL, 4, 1)

    def pump(seconds, until=None):
        stop = time.time() + seconds
        while time.time() < min(stop, t_end):
            rc = [65535] * 8
            rc[2] = throttle[0]
            m.mav.rc_channels_override_send(m.target_system, m.target_component, *rc)
            msg = m.recv_match(blocking=True, timeout=0.1)
            if msg is not None and msg.get_type() == "STATUSTEXT":
                texts.append(msg.text)
                if until and until in msg.text:
                    return True
        return False

    def param(name):
        m.param_fetch_one(name)
        while time.time() < t_end:
            msg = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
            if msg is not None and msg.param_id == name:
                return msg.param_value
        return None

    throttle = [1500]
    before = {n: param(n) for n in GAINS}
    mode = m.mode_mapping()
    armed = False
    while not armed and time.time() < t_end:                  # until the EKF lets GUIDED arm
        m.set_mode(mode["GUIDED"])
        m.mav.command_long_send(m.target_system, m.target_component, ML.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                1, 0, 0, 0, 0, 0, 0)
        pump(2.0)
        armed = m.motors_armed()
    m.mav.command_long_send(m.target_system, m.target_component, ML.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 15)
    pump(25.0 / args.speedup * 4)
    m.set_mode(mode["ALT_HOLD"])
    pump(3.0)
    m.set_mode(mode["AUTOTUNE"])
    t0 = time.time()
    ok = pump(args.timeout, until="AutoTune: Success")
    took = time.time() - t0
    throttle[0] = 1100                                          # land in AUTOTUNE, then disarm: saves
    while m.motors_armed() and time.time() < t_end:
        pump(1.0)
        m.mav.command_long_send(m.target_system, m.target_component, ML.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                0, 0, 0, 0, 0, 0, 0)
    pump(2.0)
    after = {n: param(n) for n in GAINS}
    print(f"AutoTune success: {ok}, {took:.0f} s wall at --speedup {args.speedup} (~{took * args.speedup:.0f} s sim)")
    for n in GAINS:
        print(f"{n:18s} {before[n]:>10.5g} -> {after[n]:>10.5g}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
