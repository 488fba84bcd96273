"""The link's timing in sim time, lockstep (the test ticks the Simulation itself): a ground
station sees HEARTBEAT once a sim second, stream intervals to the tick, and a command's ACK
within POLL_MAX_TICKS ticks (the guard for making the server's idle ticks cheaper);
VIBRATION carries the sensors' vibration levels (the VIBE record's), not a second filter.
"""

from __future__ import annotations

import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.link.server import POLL_MAX_TICKS, TICK_US, MavlinkServer
from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore

pytestmark = pytest.mark.usefixtures("compiled_kernels")


class Gcs:
    """A pymavlink ground station on a UDP socket, read without blocking between ticks."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink2.MAVLink(None, 255, 190)
        self.rx = mavlink2.MAVLink(None)
        self.rx.robust_parsing = True

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)

    def read(self) -> list:
        out = []
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return out
            out += [m for m in self.rx.parse_buffer(data) or () if m.get_type() != "BAD_DATA"]

    def command(self, cmd: int, *params) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))


@pytest.fixture
def link():
    sim = Simulation(params=ParamStore(), seed=3)
    server = MavlinkServer(sim, ["udpin:127.0.0.1:0"])
    gcs = Gcs(server.endpoints[0].port)
    gcs.send(gcs.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    yield sim, server, gcs
    server.close()
    sim.close()
    gcs.sock.close()


def tick_until(sim, gcs, want, max_ticks: int):
    """Tick until a message satisfying ``want`` arrives; (ticks run, message) or (max_ticks, None)."""
    for n in range(1, max_ticks + 1):
        sim.tick()
        for m in gcs.read():
            if want(m):
                return n, m
    return max_ticks, None


def test_heartbeat_each_sim_second_stream_to_the_tick_and_ack_within_a_poll(link):
    sim, server, gcs = link
    # the ACK of a command sent between two ticks leaves within POLL_MAX_TICKS ticks (10 ms sim)
    latencies = []
    for interval_us in (7500, 0):          # 3 ticks, then back to the default (none)
        gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_ATTITUDE, interval_us)
        n, ack = tick_until(sim, gcs, lambda m: m.get_type() == "COMMAND_ACK", 50)
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        latencies.append(n)
    assert max(latencies) <= POLL_MAX_TICKS, latencies
    gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_ATTITUDE, 7500)
    hb_us, att_ms = [], []
    for _ in range(4000):                  # 10 s of sim time
        sim.tick()
        for m in gcs.read():
            if m.get_type() == "HEARTBEAT":
                hb_us.append(sim.time_us)
            elif m.get_type() == "ATTITUDE":
                att_ms.append(m.time_boot_ms)
    gaps = [b - a for a, b in zip(hb_us, hb_us[1:])]
    assert len(hb_us) in (10, 11) and all(g == 1_000_000 for g in gaps), gaps
    att_gaps = {b - a for a, b in zip(att_ms[1:], att_ms[2:])}
    assert len(att_ms) >= 1300 and att_gaps <= {7, 8}, (len(att_ms), sorted(att_gaps))   # 7.5 ms, in whole ms
    assert abs((att_ms[-1] - att_ms[1]) / (len(att_ms) - 2) - 7.5) < 0.01


def test_vibration_is_the_sensors_level(link):
    sim, server, gcs = link
    gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_VIBRATION, 100_000)
    seen = []
    for _ in range(800):                   # 2 s: the levels settle from their start at rest
        sim.tick()
        for m in gcs.read():
            if m.get_type() == "VIBRATION":
                # sent from this tick's server work: the levels have not moved since
                seen.append(([m.vibration_x, m.vibration_y, m.vibration_z], sim.sensors.vibration_levels(),
                             [m.clipping_0, m.clipping_1, m.clipping_2], m.time_usec, sim.time_us))
    assert len(seen) >= 18
    for got, levels, clips, t_msg, t_now in seen:
        assert got == pytest.approx(levels, rel=1e-6), (got, levels)    # float32 on the wire
        assert clips == [0, 0, 0]
        assert 0 <= t_now - t_msg <= TICK_US
    assert all(v > 0.0 for v in seen[-1][1])   # the sensor noise makes a level: the check is not 0 == 0
