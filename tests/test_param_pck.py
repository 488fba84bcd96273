"""param.pck encoding and the MAVFTP server logic, without a network (the loopback tests with
real clients are in test_link_files.py)."""

from __future__ import annotations

import struct

import pytest
from MAVProxy.modules.lib.param_ftp import ftp_param_decode
from pymavlink.mavftp import MAVFTP

from quad_sitl.link import param_pck as pp
from quad_sitl.link.file_serving import crc32_ardupilot
from quad_sitl.link.protocols import ftp
from quad_sitl.params.store import ParamStore, float32

SIZES = {1: 1, 2: 2, 3: 4, 4: 4}


@pytest.fixture
def store():
    s = ParamStore()
    s.set_many({"ATC_RAT_RLL_P": 0.2, "ANGLE_MAX": 4500, "SYSID_THISMAV": 7, "BRD_OPTIONS": 60000})
    return s


def walk(data: bytes):
    """(name, value offset, type size, has default) per entry: an independent reader of the layout."""
    pos, last, out = 6, b"", []
    while pos < len(data):
        if data[pos] == 0:
            pos += 1
            continue
        t, flags, common, n = data[pos] & 15, data[pos] >> 4, data[pos + 1] & 15, (data[pos + 1] >> 4) + 1
        name = last[:common] + data[pos + 2:pos + 2 + n]
        vofs = pos + 2 + n
        out.append((name.decode(), vofs, SIZES[t], bool(flags & 1)))
        pos, last = vofs + SIZES[t] * (2 if flags & 1 else 1), name
    return out


@pytest.mark.parametrize("block", [239, 80, 64, 7])
def test_decoders_agree_with_the_store_and_no_value_crosses_a_block(store, block):
    data = pp.encode_store(store, pp.Options(with_defaults=True), block_size=block)
    assert struct.unpack_from("<HHH", data) == (0x671C, store.count, store.count)
    for decoded in (ftp_param_decode(data), MAVFTP.ftp_param_decode(data)):
        assert decoded is not None and len(decoded.params) == store.count
        names = [p[0].decode() for p in decoded.params]
        assert names == list(store)   # ArduPilot's table order, not sorted
        for (name, value, _), (dname, default, _) in zip(decoded.params, decoded.defaults):
            assert value == float32(store[name.decode()]) and default == float32(store.defaults_for(dname.decode()))
    entries = walk(data)
    assert sorted(n for n, *_, d in entries if d) == ["ANGLE_MAX", "ATC_RAT_RLL_P", "BRD_OPTIONS", "SYSID_THISMAV"]
    for name, vofs, size, has_default in entries:
        for start in (vofs, vofs + size) if has_default else (vofs,):
            assert start // block == (start + size - 1) // block, f"{name} crosses a {block}-byte block"
    assert pp.decode(data).entries[0] == pp.Entry("SYSID_THISMAV", "INT16", 7, 1)


def test_values_are_raw_storage_and_names_are_prefix_compressed(store):
    data = pp.encode_store(store)
    assert struct.unpack_from("<H", data)[0] == 0x671B
    d = pp.decode(data)
    assert not d.with_defaults and all(e.default is None for e in d.entries)
    by = {e.name: e for e in d.entries}
    assert by["BRD_OPTIONS"] == pp.Entry("BRD_OPTIONS", "INT32", 60000, None)
    assert by["ATC_RAT_RLL_P"].value == float32(0.2)
    assert len(data) < 6 + sum(2 + len(e.name) + SIZES[pp.PCK_TYPE[e.type]] for e in d.entries) * 0.8


def test_start_count_options():
    s = ParamStore()
    opts = pp.parse_options("start=10&count=5&withdefaults=1")
    assert opts == pp.Options(10, 5, True)
    d = pp.decode(pp.encode_store(s, opts))
    assert (d.num_params, d.total_params) == (5, s.count)
    assert [e.name for e in d.entries] == list(s)[10:15]
    assert pp.parse_options("") == pp.Options() and pp.parse_options("foo=1&start=2") == pp.Options(2, 0, False)
    for bad in ("withdefaults=2", "start=70000", "count=-1", "start=x"):
        with pytest.raises(ValueError):
            pp.parse_options(bad)
    with pytest.raises(ValueError):
        pp.encode_store(s, pp.Options(start=s.count))


def test_parse_upload_reads_mavproxy_ftpload_files():
    # what MAVProxy's "param ftpload" writes: magic 0x671b, sorted names, total_params = file length
    body = bytes([1, 0x70]) + b"ACRO_YAW" + struct.pack("<b", 3)
    body += bytes([4, 0x16]) + b"_P" + struct.pack("<f", 4.5)     # ACRO_Y_P: 6 shared bytes + "_P"
    data = struct.pack("<HHH", 0x671B, 2, 6 + len(body)) + body
    assert pp.parse_upload(data) == [("ACRO_YAW", "INT8", 3), ("ACRO_Y_P", "FLOAT", 4.5)]
    for broken in (data[:-1], b"\x1c\x67" + data[2:], data[:6] + b"\x00" + data[6:]):
        with pytest.raises(ValueError):
            pp.parse_upload(broken)


# --- the MAVFTP server logic ------------------------------------------------------------------
class Client:
    def __init__(self, srv, session=3, origin="link0"):
        self.srv, self.session, self.origin, self.seq, self.now = srv, session, origin, 0, 0

    def req(self, opcode, data=b"", offset=0, size=None, seq=None, session=None):
        self.seq = self.seq + 2 if seq is None else seq
        payload = ftp.pack(self.seq, self.session if session is None else session, opcode, 0, offset, data, size=size)
        return [ftp.Request.parse(r) for r in self.srv.handle(self.origin, 255, 190, payload, self.now)]

    def one(self, *a, **k):
        (r,) = self.req(*a, **k)
        return r.opcode, r.data[:r.size]


@pytest.fixture
def srv(tmp_path):
    for i in range(1, 31):
        (tmp_path / f"{i:08d}.BIN").write_bytes(bytes([i]) * (i * 100))
    (tmp_path / "LASTLOG.TXT").write_text("30\r\n")
    return ftp.FtpServer(ParamStore(), tmp_path)


def test_listing_pages_by_entry_index_until_eof(srv):
    c, names, offset = Client(srv), [], 0
    while True:
        opcode, data = c.one(ftp.OP_LIST, b"/logs", offset=offset)
        if opcode == ftp.OP_NACK:
            assert data == bytes([ftp.ERR_EOF])
            break
        assert len(data) < 239 and data.endswith(b"\0")
        page = data[:-1].split(b"\0")
        offset += len(page)
        names += page
    assert len(names) == 31 and names[0] == b"F00000001.BIN\t100" and names[-1] == b"FLASTLOG.TXT\t4"
    assert c.one(ftp.OP_LIST, b"/") == (ftp.OP_ACK, b"D@PARAM\0Dlogs\0")
    assert c.one(ftp.OP_LIST, b"/nope")[1] == bytes([ftp.ERR_FILE_NOT_FOUND])


def test_open_burst_read_eof_and_crc(srv, tmp_path):
    c = Client(srv)
    ref = (tmp_path / "00000030.BIN").read_bytes()
    assert c.one(ftp.OP_OPEN_RO, b"/logs/00000030.BIN") == (ftp.OP_ACK, struct.pack("<I", 3000))
    assert c.one(ftp.OP_OPEN_RO, b"/logs/00000030.BIN")[1] == bytes([ftp.ERR_FAIL])   # one open per session
    c.req(ftp.OP_BURST, size=100, offset=50, seq=40)
    (s,) = srv.bursts()
    replies = [ftp.Request.parse(p) for p in srv.burst_packets(s, 10**6)]
    assert [r.seq for r in replies] == list(range(41, 41 + len(replies)))
    acks = replies[:-1]
    assert b"".join(r.data[:r.size] for r in acks) == ref[50:] and acks[-1].size == 50
    assert [r.offset for r in acks] == list(range(50, 3000, 100)) and not any(r.burst_complete for r in acks)
    assert (replies[-1].opcode, replies[-1].offset, replies[-1].burst_complete) == (ftp.OP_NACK, 3000, 1)
    assert c.one(ftp.OP_READ, offset=2990, size=239) == (ftp.OP_ACK, ref[2990:])
    assert c.one(ftp.OP_READ, offset=3000, size=239) == (ftp.OP_NACK, bytes([ftp.ERR_EOF]))
    assert c.one(ftp.OP_TERMINATE)[0] == ftp.OP_ACK
    assert c.one(ftp.OP_READ, offset=0, size=10)[1] == bytes([ftp.ERR_FILE_NOT_FOUND])
    assert c.one(ftp.OP_CRC32, b"/logs/00000030.BIN") == (ftp.OP_ACK, struct.pack("<I", crc32_ardupilot(ref)))


def test_bursts_end_with_burst_complete_and_param_reads_are_stable(srv):
    c = Client(srv)
    c.one(ftp.OP_OPEN_RO, b"/logs/00000030.BIN")
    c.req(ftp.OP_BURST, size=1, offset=0)
    (s,) = srv.bursts()
    replies = [ftp.Request.parse(p) for p in srv.burst_packets(s, 150)]   # a tick's worth, then more
    replies += [ftp.Request.parse(p) for p in srv.burst_packets(s, 10**6)]
    assert len(replies) == ftp.BURST_PACKETS and [r.burst_complete for r in replies[-2:]] == [0, 1]
    assert [r.offset for r in replies] == list(range(ftp.BURST_PACKETS)) and not srv.bursts()
    b = Client(srv, session=5)   # a burst of param.pck: its packet size is the block size
    b.one(ftp.OP_OPEN_RO, b"@PARAM/param.pck?withdefaults=1")
    b.req(ftp.OP_BURST, size=80)
    got = [ftp.Request.parse(p) for p in srv.burst_packets(srv.bursts()[0], 10**6)]
    pck = b"".join(r.data[:r.size] for r in got if r.opcode == ftp.OP_ACK)
    assert pck == pp.encode_store(srv.params, pp.Options(with_defaults=True), block_size=80)
    d = Client(srv, session=4)
    d.one(ftp.OP_OPEN_RO, b"@PARAM/param.pck?withdefaults=1")
    replies = [d.one(ftp.OP_READ, offset=o, size=80) for o in range(0, 8000, 80)]
    data = b"".join(x for op, x in replies if op == ftp.OP_ACK)
    assert replies[-1] == (ftp.OP_NACK, bytes([ftp.ERR_EOF]))
    assert pp.decode(data).num_params == srv.params.count
    assert d.one(ftp.OP_READ, offset=100, size=37)[1] == data[100:137]   # a re-read is the same snapshot


def test_sessions_duplicates_limits_and_reset(srv):
    c = Client(srv)
    first = c.req(ftp.OP_OPEN_RO, b"/logs/00000001.BIN", seq=10)
    assert c.req(ftp.OP_OPEN_RO, b"/logs/00000001.BIN", seq=10) == first    # a retry gets the cached ack
    others = [Client(srv, session=i) for i in range(4, 9)]
    for o in others[:4]:
        assert o.one(ftp.OP_OPEN_RO, b"/logs/00000002.BIN")[0] == ftp.OP_ACK
    assert others[4].one(ftp.OP_LIST, b"/")[1] == bytes([ftp.ERR_NO_SESSIONS])   # 5 sessions busy
    others[4].now = 4_000_000                                   # 4 s later the oldest may be taken over
    assert others[4].one(ftp.OP_LIST, b"/")[0] == ftp.OP_ACK
    c.now = 4_000_000
    assert c.one(ftp.OP_READ, size=10)[1] == bytes([ftp.ERR_FILE_NOT_FOUND])   # ours was the oldest
    assert c.one(ftp.OP_RESET)[0] == ftp.OP_ACK
    assert not [k for k in srv.sessions if k[0] == "link0"]
    srv.expire(30_000_000)
    assert not srv.sessions


def test_refusals_and_unknown_commands(srv):
    c = Client(srv)
    assert c.one(ftp.OP_REMOVE, b"/logs/00000001.BIN") == (ftp.OP_NACK, bytes([ftp.ERR_FILE_PROTECTED]))
    assert "read-only" in srv.messages[-1]
    assert c.one(ftp.OP_MKDIR, b"/x")[1] == bytes([ftp.ERR_FILE_PROTECTED])
    assert c.one(ftp.OP_TRUNCATE, b"/logs/00000001.BIN")[1] == bytes([ftp.ERR_UNKNOWN_COMMAND])
    assert c.one(16, b"/")[1] == bytes([ftp.ERR_UNKNOWN_COMMAND])   # ListDirectoryWithTime: clients fall back
    assert c.one(ftp.OP_OPEN_RO, b"/logs/../../etc/passwd")[1] == bytes([ftp.ERR_FILE_NOT_FOUND])
    assert c.one(ftp.OP_OPEN_RO, b"@PARAM/param.pck?withdefaults=5") == (ftp.OP_NACK, bytes([ftp.ERR_FAIL_ERRNO, 22]))
    assert c.one(ftp.OP_OPEN_RO, b"/logs/x", size=3)[1] == bytes([ftp.ERR_INVALID_DATA_SIZE])


def test_bulk_messages_round_trip_through_pymavlink():
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    from quad_sitl.link.file_serving import file_transfer_msg, log_data_msg

    mav = mavlink2.MAVLink(None, 1, 1)
    short = bytes(range(20))
    ftp = mav.parse_char(file_transfer_msg(255, 190, short).pack(mav))
    assert (ftp.target_system, ftp.target_component) == (255, 190)
    assert bytes(ftp.payload) == short.ljust(251, b"\0")
    data = bytes(range(90))
    log = mav.parse_char(log_data_msg(3, 900, 30, data).pack(mav))
    assert (log.id, log.ofs, log.count, bytes(log.data)) == (3, 900, 30, data)
