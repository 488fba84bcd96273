#!/usr/bin/env python3
"""Hostile traffic against `quad-sitl run`: does a well-behaved ground station keep its speed
and heartbeats, and does the emulator's memory stay put?

    python tools/bench_fuzz.py [--seconds 60] [--speedups max,1] [--seed 1] [--json]

Per speedup: `quad-sitl run --speedup S` with a TCP and a UDP listener (the attacker's targets)
and a udpout to a pymavlink ground station, which heartbeats, asks for EXTRA1 at 4 Hz and
measures, in windows of 5 s wall time, the sim speed (ATTITUDE.time_boot_ms against wall time)
and the HEARTBEAT rate it receives; the emulator's CPU time per sim second comes from
/proc/PID/stat. Phases: quiet (baseline), ``--seconds`` of tools/fuzz_mix.py
at full rate on UDP and TCP, then 15 s after it stopped (silent peers expire after 10 s). RSS
(VmRSS, and the peak VmHWM) is read from /proc at the start and end of the attack.
The attacker is a separate process on the same (2-core, shared) machine, so it takes CPU the
emulator would otherwise have; the figures say what the emulator keeps despite that.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sitl_process import SitlRun, free_port, gcs, rss_kb, wait_heartbeat  # noqa: E402

WINDOW_S = 5.0
QUIET_S = 15.0
AFTER_S = 15.0


class Gcs:
    """The well-behaved client: 1 Hz heartbeats, EXTRA1 at 4 Hz, windows of speed / heartbeat rate."""

    def __init__(self, port: int):
        self.m = gcs(f"udpin:127.0.0.1:{port}")
        self._hb_sent = 0.0

    def start(self) -> None:
        wait_heartbeat(self.m)
        self.m.mav.request_data_stream_send(1, 1, 10, 4, 1)      # EXTRA1 (ATTITUDE) at 4 Hz

    def window(self, seconds: float) -> dict:
        end, hbs, first, last = time.monotonic() + seconds, 0, None, None
        while time.monotonic() < end:
            if time.monotonic() - self._hb_sent >= 1.0:
                self.m.mav.heartbeat_send(6, 8, 0, 0, 0)
                self._hb_sent = time.monotonic()
            msg = self.m.recv_match(type=["HEARTBEAT", "ATTITUDE"], blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != 1:
                continue
            if msg.get_type() == "HEARTBEAT":
                hbs += 1
            else:
                sample = (time.monotonic(), msg.time_boot_ms)
                first = first or sample
                last = sample
        ok = first and last and last[0] > first[0]
        speed = (last[1] - first[1]) * 1e-3 / (last[0] - first[0]) if ok else 0.0
        return {"speed": round(speed, 2), "hb_hz": round(hbs / seconds, 2),
                "sim_s": (last[1] - first[1]) * 1e-3 if ok else 0.0}

    def phase(self, seconds: float, pid: int) -> dict:
        cpu0 = cpu_s(pid)
        windows = [self.window(WINDOW_S) for _ in range(max(1, int(seconds // WINDOW_S)))]
        sim_s = sum(w["sim_s"] for w in windows)
        out = summary(windows)
        out["cpu_ms_per_sim_s"] = round(1e3 * (cpu_s(pid) - cpu0) / sim_s, 1) if sim_s else None
        out["windows"] = [{k: w[k] for k in ("speed", "hb_hz")} for w in windows]
        return out


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process (all its threads), from /proc/PID/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2] if xs else 0.0


def summary(windows: list[dict]) -> dict:
    return {"speed_median": median([w["speed"] for w in windows]), "speed_min": min(w["speed"] for w in windows),
            "hb_hz_median": median([w["hb_hz"] for w in windows]), "hb_hz_min": min(w["hb_hz"] for w in windows)}


def run_one(speedup: str, seconds: float, seed: int, quiet_s: float = QUIET_S) -> dict:
    tcp, udp, out = free_port(socket.SOCK_STREAM), free_port(), free_port()
    with tempfile.TemporaryDirectory() as d:
        run = SitlRun(Path(d), "--master", f"tcpin:127.0.0.1:{tcp}", "--master", f"udpin:127.0.0.1:{udp}",
                      "--out", f"udpout:127.0.0.1:{out}", "--no-log", speedup=speedup)
        try:
            client = Gcs(out)
            client.start()
            quiet = client.phase(quiet_s, run.pid)
            rss0 = rss_kb(run.pid)
            attacker = subprocess.Popen([sys.executable, str(Path(__file__).with_name("fuzz_mix.py")),
                                         "--udp", f"127.0.0.1:{udp}", "--tcp", f"127.0.0.1:{tcp}",
                                         "--seconds", str(seconds), "--seed", str(seed), "--json"],
                                        stdout=subprocess.PIPE, text=True)
            attack = client.phase(seconds, run.pid)
            sent = json.loads(attacker.communicate(timeout=60)[0])
            rss1, peak = rss_kb(run.pid), rss_kb(run.pid, "VmHWM")
            after = client.phase(AFTER_S, run.pid)
        finally:
            run.stop()
    return {"speedup": speedup, "quiet": quiet, "attack": attack, "after": after, "rss_kb_start": rss0, "rss_kb_end": rss1, "rss_growth_kb": rss1 - rss0,
            "rss_peak_kb": peak, "sent": {k: {kk: vv for kk, vv in v.items() if kk != "kinds"} for k, v in sent.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="length of the attack (default 60)")
    ap.add_argument("--speedups", default="max,1", help="comma-separated --speedup values (default max,1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quiet-s", type=float, default=QUIET_S, help="baseline before the attack (default 15)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    results = [run_one(s.strip(), a.seconds, a.seed, a.quiet_s) for s in a.speedups.split(",")]
    if a.json:
        print(json.dumps(results))
        return 0
    for r in results:
        q, t, f = r["quiet"], r["attack"], r["after"]
        print(f"--speedup {r['speedup']}: speed quiet {q['speed_median']}x, under attack {t['speed_median']}x "
              f"(min {t['speed_min']}x, {100 * t['speed_median'] / q['speed_median']:.0f} % of quiet), "
              f"after {f['speed_median']}x; heartbeats quiet {q['hb_hz_median']} Hz, attack {t['hb_hz_median']} Hz "
              f"(min {t['hb_hz_min']}); CPU per sim s quiet {q['cpu_ms_per_sim_s']} ms, attack {t['cpu_ms_per_sim_s']} ms, "
              f"after {f['cpu_ms_per_sim_s']} ms; RSS {r['rss_kb_start'] / 1024:.1f} -> {r['rss_kb_end'] / 1024:.1f} MB "
              f"(+{r['rss_growth_kb'] / 1024:.1f} MB, peak {r['rss_peak_kb'] / 1024:.1f} MB); sent {r['sent']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
