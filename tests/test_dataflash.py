"""DataFlash (.bin) writer: round trip through pymavlink, start order, units, numbering, kill -9."""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest
from pymavlink import DFReader, mavutil

from mavlink_defs.log_formats import (
    ALL_FORMATS, ATT, FMT, FORMAT_SCALE, INT_CHARS, MULTS, STRING_CHARS, UNITS, LogFormat,
    LogEvent, format_problems, record_length, validate_formats,
)
from quad_sitl.logs.dataflash import DataFlashWriter, LogDirectory

T0 = 5_000_000
META = ("FMT", "UNIT", "MULT", "FMTU")     # written by the writer itself
DATA_FORMATS = [f for f in ALL_FORMATS if f.name not in META]
K = 3                                       # records per format


def sample_values(f: LogFormat, k: int) -> list:
    """Deterministic in-range values for every field of `f` (record number k)."""
    out = []
    for i, ch in enumerate(f.fmt):
        j = i + 7 * k
        out.append({
            "Q": T0 + 2500 * k, "q": -10**12 - j, "B": (3 * j) % 256, "b": j % 200 - 100,
            "M": j % 28, "h": -20000 + 37 * j, "H": 1000 + 11 * j, "i": -10**9 + j,
            "I": 3 * 10**9 + j, "f": 0.1 * j - 3.3, "d": 1234.567890123 + j, "g": 0.5,
            "c": -123.456 + 1.01 * j, "C": 359.994 - 2.37 * j, "e": -123456.785 + j,
            "E": 12345.675 + j, "L": 47.39774215 - 1.3e-6 * j,
            "n": f"N{j:02d}", "N": f"NAME_{j}_XYZ_0123456", "Z": f"text {j} " * 12,
        }[ch])
    return out


def stored(ch: str, v):
    """What a reader should give back for value v of format char ch."""
    if ch in FORMAT_SCALE:
        return round(v * FORMAT_SCALE[ch]) / FORMAT_SCALE[ch]
    if ch == "f":
        return struct.unpack("<f", struct.pack("<f", v))[0]
    if ch in STRING_CHARS:
        return v.encode("ascii")[:struct.calcsize({"n": "4s", "N": "16s", "Z": "64s"}[ch])].decode()
    return v


def scan_records(data: bytes):
    """Strict walk of a log: [(offset, msg_type, body)], trailing bytes. Raises on garbage
    and on a record whose type was not yet defined by an FMT record."""
    lengths = {128: 89}
    records, ofs = [], 0
    while ofs + 3 <= len(data):
        assert data[ofs:ofs + 2] == b"\xa3\x95", f"bad header at {ofs}"
        mtype = data[ofs + 2]
        assert mtype in lengths, f"type {mtype} at {ofs} before its FMT"
        end = ofs + lengths[mtype]
        if end > len(data):
            break                           # truncated last record
        body = data[ofs + 3:end]
        if mtype == 128:
            lengths[body[0]] = body[1]
        records.append((ofs, mtype, body))
        ofs = end
    return records, len(data) - ofs


def write_full_log(path: Path) -> dict[str, list[list]]:
    """Every data format K times, interleaved; returns the values written per format."""
    written = defaultdict(list)
    with DataFlashWriter(path, time_us=T0) as w:
        for k in range(K):
            for f in DATA_FORMATS:
                vals = sample_values(f, k)
                w.write(f.name, *vals)
                written[f.name].append(vals)
            w.maybe_flush(T0 + 2500 * k)
    return written


@pytest.fixture(scope="module")
def full_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("df") / "00000001.BIN"
    return path, write_full_log(path)


# -- the declared formats -------------------------------------------------------
def test_declared_formats_are_valid():
    validate_formats(ALL_FORMATS)
    ids = [f.msg_id for f in ALL_FORMATS]
    assert len(ids) == len(set(ids))
    by_name = {f.name: f for f in ALL_FORMATS}
    assert by_name["FMT"].msg_id == 128 and by_name["PARM"].msg_id == 32
    assert all(f.msg_id < 128 for f in ALL_FORMATS if f.name != "FMT")
    assert record_length(FMT.fmt) == 89
    assert LogEvent.ARMED == 10 and LogEvent.LAND_COMPLETE == 18 and LogEvent.SET_HOME == 25


def test_format_check_catches_mistakes():
    bad = [
        ATT._replace(name="ATT", msg_id=38),
        ATT._replace(name="DUP", units="sdd"),                   # same id, short units
        LogFormat("TOOLONG", 70, "Qx", "TimeUS,X", "s-", "F-", "bad char"),
        LogFormat("BIG", 71, "QZZZZ", "TimeUS,A,B,C,D", "s----", "F----", "too long"),
        LogFormat("LAB", 72, "Qf", "TimeUS," + "L" * 60, "s-", "F-", "labels"),
    ]
    text = "\n".join(format_problems(bad))
    for needle in ("already used", "lengths differ", "name must be", "unknown format chars",
                   "record length", "labels longer"):
        assert needle in text
    with pytest.raises(ValueError):
        validate_formats(bad)


# -- start of log ---------------------------------------------------------------
def test_first_record_is_fmt_for_fmt_and_start_order(full_log):
    path, _ = full_log
    records, trailing = scan_records(path.read_bytes())
    assert trailing == 0
    _, mtype, body = records[0]
    typ, length, name, fmt, cols = struct.unpack("<BB4s16s64s", body)
    assert (mtype, typ, length) == (128, 128, 89)
    assert name.rstrip(b"\0") == b"FMT" and fmt.rstrip(b"\0") == b"BBnNZ"
    assert cols.rstrip(b"\0") == b"Type,Length,Name,Format,Columns"
    ids = {f.name: f.msg_id for f in ALL_FORMATS}
    kinds = [mtype for _, mtype, _ in records]
    n = len(ALL_FORMATS)
    start = [128] * n + [ids["UNIT"]] * len(UNITS) + [ids["MULT"]] * len(MULTS) + [ids["FMTU"]] * n
    assert kinds[:len(start)] == start      # FORMATS -> UNITS -> MULTIPLIERS -> FORMAT_UNITS


@pytest.mark.parametrize("fast_index", ["0", "1"])
def test_round_trip_through_dfreader(full_log, monkeypatch, capsys, fast_index):
    monkeypatch.setenv("PYMAVLINK_FAST_INDEX", fast_index)
    path, written = full_log
    reader = DFReader.DFReader_binary(str(path))
    got = defaultdict(list)
    while (m := reader.recv_msg()) is not None:
        got[m.get_type()].append(m)
    assert "bad header" not in capsys.readouterr().err
    assert len(got["FMT"]) == len(ALL_FORMATS) and len(got["FMTU"]) == len(ALL_FORMATS)
    assert len(got["UNIT"]) == len(UNITS) and len(got["MULT"]) == len(MULTS)
    for m in got["FMT"]:
        f = next(f for f in ALL_FORMATS if f.msg_id == m.Type)
        assert (m.Name, m.Format, m.Columns, m.Length) == (f.name, f.fmt, f.labels, record_length(f.fmt))
    for f in DATA_FORMATS:
        assert len(got[f.name]) == K, f.name
        for m, vals in zip(got[f.name], written[f.name]):
            for ch, label, v in zip(f.fmt, f.labels.split(","), vals):
                r = getattr(m, label)
                want = stored(ch, v)
                if ch in "fd" or ch in FORMAT_SCALE:
                    assert math.isclose(r, want, rel_tol=1e-12, abs_tol=1e-12), (f.name, label, r, want)
                else:
                    assert r == want, (f.name, label, r, want)
                if ch in FORMAT_SCALE:                         # physical value within one LSB/2
                    assert abs(r - v) <= 0.5 / FORMAT_SCALE[ch] + 1e-9, (f.name, label)
                if ch in INT_CHARS:
                    assert isinstance(r, int)


def test_units_and_multipliers_reach_pymavlink(full_log):
    path, _ = full_log
    reader = DFReader.DFReader_binary(str(path))
    assert reader.unit_lookup == UNITS
    assert reader.mult_lookup == {k: float("%.7g" % v) for k, v in MULTS.items()}
    fmt = {f.name: reader.formats[reader.name_to_id[f.name]] for f in ALL_FORMATS}
    expect = {("ATT", "Roll"): "deg", ("ATT", "Yaw"): "degheading", ("ATT", "TimeUS"): "µs",
              ("IMU", "GyrX"): "rad/s", ("IMU", "AccZ"): "m/s/s", ("IMU", "T"): "degC",
              ("GPS", "Lat"): "deglatitude", ("GPS", "Lng"): "deglongitude", ("GPS", "GMS"): "ms",
              ("CTUN", "CRt"): "cm/s", ("BARO", "Press"): "Pa", ("BAT", "Volt"): "V",
              ("RCOU", "C3"): "us", ("SIMX", "O1"): "rad/s", ("XKF1", "GX"): "deg/s"}
    for (name, col), unit in expect.items():
        assert fmt[name].get_unit(col) == unit, (name, col)
    assert fmt["IMU"].instance_field == "I" and fmt["BARO"].instance_field == "I"
    assert fmt["ATT"].instance_field is None


def test_mavutil_connection_counts(full_log):
    path, _ = full_log
    conn = mavutil.mavlink_connection(str(path))
    counts = Counter()
    while (m := conn.recv_match()) is not None:
        counts[m.get_type()] += 1
    assert all(counts[f.name] == K for f in DATA_FORMATS)
    assert counts["FMT"] == len(ALL_FORMATS)


def _mavlogdump_cmd() -> list[str]:
    script = Path(sys.executable).with_name("mavlogdump.py")
    if script.exists():
        return [sys.executable, str(script)]
    return [sys.executable, "-m", "pymavlink.tools.mavlogdump"]


def test_mavlogdump_dumps_everything(full_log):
    path, _ = full_log
    plain = subprocess.run(_mavlogdump_cmd() + [str(path)], capture_output=True, text=True, timeout=120)
    assert plain.returncode == 0, plain.stderr
    dumped = subprocess.run(_mavlogdump_cmd() + ["--format", "json", str(path)],
                            capture_output=True, text=True, timeout=120)
    assert dumped.returncode == 0, dumped.stderr
    counts = Counter(json.loads(line)["meta"]["type"] for line in dumped.stdout.splitlines())
    expected = {f.name: K for f in DATA_FORMATS}
    expected.update(FMT=len(ALL_FORMATS), FMTU=len(ALL_FORMATS), UNIT=len(UNITS), MULT=len(MULTS))
    assert dict(counts) == expected
    assert len(plain.stdout.splitlines()) == sum(expected.values())


# -- writer behaviour -------------------------------------------------------------
def test_writer_for_matches_write(tmp_path):
    a, b = tmp_path / "a.BIN", tmp_path / "b.BIN"
    with DataFlashWriter(a) as wa, DataFlashWriter(b) as wb:
        fast = {f.name: wb.writer_for(f.name) for f in DATA_FORMATS}
        for k in range(K):
            for f in DATA_FORMATS:
                wa.write(f.name, *sample_values(f, k))
                fast[f.name](*sample_values(f, k))
    assert a.read_bytes() == b.read_bytes()
    assert fast["ATT"].__name__ == "write_ATT"


def test_start_params_messages_and_convenience(tmp_path):
    path = tmp_path / "p.BIN"
    with DataFlashWriter(path, time_us=1_000_000, params=[("ATC_RAT_RLL_P", 0.135, 0.135)],
                         messages=["ArduCopter V4.6.0 (quad_sitl)"]) as w:
        w.maybe_flush(2_000_000)
        w.write_mode(5, 2)
        w.write_event(LogEvent.ARMED)
        w.write_msg("x" * 80)
    reader = DFReader.DFReader_binary(str(path))
    msgs = []
    while (m := reader.recv_msg()) is not None:
        if m.get_type() in ("PARM", "MSG", "MODE", "EV"):
            msgs.append(m)
    assert [m.get_type() for m in msgs] == ["PARM", "MSG", "MODE", "EV", "MSG"]
    assert msgs[0].Name == "ATC_RAT_RLL_P" and msgs[0].TimeUS == 1_000_000
    assert msgs[1].Message.startswith("ArduCopter V4")
    assert (msgs[2].Mode, msgs[2].ModeNum, msgs[2].Rsn, msgs[2].TimeUS) == (5, 5, 2, 2_000_000)
    assert msgs[3].Id == 10 and msgs[4].Message == "x" * 64
    assert reader.param("ATC_RAT_RLL_P") == pytest.approx(0.135)


def test_slow_path_coerces_and_rejects(tmp_path):
    path = tmp_path / "c.BIN"
    with DataFlashWriter(path) as w:
        w.write("RCOU", 10, *([1500.6] * 13 + [70000]))           # floats and overflow in H
        w.write("XKF1", 20, 0, float("nan"), 400.0, 1e9, *([0.0] * 7), 0, 0, 0, 1.0)
        assert w.coerced == 2
        with pytest.raises(TypeError, match="ATT takes 8 values"):
            w.write("ATT", 1, 2.0)
        with pytest.raises(TypeError, match="ATT.Roll"):
            w.write("ATT", 1, 0.0, "not a number", 0.0, 0.0, 0.0, 0.0, 0)
        with pytest.raises(KeyError):
            w.write("NOPE", 1)
    rcou = DFReader.DFReader_binary(str(path)).recv_match(type="RCOU")
    xkf1 = DFReader.DFReader_binary(str(path)).recv_match(type="XKF1")
    assert (rcou.C1, rcou.C14) == (1501, 65535)
    assert (xkf1.Roll, xkf1.Pitch, xkf1.Yaw) == (0.0, 327.67, 655.35)   # NaN -> 0, clamped


def test_flush_policy(tmp_path):
    path = tmp_path / "f.BIN"
    w = DataFlashWriter(path, time_us=0)
    start = os.path.getsize(path)
    assert start == w.size                  # the log start is flushed at once
    w.write("EV", 1, 10)
    assert not w.maybe_flush(499_999) and os.path.getsize(path) == start
    assert w.maybe_flush(500_000) and os.path.getsize(path) == start + 12
    att = w.writer_for("ATT")
    n = 65536 // 36 + 1                     # enough ATT records to pass 64 KiB
    for i in range(n):
        att(600_000 + i, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0)
    assert os.path.getsize(path) >= start + 12 + 65536 - 36
    w.write("EV", 2, 11)
    w.close()
    assert os.path.getsize(path) == w.size and w.closed
    w.close()                               # idempotent
    records, trailing = scan_records(path.read_bytes())
    assert trailing == 0 and sum(1 for r in records if r[1] == ATT.msg_id) == n


def test_add_format_mid_log(tmp_path):
    path = tmp_path / "x.BIN"
    extra = LogFormat("XTRA", 99, "QfL", "TimeUS,Val,Lat", "s-D", "F-G", "test-only format")
    with DataFlashWriter(path) as w:
        w.write("EV", 1, 10)
        w.add_format(extra)
        w.write("XTRA", 2, 1.5, -33.5)
        with pytest.raises(ValueError):
            w.add_format(extra._replace(name="XTR2"))              # id 99 taken
    scan_records(path.read_bytes())         # XTRA's FMT precedes its first record
    m = DFReader.DFReader_binary(str(path)).recv_match(type="XTRA")
    assert (m.Val, m.Lat) == (1.5, -33.5)


# -- log directory ------------------------------------------------------------------
def test_log_directory_numbering(tmp_path):
    d = LogDirectory(tmp_path / "logs")
    assert d.list_logs() == [] and d.last_log_num() == 0
    p1 = d.new_log()
    assert p1.name == "00000001.BIN" and (d.path / "LASTLOG.TXT").read_bytes() == b"1\r\n"
    with d.open_new(time_us=1000) as w:
        w.write_msg("hello")
    assert w.path.name == "00000002.BIN" and d.last_log_num() == 2
    logs = d.list_logs()
    assert [(n, p.name) for n, p, _, _ in logs] == [(1, "00000001.BIN"), (2, "00000002.BIN")]
    assert logs[0][2] == 0 and logs[1][2] == os.path.getsize(w.path) and logs[1][3] > 0
    (d.path / "LASTLOG.TXT").write_text("garbage")          # unreadable: files decide
    assert d.new_log().name == "00000003.BIN"
    (d.path / "LASTLOG.TXT").write_text("7\r\n")            # ArduPilot follows LASTLOG
    assert d.new_log().name == "00000008.BIN"
    (d.path / "LASTLOG.TXT").unlink()
    assert d.new_log().name == "00000009.BIN"
    assert sorted(p.name for p in d.path.iterdir() if not p.name.endswith(".BIN")) == ["LASTLOG.TXT"]


# -- kill -9 ----------------------------------------------------------------------------
KILL_WRITER = textwrap.dedent("""
    import sys, time
    from quad_sitl.logs.dataflash import DataFlashWriter
    w = DataFlashWriter(sys.argv[1], time_us=1_000_000)
    att = w.writer_for("ATT")
    n, t_sim, t_end = 0, 1_000_000, time.monotonic() + 60
    while time.monotonic() < t_end:
        for _ in range(5):
            att(1_000_000 + n, n * 0.5, -n * 0.25, n % 360, 0.0, 1.0, 2.0, n % 256)
            n += 1
        t_sim += 2500
        if w.maybe_flush(t_sim):
            print("flushed", n, flush=True)
        time.sleep(0.0005)      # ~0.1 s of wall time between flushes
""")


def test_kill_minus_9_leaves_readable_log(tmp_path, capsys):
    path = tmp_path / "killed.BIN"
    proc = subprocess.Popen([sys.executable, "-c", KILL_WRITER, str(path)],
                            stdout=subprocess.PIPE, text=True)
    flushed = 0
    try:
        for _ in range(4):
            line = proc.stdout.readline()
            assert line.startswith("flushed "), line
            flushed = int(line.split()[1])
        time.sleep(0.03)                    # die with unflushed records in the buffer
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL and flushed > 0
    records, trailing = scan_records(path.read_bytes())
    att_records = [r for r in records if r[1] == ATT.msg_id]
    assert len(att_records) >= flushed and trailing < record_length(ATT.fmt)
    reader = DFReader.DFReader_binary(str(path))
    n = 0
    while (m := reader.recv_msg()) is not None:
        if m.get_type() == "ATT":
            assert m.TimeUS == 1_000_000 + n
            assert (m.DesRoll, m.Roll, m.DesPitch, m.AEKF) == (n * 0.5, -n * 0.25, n % 360, n % 256)
            n += 1
    assert n == len(att_records) >= flushed
    assert "bad header" not in capsys.readouterr().err
