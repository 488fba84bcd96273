"""Log download over the MAVLink LOG_* messages, as ArduPilot's AP_Logger_MAVLinkLogTransfer.cpp.

* Everything is refused while armed: one STATUSTEXT ERROR "Disarm for log download" (again
  only after a disarmed request), and a running transfer pauses while armed.
* LOG_REQUEST_LIST(start, end): LOG_ENTRY for ids start..end (clamped to 1..N), id k being the
  k-th log of the directory by number; ``time_utc`` = file mtime, ``size`` = current size. No
  logs: one entry with id 0, num_logs 0. While another list or download runs on any link:
  STATUSTEXT "Log download in progress".
* LOG_REQUEST_DATA(id, ofs, count): streams LOG_DATA of 90 bytes (zero-filled, ``count`` = bytes
  used) from ``ofs`` for min(count, size - ofs) bytes, the size taken at the request (the log
  being written is served up to what it has flushed). A packet with count < 90, or the last
  byte asked for, ends the transfer; a request at or past the end gets one LOG_DATA with
  count 0. A request from another link during a transfer gets "Log download in progress"; one
  from the same link is queued behind it (ArduPilot drops it, but sends short gap fills at
  once, so MAVProxy's batch of gap requests is served there too). An unknown id cancels.
* LOG_REQUEST_END ends any transfer. LOG_ERASE deletes every log except the one open for
  writing (ArduPilot erases all and restarts logging; here the flight logger keeps its file),
  and says what it did in a STATUSTEXT.
* Sending pauses while the vehicle's own last HEARTBEAT on the requesting link is more than 3 s
  (sim time) old ("give a heartbeat a chance"): ArduPilot stamps ``last_heartbeat_time`` where it
  sends MSG_HEARTBEAT (GCS_Common.cpp); a HEARTBEAT received from the client does not change
  it, so a client that never sends one is served as well.
* Pace: ArduPilot SITL sends 40 LOG_DATA per 400 Hz call (1.4 MB/s at most). Here a wall-clock
  token bucket capped by the link's queue room decides (``file_serving.Pacer``: 3.3 MB/s on
  the wire at most, cut when the client asks again for data already sent), so a download runs
  at ~2.7 MB/s on loopback without flooding a UDP receiver.
"""

from __future__ import annotations

import os

from quad_sitl.link.file_serving import DiskFile, log_data_msg, Pacer, list_logs, log_dir_of, open_log_path
from quad_sitl.link.protocols.base import Protocol

MAV_SEVERITY_ERROR, MAV_SEVERITY_INFO = 3, 6
DATA_LEN = 90
HEARTBEAT_TIMEOUT_US = 3_000_000   # sim time since our last HEARTBEAT on the requesting link


class LogTransfer(Protocol):
    name = "log_transfer"
    handles = ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE")
    RATE_BYTES_S = (3.3e6, 0.3e6, 3.3e6)  # pacing: start, min, max wire bytes/s (file_serving.Pacer)
    PACKET_BYTES = 110      # a LOG_DATA packet on the wire (MAVLink 2, 90 data bytes, signed)

    def __init__(self, server):
        super().__init__(server)
        self.link = None            # the link a list or download is running on
        self.activity = None        # None | "list" | "data"
        self.warned_armed = False
        self.stats = {"entries": 0, "packets": 0, "bytes": 0, "refused_armed": 0, "busy": 0,
                      "erased": 0}
        self._list: list = []       # LOG_ENTRY rows still to send
        self._file: DiskFile | None = None
        self._id = 0
        self._ofs = self._remaining = 0
        self._hw = 0                # end of the furthest LOG_DATA sent from the open file
        self._gap_hw = -1           # furthest gap asked for (repeats of a gap are not new losses)
        self._pending: list = []    # LOG_REQUEST_DATA of the sending link, queued behind the current one
        self.pacer = Pacer(*self.RATE_BYTES_S)

    # --- requests -------------------------------------------------------------------------
    def handle(self, link, msg) -> None:
        if self.server.fc.armed:
            self.stats["refused_armed"] += 1
            if not self.warned_armed:
                self.warned_armed = True
                self.server.statustext(MAV_SEVERITY_ERROR, "Disarm for log download", link=link)
            return
        self.warned_armed = False
        t = msg.get_type()
        if t == "LOG_REQUEST_LIST":
            self._request_list(link, msg.start, msg.end)
        elif t == "LOG_REQUEST_DATA":
            self._request_data(link, msg.id, msg.ofs, msg.count)
        elif t == "LOG_REQUEST_END":
            self._end()
        elif t == "LOG_ERASE":
            self._erase(link)
        self._pump()

    def _busy(self, link) -> None:
        self.stats["busy"] += 1
        self.server.statustext(MAV_SEVERITY_INFO, "Log download in progress", link=link)

    def _request_list(self, link, start: int, end: int) -> None:
        if self.link is not None:
            self._busy(link)
            return
        logs = list_logs(log_dir_of(self.server))
        n = len(logs)
        if n == 0:
            self._list = [(0, 0, 0, 0, 0)]
        else:
            first, last = max(1, start), min(end, n)
            self._list = [(i, n, last, int(logs[i - 1][3]), logs[i - 1][2]) for i in range(first, last + 1)]
        if self._list:
            self.link, self.activity = link, "list"

    def _request_data(self, link, log_id: int, ofs: int, count: int) -> None:
        restart = ofs == 0 and count == 0xFFFFFFFF   # a new download, not a gap fill
        if self.link is not None and self.link is not link:
            self._busy(link)
            return
        if log_id == self._id and self._gap_hw < ofs < self._hw and not restart:
            self._gap_hw = ofs     # a new gap (not a repeated request): the client lost packets
            self.pacer.loss()
        if self.link is not None:
            # ArduPilot drops these; we queue them (MAVProxy sends up to 20 gap requests at once)
            req = (log_id, ofs, count)
            if restart:
                self._pending.clear()
            if req not in self._pending and len(self._pending) < 64:
                self._pending.append(req)
            return
        if self._file is None or self._id != log_id:
            logs = list_logs(log_dir_of(self.server))
            self._close_file()
            if not 1 <= log_id <= len(logs):
                return
            try:
                self._file = DiskFile(logs[log_id - 1][1])
            except OSError:
                return
            self._id, self._hw, self._gap_hw = log_id, 0, -1
        size = self._file.current_size()
        self._ofs = ofs
        self._remaining = max(0, min(size - ofs, count))
        self.link, self.activity = link, "data"

    def _end(self) -> None:
        self.link = self.activity = None
        self._list, self._pending = [], []
        self._close_file()

    def _close_file(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file = None
        self._id = self._hw = 0

    def _erase(self, link) -> None:
        self._end()
        keep = open_log_path(self.server)
        removed, kept = 0, None
        for _, path, _, _ in list_logs(log_dir_of(self.server)):
            if keep is not None and path.resolve() == keep.resolve():
                kept = path.name
                continue
            try:
                os.unlink(path)
                removed += 1
            except OSError:
                pass
        self.stats["erased"] += removed
        text = f"Erased {removed} logs" + (f", kept {kept} (being written)" if kept else "")
        self.server.statustext(MAV_SEVERITY_INFO, text, link=link)

    # --- sending --------------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        if self.link is not None:
            self._pump()

    def _pump(self) -> None:
        link = self.link
        if link is None:
            return
        if link.closed:
            self._end()
            return
        if self.server.fc.armed:
            return
        sent = link.heartbeat_sent_us
        if sent is None or self.server.time_us - sent > HEARTBEAT_TIMEOUT_US:
            return  # "give a heartbeat a chance"
        if self.activity == "list":
            self._send_list(link)
        else:
            self._send_data(link)

    def _send_list(self, link) -> None:
        mav = link.mav
        while self._list:
            if link.queued_bytes > self.pacer.queue_cap // 2:
                return
            self.server.send(link, mav.log_entry_encode(*self._list.pop(0)))
            self.stats["entries"] += 1
        self.link = self.activity = None

    def _send_data(self, link) -> None:
        n = self.pacer.budget(link, self.PACKET_BYTES)
        if n <= 0:
            return
        f, ofs, remaining = self._file, self._ofs, self._remaining
        chunk = f.read(ofs, min(remaining, n * DATA_LEN)) if remaining > 0 else b""
        send, log_id = self.server.send, self._id
        pos = sent = 0
        done = False
        while sent < n and not done:
            data = chunk[pos:pos + DATA_LEN]
            count = len(data)
            send(link, log_data_msg(log_id, ofs + pos, count, data.ljust(DATA_LEN, b"\0")))
            sent += 1
            pos += count
            done = count < DATA_LEN or pos >= remaining
        self.pacer.spend(sent * self.PACKET_BYTES)
        self.stats["packets"] += sent
        self.stats["bytes"] += pos
        self._ofs, self._remaining = ofs + pos, remaining - pos
        self._hw = max(self._hw, ofs + pos)
        if done:
            self.link = self.activity = None  # the file stays open for gap requests
            if self._pending:
                self._request_data(link, *self._pending.pop(0))

    def on_link_closed(self, link) -> None:
        if link is self.link:
            self._end()

    def close(self) -> None:
        self._end()
