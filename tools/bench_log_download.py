#!/usr/bin/env python3
"""Log download throughput: LOG_REQUEST_DATA/LOG_DATA and MAVFTP burst read, MB/s.

    python tools/bench_log_download.py [--mb 3] [--speedup 1] [--burst 239] [--repeat 3] [--json]

A flat-out simulation first writes a real DataFlash log of at least ``--mb`` MB (log 1).
Then the emulator runs in this process (sim + MavlinkServer on ``udpin:127.0.0.1:PORT``,
paced at ``--speedup``, its flight logger writing log 2 meanwhile) and a pymavlink client in
a separate process downloads log 1 over UDP loopback: once with LOG_REQUEST_DATA (re-asking
for gaps like MAVProxy), once with pymavlink's MAVFTP (``/logs/00000001.BIN``, burst reads).
Both copies must be byte-identical to the file. Targets: LOG_DATA >= 2 MB/s, MAVFTP >= 5 MB/s.

UDP has no back-pressure: a client that is not scheduled for ~20 ms overflows its default
receive buffer (~200 kB) and loses datagrams; the server then slows down (file_serving.Pacer)
and the client re-asks. ``--rcvbuf 4194304`` gives the clients a buffer that rides out such
pauses, which shows what the server itself sustains.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

MB = 1e6
RCVBUF = 0       # client UDP receive buffer (bytes); 0 = the OS default (--rcvbuf)
LOCAL_PORT = 0   # client UDP port: one per client kind, so repeated runs reuse one server link


# --- the clients (each runs in its own process) ----------------------------------------------
class Client:
    """A pymavlink MAVLink 2 parser/encoder on a plain UDP socket, heartbeating at 2 Hz.

    Lean on purpose: mavutil's recv_match costs more per message than the emulator spends
    sending it, so a benchmark through it measures the client."""

    def __init__(self, port: int):
        import socket

        from pymavlink.dialects.v20 import ardupilotmega as mavlink2

        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if RCVBUF:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
        self.sock.bind(("127.0.0.1", LOCAL_PORT))
        self.sock.connect(("127.0.0.1", port))
        self.sock.settimeout(0.02)
        self.mav = mavlink2.MAVLink(self, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.last_hb = 0.0
        self.target = None
        t_end = time.time() + 10
        while self.target is None:
            if time.time() > t_end:
                raise SystemExit("no HEARTBEAT from the emulator")
            for m in self.recv():
                if m.get_type() == "HEARTBEAT":
                    self.target = (m.get_srcSystem(), m.get_srcComponent())

    def write(self, buf) -> None:
        self.sock.send(buf)

    def recv(self) -> list:
        now = time.time()
        if now - self.last_hb > 0.5:
            self.last_hb = now
            self.mav.heartbeat_send(6, 8, 0, 0, 0)
        try:
            data = self.sock.recv(65536)
        except (TimeoutError, OSError):
            return []
        return self.mav.parse_buffer(data) or []


def client_logdata(port: int, log_id: int, out: str, timeout: float) -> dict:
    c = Client(port)
    ts, tc = c.target
    c.mav.log_request_list_send(ts, tc, 0, 0xFFFF)
    size, t_end = None, time.time() + 10
    while size is None:
        if time.time() > t_end:
            raise SystemExit(f"no LOG_ENTRY for log {log_id}")
        size = next((m.size for m in c.recv() if m.get_type() == "LOG_ENTRY" and m.id == log_id), None)
    buf, have, nblocks, requests = bytearray(size), set(), (size + 89) // 90, 1
    start = last_rx = time.time()
    c.mav.log_request_data_send(ts, tc, log_id, 0, 0xFFFFFFFF)
    while len(have) < nblocks:
        now = time.time()
        if now - start > timeout:
            raise SystemExit(f"LOG_DATA timeout with {len(have)}/{nblocks} blocks")
        got = False
        for m in c.recv():
            if m.get_type() == "LOG_DATA" and m.id == log_id:
                got = True
                if m.count:
                    buf[m.ofs:m.ofs + m.count] = bytes(m.data[:m.count])
                    have.add(m.ofs // 90)
        if got:
            last_rx = now
        elif now - last_rx > 0.2:   # re-ask for up to 20 missing runs, as MAVProxy does
            missing = set(range(nblocks)) - have
            for first in sorted(b for b in missing if b - 1 not in missing)[:20]:
                n = 1
                while first + n in missing:
                    n += 1
                c.mav.log_request_data_send(ts, tc, log_id, first * 90, n * 90)
                requests += 1
            last_rx = now
    dt = time.time() - start
    c.mav.log_request_end_send(ts, tc)
    Path(out).write_bytes(bytes(buf))
    return {"method": "LOG_DATA", "client": "lean pymavlink", "bytes": size, "seconds": dt,
            "requests": requests}


def client_ftp(port: int, path: str, out: str, burst: int, timeout: float) -> dict:
    """OpenFileRO, BurstReadFile, gap ReadFiles, TerminateSession (the MAVProxy algorithm)."""
    import struct

    hdr = struct.Struct("<HBBBBBBI")
    c = Client(port)
    ts, tc = c.target
    seq, session = 0, 7

    def send(opcode, size=0, offset=0, data=b""):
        nonlocal seq
        seq = (seq + 1) & 0xFFFF
        payload = (hdr.pack(seq, session, opcode, size, 0, 0, 0, offset) + data).ljust(251, b"\0")
        c.mav.file_transfer_protocol_send(0, ts, tc, payload)

    def replies():
        for m in c.recv():
            if m.get_type() == "FILE_TRANSFER_PROTOCOL" and m.payload[2] == session:
                p = bytes(m.payload)
                f = hdr.unpack_from(p)
                yield f[2], f[3], f[4], f[5], f[7], p[12:12 + f[3]]   # opcode size req bc offset data

    name = path.encode()
    send(4, len(name), 0, name)                      # OpenFileRO
    t_end, opened = time.time() + 10, False
    while not opened:
        if time.time() > t_end:
            raise SystemExit("OpenFileRO: no reply")
        for opcode, size, req, bc, offset, data in replies():
            if req == 4 and opcode != 128:
                raise SystemExit(f"OpenFileRO refused: error {data[0]}")
            opened = opened or req == 4
    chunks, gaps, inflight, expected, eof, bursts, retries = {}, [], {}, 0, None, 0, 0
    start = last_rx = time.time()
    send(15, burst, 0)                               # BurstReadFile
    while eof is None or gaps or inflight:
        now = time.time()
        if now - start > timeout:
            raise SystemExit(f"MAVFTP timeout at {expected} bytes, {len(gaps)} gaps")
        got = False
        for opcode, size, req, bc, offset, data in replies():
            got = True
            if req == 15 and opcode == 128:
                if offset > expected:
                    gaps.extend((o, min(burst, offset - o)) for o in range(expected, offset, burst))
                if offset >= expected:
                    chunks[offset] = data
                    expected = offset + size
                if bc and size == burst:
                    bursts += 1
                    send(15, burst, expected)
                elif size < burst:
                    eof = offset + size
            elif req == 15 and opcode == 129 and data[:1] == b"\x06" and offset <= expected:
                eof = expected
            elif req == 5 and opcode == 128:
                inflight.pop(offset, None)
                chunks[offset] = data
            elif req == 5 and opcode == 129:
                inflight.pop(offset, None)
        if got:
            last_rx = now
        while gaps and len(inflight) < 5:
            o, n = gaps.pop(0)
            inflight[o] = (n, now)
            send(5, n, o)                            # ReadFile
        for o, (n, t) in list(inflight.items()):
            if now - t > 0.3:
                inflight[o] = (n, now)
                send(5, n, o)
        if not got and eof is None and now - last_rx > 0.3:
            retries += 1
            send(15, burst, expected)
            last_rx = now
    dt = time.time() - start
    send(1)                                          # TerminateSession
    data = b"".join(chunks[o] for o in sorted(chunks))
    Path(out).write_bytes(data[:eof])
    return {"method": "MAVFTP", "client": "lean pymavlink", "bytes": eof, "seconds": dt,
            "bursts": bursts + 1, "stall_retries": retries}


def client_mavftp(port: int, path: str, out: str, burst: int, timeout: float) -> dict:
    """The same download through pymavlink.mavftp.MAVFTP on a mavutil connection."""
    import logging

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavftp, mavutil

    logging.disable(logging.WARNING)
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    if RCVBUF:
        import socket

        m.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
    m.port.bind(("127.0.0.1", LOCAL_PORT))
    m.mav.heartbeat_send(6, 8, 0, 0, 0)
    if m.wait_heartbeat(timeout=10) is None:
        raise SystemExit("no HEARTBEAT from the emulator")
    settings = mavftp.MAVFTPSettings([
        ("debug", int, 0), ("pkt_loss_tx", int, 0), ("pkt_loss_rx", int, 0), ("max_backlog", int, 5),
        ("burst_read_size", int, burst), ("write_size", int, 80), ("write_qsize", int, 5),
        ("idle_detection_time", float, 3.7), ("read_retry_time", float, 1.0), ("retry_time", float, 0.5)])
    ftp = mavftp.MAVFTP(m, m.target_system, m.target_component, settings=settings)
    start = time.time()
    ftp.cmd_get([path, out])
    ret = ftp.process_ftp_reply("OpenFileRO", timeout=timeout)
    dt = time.time() - start
    if ret.error_code != 0:
        raise SystemExit(f"MAVFTP get failed: {ret.error_code}")
    return {"method": "MAVFTP", "client": "pymavlink.mavftp", "bytes": os.path.getsize(out), "seconds": dt,
            "read_retries": ftp.read_retries, "duplicates": ftp.duplicates}


# --- the emulator (this process) -------------------------------------------------------------
def make_log(log_dir: Path, mb: float) -> Path:
    """Log 1: a flat-out flight-logger run until the file has ``mb`` MB."""
    from quad_sitl.logs.flight_logger import FlightLogger
    from quad_sitl.loop import Simulation
    from quad_sitl.params.store import ParamStore
    from quad_sitl.vehicle import load_vehicle

    vehicle, params = load_vehicle(), ParamStore()
    logger = FlightLogger(log_dir, params, vehicle, seed=1)
    sim = Simulation(vehicle, params, seed=1, logger=logger)
    while logger.writer.size < mb * MB:
        sim.run_for(5.0)
    sim.close()
    return logger.path


class Emulator:
    """Sim + server on a thread, paced like the real thing."""

    def __init__(self, log_dir: Path, speedup: float | None):
        from quad_sitl.link.server import MavlinkServer
        from quad_sitl.logs.flight_logger import FlightLogger
        from quad_sitl.loop import Pacer, Simulation
        from quad_sitl.params.store import ParamStore
        from quad_sitl.vehicle import load_vehicle

        vehicle, params = load_vehicle(), ParamStore()
        self.sim = Simulation(vehicle, params, logger=FlightLogger(log_dir, params, vehicle))
        self.sim.log_dir = log_dir
        self.server = MavlinkServer(self.sim, ["udpin:127.0.0.1:0"])
        self.server.log_dir = log_dir
        self.port = self.server.endpoints[0].port
        self._pacer = Pacer(speedup)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        sim, pacer = self.sim, self._pacer
        while not self._stop.is_set():
            sim.tick()
            pacer.pace(sim.time_us)

    def close(self):
        self._stop.set()
        self.thread.join(5)
        self.server.close()
        self.sim.close()


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


_CLIENT_PORTS: dict = {}


def run_client(args: list[str], timeout: float) -> dict:
    """One client process; each kind keeps its UDP port (udpin serves at most 16 peers)."""
    local = _CLIENT_PORTS.setdefault(args[0], free_udp_port())
    cmd = [sys.executable, str(Path(__file__).resolve()), "--rcvbuf", str(RCVBUF), "--local-port", str(local),
           "--client", *args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout + 30)
    if p.returncode != 0:
        raise SystemExit(f"client failed ({p.returncode}): {p.stderr.strip()[-800:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mb", type=float, default=3.0, help="size of the log to download (MB)")
    ap.add_argument("--speedup", type=float, default=1.0, help="emulator pacing (sim/wall)")
    ap.add_argument("--burst", type=int, default=239, help="MAVFTP burst_read_size (bytes per packet)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--ftp-rate", type=float, help="starting rate of the MAVFTP pacer (wire bytes/s)")
    ap.add_argument("--log-rate", type=float, help="starting rate of the LOG_DATA pacer (wire bytes/s)")
    ap.add_argument("--only", choices=("logdata", "ftp", "mavftp"), help="run one client only")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--rcvbuf", type=int, default=0,
                    help="client UDP receive buffer (bytes, capped by net.core.rmem_max); 0 = the OS default")
    ap.add_argument("--local-port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--client", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    global RCVBUF, LOCAL_PORT
    RCVBUF, LOCAL_PORT = a.rcvbuf, a.local_port
    if a.client:
        kind, port, target, out = a.client[0], int(a.client[1]), a.client[2], a.client[3]
        if kind == "logdata":
            r = client_logdata(port, int(target), out, a.timeout)
        elif kind == "ftp":
            r = client_ftp(port, target, out, a.burst, a.timeout)
        else:
            r = client_mavftp(port, target, out, a.burst, a.timeout)
        print(json.dumps(r))
        return 0

    from quad_sitl.link.protocols.ftp import Ftp
    from quad_sitl.link.protocols.log_transfer import LogTransfer

    if a.ftp_rate:
        Ftp.RATE_BYTES_S = (a.ftp_rate,) + Ftp.RATE_BYTES_S[1:]
    if a.log_rate:
        LogTransfer.RATE_BYTES_S = (a.log_rate,) + LogTransfer.RATE_BYTES_S[1:]
    methods = [(k, t) for k, t in (("logdata", "1"), ("ftp", None), ("mavftp", None)) if a.only in (None, k)]
    with tempfile.TemporaryDirectory(prefix="bench_logdl_") as tmp:
        log_dir = Path(tmp) / "logs"
        t0 = time.perf_counter()
        path = make_log(log_dir, a.mb)
        ref = path.read_bytes()
        gen_s = time.perf_counter() - t0
        emu = Emulator(log_dir, a.speedup)
        results = []
        try:
            for i in range(a.repeat):
                for kind, target in methods:
                    target = target or "/logs/" + path.name
                    out = str(Path(tmp) / f"{kind}{i}.bin")
                    r = run_client([kind, str(emu.port), target, out], a.timeout)
                    r["identical"] = Path(out).read_bytes() == ref
                    r["MB_s"] = r["bytes"] / r["seconds"] / MB
                    results.append(r)
            achieved = emu._pacer.achieved(emu.sim.time_us)
            lt = emu.server.protocol("log_transfer")
            server_stats = {"log_transfer": dict(lt.stats), "log_pacer": {"losses": lt.pacer.losses,
                            "rate_B_s": round(lt.pacer.rate)},
                            "ftp_bytes": emu.server.protocol("ftp").stats["bytes"],
                            "ftp_pacers": [{"losses": p.losses, "rate_B_s": round(p.rate)} for p in
                                           (link.data.get("ftp") for link in emu.server.links) if p],
                            "tx_drops": sum(x["tx_drops"] for x in emu.server.stats())}
        finally:
            emu.close()
    summary = {}
    for r in results:
        summary.setdefault(f"{r['method']} ({r['client']})", []).append(r["MB_s"])
    summary = {k: {"best": round(max(v), 2), "median": round(sorted(v)[len(v) // 2], 2)} for k, v in summary.items()}
    report = {"log_bytes": len(ref), "log_generation_s": round(gen_s, 2), "speedup": a.speedup,
              "achieved_speedup": round(achieved, 3), "runs": results, "MB_s": summary,
              "targets_MB_s": {"LOG_DATA": 2.0, "MAVFTP": 5.0}, "server": server_stats}
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"log: {len(ref) / MB:.2f} MB (generated in {gen_s:.1f} s); emulator at {achieved:.2f}x real time")
        for r in results:
            extra = {k: v for k, v in r.items() if k not in ("method", "client", "bytes", "seconds", "MB_s",
                                                             "identical")}
            print(f"  {r['method']:8s} {r['client']:17s} {r['MB_s']:6.2f} MB/s  {r['seconds']:6.2f} s  "
                  f"identical={r['identical']}  {extra}")
        for k, v in summary.items():
            print(f"{k:36s} best {v['best']:6.2f} MB/s  median {v['median']:6.2f} MB/s")
        print(f"targets: LOG_DATA >= 2 MB/s, MAVFTP >= 5 MB/s; server {server_stats}")
    ok = all(r["identical"] for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
