"""MAVFTP server (FILE_TRANSFER_PROTOCOL, msg 110) over a small virtual, read-only filesystem.

Follows ArduPilot ``libraries/GCS_MAVLink/GCS_FTP.cpp``: replies go to the requester with
``seq = request seq + 1`` and ``req_opcode`` = the request's opcode; up to 5 sessions, keyed
by (link, sysid, compid, session id); a session idle for 3 s may be taken over, one idle for
20 s is closed; a repeated request (same seq) gets the cached reply again; a burst read
streams up to 2000 packets (the last flagged ``burst_complete``), a read of 0 bytes ends it
with Nack EndOfFile. Deviations: the session id the client picks is kept (ArduPilot master
renumbers session 0 on open, which MAVProxy's session router does not expect); session
timeouts run on the wall clock; a burst is sent across ticks, paced (``file_serving.Pacer``)
and within the link's queue room, and ReadFile gap fills are answered while it runs (a new
burst, open or terminate replaces it).

Files: ``/`` lists ``@PARAM`` and ``logs``; ``@PARAM/param.pck[?withdefaults=1&start=&count=]``
is the parameter table (see ``quad_sitl.link.param_pck``); ``/logs/<name>`` are the files of
the flight-log directory, read up to their current size (a log being written grows). Writes
are refused (Nack FileProtected) except an upload to ``@PARAM/param.pck``, which sets all of
its known params through the store at TerminateSession, all or nothing.
"""

from __future__ import annotations

import struct
import time
from collections import Counter
from typing import NamedTuple

from quad_sitl.link.file_serving import (PARAM_FILE, file_transfer_msg, FsError, Pacer, ParamFile, ParamUpload,
                                         VirtualFS, log_dir_of)
from quad_sitl.link.protocols.base import Protocol

(OP_NONE, OP_TERMINATE, OP_RESET, OP_LIST, OP_OPEN_RO, OP_READ, OP_CREATE, OP_WRITE, OP_REMOVE,
 OP_MKDIR, OP_RMDIR, OP_OPEN_WO, OP_TRUNCATE, OP_RENAME, OP_CRC32, OP_BURST) = range(16)
OP_ACK, OP_NACK = 128, 129
(ERR_NONE, ERR_FAIL, ERR_FAIL_ERRNO, ERR_INVALID_DATA_SIZE, ERR_INVALID_SESSION, ERR_NO_SESSIONS,
 ERR_EOF, ERR_UNKNOWN_COMMAND, ERR_FILE_EXISTS, ERR_FILE_PROTECTED, ERR_FILE_NOT_FOUND) = range(11)
OP_NAMES = {OP_NONE: "None", OP_TERMINATE: "TerminateSession", OP_RESET: "ResetSessions",
            OP_LIST: "ListDirectory", OP_OPEN_RO: "OpenFileRO", OP_READ: "ReadFile",
            OP_CREATE: "CreateFile", OP_WRITE: "WriteFile", OP_REMOVE: "RemoveFile",
            OP_MKDIR: "CreateDirectory", OP_RMDIR: "RemoveDirectory", OP_OPEN_WO: "OpenFileWO",
            OP_TRUNCATE: "TruncateFile", OP_RENAME: "Rename", OP_CRC32: "CalcFileCRC32",
            OP_BURST: "BurstReadFile"}

HEADER = struct.Struct("<HBBBBBBI")
PAYLOAD_LEN = 251
MAX_DATA = PAYLOAD_LEN - HEADER.size  # 239
MAX_SESSIONS = 5
SESSION_TIMEOUT_US = 3_000_000       # an idle session may be taken over
SESSION_KILL_US = 20_000_000         # an idle session is closed
BURST_PACKETS = 2000                 # ArduPilot's transfer_size
EINVAL = 22   # errno


class FtpError(Exception):
    def __init__(self, code: int, errno: int = 0):
        super().__init__(code, errno)
        self.code, self.errno = code, errno


class Request(NamedTuple):
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def parse(cls, payload) -> "Request":
        payload = bytes(payload).ljust(PAYLOAD_LEN, b"\0")
        seq, session, opcode, size, req_opcode, burst_complete, _pad, offset = HEADER.unpack_from(payload)
        return cls(seq, session, opcode, size, req_opcode, burst_complete, offset, payload[HEADER.size:])

    def path(self) -> str:
        """The NUL-terminated name in the data, ArduPilot's check_name_len rules."""
        name = self.data[:MAX_DATA].split(b"\0", 1)[0]
        if self.size == 0 or not (len(name) == self.size or len(name) == self.size - 1):
            raise FtpError(ERR_INVALID_DATA_SIZE)
        return name.decode("ascii", "replace")


def pack(seq, session, opcode, req_opcode, offset=0, data=b"", burst_complete=0, size=None) -> bytes:
    """One reply payload, zero-filled to 251 bytes (MAVLink 2 trims the zeros on the wire)."""
    size = len(data) if size is None else size
    return (HEADER.pack(seq & 0xFFFF, session, opcode, size, req_opcode, burst_complete, 0, offset)
            + data).ljust(PAYLOAD_LEN, b"\0")


class Session:
    def __init__(self, key, now_us: int):
        self.key = key
        self.file = None
        self.last_us = now_us
        self.cached: tuple[tuple, bytes] | None = None
        self.burst: list | None = None  # [offset, max_read, reply seq, packets left]
        self.hw = 0          # end of the furthest burst packet sent since the open
        self.gap_hw = -1     # furthest offset asked for again since the open
        self.lost = False    # the client asked again for burst data: it lost packets

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
        self.file = None
        self.burst = None


# --- the server ------------------------------------------------------------------------------
class FtpServer:
    """The protocol logic without MAVLink: request payloads in, reply payloads out."""

    def __init__(self, params, log_dir=None):
        self.params = params
        self.fs = VirtualFS(params, log_dir)
        self.sessions: dict[tuple, Session] = {}
        self.stats = Counter()        # requests by opcode name, "bytes" sent, "opened:<path>"
        self.messages: list[str] = []  # text for the GCS (STATUSTEXT), drained by the caller
        self.banner_requested = False  # set when @PARAM/param.pck is opened

    # sessions -------------------------------------------------------------------------
    def _session(self, key, now_us: int) -> Session | None:
        s = self.sessions.get(key)
        if s is not None:
            return s
        if len(self.sessions) >= MAX_SESSIONS:
            oldest = min(self.sessions.values(), key=lambda x: x.last_us)
            if now_us - oldest.last_us < SESSION_TIMEOUT_US:
                return None
            oldest.close()
            del self.sessions[oldest.key]
        s = self.sessions[key] = Session(key, now_us)
        return s

    def expire(self, now_us: int) -> None:
        for key, s in list(self.sessions.items()):
            if now_us - s.last_us > SESSION_KILL_US:
                s.close()
                del self.sessions[key]

    # requests -------------------------------------------------------------------------
    def handle(self, origin, sysid: int, compid: int, payload, now_us: int) -> list[bytes]:
        """Replies to one request (a burst continues in ``burst_packets``)."""
        req = Request.parse(payload)
        name = OP_NAMES.get(req.opcode, str(req.opcode))
        self.stats[name] += 1
        seq = (req.seq + 1) & 0xFFFF
        if req.opcode == OP_RESET:
            for key in [k for k in self.sessions if k[:3] == (origin, sysid, compid)]:
                self.sessions.pop(key).close()
            return [pack(seq, req.session, OP_ACK, req.opcode)]
        if req.opcode in (OP_ACK, OP_NACK):
            return []
        key = (origin, sysid, compid, req.session)
        s = self._session(key, now_us)
        if s is None:
            return [pack(seq, req.session, OP_NACK, req.opcode, data=bytes([ERR_NO_SESSIONS]))]
        signature = (req.seq, req.opcode, req.offset, req.size)
        if s.cached is not None and s.cached[0] == signature:
            s.last_us = now_us
            return [s.cached[1]]
        if req.opcode not in (OP_READ, OP_NONE):
            s.burst = None  # anything but a gap read replaces a running burst
        if req.opcode in (OP_READ, OP_BURST) and s.gap_hw < req.offset < s.hw:
            s.gap_hw, s.lost = req.offset, True   # a new gap (repeats are not new losses)
        try:
            reply = self._dispatch(s, req, now_us)
        except FtpError as e:
            err = bytes([e.code, e.errno]) if e.code == ERR_FAIL_ERRNO and e.errno else bytes([e.code])
            reply = (OP_NACK, req.offset, err)
        s.last_us = now_us
        if reply is None:  # a burst started: the caller pulls it with burst_packets()
            return []
        opcode, offset, data = reply
        out = pack(seq, req.session, opcode, req.opcode, offset, data)
        if req.opcode == OP_TERMINATE:
            self.sessions.pop(key, None)
        else:
            s.cached = (signature, out)
        self.stats["bytes"] += len(data) if opcode == OP_ACK and req.opcode == OP_READ else 0
        return [out]

    def _dispatch(self, s: Session, req: Request, now_us: int):
        op = req.opcode
        if op == OP_NONE:
            return OP_ACK, 0, b""
        if op == OP_TERMINATE:
            f = s.file
            s.file = None
            s.close()
            if isinstance(f, ParamUpload):
                self._apply_upload(f)
            return OP_ACK, 0, b""
        if op == OP_LIST:
            return OP_ACK, req.offset, self._list(req.path(), req.offset)
        if op == OP_OPEN_RO:
            if s.file is not None and now_us - s.last_us > SESSION_TIMEOUT_US:
                s.close()  # stale open: the client never saw our ack
            if s.file is not None:
                raise FtpError(ERR_FAIL)
            path = req.path()
            s.file = self._fs(self.fs.open, path)
            s.hw, s.gap_hw = 0, -1
            name = self.fs.split(path)[0]
            self.stats["opened:" + name] += 1
            if name == PARAM_FILE:
                self.banner_requested = True
            return OP_ACK, 0, struct.pack("<I", min(s.file.size, 0xFFFFFFFF))
        if op in (OP_READ, OP_BURST):
            f = s.file
            if f is None:
                raise FtpError(ERR_FILE_NOT_FOUND)
            if isinstance(f, ParamUpload):
                raise FtpError(ERR_FAIL)
            if op == OP_BURST:
                max_read = min(req.size or MAX_DATA, MAX_DATA)
                if isinstance(f, ParamFile):
                    f.render(max_read)   # the packet size is the block size, not a tick's read
                s.burst = [req.offset, max_read, (req.seq + 1) & 0xFFFF, BURST_PACKETS]
                return None
            data = f.read(req.offset, min(req.size, MAX_DATA))
            if not data:
                raise FtpError(ERR_EOF)
            return OP_ACK, req.offset, data
        if op == OP_CRC32:
            return OP_ACK, 0, struct.pack("<I", self._fs(self.fs.crc32, req.path()))
        if op in (OP_CREATE, OP_OPEN_WO):
            path = req.path()
            if self.fs.split(path)[0] != PARAM_FILE:
                return self._refuse(op, path)
            if s.file is not None:
                raise FtpError(ERR_FAIL)
            s.file = ParamUpload()
            return OP_ACK, 0, b""
        if op == OP_WRITE:
            if not isinstance(s.file, ParamUpload):
                raise FtpError(ERR_FILE_NOT_FOUND if s.file is None else ERR_FAIL)
            if not s.file.write(req.offset, req.data[:req.size]):
                raise FtpError(ERR_FAIL_ERRNO, EINVAL)
            return OP_ACK, req.offset, b""
        if op in (OP_REMOVE, OP_MKDIR, OP_RMDIR, OP_RENAME):
            return self._refuse(op, req.data[:req.size].split(b"\0")[0].decode("ascii", "replace"))
        raise FtpError(ERR_UNKNOWN_COMMAND)  # TruncateFile, ListDirectoryWithTime, ...

    @staticmethod
    def _fs(fn, *args):
        try:
            return fn(*args)
        except FsError as e:
            if e.kind == "not_found":
                raise FtpError(ERR_FILE_NOT_FOUND) from None
            raise FtpError(ERR_FAIL_ERRNO, EINVAL if e.kind == "invalid" else e.errno) from None

    def _refuse(self, op: int, path: str):
        self.messages.append(f"MAVFTP is read-only: {OP_NAMES[op]} {path} refused")
        raise FtpError(ERR_FILE_PROTECTED)

    def _list(self, path: str, offset: int) -> bytes:
        entries = []
        for name, size in self._fs(self.fs.listdir, path):
            e = (f"D{name}\0" if size is None else f"F{name}\t{size}\0").encode("ascii", "replace")
            if len(e) < MAX_DATA:  # an entry that can never fit is dropped, as ArduPilot does
                entries.append(e)
        out = bytearray()
        for e in entries[offset:]:
            if len(out) + len(e) >= MAX_DATA:
                break
            out += e
        if not out:
            raise FtpError(ERR_EOF)
        return bytes(out)

    def _apply_upload(self, up: ParamUpload) -> None:
        try:
            self.messages.append(up.apply(self.params))
        except ValueError as e:   # nothing was set
            self.messages.append(str(e))
            raise FtpError(ERR_FAIL_ERRNO, EINVAL) from None

    # bursts ---------------------------------------------------------------------------
    def bursts(self) -> list[Session]:
        return [s for s in self.sessions.values() if s.burst is not None]

    def burst_packets(self, s: Session, budget: int) -> list[bytes]:
        """Up to ``budget`` more packets of the session's burst (one read for all of them)."""
        b = s.burst
        if b is None or budget <= 0:
            return []
        offset, max_read, seq, left = b
        n = min(budget, left)
        chunk = s.file.read(offset, n * max_read) if s.file is not None else b""
        session, out, pos = s.key[3], [], 0
        for _ in range(n):
            data = chunk[pos:pos + max_read]
            if not data:   # EOF (ArduPilot: a read of 0 bytes ends the burst with a Nack)
                out.append(pack(seq, session, OP_NACK, OP_BURST, offset + pos, bytes([ERR_EOF]), burst_complete=1))
                s.burst = None
                break
            left -= 1
            out.append(pack(seq, session, OP_ACK, OP_BURST, offset + pos, data, burst_complete=int(left == 0)))
            seq = (seq + 1) & 0xFFFF
            pos += len(data)
        else:
            if len(chunk) < n * max_read and left > 0:   # ended short: the EOF Nack follows now
                out.append(pack(seq, session, OP_NACK, OP_BURST, offset + pos, bytes([ERR_EOF]), burst_complete=1))
                s.burst = None
            else:
                s.burst = [offset + pos, max_read, seq, left] if left > 0 else None
        self.stats["bytes"] += pos
        s.hw = max(s.hw, offset + pos)
        return out


# --- the protocol unit -----------------------------------------------------------------------
def _wall_us() -> int:
    """Session timeouts are about the client's behaviour, so they run on the wall clock (a sim
    at 10x real time would otherwise drop a session after 2 s of a slow GCS)."""
    return time.monotonic_ns() // 1000


class Ftp(Protocol):
    """FILE_TRANSFER_PROTOCOL for the server; the logic is ``FtpServer`` (``self.core``).

    ``stats`` counts requests by opcode name, ``opened:<path>`` per file opened (query
    stripped, e.g. ``opened:@PARAM/param.pck``) and ``bytes`` of file data sent.
    """

    name = "ftp"
    handles = ("FILE_TRANSFER_PROTOCOL",)
    RATE_BYTES_S = (6e6, 0.3e6, 24e6)  # burst pacing per link: start, min, max (wire bytes/s)
    PACKET_BYTES = 280    # a full FILE_TRANSFER_PROTOCOL packet (MAVLink 2, signed)

    def __init__(self, server):
        super().__init__(server)
        self.core = FtpServer(server.params, log_dir_of(server))
        self.stats = self.core.stats
        self._links = {}  # id(link) -> link, for bursts

    def handle(self, link, msg) -> None:
        self._links[id(link)] = link
        self.core.fs.log_dir = log_dir_of(self.server)   # the logger may start after us
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        for payload in self.core.handle(id(link), sysid, compid, msg.payload, _wall_us()):
            self._send(link, sysid, compid, payload)
        s = self.core.sessions.get((id(link), sysid, compid, msg.payload[2]))
        if s is not None and s.lost:
            s.lost = False
            self._pacer(link).loss()
        for text in self.core.messages:
            self.server.statustext(6, text, link=link)  # MAV_SEVERITY_INFO
        self.core.messages.clear()
        if self.core.banner_requested:
            self.core.banner_requested = False
            ident = self.server.protocol("identity") if hasattr(self.server, "protocol") else None
            if ident is not None and hasattr(ident, "send_banner"):
                ident.send_banner(link)
        self._pump(id(link))

    def _send(self, link, sysid, compid, payload) -> None:
        self.server.send(link, file_transfer_msg(sysid, compid, payload))

    def _pump(self, only=None) -> None:
        for s in self.core.bursts():
            origin, sysid, compid, _ = s.key
            if only is not None and origin != only:
                continue
            link = self._links.get(origin)
            if link is None or link.closed:
                s.burst = None
                continue
            pacer = self._pacer(link)
            packets = self.core.burst_packets(s, pacer.budget(link, self.PACKET_BYTES))
            for payload in packets:
                self._send(link, sysid, compid, payload)
            if packets:
                pacer.spend(len(packets) * self.PACKET_BYTES)
                s.last_us = _wall_us()   # a session sending a burst is active (ArduPilot: last_send_ms)

    def _pacer(self, link) -> Pacer:
        pacer = link.data.get(self.name)
        if pacer is None:
            pacer = link.data[self.name] = Pacer(*self.RATE_BYTES_S)
        return pacer

    def update(self, now_us: int) -> None:
        if self.core.sessions:
            self._pump()
            self.core.expire(_wall_us())

    def on_link_closed(self, link) -> None:
        origin = id(link)
        for key in [k for k in self.core.sessions if k[0] == origin]:
            self.core.sessions.pop(key).close()
        self._links.pop(origin, None)

    def close(self) -> None:
        for s in self.core.sessions.values():
            s.close()
        self.core.sessions.clear()
