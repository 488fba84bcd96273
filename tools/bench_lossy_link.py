#!/usr/bin/env python3
"""A lossy link: parameter list and log download through a UDP proxy that drops packets.

    python tools/bench_lossy_link.py [--loss 0.2] [--log-s 60] [--seed 1] [--json]

A flat-out `quad-sitl run --duration-s LOG_S` first writes a finished DataFlash log. Then
`quad-sitl run --speedup 1` serves it on udpin; a pymavlink client reaches it through a
loopback UDP proxy (in this script) that drops each datagram with probability ``--loss`` in
both directions (seeded). The client fetches the parameter list as MAVProxy does
(PARAM_REQUEST_LIST, then PARAM_REQUEST_READ for missing indices, 10 at a time, after 1 s
without a PARAM_VALUE) and downloads the log with LOG_REQUEST_DATA, re-asking for the first
missing block after 0.3 s without LOG_DATA (as MAVProxy's log module). Reported: param list
time and completeness, log download time, throughput and byte-identity with the file on disk.
"""

from __future__ import annotations

import argparse
import json
import random
import select
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sitl_process import SitlRun, free_port, gcs, wait_heartbeat  # noqa: E402

BLOCK = 90


class LossyProxy(threading.Thread):
    """client <-> 127.0.0.1:listen_port <-> vehicle udpin, dropping datagrams with probability ``loss``."""

    def __init__(self, vehicle_port: int, loss: float, seed: int):
        super().__init__(daemon=True)
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for s in (self.front, self.back):
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.loss, self.rng = loss, random.Random(seed)
        self.client = None
        self.counts = {"up": 0, "up_dropped": 0, "down": 0, "down_dropped": 0}
        self.stop = False

    @property
    def port(self) -> int:
        return self.front.getsockname()[1]

    def run(self) -> None:
        while not self.stop:
            ready, _, _ = select.select([self.front, self.back], [], [], 0.1)
            for s in ready:
                data, addr = s.recvfrom(65535)
                up = s is self.front
                if up:
                    self.client = addr
                key = "up" if up else "down"
                self.counts[key] += 1
                if self.rng.random() < self.loss:
                    self.counts[key + "_dropped"] += 1
                    continue
                if up:
                    self.back.sendto(data, self.vehicle)
                elif self.client is not None:
                    self.front.sendto(data, self.client)


class Client:
    def __init__(self, port: int):
        self.m = gcs(f"udpout:127.0.0.1:{port}")
        self._hb = 0.0

    def recv(self, types, timeout: float):
        if time.monotonic() - self._hb > 1.0:
            self.m.mav.heartbeat_send(6, 8, 0, 0, 0)
            self._hb = time.monotonic()
        return self.m.recv_match(type=types, blocking=True, timeout=timeout)

    def param_list(self, timeout: float = 180.0) -> dict:
        t0 = time.monotonic()
        self.m.mav.param_request_list_send(1, 1)
        got, count, last, rereads = {}, None, time.monotonic(), 0
        while count is None or len(got) < count:
            if time.monotonic() - t0 > timeout:
                break
            msg = self.recv("PARAM_VALUE", 0.05)
            if msg is not None:
                count = msg.param_count
                if msg.param_index < count:
                    got[msg.param_index] = msg.param_value
                last = time.monotonic()
            elif time.monotonic() - last > 1.0:
                if count is None:
                    self.m.mav.param_request_list_send(1, 1)
                else:
                    for i in [i for i in range(count) if i not in got][:10]:
                        self.m.mav.param_request_read_send(1, 1, b"", i)
                        rereads += 1
                last = time.monotonic()
        return {"params": len(got), "param_count": count, "seconds": round(time.monotonic() - t0, 2),
                "rereads": rereads, "complete": count is not None and len(got) == count}

    def log_entries(self, timeout: float = 30.0) -> list:
        end, entries = time.monotonic() + timeout, {}
        self.m.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        last = time.monotonic()
        while time.monotonic() < end:
            msg = self.recv("LOG_ENTRY", 0.1)
            if msg is not None:
                entries[msg.id] = msg
                last = time.monotonic()
                if len(entries) == msg.num_logs:
                    break
            elif time.monotonic() - last > 1.0:
                self.m.mav.log_request_list_send(1, 1, 0, 0xFFFF)
                last = time.monotonic()
        return [entries[k] for k in sorted(entries)]

    def download(self, log_id: int, size: int, timeout: float = 600.0) -> tuple[bytes, dict]:
        n = (size + BLOCK - 1) // BLOCK
        buf, have = bytearray(size), set()
        t0 = time.monotonic()
        self.m.mav.log_request_data_send(1, 1, log_id, 0, 0xFFFFFFFF)
        last, regaps = time.monotonic(), 0
        while len(have) < n and time.monotonic() - t0 < timeout:
            msg = self.recv("LOG_DATA", 0.05)
            if msg is None:
                if time.monotonic() - last > 0.3:
                    first = min(set(range(n)) - have)
                    self.m.mav.log_request_data_send(1, 1, log_id, first * BLOCK, 0xFFFFFFFF)
                    regaps += 1
                    last = time.monotonic()
                continue
            last = time.monotonic()
            if msg.id == log_id and msg.count:
                buf[msg.ofs:msg.ofs + msg.count] = bytes(msg.data[:msg.count])
                have.add(msg.ofs // BLOCK)
        self.m.mav.log_request_end_send(1, 1)
        took = time.monotonic() - t0
        return bytes(buf), {"bytes": size, "seconds": round(took, 2), "mb_s": round(size / took / 1e6, 3),
                            "blocks": n, "received": len(have), "regap_requests": regaps,
                            "complete": len(have) == n}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--loss", type=float, default=0.2)
    ap.add_argument("--log-s", type=float, default=60.0, help="sim seconds of the log to download (default 60)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        state = Path(d)
        maker = SitlRun(state, "--master", "none", "--out", "none", "--duration-s", str(a.log_s), speedup="max")
        maker.proc.wait()
        logs = sorted((state / "logs").glob("*.BIN"))
        port = free_port()
        run = SitlRun(state, "--master", f"udpin:127.0.0.1:{port}", "--out", "none")
        proxy = LossyProxy(port, a.loss, a.seed)
        proxy.start()
        try:
            c = Client(proxy.port)
            wait_heartbeat(c.m)
            params = c.param_list()
            entries = c.log_entries()
            first = entries[0] if entries else None
            if first is None or not logs:
                raise SystemExit("no log to download")
            data, dl = c.download(first.id, first.size)
            dl["identical"] = data == logs[0].read_bytes()[:first.size]
        finally:
            proxy.stop = True
            run.stop()
    result = {"loss": a.loss, "params": params, "log_download": dl, "proxy": proxy.counts}
    if a.json:
        print(json.dumps(result))
    else:
        print(f"{a.loss:.0%} loss each way: param list {params['params']}/{params['param_count']} in "
              f"{params['seconds']} s ({params['rereads']} re-reads); log {dl['bytes'] / 1e6:.2f} MB "
              f"{'complete' if dl['complete'] else 'INCOMPLETE'} in {dl['seconds']} s ({dl['mb_s']} MB/s, "
              f"{dl['regap_requests']} gap requests, identical {dl['identical']}); proxy {proxy.counts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
