"""Benchmark: 50 Hz ATTITUDE to two ground stations while flying at 10x; target vs achieved speed.

    python tools/bench_streams.py [--speedup 10] [--sim-s 20] [--rate 50] [--flood 5000] [--json]

1. Baseline: the same flight (ALT_HOLD take-off and hover) with no MAVLink server, flat out:
   the machine's ceiling for this sim.
2. The run: Simulation + MavlinkServer (udpin + tcpin listeners), paced at --speedup. Two
   pymavlink ground stations in separate processes (one UDP, one TCP) send HEARTBEATs and
   MAV_CMD_SET_MESSAGE_INTERVAL(ATTITUDE, 1e6/rate) (falls back to the server-side helper when
   no commands unit is loaded, and says so), and count what arrives.
3. Flood: a burst of --flood PARAM_REQUEST_LIST + as many HEARTBEATs over TCP during 5 s of
   paced sim time: how much the sim is slowed and the worst single server tick.
Reported: target and achieved speedup, the ceiling, each GCS's ATTITUDE rate in sim time
(from time_boot_ms) and in wall time, the link counters (tx packets, drops, rx errors).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def gcs(kind: str, port: int, rate_hz: float, wall_s: float, out) -> None:
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as m2

    spec = f"udpout:127.0.0.1:{port}" if kind == "udp" else f"tcp:127.0.0.1:{port}"
    c = mavutil.mavlink_connection(spec, source_system=250 if kind == "udp" else 251, source_component=190)
    end, next_hb, asked = time.monotonic() + wall_s, 0.0, 0
    stamps, t_first, t_last = [], None, None
    while time.monotonic() < end:
        now = time.monotonic()
        if now >= next_hb:
            c.mav.heartbeat_send(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_hb = now + 1.0
            if asked < 3:          # ask a few times (UDP), the interval is idempotent
                c.mav.command_long_send(1, 1, m2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m2.MAVLINK_MSG_ID_ATTITUDE,
                                        1e6 / rate_hz, 0, 0, 0, 0, 0)
                asked += 1
        msg = c.recv_match(type="ATTITUDE", blocking=True, timeout=0.05)
        if msg is not None:
            stamps.append(msg.time_boot_ms)
            t_last = time.monotonic()
            t_first = t_first or t_last
    c.close()
    # skip the first second of sim time (ramp-up) when computing the rate
    steady = [t for t in stamps if stamps and t >= stamps[0] + 1000]
    sim_rate = (len(steady) - 1) / ((steady[-1] - steady[0]) / 1000.0) if len(steady) > 2 else 0.0
    wall_rate = (len(stamps) - 1) / (t_last - t_first) if len(stamps) > 2 and t_last > t_first else 0.0
    out.put({"gcs": kind, "attitude_received": len(stamps), "rate_sim_hz": sim_rate, "rate_wall_hz": wall_rate})


def fly(sim, t_s: float) -> None:
    """ALT_HOLD: arm at 2 s, climb with the stick up for 3 s, then hover (stick centred)."""
    if abs(t_s - 2.0) < 1e-6:
        sim.set_mode("ALT_HOLD")
        sim.arm(force=True)
    sim.set_rc(3, 1750 if 2.0 <= t_s < 5.0 else 1500 if t_s >= 5.0 else 1000)


def baseline(sim_s: float) -> float:
    from quad_sitl.loop import Simulation

    sim = Simulation(seed=1)
    t0 = time.perf_counter()
    while sim.time_us < sim_s * 1e6:
        fly(sim, sim.time_us * 1e-6)
        sim.tick()
    return sim_s / (time.perf_counter() - t0)


def flood(speedup: float, n: int, sim_s: float = 5.0) -> dict:
    """A burst of n PARAM_REQUEST_LIST + n HEARTBEAT over TCP while the sim runs paced."""
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as m2

    from quad_sitl.link.server import MavlinkServer
    from quad_sitl.loop import Pacer, Simulation

    sim = Simulation(seed=1)
    server = MavlinkServer(sim, ["tcpin:127.0.0.1:0"])
    worst = [0.0]

    def timed_tick(s, _tick=server.tick):
        t = time.perf_counter()
        _tick(s)
        worst[0] = max(worst[0], time.perf_counter() - t)

    sim.tick_hooks[sim.tick_hooks.index(server.tick)] = timed_tick
    mav = m2.MAVLink(None, 255, 190)
    burst = b"".join(mav.param_request_list_encode(1, 1).pack(mav) for _ in range(n))
    burst += b"".join(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav) for _ in range(n))
    sock = socket.create_connection(("127.0.0.1", server.endpoints[0].port))
    sock.setblocking(False)
    for _ in range(40):
        sim.tick()
    pacer = Pacer(speedup)
    t0, start = time.perf_counter(), sim.time_us
    sent = 0
    while sim.time_us - start < sim_s * 1e6:
        if sent < len(burst):
            try:
                sent += sock.send(burst[sent:])
            except BlockingIOError:
                pass
        sim.tick()
        pacer.pace(sim.time_us)
    wall = time.perf_counter() - t0
    rx = server.links[0].stats.rx_packets if server.links else 0
    server.close()
    sock.close()
    return {"flood_messages": 2 * n, "received": rx, "sim_s": sim_s, "wall_s": round(wall, 3),
            "achieved_speedup": round(sim_s / wall, 2), "target_speedup": speedup,
            "worst_server_tick_ms": round(worst[0] * 1e3, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--sim-s", type=float, default=20.0, help="sim seconds of the paced run")
    ap.add_argument("--rate", type=float, default=50.0, help="ATTITUDE rate asked by each GCS, Hz")
    ap.add_argument("--flood", type=int, default=5000, help="burst size of the flood run (0: skip)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)

    from pymavlink.dialects.v20 import ardupilotmega as m2

    from quad_sitl.link.server import MavlinkServer
    from quad_sitl.loop import Pacer, Simulation

    ceiling = baseline(min(a.sim_s, 10.0))
    sim = Simulation(seed=1)
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"])
    cost = [0.0, 0, 0.0]                # wall s in server.tick, ticks, CPU s (this thread) in server.tick

    def timed_tick(s, _tick=server.tick):
        t, c = time.perf_counter(), time.thread_time()
        _tick(s)
        cost[0] += time.perf_counter() - t
        cost[2] += time.thread_time() - c
        cost[1] += 1

    sim.tick_hooks[sim.tick_hooks.index(server.tick)] = timed_tick
    ports = [ep.port for ep in server.endpoints]
    wall_s = a.sim_s / a.speedup + 8.0
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=gcs, args=(k, p, a.rate, wall_s, q)) for k, p in zip(("udp", "tcp"), ports)]
    for p in procs:
        p.start()
    t_wait = time.monotonic() + 20
    pacer = Pacer(a.speedup)
    while len(server.links) < 2 and time.monotonic() < t_wait:      # idle the sim until both connect
        sim.tick()
        pacer.pace(sim.time_us)
    fallback = False
    start_us = sim.time_us
    pacer = Pacer(a.speedup)
    while sim.time_us - start_us < a.sim_s * 1e6:
        fly(sim, (sim.time_us - start_us) * 1e-6)
        sim.tick()
        pacer.pace(sim.time_us)
        if sim.time_us - start_us == 2_000_000:
            for link in server.links:
                if server.interval(link, m2.MAVLINK_MSG_ID_ATTITUDE) != int(1e6 / a.rate):
                    server.protocol("streams").set_message_interval(link, m2.MAVLINK_MSG_ID_ATTITUDE, 1e6 / a.rate)
                    fallback = True
    achieved = pacer.achieved(sim.time_us)
    link_us = cost[0] / max(cost[1], 1) * 1e6
    link_cpu_us = cost[2] / max(cost[1], 1) * 1e6
    stats = server.stats()
    alt = sim.altitude_m()
    # keep ticking (unpaced, no sends needed) until the clients finish, then collect
    results = [q.get(timeout=wall_s + 30) for _ in procs]
    for p in procs:
        p.join(10)
    server.close()
    flooded = flood(a.speedup, a.flood) if a.flood > 0 else None
    report = {
        "target_speedup": a.speedup, "achieved_speedup": round(achieved, 2),
        "ceiling_no_link_speedup": round(ceiling, 2), "link_us_per_tick": round(link_us, 1),
        "link_cpu_us_per_tick": round(link_cpu_us, 1), "sim_s": a.sim_s, "altitude_end_m": round(alt, 2),
        "attitude_rate_asked_hz": a.rate, "set_message_interval_via": "server helper (no commands unit)"
        if fallback else "MAV_CMD_SET_MESSAGE_INTERVAL", "gcs": sorted(results, key=lambda r: r["gcs"]),
        "links": [{k: s[k] for k in ("name", "tx_packets", "tx_drops", "rx_packets", "rx_errors")} for s in stats],
        "flood": flooded, "cpu": os.cpu_count(), "python": sys.version.split()[0],
    }
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"speed: target {a.speedup:g}x, achieved {achieved:.2f}x (no-link ceiling {ceiling:.1f}x), "
              f"{a.sim_s:g} s sim, end altitude {alt:.1f} m; server.tick {link_us:.1f} us wall "
              f"({link_cpu_us:.1f} us CPU) per 400 Hz tick")
        print(f"ATTITUDE asked at {a.rate:g} Hz via {report['set_message_interval_via']}")
        for r in report["gcs"]:
            print(f"  gcs {r['gcs']}: {r['attitude_received']} ATTITUDE, {r['rate_sim_hz']:.1f} Hz sim time, "
                  f"{r['rate_wall_hz']:.0f} Hz wall")
        for s in report["links"]:
            print(f"  link {s['name']}: tx {s['tx_packets']} (drops {s['tx_drops']}), rx {s['rx_packets']} "
                  f"(errors {s['rx_errors']})")
        if flooded:
            f = flooded
            print(f"flood: {f['flood_messages']} msgs burst over TCP, {f['received']} parsed; {f['sim_s']:g} s sim "
                  f"in {f['wall_s']:.2f} s wall = {f['achieved_speedup']:.2f}x (target {f['target_speedup']:g}x), "
                  f"worst server tick {f['worst_server_tick_ms']:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
