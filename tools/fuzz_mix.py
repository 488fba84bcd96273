#!/usr/bin/env python3
"""A hostile MAVLink traffic mix, sent at full rate to a running emulator (the fuzz benchmark
and tests/test_link_abuse.py start it as a separate process, like a real attacker).

    python tools/fuzz_mix.py [--udp HOST:PORT] [--tcp HOST:PORT] --seconds S [--seed N] [--json]

Seeded; every item is one of: random bytes, a truncated frame, a frame with a bad CRC, a frame
with flipped payload bits, a frame addressed to another system (sysid 42), a frame with an
unknown message id, or a burst of valid requests to us (HEARTBEAT, PARAM_REQUEST_READ,
REQUEST_DATA_STREAM at 50 Hz, TIMESYNC, PING) from sysid 66. Nothing in the mix writes state
(no PARAM_SET, no commands). UDP goes out from 4 sockets plus a fresh source port every
second (so the emulator sees new and dying peers); TCP is one connection written with
``sendall`` (the emulator's backlog pushes back). Prints what it sent (``--json``: one line).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import socket
import sys
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

KINDS = ("random", "truncated", "bad_crc", "flipped", "other_sysid", "unknown_id", "valid_burst")


class Mix:
    """Seeded generator of hostile chunks (bytes) and a count per kind."""

    def __init__(self, seed: int):
        self.rng = random.Random(seed)
        self.mav = mavlink2.MAVLink(None, 66, 190)
        self.sent = dict.fromkeys(KINDS, 0)

    def _valid(self, to_us: bool = True):
        r, mav = self.rng, self.mav
        target = 1 if to_us else 42
        pick = r.randrange(5)
        if pick == 0:
            msg = mav.heartbeat_encode(6, 8, 0, 0, 0, 3)
        elif pick == 1:
            msg = mav.param_request_read_encode(target, 1, b"", r.randrange(400))
        elif pick == 2:
            msg = mav.request_data_stream_encode(target, 1, 0, 50, 1)
        elif pick == 3:
            msg = mav.timesync_encode(0, r.getrandbits(62))
        else:
            msg = mav.ping_encode(r.getrandbits(62), r.getrandbits(32), target, 1)
        return bytearray(msg.pack(mav))

    def chunk(self) -> bytes:
        r = self.rng
        kind = KINDS[r.randrange(len(KINDS))]
        self.sent[kind] += 1
        if kind == "random":
            return r.randbytes(r.randrange(1, 300))
        if kind == "valid_burst":
            return b"".join(bytes(self._valid()) for _ in range(r.randrange(1, 20)))
        frame = self._valid(to_us=kind != "other_sysid")
        if kind == "truncated":
            return bytes(frame[:r.randrange(1, len(frame))])
        if kind == "bad_crc":
            frame[-1] ^= 0xFF
        elif kind == "flipped":
            i = r.randrange(10, len(frame) - 2) if len(frame) > 12 else len(frame) - 3
            frame[i] ^= 1 << r.randrange(8)
        elif kind == "unknown_id":
            frame[7:10] = (60000 + r.randrange(1000)).to_bytes(3, "little")
        return bytes(frame)


def _hostport(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host or "127.0.0.1", int(port)


def blast_udp(addr, seconds: float, seed: int, stats: dict) -> None:
    mix = Mix(seed)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(4)]
    end = time.monotonic() + seconds
    next_new, datagrams, nbytes = time.monotonic() + 1.0, 0, 0
    while time.monotonic() < end:
        if time.monotonic() >= next_new:        # a fresh source port: a new peer that soon goes silent
            socks.append(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
            if len(socks) > 8:
                socks.pop(4).close()
            next_new += 1.0
        for s in socks:
            data = mix.chunk()
            try:
                s.sendto(data, addr)
                datagrams += 1
                nbytes += len(data)
            except OSError:
                pass
    for s in socks:
        s.close()
    stats["udp"] = {"datagrams": datagrams, "bytes": nbytes, "kinds": mix.sent}


def blast_tcp(addr, seconds: float, seed: int, stats: dict) -> None:
    mix = Mix(seed + 1)
    nbytes = 0
    try:
        sock = socket.create_connection(addr, timeout=5)
    except OSError as e:
        stats["tcp"] = {"error": str(e)}
        return
    sock.settimeout(0.5)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        data = b"".join(mix.chunk() for _ in range(32))
        try:
            sock.sendall(data)
            nbytes += len(data)
        except socket.timeout:
            continue                              # pushed back: try again
        except OSError:
            break
        try:
            sock.recv(65536)                      # read what we are sent, so our queue never blocks it
        except (socket.timeout, BlockingIOError):
            pass
        except OSError:
            break
    sock.close()
    stats["tcp"] = {"bytes": nbytes, "kinds": mix.sent}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--udp", metavar="HOST:PORT")
    ap.add_argument("--tcp", metavar="HOST:PORT")
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    stats: dict = {}
    threads = []
    if a.udp:
        threads.append(threading.Thread(target=blast_udp, args=(_hostport(a.udp), a.seconds, a.seed, stats)))
    if a.tcp:
        threads.append(threading.Thread(target=blast_tcp, args=(_hostport(a.tcp), a.seconds, a.seed, stats)))
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(json.dumps(stats) if a.json else stats, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
