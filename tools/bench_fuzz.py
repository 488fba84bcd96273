#!/usr/bin/env python3
"""Hostile traffic against `quad-sitl run`: does a well-behaved ground station keep its speed
and heartbeats, and does the emulator's memory stay put?

    python tools/bench_fuzz.py [--seconds 60] [--cycles 3] [--speedups max,1] [--seed 1] [--no-pin]
                                [--attacker fuzz|busy|sink] [--json]

Per speedup: `quad-sitl run --speedup S` with a TCP and a UDP listener (the attacker's targets)
and a udpout to a pymavlink ground station, which heartbeats, asks for EXTRA1 at 4 Hz and
measures, in windows of 5 s wall time, the sim speed (ATTITUDE.time_boot_ms against wall time)
and the HEARTBEAT rate it receives; the emulator's CPU time per sim second comes from
/proc/PID/stat (user + system, all threads: what psutil reports). One run alternates
``--cycles`` quiet and attacked phases of ``--seconds / --cycles`` each (tools/fuzz_mix.py at
full rate on UDP and TCP, paused with SIGSTOP between attacks; 2 s settle before each phase),
so a drift in the machine's load hits both; then 15 s after it stopped (silent peers expire
after 10 s). RSS (VmRSS, and the peak VmHWM) is read from /proc before the first attack and at
the end. With 2 or more CPUs the emulator is pinned to the first and the attacker and the ground
station to the second (``--no-pin``: anywhere), so the attacker does not take the emulator's core
and CPU per sim second compares like with like.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sitl_process import SitlRun, free_port, gcs, rss_kb, wait_heartbeat  # noqa: E402

WINDOW_S = 5.0
AFTER_S = 15.0
SETTLE_S = 2.0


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
        user0, sys0 = cpu_split_s(pid)
        windows = [self.window(WINDOW_S) for _ in range(max(1, int(seconds // WINDOW_S)))]
        sim_s = sum(w["sim_s"] for w in windows)
        out = summary(windows)
        user1, sys1 = cpu_split_s(pid)
        per_sim = (lambda d: round(1e3 * d / sim_s, 1) if sim_s else None)  # noqa: E731
        out["cpu_ms_per_sim_s"] = per_sim(user1 - user0 + sys1 - sys0)
        out["sys_ms_per_sim_s"] = per_sim(sys1 - sys0)     # the kernel's share: socket reads, wake-ups
        out["windows"] = [{k: w[k] for k in ("speed", "hb_hz")} for w in windows]
        return out


def cpu_split_s(pid: int) -> tuple[float, float]:
    """User and system CPU time of a process (all its threads), from /proc/PID/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    tick = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / tick, int(fields[12]) / tick


def median(xs):
    xs = sorted(xs)
    return xs[len(xs) // 2] if xs else 0.0


def summary(windows: list[dict]) -> dict:
    return {"speed_median": median([w["speed"] for w in windows]), "speed_min": min(w["speed"] for w in windows),
            "hb_hz_median": median([w["hb_hz"] for w in windows]), "hb_hz_min": min(w["hb_hz"] for w in windows)}


def merged(phases: list[dict]) -> dict:
    """The phases of one kind (quiet or attack) together: medians over their windows and CPU."""
    windows = [w for p in phases for w in p["windows"]]
    out = summary(windows)
    for key in ("cpu_ms_per_sim_s", "sys_ms_per_sim_s"):
        out[key] = median([p[key] for p in phases if p[key] is not None])
    out["phases"] = phases
    return out


def pin(pid: int, cpu: int | None) -> None:
    if cpu is not None:
        os.sched_setaffinity(pid, {cpu})


BUSY_LOOP = "import time\nend = time.time() + float(__import__('sys').argv[1])\nwhile time.time() < end: pass\nprint('{}')"


def run_one(speedup: str, seconds: float, seed: int, cycles: int = 3, pinned: bool = True,
            attacker_kind: str = "fuzz") -> dict:
    cpus = sorted(os.sched_getaffinity(0))
    emu_cpu, other_cpu = (cpus[0], cpus[1]) if pinned and len(cpus) >= 2 else (None, None)
    phase_s = max(WINDOW_S, seconds / cycles)
    tcp, udp, out = free_port(socket.SOCK_STREAM), free_port(), free_port()
    with tempfile.TemporaryDirectory() as d:
        run = SitlRun(Path(d), "--master", f"tcpin:127.0.0.1:{tcp}", "--master", f"udpin:127.0.0.1:{udp}",
                      "--out", f"udpout:127.0.0.1:{out}", "--no-log", speedup=speedup)
        attacker = sink = None
        try:
            pin(run.pid, emu_cpu)
            pin(0, other_cpu)
            client = Gcs(out)
            client.start()
            client.phase(SETTLE_S, run.pid)
            rss0 = rss_kb(run.pid)
            total_s = cycles * 2 * (phase_s + SETTLE_S) + 5
            if attacker_kind == "busy":      # the control: the other core busy, no traffic at all
                argv = [sys.executable, "-c", BUSY_LOOP, str(total_s)]
            elif attacker_kind == "sink":    # the control: the same UDP flood to a socket nobody reads
                sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sink.bind(("127.0.0.1", 0))
                argv = [sys.executable, str(Path(__file__).with_name("fuzz_mix.py")), "--udp",
                        f"127.0.0.1:{sink.getsockname()[1]}", "--seconds", str(total_s), "--seed", str(seed), "--json"]
            else:
                argv = [sys.executable, str(Path(__file__).with_name("fuzz_mix.py")), "--udp", f"127.0.0.1:{udp}",
                        "--tcp", f"127.0.0.1:{tcp}", "--seconds", str(total_s), "--seed", str(seed), "--json"]
            attacker = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
            pin(attacker.pid, other_cpu)
            quiet, attack = [], []
            for _ in range(cycles):
                attacker.send_signal(signal.SIGSTOP)
                client.window(SETTLE_S)
                quiet.append(client.phase(phase_s, run.pid))
                attacker.send_signal(signal.SIGCONT)
                client.window(SETTLE_S)
                attack.append(client.phase(phase_s, run.pid))
            sent = json.loads(attacker.communicate(timeout=total_s + 60)[0])
            rss1, peak = rss_kb(run.pid), rss_kb(run.pid, "VmHWM")
            after = client.phase(AFTER_S, run.pid)
        finally:
            if attacker is not None and attacker.poll() is None:
                attacker.send_signal(signal.SIGCONT)
                attacker.kill()
            if sink is not None:
                sink.close()
            run.stop()
    pairs = [round(a["cpu_ms_per_sim_s"] / q["cpu_ms_per_sim_s"], 3) for q, a in zip(quiet, attack)
             if q["cpu_ms_per_sim_s"] and a["cpu_ms_per_sim_s"]]
    return {"speedup": speedup, "attacker": attacker_kind, "pinned": emu_cpu is not None, "phase_s": phase_s, "quiet": merged(quiet),
            "attack": merged(attack), "cpu_ratio_per_cycle": pairs, "after": after, "rss_kb_start": rss0,
            "rss_kb_end": rss1, "rss_growth_kb": rss1 - rss0, "rss_peak_kb": peak,
            "sent": {k: {kk: vv for kk, vv in v.items() if kk != "kinds"} for k, v in sent.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="attacked time in all (default 60)")
    ap.add_argument("--cycles", type=int, default=3, help="quiet/attack alternations (default 3)")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the emulator and the attacker to different CPUs")
    ap.add_argument("--speedups", default="max,1", help="comma-separated --speedup values (default max,1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--attacker", choices=("fuzz", "busy", "sink"), default="fuzz",
                    help="fuzz: tools/fuzz_mix.py; busy: a CPU loop on the attacker's core and no traffic, the "
                         "control that shows what the other core's load alone costs the emulator; sink: the same "
                         "UDP flood to a loopback socket nobody reads (the emulator sees none of it): what the "
                         "machine's network work alone costs it")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    results = [run_one(s.strip(), a.seconds, a.seed, a.cycles, not a.no_pin, a.attacker) for s in a.speedups.split(",")]
    if a.json:
        print(json.dumps(results))
        return 0
    for r in results:
        q, t, f = r["quiet"], r["attack"], r["after"]
        print(f"--speedup {r['speedup']}, attacker {r['attacker']}: speed quiet {q['speed_median']}x, under attack {t['speed_median']}x "
              f"(min {t['speed_min']}x, {100 * t['speed_median'] / q['speed_median']:.0f} % of quiet), "
              f"{'pinned' if r['pinned'] else 'not pinned'}, {len(r['cpu_ratio_per_cycle'])} cycles of {r['phase_s']:g} s; "
              f"after {f['speed_median']}x; heartbeats quiet {q['hb_hz_median']} Hz, attack {t['hb_hz_median']} Hz "
              f"(min {t['hb_hz_min']}); CPU per sim s quiet {q['cpu_ms_per_sim_s']} ms, attack {t['cpu_ms_per_sim_s']} ms, "
              f"after {f['cpu_ms_per_sim_s']} ms (of it system: quiet {q['sys_ms_per_sim_s']}, attack {t['sys_ms_per_sim_s']} ms); attack/quiet per cycle {r['cpu_ratio_per_cycle']}; RSS {r['rss_kb_start'] / 1024:.1f} -> {r['rss_kb_end'] / 1024:.1f} MB "
              f"(+{r['rss_growth_kb'] / 1024:.1f} MB, peak {r['rss_peak_kb'] / 1024:.1f} MB); sent {r['sent']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
