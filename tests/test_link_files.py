"""Log download (LOG_*) and MAVFTP against real clients over loopback: pymavlink, pymavlink's
mavftp, MAVProxy headless. The emulator (Simulation + FlightLogger + MavlinkServer) ticks on a
background thread at 2x real time; log 1 is a finished flight log, log 2 is being written.
Every wait has a wall-clock deadline, so a broken server fails the test instead of hanging it.
"""

from __future__ import annotations

import os
import shutil
import struct
import threading
import time
import zlib
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")

from MAVProxy.modules.lib.param_ftp import ftp_param_decode  # noqa: E402
from pymavlink import DFReader, mavftp, mavutil  # noqa: E402

from quad_sitl.link.server import MavlinkServer  # noqa: E402
from quad_sitl.logs.flight_logger import FlightLogger  # noqa: E402
from quad_sitl.loop import Pacer, Simulation  # noqa: E402
from quad_sitl.params.store import ParamStore, float32  # noqa: E402
from quad_sitl.vehicle import load_vehicle  # noqa: E402
from mavproxy_harness import MAVProxy  # noqa: E402


@pytest.fixture(scope="module")
def finished_log(tmp_path_factory) -> Path:
    """A complete flight log (00000001.BIN) written flat out, shared by the module's tests."""
    d = tmp_path_factory.mktemp("finished")
    vehicle, params = load_vehicle(), ParamStore()
    logger = FlightLogger(d, params, vehicle, seed=5)
    sim = Simulation(vehicle, params, seed=5, logger=logger)
    sim.run_for(2.0)
    sim.close()
    return logger.path


class Emulator:
    def __init__(self, log_dir: Path, logger: bool = True, speedup: float = 2.0):
        vehicle, self.params = load_vehicle(), ParamStore()
        self.params.set("DISARM_DELAY", 0)
        lg = FlightLogger(log_dir, self.params, vehicle) if logger else None
        self.sim = Simulation(vehicle, self.params, logger=lg)
        self.server = MavlinkServer(self.sim, ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"])
        self.server.log_dir = log_dir
        self.log_dir = log_dir
        self.lock = threading.Lock()
        self._stop = False
        self._speedup = speedup
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        pacer = Pacer(self._speedup)
        while not self._stop:
            with self.lock:
                self.sim.tick()
            pacer.pace(self.sim.time_us)

    @property
    def udp(self) -> int:
        return self.server.endpoints[0].port

    @property
    def tcp(self) -> int:
        return self.server.endpoints[1].port

    def close(self):
        self._stop = True
        self.thread.join(5)
        self.server.close()
        self.sim.close()


@pytest.fixture
def emu(tmp_path, finished_log):
    log_dir = tmp_path / "logs"
    log_dir.mkdir()
    shutil.copy(finished_log, log_dir / "00000001.BIN")
    e = Emulator(log_dir)
    yield e
    e.close()


def connect(port: int, sysid: int = 255):
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190)
    m.mav.heartbeat_send(6, 8, 0, 0, 0)
    assert m.wait_heartbeat(timeout=10) is not None, "no HEARTBEAT from the emulator"
    return m


def collect(m, types, seconds: float, until=None) -> list:
    """Messages of ``types`` for up to ``seconds`` (heartbeating), stopping when ``until(msgs)``."""
    out, end, hb = [], time.time() + seconds, 0.0
    while time.time() < end:
        if time.time() - hb > 0.5:
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            hb = time.time()
        msg = m.recv_match(type=types, blocking=True, timeout=0.05)
        if msg is not None:
            out.append(msg)
            if until is not None and until(out):
                break
    return out


def log_list(m, seconds: float = 5.0) -> list:
    m.mav.log_request_list_send(m.target_system, m.target_component, 0, 0xFFFF)
    return collect(m, ["LOG_ENTRY"], seconds, until=lambda xs: xs[-1].id == xs[-1].last_log_num)


def download(m, log_id: int, size: int, timeout: float = 30.0) -> bytes:
    """LOG_REQUEST_DATA, gaps re-requested after 0.3 s of silence (as MAVProxy), LOG_REQUEST_END."""
    buf, have, n = bytearray(size), set(), (size + 89) // 90
    m.mav.log_request_data_send(m.target_system, m.target_component, log_id, 0, 0xFFFFFFFF)
    end, last, hb = time.time() + timeout, time.time(), 0.0
    while len(have) < n:
        assert time.time() < end, f"LOG_DATA: {len(have)}/{n} blocks after {timeout} s"
        if time.time() - hb > 0.5:
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            hb = time.time()
        msg = m.recv_match(type="LOG_DATA", blocking=True, timeout=0.05)
        if msg is None:
            if time.time() - last > 0.3:
                first = min(set(range(n)) - have)
                m.mav.log_request_data_send(m.target_system, m.target_component, log_id, first * 90, 0xFFFFFFFF)
                last = time.time()
            continue
        last = time.time()
        assert msg.id == log_id and len(msg.data) == 90
        if msg.count:
            buf[msg.ofs:msg.ofs + msg.count] = bytes(msg.data[:msg.count])
            have.add(msg.ofs // 90)
            assert msg.count == 90 or msg.ofs + msg.count == size, "short LOG_DATA before the end"
            assert not any(msg.data[msg.count:]), "unused LOG_DATA bytes must be zero"
    m.mav.log_request_end_send(m.target_system, m.target_component)
    return bytes(buf)


def read_dataflash(path: Path) -> tuple[int, set, int]:
    """(messages, types, end offset) read by pymavlink's DFReader."""
    r = DFReader.DFReader_binary(str(path))
    count, types = 0, set()
    while True:
        msg = r.recv_msg()
        if msg is None:
            break
        count += 1
        types.add(msg.get_type())
    return count, types, r.offset


def statustexts(m, seconds: float) -> list[str]:
    return [x.text for x in collect(m, ["STATUSTEXT"], seconds)]


# --- LOG_* ------------------------------------------------------------------------------------
def test_log_list_and_download_is_byte_identical_and_dfreader_reads_it(emu, tmp_path):
    m = connect(emu.udp)
    entries = log_list(m)
    assert [e.id for e in entries] == [1, 2]
    assert {e.num_logs for e in entries} == {2} and {e.last_log_num for e in entries} == {2}
    ref = (emu.log_dir / "00000001.BIN").read_bytes()
    assert entries[0].size == len(ref) and abs(entries[0].time_utc - time.time()) < 600
    data = download(m, 1, entries[0].size)
    assert data == ref
    out = tmp_path / "out.bin"
    out.write_bytes(data)
    count, types, end = read_dataflash(out)
    assert (count, end) == read_dataflash(emu.log_dir / "00000001.BIN")[::2]
    assert end == len(ref) and count > 1000
    assert {"FMT", "PARM", "MSG", "ATT", "IMU"} <= types


def test_log_being_written_is_served_up_to_its_current_size(emu):
    m = connect(emu.udp)
    e2 = log_list(m)[1]
    assert e2.size > 0
    data = download(m, 2, e2.size)
    assert (emu.log_dir / "00000002.BIN").read_bytes()[:e2.size] == data


def test_a_batch_of_gap_requests_is_served_in_full(emu):
    lt = emu.server.protocol("log_transfer")
    lt.pacer.rate = lt.pacer.max_rate = 20e3   # slow: each request is still running when the next comes
    m = connect(emu.udp)
    for ofs in (0, 9000, 18000):   # MAVProxy sends up to 20 of these at once
        m.mav.log_request_data_send(m.target_system, m.target_component, 1, ofs, 900)
    got = collect(m, ["LOG_DATA"], 5.0, until=lambda xs: len(xs) == 30)
    assert sorted(x.ofs for x in got) == [o + 90 * i for o in (0, 9000, 18000) for i in range(10)]


def test_no_logs_gives_one_entry_with_id_zero(tmp_path):
    e = Emulator(tmp_path, logger=False)
    try:
        m = connect(e.udp)
        entries = log_list(m, 3.0)
        assert [(x.id, x.num_logs, x.size) for x in entries] == [(0, 0, 0)]
    finally:
        e.close()


def silent_collect(m, types, seconds: float, until) -> list:
    """Messages of ``types`` for up to ``seconds``, the client never sending a HEARTBEAT."""
    out, end = [], time.time() + seconds
    while time.time() < end and not (out and until(out)):
        msg = m.recv_match(type=types, blocking=True, timeout=0.05)
        if msg is not None:
            out.append(msg)
    return out


def test_a_client_that_never_heartbeats_is_served_and_frees_the_unit(emu):
    # ArduPilot waits on its *own* last HEARTBEAT on the link (sent at 1 Hz), not the client's
    a = mavutil.mavlink_connection(f"udpout:127.0.0.1:{emu.udp}", source_system=250, source_component=190)
    a.mav.log_request_list_send(1, 1, 0, 0xFFFF)
    got = silent_collect(a, ["LOG_ENTRY"], 5.0, until=lambda xs: xs[-1].id == xs[-1].last_log_num)
    assert [e.id for e in got] == [1, 2]
    # the answered list released the unit: a second silent client is not told "in progress"
    b = mavutil.mavlink_connection(f"udpout:127.0.0.1:{emu.udp}", source_system=249, source_component=190)
    b.mav.log_request_list_send(1, 1, 0, 0xFFFF)
    got = silent_collect(b, ["LOG_ENTRY", "STATUSTEXT"], 5.0,
                         until=lambda xs: xs[-1].get_type() == "LOG_ENTRY" and xs[-1].id == xs[-1].last_log_num)
    assert [e.id for e in got if e.get_type() == "LOG_ENTRY"] == [1, 2]
    assert "Log download in progress" not in [x.text for x in got if x.get_type() == "STATUSTEXT"]
    b.mav.log_request_data_send(1, 1, 1, 0, 90 * 5)
    data = silent_collect(b, ["LOG_DATA"], 5.0, until=lambda xs: len(xs) == 5)
    assert [d.ofs for d in data] == [0, 90, 180, 270, 360]


def test_transfer_pauses_while_our_own_heartbeat_is_over_3_s_old(emu):
    lt = emu.server.protocol("log_transfer")
    m = connect(emu.udp)
    link = emu.server.links[0]
    with emu.lock:
        emu.server.set_interval(link, 0, -1)          # the vehicle stops heartbeating on this link
        link.heartbeat_sent_us = emu.sim.time_us - 3_100_000
    m.mav.log_request_list_send(m.target_system, m.target_component, 0, 0xFFFF)
    assert silent_collect(m, ["LOG_ENTRY"], 1.0, until=lambda xs: True) == []
    assert lt.activity == "list"
    with emu.lock:
        emu.server.set_interval(link, 0, 1_000_000)   # heartbeats again: the list goes out
    got = silent_collect(m, ["LOG_ENTRY"], 5.0, until=lambda xs: xs[-1].id == xs[-1].last_log_num)
    assert [e.id for e in got] == [1, 2]


def test_refused_while_armed_with_one_statustext(emu):
    m = connect(emu.udp)
    end = time.time() + 30
    while not emu.sim.fc.est.healthy:   # arming needs the estimator converged (a few sim s)
        assert time.time() < end, "estimator never healthy"
        time.sleep(0.1)
    with emu.lock:
        ok, why = emu.sim.arm()
    assert ok, why
    for _ in range(3):
        m.mav.log_request_list_send(m.target_system, m.target_component, 0, 0xFFFF)
        m.mav.log_request_data_send(m.target_system, m.target_component, 1, 0, 0xFFFFFFFF)
    got = collect(m, ["STATUSTEXT", "LOG_ENTRY", "LOG_DATA"], 2.0)
    texts = [x.text for x in got if x.get_type() == "STATUSTEXT" and "log download" in x.text]
    assert texts == ["Disarm for log download"]
    assert not [x for x in got if x.get_type() in ("LOG_ENTRY", "LOG_DATA")]
    with emu.lock:
        assert emu.sim.disarm(force=True)[0]
    assert [e.id for e in log_list(m)] == [1, 2]


def test_second_link_during_a_transfer_is_told_download_in_progress(emu):
    lt = emu.server.protocol("log_transfer")
    lt.pacer.rate = lt.pacer.max_rate = 20e3   # a slow transfer, so it is still running
    a, b = connect(emu.udp, 255), connect(emu.udp, 254)
    a.mav.log_request_data_send(a.target_system, a.target_component, 1, 0, 0xFFFFFFFF)
    assert collect(a, ["LOG_DATA"], 3.0, until=lambda xs: len(xs) > 3)
    b.mav.log_request_data_send(b.target_system, b.target_component, 1, 0, 0xFFFFFFFF)
    b.mav.log_request_list_send(b.target_system, b.target_component, 0, 0xFFFF)
    assert statustexts(b, 1.5).count("Log download in progress") == 2
    a.mav.log_request_end_send(a.target_system, a.target_component)
    time.sleep(0.3)
    assert [e.id for e in log_list(b)] == [1, 2]


def test_erase_deletes_all_but_the_log_being_written(emu):
    m = connect(emu.udp)
    m.mav.log_erase_send(m.target_system, m.target_component)
    assert "Erased 1 logs, kept 00000002.BIN (being written)" in statustexts(m, 1.5)
    assert not (emu.log_dir / "00000001.BIN").exists() and (emu.log_dir / "00000002.BIN").exists()
    assert [e.id for e in log_list(m)] == [1]


# --- MAVFTP -----------------------------------------------------------------------------------
HDR = struct.Struct("<HBBBBBBI")


def ftp_raw(m, opcode, data=b"", offset=0, session=9, seq=1, size=None, wait=3.0):
    """One raw MAVFTP request; (opcode, data) of the reply with seq+1."""
    size = len(data) if size is None else size
    m.mav.file_transfer_protocol_send(0, m.target_system, m.target_component,
                                      (HDR.pack(seq, session, opcode, size, 0, 0, 0, offset) + data).ljust(251, b"\0"))
    def reply(x):
        f = HDR.unpack_from(bytes(x.payload))
        return f[0] == (seq + 1) & 0xFFFF and f[1] == session and f[4] == opcode

    got = collect(m, ["FILE_TRANSFER_PROTOCOL"], wait, until=lambda xs: reply(xs[-1]))
    if got and reply(got[-1]):
        p = bytes(got[-1].payload)
        return p[3], p[12:12 + p[4]]
    raise AssertionError(f"no reply to FTP opcode {opcode}")


def test_mavftp_list_get_crc_and_refused_writes(emu, tmp_path):
    m = connect(emu.udp)
    ftp = mavftp.MAVFTP(m, m.target_system, m.target_component)
    assert ftp.cmd_list(["/"]).error_code == 0
    assert {(e.name, e.is_dir) for e in ftp.list_result} == {("@PARAM", True), ("logs", True)}
    assert ftp.cmd_list(["/logs"]).error_code == 0
    ref = (emu.log_dir / "00000001.BIN").read_bytes()
    listed = {e.name: e.size_b for e in ftp.list_result}
    assert listed["00000001.BIN"] == len(ref) and {"00000002.BIN", "LASTLOG.TXT"} <= set(listed)
    out = tmp_path / "ftp.bin"
    ftp.cmd_get(["/logs/00000001.BIN", str(out)])
    assert ftp.process_ftp_reply("OpenFileRO", timeout=30).error_code == 0
    assert out.read_bytes() == ref
    opcode, data = ftp_raw(m, 14, b"/logs/00000001.BIN")           # CalcFileCRC32
    assert opcode == 128 and struct.unpack("<I", data)[0] == zlib.crc32(ref, 0xFFFFFFFF) ^ 0xFFFFFFFF
    assert ftp_raw(m, 8, b"/logs/00000001.BIN", seq=3) == (129, bytes([9]))   # RemoveFile: FileProtected
    assert ftp_raw(m, 6, b"/logs/x.bin", seq=5) == (129, bytes([9]))          # CreateFile
    assert ftp_raw(m, 12, b"/logs/00000001.BIN", seq=7) == (129, bytes([7]))  # Truncate: UnknownCommand
    assert ftp_raw(m, 4, b"/logs/../../etc/passwd", seq=9) == (129, bytes([10]))
    assert (emu.log_dir / "00000001.BIN").exists()


def test_param_pck_by_mavftp_decodes_to_the_store(emu):
    with emu.lock:
        emu.params.set("ATC_RAT_RLL_P", 0.19)
        emu.params.set("ANGLE_MAX", 4000)
    m = connect(emu.udp)
    ftp = mavftp.MAVFTP(m, m.target_system, m.target_component)
    got = []
    ftp.cmd_get(["@PARAM/param.pck?withdefaults=1"], callback=lambda fh: got.append(fh.read()))
    assert ftp.process_ftp_reply("OpenFileRO", timeout=10).error_code == 0
    pdata = ftp_param_decode(got[0])
    assert pdata is not None and len(pdata.params) == emu.params.count
    values = {n.decode(): v for n, v, _ in pdata.params}
    defaults = {n.decode(): v for n, v, _ in pdata.defaults}
    for name, value, default in emu.params.with_defaults():
        assert values[name] == pytest.approx(float32(value), rel=0, abs=0), name
        assert defaults[name] == pytest.approx(float32(default), rel=0, abs=0), name
    assert (values["ATC_RAT_RLL_P"], defaults["ANGLE_MAX"]) == (float32(0.19), 3000)
    assert emu.server.protocol("ftp").stats["opened:@PARAM/param.pck"] == 1


def test_param_pck_upload_sets_all_or_nothing(emu):
    def pck(items):
        body = b"".join(bytes([4, (len(n) - 1) << 4]) + n.encode() + struct.pack("<f", v) for n, v in items)
        return struct.pack("<HHH", 0x671B, len(items), 6 + len(body)) + body

    m = connect(emu.udp)
    for i, (items, ok) in enumerate([([("PILOT_Y_RATE", 150.0), ("NO_SUCH_PARAM", 1.0)], True),
                                     ([("PILOT_Y_RATE", 90.0), ("ANGLE_MAX", 1e9)], False)]):
        s, data = 20 + i, pck(items)
        assert ftp_raw(m, 6, b"@PARAM/param.pck", session=s, seq=1)[0] == 128
        assert ftp_raw(m, 7, data, session=s, seq=3)[0] == 128
        reply = ftp_raw(m, 1, session=s, seq=5)
        assert (reply[0] == 128) is ok
        assert emu.params.get("PILOT_Y_RATE") == 150.0


# --- MAVProxy ---------------------------------------------------------------------------------
def test_mavproxy_param_fetch_by_ftp_log_list_and_download(emu, tmp_path):
    mp = MAVProxy(emu.tcp, tmp_path, "log,ftp,param", streamrate=-1)
    try:
        mp.expect_text("online system 1", 20)
        mp.send("param fetch")
        mp.expect_text(f"Received {emu.params.count} parameters (ftp)", 20)
        assert emu.server.protocol("ftp").stats["opened:@PARAM/param.pck"] >= 1
        mp.send("param show SYSID_THISMAV")
        mp.expect_text("SYSID_THISMAV    1", 5)
        mp.send("log list")
        mp.expect_text("Log 2  numLogs 2 lastLog 2", 10)
        mp.send(f"log download 1 {tmp_path / 'mp.bin'}")
        mp.expect_text("Finished downloading", 60)
        mp.send("ftp crc /logs/00000001.BIN")
        ref = (emu.log_dir / "00000001.BIN").read_bytes()
        mp.expect_text("crc: /logs/00000001.BIN 0x%08x" % (zlib.crc32(ref, 0xFFFFFFFF) ^ 0xFFFFFFFF), 10)
    finally:
        mp.close()
    assert (tmp_path / "mp.bin").read_bytes() == ref
    assert read_dataflash(tmp_path / "mp.bin")[2] == len(ref)
