"""Link: one conversation with one peer (its own pymavlink MAVLink instance, outgoing queue,
counters and scheduler state), LinkStats (its counters) and Endpoint (the transport base class).

Endpoints (endpoints.py) create links; the server packs messages with ``link.mav`` (whose
``file`` is the link's queue writer) and flushes the queue through the endpoint each tick.
The queue is capped at TX_QUEUE_MAX_BYTES: beyond it the oldest packets are dropped and counted
in ``stats.tx_drops``, so a slow peer never grows memory or stalls the simulation.
"""

from __future__ import annotations

import socket
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.errors import InputError

RX_BUDGET_BYTES = 16384      # per link per tick (400 Hz: 6.5 MB/s of sim time, far above real MAVLink)
TX_QUEUE_MAX_BYTES = 262144  # per link; beyond it the oldest packets are dropped


class LinkStats:
    """Counters of one link; rates (packets per sim second) are refreshed by the server."""

    __slots__ = ("rx_packets", "rx_bytes", "rx_errors", "errors", "rx_other_target", "tx_packets",
                 "tx_bytes", "tx_drops", "tx_errors", "rx_rate", "tx_rate", "_mark")

    def __init__(self):
        self.rx_packets = self.rx_bytes = self.rx_errors = self.rx_other_target = 0
        self.tx_packets = self.tx_bytes = self.tx_drops = self.tx_errors = 0
        self.errors: dict[str, int] = {}   # rx error kind -> count (bad_crc, bad_data, unknown_msg, ...)
        self.rx_rate = self.tx_rate = 0.0
        self._mark = None                  # (time_us, rx_packets, tx_packets) of the last rate update

    def error(self, kind: str) -> None:
        self.rx_errors += 1
        self.errors[kind] = self.errors.get(kind, 0) + 1

    def update_rates(self, now_us: int, window_us: int = 1_000_000) -> None:
        if self._mark is None or now_us < self._mark[0]:
            self._mark = (now_us, self.rx_packets, self.tx_packets)
            return
        dt = now_us - self._mark[0]
        if dt >= window_us:
            self.rx_rate = (self.rx_packets - self._mark[1]) * 1e6 / dt
            self.tx_rate = (self.tx_packets - self._mark[2]) * 1e6 / dt
            self._mark = (now_us, self.rx_packets, self.tx_packets)

    def as_dict(self) -> dict:
        return {"rx_packets": self.rx_packets, "rx_bytes": self.rx_bytes, "rx_errors": self.rx_errors,
                "errors": dict(self.errors), "rx_other_target": self.rx_other_target,
                "tx_packets": self.tx_packets, "tx_bytes": self.tx_bytes, "tx_drops": self.tx_drops,
                "tx_errors": self.tx_errors, "rx_rate": self.rx_rate, "tx_rate": self.tx_rate}


class _Writer:
    """The ``file`` of a link's MAVLink instance: packed packets go to the link's queue."""

    __slots__ = ("link",)

    def __init__(self, link):
        self.link = link

    def write(self, buf) -> None:
        self.link.queue(bytes(buf))


class Link:
    """One conversation with one peer: its own MAVLink instance, queue, stats and scheduler state."""

    def __init__(self, endpoint, name: str, channel: int, peer=None):
        self.endpoint = endpoint
        self.name = name
        self.channel = channel          # SRn_ parameter index / signing link_id
        self.peer = peer                # socket address (UDP/TCP) or device path
        self.mav = mavlink2.MAVLink(_Writer(self), srcSystem=1, srcComponent=1)
        self.mav.robust_parsing = True
        self.stats = LinkStats()
        self.mavlink1 = False           # reply in MAVLink1 (peer has only spoken v1 so far)
        self.seen_v2 = False
        self.sysid = self.compid = None  # of the peer (its HEARTBEAT, else its first message)
        self.peer_type = None           # MAV_TYPE from the peer's HEARTBEAT
        self.last_heartbeat_us = None   # sim time of the peer's last HEARTBEAT
        self.heartbeat_sent_us = None   # sim time of our last HEARTBEAT on this link (log transfer pacing)
        self.last_rx_us = None
        self.closed = False
        self.intervals: dict[int, int] = {}   # msg id -> interval us (scheduler, owned by the server)
        self.next_due: dict[int, int] = {}
        self.next_wake = 0
        self.stream_stretch = 1.0       # >1: intervals stretched to keep within the server's stream budget
        self.data: dict = {}            # per-protocol state, keyed by protocol name
        self._q: deque = deque()
        self._queued = 0
        self._partial = b""             # stream transports: bytes of a half-sent write

    def __repr__(self) -> str:
        return f"<Link {self.name}>"

    def queue(self, buf: bytes) -> None:
        if self.closed:
            return
        self._q.append(buf)
        self._queued += len(buf)
        self.stats.tx_packets += 1
        self.stats.tx_bytes += len(buf)
        while self._queued > TX_QUEUE_MAX_BYTES and self._q:
            self._queued -= len(self._q.popleft())
            self.stats.tx_drops += 1

    @property
    def queued_bytes(self) -> int:
        return self._queued + len(self._partial)

    def take_queue(self) -> list[bytes]:
        out = list(self._q)
        self._q.clear()
        self._queued = 0
        return out

    def drop_queue(self) -> None:
        self.stats.tx_drops += len(self._q)
        self.take_queue()
        self._partial = b""

    def reset_parser(self) -> None:
        m = self.mav
        m.buf = bytearray()
        m.buf_index = 0
        m.expected_length = mavlink2.HEADER_LEN_V1 + 2
        m.have_prefix_error = False


class Endpoint:
    """One connection string. Subclasses implement open/poll/flush/close."""

    kind = "?"
    listener = False      # binds a local port (udpin, tcpin): ``port`` is the port actually bound

    def __init__(self, spec: str, host: str, port: int, channel: int, on_link=None, on_close=None):
        self.spec, self.host, self.port, self.channel = spec, host, port, channel
        self.links: list[Link] = []
        self._on_link = on_link or (lambda link: None)
        self._on_close = on_close or (lambda link: None)
        self.refused_peers = 0

    def _new_link(self, name: str, peer=None) -> Link:
        link = Link(self, name, self.channel, peer)
        self.links.append(link)
        self._on_link(link)
        return link

    def _close_link(self, link: Link) -> None:
        if link in self.links:
            self.links.remove(link)
        link.closed = True
        self._on_close(link)

    always_poll = False   # poll every tick even without readable fds (tcp: connecting)

    def open(self) -> None:
        raise NotImplementedError

    def fds(self) -> list:
        """File descriptors to watch for input; ``fds_version`` changes when this list does."""
        return []

    fds_version = 0

    def poll(self, ready=None) -> list:
        """[(link, bytes)] read this tick (``ready``: readable fds, None = try all), bounded per link."""
        raise NotImplementedError

    def flush(self) -> None:
        raise NotImplementedError

    def housekeeping(self) -> None:
        """Called about ten times a second (sim time): drop dead peers and the like."""

    def close(self) -> None:
        for link in list(self.links):
            self._close_link(link)

    def describe(self) -> str:
        """The spec with the address actually bound (port 0 -> the port chosen)."""
        if self.listener:
            return f"{self.kind}:{self.host}:{self.port}"
        return self.spec


def resolve(host: str, port: int, spec: str) -> tuple:
    try:
        return socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    except OSError as e:
        raise InputError(spec, None, host, f"a resolvable host ({e})") from None
