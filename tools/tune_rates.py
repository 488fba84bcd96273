#!/usr/bin/env python3
"""The thesis' manual PID tuning loop (Fig. 3.2.9) automated over MAVLink: set, fly a step, judge.

    python tools/tune_rates.py [--connect tcp:127.0.0.1:5760] [--speedup 8]
                               [--p 0.09,0.135,0.18] [--d 0.002,0.0036,0.006]
                               [--step-deg 15] [--step-s 2] [--png tune.png] [--json]

Without ``--connect`` it spawns ``quad-sitl run`` itself (tcpin on a free port, no log, a
throw-away state dir, ``--speedup``). One flight: GUIDED take-off to ``--alt`` m, then
ALT_HOLD with the sticks on RC_CHANNELS_OVERRIDE (throttle mid = hold altitude). For every
(ATC_RAT_RLL_P, ATC_RAT_RLL_D) of the grid the gains are set live by PARAM_SET (checked by
the PARAM_VALUE echo), the vehicle settles, and the roll stick makes four steps: 0 -> +A ->
0 -> -A -> 0 with A = ``--step-deg`` (stick = A / ANGLE_MAX of the half range above the dead
band). Everything is timed by the vehicle's clock (ATTITUDE.time_boot_ms, 50 Hz), so results
do not depend on the speedup. Per step: rise time (10 -> 90 % of the step), overshoot (% of
the step), settling time (into and staying inside +-``--band`` % of the step, at least 0.5
deg) and the mean error over the last 20 % of the hold; the table shows the mean of the four
steps and a cost (settling + 20 ms per % overshoot) picks the best point. A point where the
vehicle leaves +-60 deg, drops below half the altitude or disarms is marked unstable; the
baseline gains come back and the loop goes on (after a new take-off if needed).
Prints a rich table and saves a PNG (roll vs the shaped target, NAV_CONTROLLER_OUTPUT.nav_roll).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as M2  # noqa: E402

GUIDED, ALT_HOLD, LAND = 4, 2, 9
IGNORE = 65535


class Vehicle:
    """A pymavlink connection that records ATTITUDE / NAV_CONTROLLER_OUTPUT with sim timestamps."""

    def __init__(self, spec: str, wall_timeout: float, verbose: bool = False):
        self.c = mavutil.mavlink_connection(spec, source_system=255, source_component=190)
        self.verbose = verbose
        self.texts: list[str] = []
        self.timeout = wall_timeout
        self.t_ms = 0                      # vehicle clock (time_boot_ms of the last ATTITUDE)
        self.roll = self.target = 0.0
        self.alt = 0.0
        self.armed = False
        self.mode = -1
        self.trace: list[tuple[float, float, float]] = []   # (t s, roll deg, nav_roll deg)
        self.rc = None                     # override to keep sending: (roll, pitch, thr, yaw) pwm
        self._last_rc_ms = -1e9
        self._last_hb = 0.0
        self.beat()
        if self.wait(lambda m: m.get_type() == "HEARTBEAT", 30) is None:
            raise SystemExit(f"no HEARTBEAT from {spec}")
        for mid, us in ((M2.MAVLINK_MSG_ID_ATTITUDE, 20000), (M2.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, 20000),
                        (M2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100000)):
            self.command(M2.MAV_CMD_SET_MESSAGE_INTERVAL, mid, us)

    def beat(self) -> None:
        self.c.mav.heartbeat_send(M2.MAV_TYPE_GCS, M2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self._last_hb = time.monotonic()

    def pump(self, block=0.05):
        m = self.c.recv_match(blocking=True, timeout=block)
        if time.monotonic() - self._last_hb > 0.5:
            self.beat()
        if m is None:
            return None
        t = m.get_type()
        if t == "ATTITUDE":
            self.t_ms, self.roll = m.time_boot_ms, math.degrees(m.roll)
            self.trace.append((m.time_boot_ms / 1000.0, self.roll, self.target))
            if self.rc is not None and self.t_ms - self._last_rc_ms >= 100:     # every 0.1 s of sim time
                self.c.mav.rc_channels_override_send(1, 1, self.rc[0], self.rc[1], self.rc[2], self.rc[3],
                                                     IGNORE, IGNORE, IGNORE, IGNORE)
                self._last_rc_ms = self.t_ms
        elif t == "NAV_CONTROLLER_OUTPUT":
            self.target = m.nav_roll
        elif t == "GLOBAL_POSITION_INT":
            self.alt = m.relative_alt / 1000.0
        elif t == "STATUSTEXT":
            self.texts.append(m.text)
            if self.verbose:
                print(f"[{self.t_ms / 1000:7.2f}] {m.text}", file=sys.stderr)
        elif t == "HEARTBEAT" and m.get_srcComponent() == 1 and m.type != M2.MAV_TYPE_GCS:
            self.armed = bool(m.base_mode & M2.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = m.custom_mode
        return m

    def wait(self, cond, timeout=None):
        end = time.monotonic() + (timeout or self.timeout)
        while time.monotonic() < end:
            m = self.pump()
            if m is not None and cond(m):
                return m
        return None

    def hold(self, seconds: float) -> None:
        """Let ``seconds`` of vehicle time pass (keeping the RC override alive)."""
        end_ms = self.t_ms + seconds * 1000.0
        deadline = time.monotonic() + self.timeout + seconds * 2
        while self.t_ms < end_ms and time.monotonic() < deadline:
            self.pump()

    def command(self, cmd, *p, timeout=10.0):
        p = list(p) + [0] * (7 - len(p))
        for _ in range(3):
            self.c.mav.command_long_send(1, 1, cmd, 0, *p)
            ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, timeout)
            if ack is not None:
                return ack.result
        return None

    def set_param(self, name: str, value: float) -> bool:
        for _ in range(5):
            self.c.mav.param_set_send(1, 1, name.encode(), float(value), M2.MAV_PARAM_TYPE_REAL32)
            m = self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 3.0)
            if m is not None and math.isclose(m.param_value, value, rel_tol=1e-5, abs_tol=1e-7):
                return True
        return False

    def get_param(self, name: str) -> float:
        self.c.mav.param_request_read_send(1, 1, name.encode(), -1)
        m = self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 10.0)
        if m is None:
            raise SystemExit(f"cannot read {name}")
        return m.param_value


# --- flight ---------------------------------------------------------------------------------
def take_off(v: Vehicle, alt: float) -> None:
    v.rc = None
    v.c.mav.rc_channels_override_send(1, 1, 0, 0, 0, 0, IGNORE, IGNORE, IGNORE, IGNORE)   # release
    for _ in range(40):             # at boot the mode switch (FLTMODE_CH) and the estimator settle first
        if v.mode != GUIDED:
            v.command(M2.MAV_CMD_DO_SET_MODE, 1, GUIDED)
            v.hold(0.3)
        elif v.armed or v.command(M2.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M2.MAV_RESULT_ACCEPTED:
            v.hold(0.1)
            if v.mode == GUIDED and v.armed:
                break
        else:
            v.hold(0.5)
    else:
        raise SystemExit("GUIDED or arming refused: " + "; ".join(v.texts[-3:]))
    if v.command(M2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) != M2.MAV_RESULT_ACCEPTED:
        raise SystemExit("take-off refused: " + "; ".join(v.texts[-3:]))
    end = time.monotonic() + v.timeout
    while v.alt < alt * 0.9 and time.monotonic() < end:
        v.pump()
    if v.alt < alt * 0.9:
        raise SystemExit(f"take-off did not reach {alt} m (at {v.alt:.1f} m)")
    v.rc = (1500, 1500, 1500, 1500)
    v.hold(0.3)
    if v.command(M2.MAV_CMD_DO_SET_MODE, 1, ALT_HOLD) != M2.MAV_RESULT_ACCEPTED:
        raise SystemExit("ALT_HOLD refused")
    v.hold(1.0)


def stick_for(angle_deg: float, p: dict) -> int:
    """RC1 PWM for a roll angle target (RcInput: dead band, then ANGLE_MAX at full stick)."""
    top = p["RC1_TRIM"] + p["RC1_DZ"]
    frac = angle_deg / (p["ANGLE_MAX"] / 100.0)
    span = (p["RC1_MAX"] - top) if frac >= 0 else (p["RC1_TRIM"] - p["RC1_DZ"] - p["RC1_MIN"])
    base = top if frac >= 0 else p["RC1_TRIM"] - p["RC1_DZ"]
    return int(round(base + frac * span)) if frac else int(p["RC1_TRIM"])


def step_metrics(t, y, t0, a0, a1, band_pct) -> dict:
    """Rise (10-90 %), overshoot (%), settling (s) and final error of one step at t0."""
    d = a1 - a0
    sgn = 1.0 if d >= 0 else -1.0
    pts = [(ti - t0, yi) for ti, yi in zip(t, y) if ti >= t0]
    if abs(d) < 1e-6 or len(pts) < 5:
        return {}
    frac = [(ti, (yi - a0) / d) for ti, yi in pts]
    t10 = next((ti for ti, f in frac if f >= 0.1), None)
    t90 = next((ti for ti, f in frac if f >= 0.9), None)
    over = max(0.0, max(sgn * (yi - a1) for _, yi in pts) / abs(d) * 100.0)
    tol = max(abs(d) * band_pct / 100.0, 0.5)
    settle = None
    for i in range(len(pts) - 1, -1, -1):
        if abs(pts[i][1] - a1) > tol:
            settle = pts[i + 1][0] if i + 1 < len(pts) else None
            break
    else:
        settle = 0.0
    tail = [yi for ti, yi in pts if ti >= 0.8 * pts[-1][0]]
    return {"rise_s": None if t10 is None or t90 is None else t90 - t10, "overshoot_pct": over,
            "settle_s": settle, "err_deg": sum(tail) / len(tail) - a1}


def run_point(v: Vehicle, p_gain, d_gain, args, rc_params, alt) -> dict:
    ok = v.set_param("ATC_RAT_RLL_P", p_gain) and v.set_param("ATC_RAT_RLL_D", d_gain)
    row = {"P": p_gain, "D": d_gain, "stable": ok, "steps": []}
    v.hold(args.settle_s)
    start = len(v.trace)
    edges = []
    for a in (args.step_deg, 0.0, -args.step_deg, 0.0):
        prev = 0.0 if not edges else edges[-1][1]
        edges.append((v.t_ms / 1000.0, a, prev))
        v.rc = (stick_for(a, rc_params), 1500, 1500, 1500)
        end_ms = v.t_ms + args.step_s * 1000.0
        while v.t_ms < end_ms:
            if v.pump() is None:
                continue
            if abs(v.roll) > 60 or v.alt < alt * 0.5 or (v.mode == ALT_HOLD and not v.armed):
                row["stable"] = False
                break
        if not row["stable"]:
            break
    v.rc = (1500, 1500, 1500, 1500)
    row["trace"] = v.trace[start:]
    t = [x[0] for x in row["trace"]]
    y = [x[1] for x in row["trace"]]
    for i, (t0, a1, a0) in enumerate(edges):
        t_end = edges[i + 1][0] if i + 1 < len(edges) else t0 + args.step_s
        sel = [(ti, yi) for ti, yi in zip(t, y) if t0 <= ti < t_end]
        row["steps"].append(step_metrics([s[0] for s in sel], [s[1] for s in sel], t0, a0, a1, args.band))
    for k in ("rise_s", "overshoot_pct", "settle_s", "err_deg"):
        vals = [s[k] for s in row["steps"] if s.get(k) is not None]
        row[k] = sum(vals) / len(vals) if vals and len(vals) == len(row["steps"]) else None
    row["cost"] = (row["settle_s"] + 0.02 * row["overshoot_pct"]) if row["stable"] and row["settle_s"] is not None \
        and row["overshoot_pct"] is not None else math.inf
    return row


# --- reporting ------------------------------------------------------------------------------
def print_table(rows, best) -> None:
    from rich.console import Console
    from rich.table import Table

    tab = Table(title="Roll rate PID sweep (mean of 4 roll steps, ALT_HOLD)")
    for col in ("RLL_P", "RLL_D", "rise ms", "overshoot %", "settling ms", "error deg", "verdict"):
        tab.add_column(col, justify="right")
    fmt = lambda x, k=1.0, f="{:.0f}": "-" if x is None else f.format(x * k)  # noqa: E731
    for r in rows:
        verdict = ("[red]unstable[/]" if not r["stable"] else "[bold green]best[/]" if r is best else
                   "[yellow]no settling[/]" if r["settle_s"] is None else "ok")
        tab.add_row(f"{r['P']:.4g}", f"{r['D']:.4g}", fmt(r["rise_s"], 1000), fmt(r["overshoot_pct"], 1, "{:.1f}"),
                    fmt(r["settle_s"], 1000), fmt(r["err_deg"], 1, "{:+.2f}"), verdict)
    Console().print(tab)


def plot(rows, ps, ds, path: Path, step_deg: float) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(ps), len(ds), figsize=(3.2 * len(ds) + 1, 2.4 * len(ps) + 1), squeeze=False,
                             sharex=True, sharey=True)
    for r in rows:
        ax = axes[ps.index(r["P"])][ds.index(r["D"])]
        if r["trace"]:
            t0 = r["trace"][0][0]
            ax.plot([x[0] - t0 for x in r["trace"]], [x[2] for x in r["trace"]], "k--", lw=0.8, label="target")
            ax.plot([x[0] - t0 for x in r["trace"]], [x[1] for x in r["trace"]], "C0" if r["stable"] else "C3",
                    lw=1.0, label="roll")
        ax.set_title(f"P {r['P']:.4g}  D {r['D']:.4g}" + ("" if r["stable"] else "  UNSTABLE"), fontsize=8)
        ax.set_ylim(-2 * step_deg, 2 * step_deg)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.supxlabel("s (vehicle time)")
    fig.supylabel("roll deg")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- main -----------------------------------------------------------------------------------
def spawn(speedup: str, state_dir: str):
    cmd = [sys.executable, "-m", "quad_sitl", "run", "--master", "tcpin:127.0.0.1:0", "--out", "none", "--no-log",
           "--speedup", speedup, "--state-dir", state_dir, "--wipe"]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        line = proc.stdout.readline()
        m = re.search(r"tcpin:127\.0\.0\.1:(\d+)", line or "")
        if m:
            return proc, f"tcp:127.0.0.1:{m.group(1)}"
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise SystemExit("quad-sitl run did not start: " + (proc.stderr.read() if proc.stderr else ""))


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", help="a running quad-sitl (pymavlink string, e.g. tcp:127.0.0.1:5760)")
    ap.add_argument("--speedup", default="8", help="speedup of the spawned quad-sitl run (number or max)")
    ap.add_argument("--p", type=floats, default=floats("0.09,0.135,0.18"), help="ATC_RAT_RLL_P values")
    ap.add_argument("--d", type=floats, default=floats("0.002,0.0036,0.006"), help="ATC_RAT_RLL_D values")
    ap.add_argument("--step-deg", type=float, default=15.0)
    ap.add_argument("--step-s", type=float, default=2.0, help="hold of each step (vehicle seconds)")
    ap.add_argument("--settle-s", type=float, default=1.5, help="hover after a gain change (vehicle s)")
    ap.add_argument("--band", type=float, default=5.0, help="settling band, %% of the step")
    ap.add_argument("--alt", type=float, default=10.0, help="hover altitude m")
    ap.add_argument("--png", default="tune_rates.png")
    ap.add_argument("--json", action="store_true", help="also print the results as JSON")
    ap.add_argument("--wall-timeout", type=float, default=120.0)
    ap.add_argument("--verbose", action="store_true", help="print the vehicle's STATUSTEXTs")
    args = ap.parse_args(argv)
    proc = tmp = None
    if args.connect:
        spec = args.connect
    else:
        tmp = tempfile.TemporaryDirectory(prefix="tune_rates_")
        proc, spec = spawn(args.speedup, tmp.name)
    try:
        v = Vehicle(spec, args.wall_timeout, args.verbose)
        rc_params = {n: v.get_param(n) for n in ("RC1_MIN", "RC1_MAX", "RC1_TRIM", "RC1_DZ", "ANGLE_MAX")}
        base = {n: v.get_param(n) for n in ("ATC_RAT_RLL_P", "ATC_RAT_RLL_D")}
        take_off(v, args.alt)
        rows = []
        for pg in args.p:
            for dg in args.d:
                if not v.armed or v.alt < args.alt * 0.5:
                    take_off(v, args.alt)
                row = run_point(v, pg, dg, args, rc_params, args.alt)
                rows.append(row)
                if not row["stable"]:
                    v.set_param("ATC_RAT_RLL_P", base["ATC_RAT_RLL_P"])
                    v.set_param("ATC_RAT_RLL_D", base["ATC_RAT_RLL_D"])
                    v.hold(2.0)
        for n, val in base.items():
            v.set_param(n, val)
        v.rc = None
        v.command(M2.MAV_CMD_DO_SET_MODE, 1, LAND)
    finally:
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
        if tmp is not None:
            tmp.cleanup()
    best = min(rows, key=lambda r: r["cost"]) if rows else None
    print_table(rows, best if best is not None and math.isfinite(best["cost"]) else None)
    plot(rows, args.p, args.d, Path(args.png), args.step_deg)
    print(f"plot: {args.png}")
    if args.json:
        print(json.dumps([{k: r[k] for k in ("P", "D", "stable", "rise_s", "overshoot_pct", "settle_s", "err_deg",
                                             "cost")} for r in rows], default=str))
    return 0 if rows and any(r["stable"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
