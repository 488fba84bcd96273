#!/usr/bin/env python3
"""Full parameter download over loopback: PARAM protocol (target < 100 ms) and MAVFTP (< 50 ms).

    python tools/bench_params.py [--repeat 10] [--speedup 1] [--json] [--no-ftp]

PARAM protocol: the emulator (Simulation + MavlinkServer with udpin and tcpin listeners,
paced at ``--speedup``, 1 = real time as a real vehicle) runs in this process; the ground
station is a separate process (its own GIL) with pymavlink: HEARTBEAT, then per run one
PARAM_REQUEST_LIST and the time until every index 0..N-1 has arrived (the banner and the
per-tick pacing included; duplicates or a missing index fail the run). Values are checked
against the store. MAVFTP: tools/bench_param_download.py (``@PARAM/param.pck?withdefaults=1``,
burst read + decode) is run and its figures quoted, so there is one MAVFTP benchmark.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TARGET_PARAM_MS, TARGET_FTP_MS = 100, 50


def client(spec: str, repeat: int) -> dict:
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    c = mavutil.mavlink_connection(spec, source_system=255, source_component=190)
    c.mav.heartbeat_send(6, 8, 0, 0, 0)
    if c.wait_heartbeat(timeout=10) is None:
        raise SystemExit("no HEARTBEAT")
    runs, values = [], {}
    for _ in range(repeat):
        while c.recv_match(blocking=False) is not None:      # drain
            pass
        got, count, dup = {}, None, 0
        t = time.perf_counter()
        c.mav.param_request_list_send(1, 1)
        deadline = t + 10
        while (count is None or len(got) < count) and time.perf_counter() < deadline:
            m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
            if m is None or m.param_index == 65535:
                continue
            count = m.param_count
            dup += m.param_index in got
            got[m.param_index] = (m.param_id, m.param_value)
        ms = (time.perf_counter() - t) * 1e3
        complete = count is not None and sorted(got) == list(range(count)) and dup == 0
        runs.append({"ms": ms, "params": len(got), "complete": complete})
        values = {name: v for name, v in got.values()}
        c.mav.heartbeat_send(6, 8, 0, 0, 0)
        time.sleep(0.05)
    return {"runs": runs, "values": values}


class Emulator:
    def __init__(self, speedup):
        from quad_sitl.link.server import MavlinkServer
        from quad_sitl.loop import Pacer, Simulation
        from quad_sitl.params.store import ParamStore

        self.sim = Simulation(params=ParamStore(), seed=1)
        self.server = MavlinkServer(self.sim, ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"])
        self.ports = {"udp": self.server.endpoints[0].port, "tcp": self.server.endpoints[1].port}
        self._pacer, self._stop = Pacer(speedup), threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop.is_set():
            self.sim.tick()
            self._pacer.pace(self.sim.time_us)

    def close(self):
        self._stop.set()
        self.thread.join(5)
        self.server.close()
        self.sim.close()


def bench_param(repeat: int, speedup) -> dict:
    from quad_sitl.params.store import float32

    emu = Emulator(speedup)
    out = {}
    try:
        store = emu.sim.params
        for kind, spec in (("udp", f"udpout:127.0.0.1:{emu.ports['udp']}"), ("tcp", f"tcp:127.0.0.1:{emu.ports['tcp']}")):
            p = subprocess.run([sys.executable, __file__, "--client", spec, str(repeat)], capture_output=True,
                               text=True, timeout=120)
            if p.returncode != 0:
                raise SystemExit(f"client failed: {p.stderr.strip()[-800:]}")
            r = json.loads(p.stdout.strip().splitlines()[-1])
            ms = [x["ms"] for x in r["runs"]]
            out[kind] = {"median_ms": round(statistics.median(ms), 1), "min_ms": round(min(ms), 1),
                         "max_ms": round(max(ms), 1), "runs": len(ms),
                         "all_complete": all(x["complete"] for x in r["runs"]),
                         "values_ok": r["values"] == {n: float32(v) for n, v in store.items()}}
        out["params"] = store.count
        out["server_stats"] = dict(emu.server.protocol("params").stats)
    finally:
        emu.close()
    return out


def bench_ftp(repeat: int, speedup) -> dict | None:
    script = ROOT / "tools" / "bench_param_download.py"
    if not script.exists():
        return None
    p = subprocess.run([sys.executable, str(script), "--repeat", str(repeat), "--speedup", str(speedup or 1), "--json"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    if p.returncode != 0:
        return {"error": p.stderr.strip()[-500:] or p.stdout.strip()[-500:]}
    text = p.stdout[p.stdout.index("{"):]
    return json.loads(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--no-ftp", action="store_true", help="skip the MAVFTP benchmark")
    ap.add_argument("--client", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.client:
        print(json.dumps(client(a.client[0], int(a.client[1]))))
        return 0
    report = {"param_protocol": bench_param(a.repeat, a.speedup), "target_param_ms": TARGET_PARAM_MS}
    if not a.no_ftp:
        report["mavftp"] = bench_ftp(a.repeat, a.speedup)
        report["target_ftp_ms"] = TARGET_FTP_MS
    pp = report["param_protocol"]
    ok = all(pp[k]["all_complete"] and pp[k]["values_ok"] and pp[k]["median_ms"] < TARGET_PARAM_MS
             for k in ("udp", "tcp"))
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        for k in ("udp", "tcp"):
            v = pp[k]
            print(f"PARAM protocol {k}: median {v['median_ms']:6.1f} ms  min {v['min_ms']:6.1f}  max {v['max_ms']:6.1f}"
                  f"  ({pp['params']} params, {v['runs']} runs, complete {v['all_complete']}, values ok "
                  f"{v['values_ok']}; target < {TARGET_PARAM_MS} ms)")
        ftp = report.get("mavftp")
        if ftp and "ms" in ftp:
            for k, v in ftp["ms"].items():
                print(f"MAVFTP {k}: median {v['median_ms']:6.1f} ms  min {v['min_ms']:6.1f}  max {v['max_ms']:6.1f}"
                      f"  (target < {TARGET_FTP_MS} ms)")
        elif ftp:
            print(f"MAVFTP: {ftp}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
