"""The link under abuse: dead UDP peers, greedy stream requests, foreign senders on udpout,
unsigned input with a key set, parameter floods and hostile bytes. Each test drives the
emulator single-threaded (``sim.tick()``) against raw sockets speaking pymavlink, so it runs
in sim time and fails with numbers, not by hanging.
"""

from __future__ import annotations

import json
import os
import math
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.link.scheduler import STREAM_BUDGET_MSGS_S
from quad_sitl.link.server import MavlinkServer
from quad_sitl.link.signing import signing_timestamp_now
from quad_sitl.loop import Simulation


class Peer:
    """One UDP client socket with its own MAVLink encoder/parser."""

    def __init__(self, port: int, sysid: int = 255, host: str = "127.0.0.1", bind: str = "127.0.0.1"):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((bind, 0))
        self.sock.setblocking(False)
        self.addr = (host, port)
        self.mav = mavlink2.MAVLink(None, sysid, 190)
        self.mav.robust_parsing = True
        self.got: list = []

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def drain(self) -> list:
        while True:
            try:
                data = self.sock.recv(65535)
            except OSError:
                break
            self.got.extend(self.mav.parse_buffer(data) or ())
        return self.got

    def of_type(self, t: str) -> list:
        return [m for m in self.drain() if m.get_type() == t]

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def sim():
    s = Simulation(seed=3)
    yield s
    s.close()


def ticks(sim, n: int) -> None:
    for _ in range(n):
        sim.tick()


def heartbeat(p: Peer):
    return p.mav.heartbeat_encode(6, 8, 0, 0, 0, 3)


def request_all(p: Peer, hz: int):
    return p.mav.request_data_stream_encode(1, 1, 0, hz, 1)


def test_silent_udp_peers_expire_and_new_ones_are_served(sim):
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0"])
    ep = server.endpoints[0]
    ep.peer_timeout_s = 1.0                 # 10 s in service; short here so the test is quick
    port = ep.port
    gone = [Peer(port, 100 + i) for i in range(16)]
    try:
        for p in gone:
            p.send(heartbeat(p))
            p.send(request_all(p, 400))
        ticks(sim, 10)
        assert len(server.links) == 16
        late = Peer(port, 200)
        late.send(heartbeat(late))
        ticks(sim, 10)
        assert ep.refused_peers == 1 and late.of_type("HEARTBEAT") == []
        end = time.monotonic() + 2.5        # the 16 stay silent for longer than the timeout
        while time.monotonic() < end:
            ticks(sim, 40)
        assert server.links == [] and ep.expired_peers == 16
        [p.drain() for p in gone]
        before = sum(len(p.got) for p in gone)
        late.send(heartbeat(late))
        ticks(sim, 400)
        assert len(late.of_type("HEARTBEAT")) >= 1 and len(server.links) == 1
        assert sum(len(p.drain()) for p in gone) == before   # nothing more is streamed to the dead
    finally:
        server.close()


def test_greedy_peers_share_a_capped_stream_budget_and_a_modest_one_keeps_its_rate(sim):
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0"])
    port = server.endpoints[0].port
    greedy = [Peer(port, 100 + i) for i in range(8)]
    modest = Peer(port, 255)
    try:
        for p in greedy:
            p.send(heartbeat(p))
            p.send(request_all(p, 400))
        modest.send(heartbeat(modest))
        modest.send(request_all(modest, 4))
        ticks(sim, 40)
        by_peer = {link.sysid: link for link in server.links}
        sent0 = {s: link.stats.tx_packets for s, link in by_peer.items()}
        ticks(sim, 800)                     # 2 s of sim time
        sent = {s: by_peer[s].stats.tx_packets - sent0[s] for s in by_peer}
        total = sum(sent.values())
        hb = 2 * len(by_peer)               # HEARTBEAT is outside the budget
        assert total <= 2 * STREAM_BUDGET_MSGS_S * 1.05 + hb, sent
        assert total >= 2 * STREAM_BUDGET_MSGS_S * 0.8, sent            # the budget is used, not starved
        att = [m for m in modest.drain() if m.get_type() == "ATTITUDE"]
        assert 7 <= len(att) <= 10          # 4 Hz for 2 s: untouched by the greedy ones
        greedy_rates = [sent[100 + i] for i in range(8)]
        assert max(greedy_rates) - min(greedy_rates) <= 0.1 * max(greedy_rates)   # a fair share each
    finally:
        for p in greedy + [modest]:
            p.close()
        server.close()


def test_udpout_reads_only_its_peer(sim):
    gcs = Peer(0)
    gcs_port = gcs.sock.getsockname()[1]
    server = MavlinkServer(sim, [f"udpout:127.0.0.1:{gcs_port}"])
    rogues = [Peer(0, 66, bind="127.0.0.2"), Peer(0, 67, bind="127.0.0.1")]   # another host, another port
    try:
        ticks(sim, 10)
        hb = gcs.sock.recvfrom(65535)       # our first HEARTBEAT tells where the vehicle sends from
        vehicle = hb[1]
        before = sim.params.get("DISARM_DELAY")
        for r in rogues:
            r.addr = vehicle
            r.send(r.mav.param_set_encode(1, 1, b"DISARM_DELAY", 42, mavlink2.MAV_PARAM_TYPE_INT8))
        ticks(sim, 20)
        link = server.links[0]
        assert sim.params.get("DISARM_DELAY") == before and link.stats.rx_packets == 0
        gcs.addr = vehicle                  # the peer itself is heard
        gcs.send(gcs.mav.param_set_encode(1, 1, b"DISARM_DELAY", 42, mavlink2.MAV_PARAM_TYPE_INT8))
        ticks(sim, 20)
        assert sim.params.get("DISARM_DELAY") == 42 and link.stats.rx_packets == 1
    finally:
        for p in rogues + [gcs]:
            p.close()
        server.close()


KEY = bytes(range(1, 33))


def tcp_client(port: int) -> socket.socket:
    c = socket.create_connection(("127.0.0.1", port), timeout=2)
    c.setblocking(False)
    return c


def param_set(mav, name: bytes, value: float):
    return mav.param_set_encode(1, 1, name, value, mavlink2.MAV_PARAM_TYPE_INT8)


def test_with_a_key_only_the_local_tcp_master_takes_unsigned_input(sim):
    server = MavlinkServer(sim, ["tcpin:127.0.0.1:0", "udpin:127.0.0.1:0"], signing_key=KEY.hex())
    tcp_port, udp_port = (ep.port for ep in server.endpoints)
    udp = Peer(udp_port, 250)
    signed = Peer(udp_port, 251)
    signed.mav.signing.secret_key, signed.mav.signing.sign_outgoing = KEY, True
    signed.mav.signing.timestamp = signing_timestamp_now()
    tcp = tcp_client(tcp_port)
    tcp_mav = mavlink2.MAVLink(None, 249, 190)
    try:
        ticks(sim, 4)                       # the TCP client is accepted
        udp.send(param_set(udp.mav, b"DISARM_DELAY", 33))                                  # unsigned, channel 1
        udp.send(udp.mav.setup_signing_encode(1, 1, [0] * 32, 0))                           # "signing off"
        udp.send(udp.mav.radio_status_encode(200, 190, 100, 90, 10, 0, 0))
        ticks(sim, 10)
        assert sim.params.get("DISARM_DELAY") != 33 and server.signing.key == KEY
        assert server.signing.setup_refused == 0 and server.signing.rejected == 2  # dropped by the parser
        udp_link = next(link for link in server.links if link.channel == 1)
        assert udp_link.stats.rx_packets == 1                                               # RADIO_STATUS only
        signed.send(param_set(signed.mav, b"DISARM_DELAY", 34))                             # signed: obeyed
        ticks(sim, 10)
        assert sim.params.get("DISARM_DELAY") == 34
        tcp.sendall(param_set(tcp_mav, b"DISARM_DELAY", 35).pack(tcp_mav))                  # channel 0, unsigned
        ticks(sim, 10)
        assert sim.params.get("DISARM_DELAY") == 35
        tcp.sendall(tcp_mav.setup_signing_encode(1, 1, [0] * 32, 0).pack(tcp_mav))          # trusted: obeyed
        ticks(sim, 10)
        assert server.signing.key is None
    finally:
        tcp.close()
        udp.close()
        signed.close()
        server.close()


def test_without_a_key_setup_signing_is_taken_only_on_the_trusted_channel(sim):
    server = MavlinkServer(sim, ["tcpin:127.0.0.1:0", "udpin:127.0.0.1:0"])
    tcp_port, udp_port = (ep.port for ep in server.endpoints)
    udp = Peer(udp_port, 250)
    tcp = tcp_client(tcp_port)
    tcp_mav = mavlink2.MAVLink(None, 249, 190)
    try:
        ticks(sim, 4)
        udp.send(udp.mav.setup_signing_encode(1, 1, list(KEY), 1000))   # a stranger's key would lock us out
        ticks(sim, 10)
        assert server.signing.key is None and server.signing.setup_refused == 1
        tcp.sendall(tcp_mav.setup_signing_encode(1, 1, list(KEY), 1000).pack(tcp_mav))
        ticks(sim, 10)
        assert server.signing.key == KEY
    finally:
        tcp.close()
        udp.close()
        server.close()


def test_a_flood_of_349_param_sets_all_land_without_stalling_the_tick(tmp_path):
    from gcs_harness import SimThread
    from pymavlink import mavutil

    from quad_sitl.params.files import parse_param_file
    from quad_sitl.params.store import STATE_FILE, float32

    st = SimThread(["udpin:127.0.0.1:0"], speedup=1.0, state_dir=tmp_path)
    gaps, last = [], [None]

    def stamp(sim):
        now = time.perf_counter()
        if last[0] is not None:
            gaps.append(now - last[0])
        last[0] = now

    store = st.params
    names = [p.name for p in store.table if p.name != "SYSID_THISMAV"][:349]
    floats = [p for p in store.table if p.type == "FLOAT" and p.lo < p.hi and p.name in names[:200]]
    wanted = {n: store.values_as_float(n) for n in names}     # most keep their value (still saved) ...
    wanted.update({p.name: float32(p.lo + 0.25 * (p.hi - p.lo)) for p in floats})   # ... some change
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{st.port()}", source_system=255, source_component=190)
    try:
        c.mav.heartbeat_send(6, 8, 0, 0, 0)
        assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None
        with st.lock:
            st.sim.tick_hooks.append(stamp)
        for name, value in wanted.items():                    # one datagram each, as fast as Python sends
            c.mav.param_set_send(1, 1, name.encode(), value, store.mav_type(name))
        echoed, end = set(), time.monotonic() + 15
        while len(echoed) < len(wanted) and time.monotonic() < end:
            m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if m is not None:
                echoed.add(m.param_id)
        assert len(echoed) == len(wanted), f"{len(wanted) - len(echoed)} sets unanswered"
        assert max(gaps) < 0.1, f"a tick stalled {max(gaps):.3f} s"
        wrong = {n: (store.get(n), v) for n, v in wanted.items() if store.get(n) != v}
        assert not wrong, wrong
        assert store.saves <= 3                               # one debounced write, not 349 fsyncs
    finally:
        st.close()                                            # flushes
        c.close()
    on_disk = {n: v for n, v, _ in parse_param_file(tmp_path / STATE_FILE)}
    assert set(on_disk) == set(wanted)
    assert all(math.isclose(on_disk[n], v, rel_tol=1e-6, abs_tol=1e-9) for n, v in wanted.items())


def test_hostile_mix_on_udp_and_tcp_leaves_speed_and_heartbeats_to_a_gcs_within_10_percent(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from gcs_harness import SimThread

    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(0.05)
    speedup = 1.0
    st = SimThread(["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0", f"udpout:127.0.0.1:{gcs.getsockname()[1]}"],
                   speedup=speedup)
    server = st.server
    fuzz = Path(__file__).resolve().parents[1] / "tools" / "fuzz_mix.py"
    mav = mavlink2.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    proc = None

    def input_cpu_s() -> float:       # the whole input phase (reads, parsing, handlers), all links
        return server.input_cpu_s

    try:
        st.wait_sim(1.0)
        proc = subprocess.Popen([sys.executable, str(fuzz), "--udp", f"127.0.0.1:{st.port(0)}",
                                 "--tcp", f"127.0.0.1:{st.port(1)}", "--seconds", "4", "--seed", "7", "--json"],
                                stdout=subprocess.PIPE, text=True)
        time.sleep(0.8)                                   # the attacker is up to full rate
        with st.lock:
            heartbeats, w0, s0 = 0, time.monotonic(), st.sim.time_us
            clock = server.input_clock
            cpu0, idle0, in0 = clock.cpu_s, clock.idle_s, input_cpu_s()
        while time.monotonic() - w0 < 2.5:
            try:
                data = gcs.recv(65535)
            except OSError:
                continue
            heartbeats += sum(m.get_type() == "HEARTBEAT" for m in mav.parse_buffer(data) or ())
        with st.lock:
            wall, sim_s = time.monotonic() - w0, (st.sim.time_us - s0) * 1e-6
            cpu, idle, spent = clock.cpu_s - cpu0, clock.idle_s - idle0, input_cpu_s() - in0
        assert sim_s / wall >= 0.9 * speedup, f"{sim_s / wall:.2f}x under attack, target {speedup}x"
        assert heartbeats >= 0.9 * sim_s - 1, f"{heartbeats} heartbeats in {sim_s:.1f} s of sim time"
        # the bound itself, free of the machine's load: all input, on every link together, costs at
        # most INPUT_SHARE of the sim's own CPU time and IDLE_SHARE of the time the loop slept,
        # plus a burst, a ground station's debt and one parse chunk (~1 ms) past the last check
        budget = server.input_budget
        bound = budget.share * cpu + budget.idle_share * idle + budget.burst_s * (1 + budget.DEBT_BURSTS) + 0.002
        assert spent <= bound, f"input took {spent * 1e3:.1f} ms, bound {bound * 1e3:.1f} ms"
        out, _ = proc.communicate(timeout=30)
        sent = json.loads(out)
        assert sent["udp"]["datagrams"] > 10_000 and sent["tcp"]["bytes"] > 10_000, sent   # TCP: pushed back
        errors = sum(link.stats.rx_errors for link in server.links)
        assert errors > 20         # the mix did arrive and was parsed in part (within 3 % of the CPU: a few KB)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        st.close()
        gcs.close()


class _HookClock:
    """The sim thread's CPU time spent in the link's tick hook (``thread_time`` around it): the
    link's share of the simulation, measured the same way whatever the machine's load."""

    def __init__(self, hook):
        self.hook, self.cpu_s = hook, 0.0

    def __call__(self, sim):
        t0 = time.thread_time()
        self.hook(sim)
        self.cpu_s += time.thread_time() - t0


def _pin(cpu: int) -> None:
    try:
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        pass


def test_hostile_mix_at_full_speed_costs_the_sim_at_most_10_percent_more_cpu_per_sim_second():
    """Flat out (ticked back to back, as --speedup max), the attacker paused (SIGSTOP) and
    resumed in turns on another core: the sim thread's CPU per sim second under attack stays
    within 10 % (the issue's bound) of what it was before any attacker connected, and within 5 %
    of the paused phases (its links still open, its backlog still parsed); measured as the link
    hook's CPU over the rest of the tick, phase by phase, so the machine's load cancels. The
    ground station on its own link keeps 1 heartbeat per sim second."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from kernels import ready

    ready()
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.setblocking(False)
    sim = Simulation(seed=3)
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0", f"udpout:127.0.0.1:{gcs.getsockname()[1]}"])
    hook = _HookClock(server.tick)
    sim.tick_hooks[sim.tick_hooks.index(server.tick)] = hook
    mav = mavlink2.MAVLink(None, 255, 190)
    mav.robust_parsing = True
    fuzz = Path(__file__).resolve().parents[1] / "tools" / "fuzz_mix.py"
    udp_port, tcp_port = server.endpoints[0].port, server.endpoints[1].port
    heartbeats = [0]

    def run(wall_s: float, measure: bool = True):
        end, n = time.monotonic() + wall_s, 0
        cpu0, link0, sim0, hb0 = time.thread_time(), hook.cpu_s, sim.time_us, heartbeats[0]
        while time.monotonic() < end:
            sim.tick()
            n += 1
            if n % 200 == 0:
                while True:
                    try:
                        data = gcs.recv(65535)
                    except OSError:
                        break
                    heartbeats[0] += sum(m.get_type() == "HEARTBEAT" for m in mav.parse_buffer(data) or ())
        cpu, link = time.thread_time() - cpu0, hook.cpu_s - link0
        return {"link_over_rest": link / (cpu - link), "sim_s": (sim.time_us - sim0) * 1e-6,
                "heartbeats": heartbeats[0] - hb0, "cpu_ms_per_sim_s": 1e3 * cpu / ((sim.time_us - sim0) * 1e-6)}

    proc = None
    old_affinity = set(cpus)
    try:
        if len(cpus) >= 2:
            _pin(cpus[0])
        cmd = [sys.executable, str(fuzz), "--udp", f"127.0.0.1:{udp_port}", "--tcp", f"127.0.0.1:{tcp_port}",
               "--seconds", "40", "--seed", "5", "--json"]
        if len(cpus) >= 2:
            cmd = ["taskset", "-c", str(cpus[1])] + cmd
        run(0.3)
        baseline = sorted((run(0.4) for _ in range(3)), key=lambda r: r["link_over_rest"])[1]   # no attacker yet
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        run(1.5)                                          # the attacker starts (imports), connects and reaches full rate
        pairs = []
        for _ in range(5):
            proc.send_signal(signal.SIGSTOP)
            run(0.2)                                      # what was sent before the pause is handled
            quiet = run(0.5)
            proc.send_signal(signal.SIGCONT)
            run(0.2)
            attack = run(0.7)
            pairs.append((quiet, attack))
        ratios = sorted((1 + a["link_over_rest"]) / (1 + q["link_over_rest"]) for q, a in pairs)
        to_base = sorted((1 + a["link_over_rest"]) / (1 + baseline["link_over_rest"]) for _, a in pairs)
        detail = [(round(q["cpu_ms_per_sim_s"], 1), round(a["cpu_ms_per_sim_s"], 1),
                   round(q["link_over_rest"], 3), round(a["link_over_rest"], 3)) for q, a in pairs]
        detail = f"(quiet, attack ms/sim-s, link/rest): {detail}; no attacker: link/rest {baseline['link_over_rest']:.3f}"
        assert to_base[2] <= 1.10, f"CPU per sim s under attack / before any attacker: {to_base} {detail}"
        assert ratios[2] <= 1.05, f"CPU per sim s under attack / quiet: {ratios} {detail}"
        for _, a in pairs:
            assert a["heartbeats"] >= 0.9 * a["sim_s"] - 1, (a, detail)
        print(f"attack/baseline {to_base}, attack/quiet {ratios} {detail}")
        errors = sum(link.stats.rx_errors for link in server.links)
        assert errors > 20         # the mix did arrive and was parsed in part (within 3 % of the CPU: a few KB)
    finally:
        if proc is not None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
        if old_affinity:
            try:
                os.sched_setaffinity(0, old_affinity)
            except OSError:
                pass
        server.close()
        sim.close()
        gcs.close()
