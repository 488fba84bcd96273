"""Connection strings (pymavlink/MAVProxy style) and signing keys: parsing and bad input."""

from __future__ import annotations

import pytest

from quad_sitl.errors import InputError
from quad_sitl.link.endpoints import SerialPort, TcpIn, TcpOut, UdpIn, UdpOut, parse_endpoint
from quad_sitl.link.signing import load_key


@pytest.mark.parametrize("spec, kind, host, port", [
    ("udpout:127.0.0.1:14550", UdpOut, "127.0.0.1", 14550),
    ("udpin:0.0.0.0:14551", UdpIn, "0.0.0.0", 14551),
    ("udp:127.0.0.1:14552", UdpIn, "127.0.0.1", 14552),
    ("udpin::14553", UdpIn, "127.0.0.1", 14553),            # listeners default to loopback
    ("tcpin:127.0.0.1:5760", TcpIn, "127.0.0.1", 5760),
    ("tcp:localhost:5762", TcpOut, "localhost", 5762),
    ("10.0.0.2:14550", UdpOut, "10.0.0.2", 14550),          # bare HOST:PORT = the default kind
    ("/dev/ttyUSB0", SerialPort, "/dev/ttyUSB0", 115200),
    ("/dev/ttyACM0:57600", SerialPort, "/dev/ttyACM0", 57600),
    ("/dev/ttyACM0,921600", SerialPort, "/dev/ttyACM0", 921600),
    ("serial:/dev/ttyS1:57600", SerialPort, "/dev/ttyS1", 57600),
])
def test_parse(spec, kind, host, port):
    assert parse_endpoint(spec) == (kind, host, port)


def test_bind_host_overrides_listeners_only():
    assert parse_endpoint("tcpin:127.0.0.1:5760", bind_host="0.0.0.0") == (TcpIn, "0.0.0.0", 5760)
    assert parse_endpoint("udpout:127.0.0.1:14550", bind_host="0.0.0.0") == (UdpOut, "127.0.0.1", 14550)


@pytest.mark.parametrize("spec", ["udpout:127.0.0.1:x", "tcpin:127.0.0.1:70000", "udpout:127.0.0.1:0",
                                  "/dev/ttyUSB0:fast", "nonsense"])
def test_bad_specs_name_themselves(spec):
    with pytest.raises(InputError) as e:
        parse_endpoint(spec)
    assert spec in str(e.value)


def test_signing_keys(tmp_path):
    raw = bytes(range(32))
    assert load_key(raw.hex()) == raw
    (tmp_path / "raw.key").write_bytes(raw)
    (tmp_path / "hex.key").write_text(raw.hex() + "\n")
    assert load_key(str(tmp_path / "raw.key")) == raw == load_key(str(tmp_path / "hex.key"))
    assert len(load_key("passphrase:secret")) == 32
    (tmp_path / "bad.key").write_text("too short")
    for bad in (tmp_path / "bad.key", tmp_path / "missing.key"):
        with pytest.raises(InputError) as e:
            load_key(str(bad))
        assert str(bad) in str(e.value)


def test_setup_signing_installs_and_persists_key(tmp_path):
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    from quad_sitl.link.server import MavlinkServer
    from quad_sitl.link.signing import KEY_FILE
    from quad_sitl.loop import Simulation

    sim = Simulation(seed=1)
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0"], state_dir=tmp_path)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    mav = mavlink2.MAVLink(None, 255, 190)
    key = bytes(range(100, 132))
    try:
        sock.sendto(mav.setup_signing_encode(1, 1, list(key), 12345).pack(mav), ("127.0.0.1", server.endpoints[0].port))
        for _ in range(800):                      # 2 s of sim time, single-threaded
            sim.tick()
        assert (tmp_path / KEY_FILE).read_bytes() == key and server.signing.key == key
        link = server.links[0]
        assert link.mav.signing.sign_outgoing and link.mav.signing.secret_key == key
        signed = [d for d in iter(lambda: _recv(sock), None) if d[0] == 0xFD and d[2] & mavlink2.MAVLINK_IFLAG_SIGNED]
        assert signed                             # heartbeats after the key are signed
    finally:
        sock.close()
        server.close()
        sim.close()


def _recv(sock):
    try:
        return sock.recv(65535)
    except OSError:
        return None


def test_tcp_out_connects_late_and_reconnects():
    import socket
    import time

    from quad_sitl.link.server import MavlinkServer
    from quad_sitl.loop import Simulation

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()                                  # nobody listens yet: connects are refused
    sim = Simulation(seed=1)
    server = MavlinkServer(sim, [f"tcp:127.0.0.1:{port}"])
    ep = server.endpoints[0]

    def tick_until(pred, wall_s):
        end = time.monotonic() + wall_s
        while time.monotonic() < end and not pred():
            sim.tick()
        return pred()

    try:
        assert not tick_until(lambda: ep.connected, 0.3)
        gcs = socket.socket()
        gcs.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        gcs.bind(("127.0.0.1", port))
        gcs.listen(1)
        assert tick_until(lambda: ep.connected, 5.0)
        conn, _ = gcs.accept()
        conn.setblocking(False)
        got = bytearray()

        def heard():
            try:
                got.extend(conn.recv(4096))
            except OSError:
                pass
            return len(got) > 0
        assert tick_until(heard, 5.0) and got[0] == 0xFD          # our HEARTBEAT, MAVLink2
        conn.close()                                              # the GCS goes away ...
        assert tick_until(lambda: not ep.connected, 5.0)
        assert tick_until(lambda: ep.connected, 5.0)              # ... and we dial again
        gcs.accept()[0].close()
        gcs.close()
        assert ep.link.stats.tx_packets > 0 and server.links == [ep.link]
    finally:
        server.close()
        sim.close()
