"""Link: one conversation with one peer (its own pymavlink MAVLink instance, outgoing queue,
counters and scheduler state), LinkStats (its counters) and Endpoint (the transport base class).

Endpoints (endpoints.py) create links; the server packs messages with ``link.mav`` (whose
``file`` is the link's queue writer) and flushes the queue through the endpoint each tick.
The queue is capped at TX_QUEUE_MAX_BYTES: beyond it the oldest packets are dropped and counted
in ``stats.tx_drops``, so a slow peer never grows memory or stalls the simulation.

Input waits in the link's ``rx_backlog`` (at most RX_BACKLOG_MAX_BYTES; stream transports stop
reading when it is full, UDP drops and counts the excess) until the server parses it. Parsing
costs about 0.5-1.3 us per byte in pymavlink whatever the bytes are, so all input handling
(reading, parsing, a hostile link's handlers) is paid from ONE ``ParseBudget`` for all links
together, a small share of the simulation's own time: hostile peers pour in as much as they like
and are handled at a bounded total cost, while a ground station (a light link, served first and
allowed a bounded debt) never comes near it.
"""

from __future__ import annotations

import socket
import time
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.errors import InputError

RX_BUDGET_BYTES = 16384      # per link per tick (400 Hz: 6.5 MB/s of sim time, far above real MAVLink)
TX_QUEUE_MAX_BYTES = 262144  # per link; beyond it the oldest packets are dropped
RX_BACKLOG_MAX_BYTES = 65536  # per link: input read but not parsed yet
NOISY_MIN_ERRORS = 3         # rx errors in a 0.1 s (sim) window before a link can count as noisy ...
NOISY_ERROR_RATIO = 0.25     # ... and more than this many per good packet (loopback GCS: 0; a bad serial line: a few %)
LIGHT_BACKLOG_BYTES = 16384  # a clean link with no more input waiting (a 349-param upload is 13 KB) is
                             # parsed even when the server's budget is spent
IDLE_SHARE = 0.002           # of the sim thread's off-CPU time input handling may use on top of its CPU share
                             # (--speedup 1: ~2 ms per sim second; flat out on a busy machine: a little)


class InputClock:
    """What input handling may be paid from: the CPU time the simulation thread used and the
    wall time it spent off the CPU (sleeping to keep --speedup, or waiting for a busy machine:
    that is why only a small share of it is ever used). Both are totals, so the clock is read
    (one ``thread_time`` syscall) only when there is input to pay for, never on a quiet tick;
    always from the simulation thread."""

    __slots__ = ("cpu_s", "idle_s", "_last")

    def __init__(self):
        self.cpu_s = self.idle_s = 0.0
        self._last = None

    def refresh(self) -> float:
        """Bring the totals up to now; returns the thread's CPU time (``time.thread_time``)."""
        wall, cpu = time.perf_counter(), time.thread_time()
        if self._last is not None:
            d_cpu = max(0.0, cpu - self._last[1])
            self.cpu_s += d_cpu
            self.idle_s += max(0.0, (wall - self._last[0]) - d_cpu)
        self._last = (wall, cpu)
        return cpu


class ParseBudget:
    """A token bucket of CPU seconds for work on input (reading, parsing), holding at most
    ``burst_s``, filled by ``share`` of the clock's CPU time and ``idle_share`` of its idle time:
    flat out, input costs at most ``share`` of the simulation's own time whatever the machine's
    load; paced, it may also use a little of the time the loop would sleep anyway."""

    __slots__ = ("clock", "share", "idle_share", "burst_s", "tokens_s", "spent_s", "_mark")

    # a light consumer (a ground station) may still spend while the tokens are above this many
    # bursts below zero: it is served first and never starved, and the total stays bounded
    DEBT_BURSTS = 1.0

    def __init__(self, clock: InputClock, share: float, idle_share: float, burst_s: float):
        self.clock, self.share, self.idle_share, self.burst_s = clock, share, idle_share, burst_s
        self.tokens_s = burst_s
        self.spent_s = 0.0
        self._mark = (clock.cpu_s, clock.idle_s)

    def refill(self) -> None:
        c = self.clock
        cpu0, idle0 = self._mark
        self.tokens_s = min(self.burst_s, self.tokens_s + self.share * (c.cpu_s - cpu0)
                            + self.idle_share * (c.idle_s - idle0))
        self._mark = (c.cpu_s, c.idle_s)

    @property
    def available(self) -> bool:
        return self.tokens_s > 0.0

    def allows(self, light: bool) -> bool:
        """May a consumer spend now: anyone while tokens last, a light one within the debt."""
        return self.tokens_s > (-self.DEBT_BURSTS * self.burst_s if light else 0.0)

    def spend(self, seconds: float) -> None:
        self.tokens_s -= seconds
        self.spent_s += seconds


class LinkStats:
    """Counters of one link; rates (packets per sim second) are refreshed by the server."""

    __slots__ = ("rx_packets", "rx_bytes", "rx_errors", "errors", "rx_other_target", "rx_dropped_bytes",
                 "rx_parse_s", "tx_packets", "tx_bytes", "tx_drops", "tx_errors", "rx_rate", "tx_rate", "noisy",
                 "clean", "_mark", "_noise_mark")

    def __init__(self):
        self.rx_packets = self.rx_bytes = self.rx_errors = self.rx_other_target = 0
        self.rx_dropped_bytes = 0          # input dropped unparsed (backlog full)
        self.rx_parse_s = 0.0              # time spent reading and parsing this link's input (and, unless
                                           # it is light, handling it): the order links are served in
        self.tx_packets = self.tx_bytes = self.tx_drops = self.tx_errors = 0
        self.errors: dict[str, int] = {}   # rx error kind -> count (bad_crc, bad_data, unknown_msg, ...)
        self.rx_rate = self.tx_rate = 0.0
        self.noisy = False                 # mostly bad input in the last window: no streams
        self.clean = False                 # its last window with input had good packets and no error
        self._mark = None                  # (time_us, rx_packets, tx_packets) of the last rate update
        self._noise_mark = (0, 0)          # (rx_packets, rx_errors) at the last noise check

    @property
    def muted(self) -> bool:
        """HEARTBEAT only: its input was mostly errors lately, or it sent bytes but not one valid
        packet yet (a udpin peer that only sends garbage, input still waiting to be parsed)."""
        return self.noisy or (self.rx_packets == 0 and self.rx_bytes > 0)

    def error(self, kind: str) -> None:
        self.rx_errors += 1
        self.errors[kind] = self.errors.get(kind, 0) + 1

    def refresh(self, now_us: int) -> bool:
        """The server's 0.1 s update: rates (once a second) and noise, each only when due or
        when there was input; True when ``muted`` changed."""
        muted = self.muted
        if self._mark is None or not 0 <= now_us - self._mark[0] < 1_000_000:
            self.update_rates(now_us)
        if (self.rx_packets, self.rx_errors) != self._noise_mark:
            self.update_noise()
        return self.muted != muted

    def update_rates(self, now_us: int, window_us: int = 1_000_000) -> None:
        if self._mark is None or now_us < self._mark[0]:
            self._mark = (now_us, self.rx_packets, self.tx_packets)
            return
        dt = now_us - self._mark[0]
        if dt >= window_us:
            self.rx_rate = (self.rx_packets - self._mark[1]) * 1e6 / dt
            self.tx_rate = (self.tx_packets - self._mark[2]) * 1e6 / dt
            self._mark = (now_us, self.rx_packets, self.tx_packets)

    def update_noise(self) -> None:
        """Called every 0.1 s of sim time: ``noisy`` after a window of mostly errors, until a
        window with good packets and no error."""
        good, bad = self.rx_packets - self._noise_mark[0], self.rx_errors - self._noise_mark[1]
        if bad >= NOISY_MIN_ERRORS and bad > NOISY_ERROR_RATIO * good:
            self.noisy = True
        elif bad == 0 and good > 0:
            self.noisy = False
        if bad or good:
            self.clean = bad == 0
        self._noise_mark = (self.rx_packets, self.rx_errors)

    def as_dict(self) -> dict:
        return {"rx_packets": self.rx_packets, "rx_bytes": self.rx_bytes, "rx_errors": self.rx_errors,
                "errors": dict(self.errors), "rx_other_target": self.rx_other_target,
                "rx_dropped_bytes": self.rx_dropped_bytes, "rx_parse_s": self.rx_parse_s,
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
        self.next_wake = 1 << 62        # sim us of its entry in the server's wake heap (1 << 62: none)
        self.stream_stretch = 1.0       # >1: intervals stretched to keep within the server's stream budget
        self.data: dict = {}            # per-protocol state, keyed by protocol name
        self._q: deque = deque()
        self._queued = 0
        self._partial = b""             # stream transports: bytes of a half-sent write
        self.rx_backlog = bytearray()   # input not parsed yet (server.tick parses it within budget)

    def __repr__(self) -> str:
        return f"<Link {self.name}>"

    def queue(self, buf: bytes) -> None:
        if self.closed:
            return
        if not self._q:
            self.endpoint.tx_ready(self)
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

    @property
    def has_queued(self) -> bool:
        """Packets wait to be sent (a half-sent write does not count: see ``take_unsent``)."""
        return bool(self._q)

    def take_queue(self) -> list[bytes]:
        out = list(self._q)
        self._q.clear()
        self._queued = 0
        return out

    def take_unsent(self) -> bytes:
        """Stream transports: the bytes of a half-sent write (to be written first), cleared."""
        data, self._partial = self._partial, b""
        return data

    def keep_unsent(self, data: bytes) -> None:
        """Stream transports: what a write left unsent; new packets wait in the queue meanwhile."""
        self._partial = bytes(data)

    def drop_queue(self) -> None:
        self.stats.tx_drops += len(self._q)
        self.take_queue()
        self._partial = b""

    @property
    def light(self) -> bool:
        """A link whose last input was clean, with little waiting (a ground station): served
        first, never starved. A new link has to show a clean window first (0.1 s of sim time)."""
        return self.stats.clean and len(self.rx_backlog) <= LIGHT_BACKLOG_BYTES

    @property
    def rx_room(self) -> int:
        """Bytes the backlog can still take (stream transports read no more than this)."""
        return max(0, RX_BACKLOG_MAX_BYTES - len(self.rx_backlog))

    def feed(self, data: bytes) -> None:
        """Queue input for parsing; what does not fit is dropped and counted."""
        room = self.rx_room
        if len(data) > room:
            self.stats.rx_dropped_bytes += len(data) - room
            data = data[:room]
        self.rx_backlog += data

    def take_input(self, n: int) -> bytes:
        chunk = bytes(self.rx_backlog[:n])
        del self.rx_backlog[:n]
        return chunk

    def reset_parser(self) -> None:
        m = self.mav
        m.buf = bytearray()
        m.buf_index = 0
        m.expected_length = mavlink2.HEADER_LEN_V1 + 2
        m.have_prefix_error = False


class Endpoint:
    """One connection string. Subclasses implement open/poll/flush/close."""

    kind = "?"
    read_budget = None    # the server's input ParseBudget, for reading datagrams (None: unlimited)
    listener = False      # binds a local port (udpin, tcpin): ``port`` is the port actually bound
    light = True          # quiet lately: read first and even from the input budget's debt (UDP counts)

    def __init__(self, spec: str, host: str, port: int, channel: int, on_link=None, on_close=None):
        self.spec, self.host, self.port, self.channel = spec, host, port, channel
        self.links: list[Link] = []
        self.tx_links: dict[Link, None] = {}   # links with packets queued (an ordered set): what flush() sends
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
        self.tx_links.pop(link, None)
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

    def tx_ready(self, link: Link) -> None:
        """``link`` has packets queued: the next flush sends them (a quiet link costs no flush)."""
        self.tx_links[link] = None

    def take_tx_links(self) -> list:
        """The links with packets queued, cleared (a link whose write was cut short is put back)."""
        links = list(self.tx_links)
        self.tx_links.clear()
        return links

    def flush(self) -> None:
        """Send what the links in ``tx_links`` have queued."""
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
