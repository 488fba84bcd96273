#!/usr/bin/env python3
"""Full parameter download through MAVFTP ``@PARAM/param.pck?withdefaults=1``, in ms.

    python tools/bench_param_download.py [--repeat 10] [--speedup 1] [--json]

The emulator (sim + MavlinkServer on udpin, paced at ``--speedup``) runs in this process; each
download is a fresh client process over UDP loopback: the lean pymavlink MAVFTP client of
bench_log_download.py (open, burst read, EOF) and pymavlink.mavftp.MAVFTP.cmd_getparams. The
time runs from the OpenFileRO request to the decoded table (MAVProxy's decoder; every value
is checked against the store). Target: < 50 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_log_download as bl  # noqa: E402

PATH = "@PARAM/param.pck?withdefaults=1"


def client_lean(port: int, out: str) -> dict:
    from MAVProxy.modules.lib.param_ftp import ftp_param_decode

    r = bl.client_ftp(port, PATH, out, 239, 10.0)
    t = time.perf_counter()
    pdata = ftp_param_decode(Path(out).read_bytes())
    decode_s = time.perf_counter() - t
    return {"client": "lean pymavlink", "ms": (r["seconds"] + decode_s) * 1e3, "bytes": r["bytes"],
            "params": len(pdata.params) if pdata else 0}


def client_mavftp(port: int, out: str) -> dict:
    import logging

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavftp, mavutil

    logging.disable(logging.WARNING)
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    m.port.bind(("127.0.0.1", bl.LOCAL_PORT))
    m.mav.heartbeat_send(6, 8, 0, 0, 0)
    if m.wait_heartbeat(timeout=10) is None:
        raise SystemExit("no HEARTBEAT from the emulator")
    ftp = mavftp.MAVFTP(m, m.target_system, m.target_component)   # sends ResetSessions (not timed)
    got = []
    t = time.perf_counter()
    ftp.cmd_get([PATH], callback=lambda fh: got.append(mavftp.MAVFTP.ftp_param_decode(fh.read())))
    ret = ftp.process_ftp_reply("OpenFileRO", timeout=10)
    ms = (time.perf_counter() - t) * 1e3
    if ret.error_code != 0 or not got or got[0] is None:
        raise SystemExit(f"param.pck download failed: {ret.error_code}")
    Path(out).write_text(json.dumps([[n.decode(), v] for n, v, _ in got[0].params]))
    return {"client": "pymavlink.mavftp", "ms": ms, "params": len(got[0].params)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--client", nargs=4, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.client:
        bl.LOCAL_PORT = int(a.client.pop())
        kind, port, out = a.client
        print(json.dumps((client_lean if kind == "lean" else client_mavftp)(int(port), out)))
        return 0

    import subprocess

    from quad_sitl.params.store import float32

    results = []
    with tempfile.TemporaryDirectory(prefix="bench_params_") as tmp:
        emu = bl.Emulator(Path(tmp) / "logs", a.speedup)
        try:
            store = emu.sim.params
            local = {kind: bl.free_udp_port() for kind in ("lean", "mavftp")}   # udpin serves <= 16 peers
            for i in range(a.repeat):
                for kind in ("lean", "mavftp"):
                    out = str(Path(tmp) / f"{kind}{i}.out")
                    cmd = [sys.executable, str(Path(__file__).resolve()), "--client", kind, str(emu.port), out,
                           str(local[kind])]
                    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
                    if p.returncode != 0:
                        raise SystemExit(f"client failed: {p.stderr.strip()[-800:]}")
                    r = json.loads(p.stdout.strip().splitlines()[-1])
                    if kind == "mavftp":   # every value must be the store's
                        values = dict(json.loads(Path(out).read_text()))
                        r["values_ok"] = all(values[n] == float32(v) for n, v in store.items())
                    results.append(r)
            stats = dict(emu.server.protocol("ftp").stats)
            count = store.count
        finally:
            emu.close()
    summary = {}
    for r in results:
        summary.setdefault(r["client"], []).append(r["ms"])
    summary = {k: {"median_ms": round(statistics.median(v), 1), "min_ms": round(min(v), 1),
                   "max_ms": round(max(v), 1)} for k, v in summary.items()}
    ok = all(r["params"] == count and r.get("values_ok", True) for r in results)
    report = {"params": count, "runs": len(results), "ms": summary, "target_ms": 50, "all_values_ok": ok,
              "param_pck_opens": stats.get("opened:@PARAM/param.pck", 0)}
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        for k, v in summary.items():
            print(f"{k:18s} median {v['median_ms']:6.1f} ms  min {v['min_ms']:6.1f}  max {v['max_ms']:6.1f}"
                  f"  ({count} params, target < 50 ms)")
        print(f"all decoded tables complete and equal to the store: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
