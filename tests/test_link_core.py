"""MAVLink link core: real pymavlink clients over loopback against the in-process Simulation.

The simulation (real FC, sensors, plant) ticks on a background thread, paced at a few x real
time; clients run on the test thread. Rates are measured in sim time (message timestamps or
the sim clock), never the wall clock. Every listener binds port 0 (a free port per test).
"""

from __future__ import annotations

import os
import socket
import threading
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")   # clients speak MAVLink2 unless a test says otherwise

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v10 import ardupilotmega as mavlink1  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

from quad_sitl.link import protocols  # noqa: E402
from quad_sitl.link.protocols.base import Protocol  # noqa: E402
from quad_sitl.link.server import MavlinkServer  # noqa: E402
from quad_sitl.loop import Pacer, Simulation  # noqa: E402
from quad_sitl.params.store import ParamStore  # noqa: E402

KEY = bytes(range(32))
ALL_STREAMS = mavlink2.MAV_DATA_STREAM_ALL

pytestmark = pytest.mark.usefixtures("compiled_kernels")   # paced runs with wall-clock timeouts


class CommandsShim(Protocol):
    """Stand-in for the commands unit (used only while the registry has none): routes the three
    commands this unit serves to the public helpers, exactly as the commands unit is meant to."""

    name = "commands"
    handles = ("COMMAND_LONG",)

    def handle(self, link, msg):
        s, streams = self.server, self.server.protocol("streams")
        if msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = streams.set_message_interval(link, msg.param1, msg.param2)
        elif msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            result = streams.send_message_now(link, msg.param1, msg.param2)
        elif msg.command == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            s.protocol("identity").send_autopilot_version(link)
            result = mavlink2.MAV_RESULT_ACCEPTED
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
        s.send(link, link.mav.command_ack_encode(msg.command, result))


def units():
    reg = list(protocols.REGISTRY)
    return reg if any(getattr(c, "name", "") == "commands" for c in reg) else reg + [CommandsShim]


class SimThread:
    """Simulation + MavlinkServer ticking on a thread; ``with st.lock`` to touch the sim."""

    def __init__(self, endpoints, speedup=4.0, protocols=None, **kw):
        self.sim = Simulation(params=ParamStore(), seed=3)
        self.server = MavlinkServer(self.sim, endpoints, protocols=protocols or units(), **kw)
        self.lock = threading.Lock()
        self.speedup = speedup
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        pacer = Pacer(self.speedup)
        while not self._stop:
            with self.lock:
                self.sim.tick()
            pacer.pace(self.sim.time_us)

    def port(self, i=0) -> int:
        return self.server.endpoints[i].port

    def wait_sim(self, seconds: float, wall_timeout: float = 30.0) -> None:
        end = self.sim.time_us + int(seconds * 1e6)
        deadline = time.monotonic() + wall_timeout
        while self.sim.time_us < end:
            assert time.monotonic() < deadline, "simulation stalled"
            time.sleep(0.005)

    def close(self):
        self._stop = True
        self.thread.join(10)
        self.server.close()
        self.sim.close()


@pytest.fixture
def make():
    made = []

    def _make(endpoints=("udpin:127.0.0.1:0",), **kw):
        st = SimThread(list(endpoints), **kw)
        made.append(st)
        return st

    yield _make
    for st in made:
        st.close()


def client(spec, **kw):
    c = mavutil.mavlink_connection(spec, source_system=255, source_component=190, **kw)
    c.mav.heartbeat_send(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return c


def collect(c, st, sim_seconds, types=None):
    """Messages received while the sim advances ``sim_seconds``: [(sim_time_us, msg)]."""
    out, end = [], st.sim.time_us + int(sim_seconds * 1e6)
    deadline = time.monotonic() + 30
    while st.sim.time_us < end and time.monotonic() < deadline:
        m = c.recv_match(type=types, blocking=True, timeout=0.05)
        if m is not None:
            out.append((st.sim.time_us, m))
    return out


def drain(c):
    while c.recv_match(blocking=False) is not None:
        pass


def rate_hz(msgs, field="time_boot_ms", scale=1e-3):
    t = [getattr(m, field) * scale for _, m in msgs]
    return (len(t) - 1) / (t[-1] - t[0])


def test_heartbeat_content_and_rate(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None
    hbs = collect(c, st, 4.0, "HEARTBEAT")
    assert 3 <= len(hbs) <= 5, len(hbs)          # 1 Hz in sim time
    hb = hbs[-1][1]
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode) == (2, 3, 81, 0)
    assert hb.system_status == mavlink2.MAV_STATE_STANDBY and hb.mavlink_version == 3
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    with st.lock:
        ok, _ = st.sim.fc.set_mode("ALT_HOLD")
    if ok:
        m = c.recv_match(type="HEARTBEAT", blocking=True, timeout=10,
                         condition="HEARTBEAT.custom_mode==2")
        assert m is not None and m.base_mode == 81
    link = st.server.links[0]
    assert link.sysid == 255 and link.last_heartbeat_us is not None


def test_two_clients_udpin_and_tcpin(make):
    st = make(["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"])
    a = client(f"udpout:127.0.0.1:{st.port(0)}")
    b = client(f"tcp:127.0.0.1:{st.port(1)}")
    for c in (a, b):
        assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10) is not None
    assert sorted(link.endpoint.kind for link in st.server.links) == ["tcpin", "udpin"]
    assert [link.channel for link in st.server.links] == [0, 1]


def test_request_data_stream_all_4hz(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    c.mav.request_data_stream_send(1, 1, ALL_STREAMS, 4, 1)
    st.wait_sim(0.5)
    msgs = collect(c, st, 3.0)
    att = [(t, m) for t, m in msgs if m.get_type() == "ATTITUDE"]
    assert 3.0 <= rate_hz(att) <= 5.0
    seen = {m.get_type() for _, m in msgs}
    assert {"SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "VFR_HUD", "RC_CHANNELS", "SERVO_OUTPUT_RAW",
            "RAW_IMU", "SCALED_PRESSURE", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION", "SIMSTATE",
            "AHRS2", "SYSTEM_TIME", "LOCAL_POSITION_NED"} <= seen
    gpi = [m for _, m in msgs if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert abs(gpi.lat * 1e-7 - st.sim.vehicle.home_lat_deg) < 1e-3 and abs(gpi.relative_alt) < 2000
    bat = [m for _, m in msgs if m.get_type() == "BATTERY_STATUS"][-1]
    assert 9000 < bat.voltages[0] < 26000 and bat.voltages[1] == 65535
    streams = st.server.protocol("streams")
    assert streams.stream_rate(st.server.links[0], "EXTRA1") == 4
    assert st.sim.params.get("SR0_EXTRA1") == 4 and not st.sim.params.is_saved("SR0_EXTRA1")   # not persisted
    c.mav.request_data_stream_send(1, 1, ALL_STREAMS, 0, 0)          # stop
    st.wait_sim(0.3)
    drain(c)
    assert not collect(c, st, 1.5, "ATTITUDE")


def test_set_message_interval_and_request_message(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    c.mav.command_long_send(1, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                            mavlink2.MAVLINK_MSG_ID_ATTITUDE, 20000, 0, 0, 0, 0, 0)
    ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
    assert ack.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    att = collect(c, st, 2.0, "ATTITUDE")
    assert 48.0 <= rate_hz(att[2:]) <= 52.0
    c.mav.command_long_send(1, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 60000, 1000, 0, 0, 0, 0, 0)
    ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=10)
    assert ack.result == mavlink2.MAV_RESULT_DENIED                      # no such message
    c.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                            mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    av = c.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=10)
    caps = av.capabilities
    for bit in ("MISSION_FLOAT", "PARAM_FLOAT", "MISSION_INT", "COMMAND_INT", "SET_ATTITUDE_TARGET",
                "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "FLIGHT_TERMINATION",
                "COMPASS_CALIBRATION", "MAVLINK2", "MISSION_FENCE", "MISSION_RALLY"):
        assert caps & getattr(mavlink2, "MAV_PROTOCOL_CAPABILITY_" + bit), bit
    assert bool(caps & mavlink2.MAV_PROTOCOL_CAPABILITY_FTP) == (st.server.protocol("ftp") is not None)
    assert not caps & mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert av.flight_sw_version == (4 << 24 | 5 << 16 | 7 << 8 | 255)
    c.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                            mavlink2.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
    home = c.recv_match(type="HOME_POSITION", blocking=True, timeout=10)
    assert abs(home.latitude * 1e-7 - st.sim.vehicle.home_lat_deg) < 1e-4          # first fix, +-10 m


def test_timesync_reply(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    c.mav.timesync_send(0, 123456789)
    m = c.recv_match(type="TIMESYNC", blocking=True, timeout=10)
    assert m.ts1 == 123456789
    assert abs(m.tc1 - st.sim.time_us * 1000) < 0.5e9                   # sim time in ns


def test_mavlink1_only_peer_gets_v1(make):
    st = make()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    mav = mavlink1.MAVLink(None, 255, 190)
    sock.sendto(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav), ("127.0.0.1", st.port()))
    first_bytes, msgs, deadline = set(), [], time.monotonic() + 10
    while time.monotonic() < deadline and len(msgs) < 3:
        try:
            data = sock.recv(4096)
        except socket.timeout:
            continue
        first_bytes.add(data[0])
        msgs += [m for m in mav.parse_buffer(data) or () if m.get_type() == "HEARTBEAT"]
    sock.close()
    assert first_bytes == {0xFE} and len(msgs) >= 3 and msgs[0].type == 2
    assert st.server.links[0].mavlink1


def test_signing_required_refuses_unsigned_command(make):
    st = make(signing_key=KEY.hex(), require_signing=True)
    signed = client(f"udpout:127.0.0.1:{st.port()}")
    signed.setup_signing(KEY, sign_outgoing=True)
    signed.mav.heartbeat_send(6, 8, 0, 0, 0)
    plain = client(f"udpout:127.0.0.1:{st.port()}")
    hb = plain.recv_match(type="HEARTBEAT", blocking=True, timeout=10)    # ours are signed
    assert hb is not None and hb.get_header().incompat_flags & mavlink2.MAVLINK_IFLAG_SIGNED
    plain.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    assert not collect(plain, st, 1.0, ["COMMAND_ACK", "AUTOPILOT_VERSION"])
    signed.mav.command_long_send(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0,
                                 mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    av = signed.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=10)
    assert av is not None and av._signed
    rejected = sum(link.stats.errors.get("signature", 0) for link in st.server.links)
    assert rejected >= 2 and st.server.signing.rejected == rejected     # its HEARTBEAT + COMMAND_LONG


def _bridge(a, b, stop):
    import select
    while not stop.is_set():
        r, _, _ = select.select([a, b], [], [], 0.05)
        for src in r:
            try:
                data = os.read(src, 4096)
            except OSError:
                continue
            os.write(b if src == a else a, data)


def test_serial_link_through_pty_pair(make):
    import tty
    (m1, s1), (m2, s2) = os.openpty(), os.openpty()
    for fd in (s1, s2):
        tty.setraw(fd)
    stop = threading.Event()
    bridge = threading.Thread(target=_bridge, args=(m1, m2, stop), daemon=True)
    bridge.start()
    try:
        st = make([os.ttyname(s1) + ":115200"])
        c = mavutil.mavlink_connection(os.ttyname(s2), baud=115200, source_system=255)
        c.mav.heartbeat_send(6, 8, 0, 0, 0)
        assert c.recv_match(type="HEARTBEAT", blocking=True, timeout=10).autopilot == 3
        c.mav.request_data_stream_send(1, 1, mavlink2.MAV_DATA_STREAM_EXTRA1, 10, 1)
        assert len(collect(c, st, 1.0, "ATTITUDE")) >= 5
        assert st.server.links[0].endpoint.kind == "serial" and st.server.links[0].sysid == 255
        c.close()
    finally:
        stop.set()
        bridge.join(2)
        for fd in (m1, s1, m2, s2):
            os.close(fd)


def test_robustness_bad_input_and_flood(make):
    st = make(["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"], speedup=8.0)
    mav = mavlink2.MAVLink(None, 255, 190)
    hb = mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    bad_crc = hb[:-1] + bytes([hb[-1] ^ 0xFF])
    unknown = bytearray(mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav))
    unknown[7:10] = (60000).to_bytes(3, "little")                     # no such message id
    other = mav.request_data_stream_encode(42, 1, ALL_STREAMS, 10, 1).pack(mav)   # for sysid 42
    junk = bytes((i * 37 + 11) % 251 for i in range(300))
    u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for pkt in (junk, bad_crc, bytes(unknown), other, hb, hb[:7], hb, hb, hb):   # hb[:7]: truncated
        u.sendto(pkt, ("127.0.0.1", st.port(0)))
    st.wait_sim(0.5)
    s = st.server.links[0].stats
    assert s.errors.get("bad_crc", 0) >= 1 and s.errors.get("unknown_msg", 0) >= 1
    assert s.errors.get("garbage", 0) + s.errors.get("bad_data", 0) >= 1
    assert s.rx_other_target == 1 and not st.server.links[0].intervals.get(mavlink2.MAVLINK_MSG_ID_ATTITUDE)
    assert s.rx_packets >= 2
    t = socket.create_connection(("127.0.0.1", st.port(1)))
    flood = b"".join(mav.param_request_list_encode(1, 1).pack(mav) for _ in range(2500))
    flood += b"".join(hb for _ in range(2500))
    t0, w0 = st.sim.time_us, time.monotonic()
    t.sendall(flood)
    st.wait_sim(2.0)
    assert time.monotonic() - w0 < 2.0 / 8 * 2               # the sim kept (about) its 8x pace
    tcp = [link for link in st.server.links if link.endpoint.kind == "tcpin"][0]
    # parsed at a bounded share of wall time, so the whole flood takes a few seconds of wall time
    end = time.monotonic() + 30
    while tcp.stats.rx_packets < 5000 and time.monotonic() < end:
        time.sleep(0.05)
    assert tcp.stats.rx_packets >= 5000
    assert tcp.stats.rx_dropped_bytes == 0                        # TCP: the backlog pushes back, nothing lost
    t.settimeout(5)
    assert t.recv(4096)                                                # still answering
    u.close()
    t.close()


class Boom(Protocol):
    name = "boom"
    handles = ("PING",)

    def handle(self, link, msg):
        raise RuntimeError("boom")


def test_handler_exception_is_counted_not_raised(make):
    st = make(protocols=units() + [Boom])
    c = client(f"udpout:127.0.0.1:{st.port()}")
    c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    for i in range(3):
        c.mav.ping_send(i, i, 0, 0)
    t0 = st.sim.time_us
    st.wait_sim(0.5)
    assert st.sim.time_us > t0 and st.server.links[0].stats.errors.get("handler") == 3
    assert "boom" in st.server.handler_errors[-1][2]


def test_statustext_chunks_and_fc_messages(make):
    st = make()
    c = client(f"udpout:127.0.0.1:{st.port()}")
    c.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    text = "x" * 60 + "y" * 50 + "end"
    with st.lock:
        st.server.statustext(mavlink2.MAV_SEVERITY_INFO, text)
    parts = [m for _, m in collect(c, st, 0.5, "STATUSTEXT")]
    assert len(parts) == 3 and len({m.id for m in parts}) == 1 and parts[0].id != 0
    assert "".join(m.text for m in sorted(parts, key=lambda m: m.chunk_seq)) == text
    with st.lock:                                   # a real FC message: the arming result text
        ok, reason = st.sim.fc.arm(method="mavlink")
    want = "Arming motors" if ok else reason
    texts = [m.text for _, m in collect(c, st, 0.5, "STATUSTEXT")]
    assert texts.count(want) == 1, (want, texts)


def test_slow_peer_drops_oldest_never_stalls(make, monkeypatch):
    import quad_sitl.link.links as links
    monkeypatch.setattr(links, "TX_QUEUE_MAX_BYTES", 4096)
    st = make(["tcpin:127.0.0.1:0"], speedup=20.0)
    t = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    t.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    t.connect(("127.0.0.1", st.port()))
    mav = mavlink2.MAVLink(None, 255, 190)
    t.sendall(mav.request_data_stream_encode(1, 1, ALL_STREAMS, 50, 1).pack(mav))   # then never read
    st.wait_sim(0.5)
    st.server.endpoints[0].clients[st.server.links[0]].setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
    t0 = st.sim.time_us
    st.wait_sim(6.0)
    link = st.server.links[0]
    assert link.stats.tx_drops > 0 and link.queued_bytes <= 2 * 4096 + 300 and st.sim.time_us - t0 >= 6e6
    t.close()
