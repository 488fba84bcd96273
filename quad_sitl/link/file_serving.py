"""What the MAVFTP and LOG_* units serve: a small read-only virtual filesystem, and send pacing.

Paths (ArduPilot SITL maps a leading ``/`` to its working directory, so ``/logs`` and ``logs``
are the same): ``/`` holds ``@PARAM`` and ``logs``; ``@PARAM/param.pck`` (options after ``?``)
is the parameter table; ``/logs/<name>`` are the regular files of the flight-log directory
(``00000001.BIN`` ..., ``LASTLOG.TXT``; dot-files are hidden). Disk files are read with pread
up to their current size, so a log that is still being written can be served as it grows.
"""

from __future__ import annotations

import os
import re
import time
import zlib
from pathlib import Path

from quad_sitl.link import param_pck

PARAM_FILE = "@PARAM/param.pck"
_LOG_RE = re.compile(r"^(\d{8})\.BIN$", re.IGNORECASE)


def log_dir_of(server) -> Path | None:
    """The flight-log directory: ``server.log_dir``, else that of the sim's flight logger."""
    d = getattr(server, "log_dir", None)
    if d is None:
        logger = getattr(getattr(server, "sim", None), "logger", None)
        d = getattr(getattr(logger, "dir", None), "path", None)
    return Path(d) if d is not None else None


def list_logs(log_dir: Path | None) -> list[tuple[int, Path, int, float]]:
    """(num, path, size, mtime) of every NNNNNNNN.BIN, by number (LogDirectory.list_logs order)."""
    if log_dir is None or not log_dir.is_dir():
        return []
    out = []
    for p in log_dir.iterdir():
        m = _LOG_RE.match(p.name)
        if m:
            try:
                st = p.stat()
            except OSError:
                continue
            out.append((int(m.group(1)), p, st.st_size, st.st_mtime))
    return sorted(out)


def open_log_path(server) -> Path | None:
    """The log the flight logger is writing now, if any."""
    logger = getattr(getattr(server, "sim", None), "logger", None)
    writer = getattr(logger, "writer", None)
    if logger is None or getattr(writer, "closed", False):
        return None
    p = getattr(logger, "path", None)
    return Path(p) if p is not None else None


class FsError(Exception):
    """``kind`` is 'not_found', 'invalid' (bad option) or 'os' (``errno`` set)."""

    def __init__(self, kind: str, errno: int = 0):
        super().__init__(kind, errno)
        self.kind, self.errno = kind, errno


def crc32_ardupilot(data: bytes, crc: int = 0) -> int:
    """ArduPilot's crc_crc32: reflected 0xEDB88320 table, seed 0, no final xor.

    That is zlib's CRC-32 without its two inversions: ``zlib.crc32(b, 0xffffffff) ^ 0xffffffff``.
    """
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


class DiskFile:
    """A real file opened read-only; ``size`` is the size at open, reads see later growth."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.fd = os.open(self.path, os.O_RDONLY | getattr(os, "O_BINARY", 0))
        self.size = os.fstat(self.fd).st_size

    def read(self, offset: int, n: int) -> bytes:
        return os.pread(self.fd, n, offset)

    def current_size(self) -> int:
        return os.fstat(self.fd).st_size

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class ParamFile:
    """param.pck, rendered once at the first read with that read's size as the block size.

    One snapshot per open: re-reads (gap fills) are byte-identical, whatever their size.
    ``size`` is ArduPilot's estimate (count * 12) until the file has been rendered.
    """

    def __init__(self, store, options: param_pck.Options):
        self.store, self.options = store, options
        self.size = param_pck.size_estimate(store)
        self.data: bytes | None = None

    def render(self, block_size: int) -> None:
        """Fix the block size (the first one wins) and take the snapshot."""
        if self.data is None:
            self.data = param_pck.encode_store(self.store, self.options, block_size=max(1, block_size))
            self.size = len(self.data)

    def read(self, offset: int, n: int) -> bytes:
        self.render(n)
        return self.data[offset:offset + n]

    def close(self) -> None:
        self.data = None


class ParamUpload:
    """A write to @PARAM/param.pck, applied to the store when the file is closed."""

    def __init__(self):
        self.buf = bytearray()

    def write(self, offset: int, data: bytes) -> bool:
        if offset + len(data) > 0xFFFF:   # the upload header holds the length in a uint16
            return False
        if len(self.buf) < offset + len(data):
            self.buf.extend(bytes(offset + len(data) - len(self.buf)))
        self.buf[offset:offset + len(data)] = data
        return True

    def apply(self, params) -> str:
        """Set every known param of the upload, all or nothing; ValueError saying why not.

        Unknown names are skipped, as ArduPilot does; values are validated by the store."""
        try:
            rows = param_pck.parse_upload(bytes(self.buf))
        except ValueError as e:
            raise ValueError(f"param.pck upload rejected: {e}") from None
        known = [(name, value) for name, _, value in rows if name in params]
        try:
            params.set_many(known, source="param.pck")
        except Exception as e:   # ParamError
            raise ValueError(f"param.pck upload rejected, nothing set: {e}") from None
        skipped = len(rows) - len(known)
        return f"param.pck upload: set {len(known)} params" + (f", {skipped} unknown skipped" if skipped else "")

    def close(self) -> None:
        pass


class VirtualFS:
    def __init__(self, params, log_dir=None):
        self.params = params
        self.log_dir = Path(log_dir) if log_dir is not None else None

    @staticmethod
    def split(path: str) -> tuple[str, str]:
        """(normalised path without leading/trailing '/', query after '?'); '..' is not found."""
        path, _, query = path.partition("?")
        parts = [p for p in path.replace("\\", "/").split("/") if p not in ("", ".")]
        if ".." in parts:
            raise FsError("not_found")
        return "/".join(parts), query

    def listdir(self, path: str) -> list[tuple[str, int | None]]:
        """(name, size) per entry, size None for a directory."""
        name, _ = self.split(path)
        if name == "":
            return [("@PARAM", None), ("logs", None)]
        if name == "@PARAM":
            return [("param.pck", param_pck.size_estimate(self.params))]
        if name == "logs" and self.log_dir is not None and self.log_dir.is_dir():
            out = []
            for p in sorted(self.log_dir.iterdir()):
                if p.name.startswith("."):
                    continue
                try:
                    if p.is_file():
                        out.append((p.name, p.stat().st_size))
                except OSError:
                    continue
            return out
        raise FsError("not_found")

    def open(self, path: str):
        """A DiskFile or ParamFile; FsError when there is no such file."""
        name, query = self.split(path)
        if name == PARAM_FILE:
            try:
                return ParamFile(self.params, param_pck.parse_options(query))
            except ValueError:
                raise FsError("invalid") from None
        head, _, leaf = name.partition("/")
        if head == "logs" and leaf and "/" not in leaf and self.log_dir is not None:
            try:
                return DiskFile(self.log_dir / leaf)
            except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
                raise FsError("not_found") from None
            except OSError as e:
                raise FsError("os", e.errno or 0) from None
        raise FsError("not_found")

    def crc32(self, path: str, block: int = 239) -> int:
        f = self.open(path)
        step = 1 << 16 if isinstance(f, DiskFile) else block
        try:
            crc, ofs = 0, 0
            while True:
                chunk = f.read(ofs, step)
                if not chunk:
                    return crc
                crc = crc32_ardupilot(chunk, crc)
                ofs += len(chunk)
        finally:
            f.close()


class Pacer:
    """How many packets a bulk transfer may queue now.

    A wall-clock token bucket at ``rate`` bytes/s, capped by the room left in the link's
    outgoing queue. On TCP unsent bytes stay queued, so a slow reader slows the transfer. UDP
    has no back-pressure (a full receive buffer drops datagrams silently), so the rate adapts
    like TCP's congestion window: until the first loss it grows by ``START_GROW`` every
    ``GROW_S`` of sending ("slow start"), after that by ``GROW``; ``loss()`` (the client asked
    again for data already sent) cuts it by ``CUT``; always within [min_rate, max_rate]. The
    state lives as long as the link, so a client's second download starts at its learned rate.
    """

    START_GROW, GROW, GROW_S, CUT, HOLDOFF_S = 1.25, 1.06, 0.05, 0.85, 0.2

    def __init__(self, rate: float, min_rate: float | None = None, max_rate: float | None = None,
                 bucket_s: float = 0.02, queue_cap: int | None = None):
        if queue_cap is None:
            try:
                from quad_sitl.link.links import TX_QUEUE_MAX_BYTES as queue_cap
            except ImportError:  # pragma: no cover
                queue_cap = 262144
        self.rate = float(rate)
        self.min_rate = float(min_rate if min_rate is not None else rate / 16)
        self.max_rate = float(max_rate if max_rate is not None else rate * 4)
        self.bucket_s, self.queue_cap = bucket_s, queue_cap
        self.tokens, self.t = 0.0, None
        self.t_grow = self.t_loss = 0.0
        self.losses = 0

    def budget(self, link, packet_bytes: int) -> int:
        now = time.monotonic()
        if self.t is None or now - self.t > 1.0:   # idle: start a new transfer with a full bucket
            self.tokens, self.t_grow = self.rate * self.bucket_s, now
        else:
            self.tokens = min(self.rate * self.bucket_s, self.tokens + (now - self.t) * self.rate)
            if now - self.t_grow >= self.GROW_S:
                self.t_grow = now
                if now - self.t_loss >= self.HOLDOFF_S:
                    grow = self.START_GROW if self.losses == 0 else self.GROW
                    self.rate = min(self.max_rate, self.rate * grow)
        self.t = now
        # keep half the queue free for everything else the link sends
        room = self.queue_cap // 2 - getattr(link, "queued_bytes", 0)
        return max(0, int(min(self.tokens, room) // packet_bytes))

    def spend(self, nbytes: int) -> None:
        self.tokens -= nbytes

    def loss(self) -> None:
        """The peer missed packets: cut the rate (once per HOLDOFF_S: one loss event)."""
        now = time.monotonic()
        if now - self.t_loss >= self.HOLDOFF_S:
            self.t_loss = now
            self.losses += 1
            self.rate = max(self.min_rate, self.rate * self.CUT)


# --- bulk messages, encoded by pymavlink's dialect ----------------------------------------------
from pymavlink.dialects.v20 import ardupilotmega as _mavlink2  # noqa: E402

_FTP_PAYLOAD_LEN = 251


def file_transfer_msg(target_system: int, target_component: int, payload: bytes):
    """FILE_TRANSFER_PROTOCOL to (target_system, target_component), payload padded to 251 B."""
    return _mavlink2.MAVLink_file_transfer_protocol_message(
        0, target_system, target_component, payload.ljust(_FTP_PAYLOAD_LEN, b"\0"))


def log_data_msg(log_id: int, ofs: int, count: int, data90: bytes):
    return _mavlink2.MAVLink_log_data_message(log_id, ofs, count, data90)
