"""MAVLink transports, named like pymavlink/MAVProxy connection strings, all non-blocking.

``udpout:HOST:PORT`` send there (the socket is connected to it: only that address's replies are
read, the address is never re-learned; a broadcast address stays unconnected);
``udpin:HOST:PORT`` / ``udp:`` listen, one link per peer address seen; ``tcpin:HOST:PORT`` listen,
one link per accepted client; ``tcp:HOST:PORT`` connect out, reconnecting every second on
failure; ``/dev/ttyX[:BAUD]`` or ``serial:/dev/ttyX:BAUD`` (also ``,BAUD``) via pyserial.

The server polls each endpoint once per tick: at most ``RX_BUDGET_BYTES`` are read per link per
tick and every link has a capped outgoing queue (the oldest packets are dropped and counted), so
a slow or hostile peer can never stall the simulation. Listeners bind 127.0.0.1 unless the spec
names a host; ``bind_host`` (``--bind``) overrides the host of every listener.
"""

from __future__ import annotations

import socket
import time

from quad_sitl.errors import InputError
from quad_sitl.link.links import (RX_BUDGET_BYTES, TX_QUEUE_MAX_BYTES, Endpoint, Link,
                                  LinkStats, ParseBudget, resolve)
from quad_sitl.link.stream_endpoints import SerialPort, TcpIn, TcpOut

__all__ = ["Endpoint", "Link", "LinkStats", "TX_QUEUE_MAX_BYTES", "RX_BUDGET_BYTES", "UdpOut", "UdpIn", "TcpIn",
           "TcpOut", "SerialPort", "KINDS", "parse_endpoint", "open_endpoint"]

DATAGRAM_MAX = 1400          # UDP: packets are coalesced up to this size per datagram
MAX_UDP_PEERS = 16           # per udpin endpoint at once
UDP_RCVBUF_BYTES = 4 << 20  # a GCS writing hundreds of params at once must not overflow the kernel queue
PEER_TIMEOUT_S = 10.0        # a udpin peer silent this long (wall time: the peer's clock) is dropped
LIGHT_DATAGRAMS = 64         # a socket that read at most this many in the last housekeeping window (0.1 s
                             # of sim time) is light: read first, even when the input budget is spent
DEFAULT_BAUD = 115200
DEFAULT_LISTEN_HOST = "127.0.0.1"
SPEC_HELP = "udpout:HOST:PORT, udpin:HOST:PORT, udp:HOST:PORT, tcpin:HOST:PORT, tcp:HOST:PORT or /dev/ttyX[:BAUD]"


def _send_datagrams(sock, link: Link, addr) -> None:
    packets = link.take_queue()
    i, n = 0, len(packets)
    while i < n:
        chunk, size = [], 0
        while i < n and (not chunk or size + len(packets[i]) <= DATAGRAM_MAX):
            chunk.append(packets[i])
            size += len(packets[i])
            i += 1
        try:
            sock.sendto(b"".join(chunk), addr)
        except (BlockingIOError, InterruptedError):
            link.stats.tx_drops += n - i + len(chunk)
            return
        except OSError:
            link.stats.tx_errors += 1


def _udp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:        # the kernel caps it at net.core.rmem_max (212 KB default queue: ~100 small datagrams)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF_BYTES)
    except OSError:
        pass
    return sock


def _recv_datagrams(sock, budget: ParseBudget | None, light: bool = False):
    """((data, addr), ..., drained) read until the socket is empty (``drained``), the per-tick
    bytes or the CPU ``budget`` are spent (a flood of tiny datagrams costs ~1 us each to read;
    the kernel drops the rest). ``light``: the socket has been quiet, it may read within the
    budget's debt."""
    out, got, drained = [], 0, False
    clock = time.thread_time       # CPU time: a busy machine's preemption is not charged
    start = clock()
    while got < RX_BUDGET_BYTES and (budget is None or budget.allows(light)):
        try:
            data, addr = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            drained = True
            break
        except OSError:          # e.g. ICMP port unreachable surfaced on Linux
            drained = True
            break
        got += len(data)
        out.append((data, addr))
        if budget is not None and len(out) % 16 == 0:
            now = clock()
            budget.spend(now - start)
            start = now
    if budget is not None:
        budget.spend(clock() - start)
    return out, drained


class _UdpEndpoint(Endpoint):
    """Counts the datagrams read per housekeeping window: a socket that had few, and was read
    empty every time, is ``light``. A window in which it was not read at all (the input budget
    was short) keeps a flooding socket busy (many datagrams, or a peer's backlog full, when it
    was last read); one that was busy only because the budget ran out is light again."""

    _window_datagrams = 0
    _window_backlogged = False
    _window_read = False
    _flooding = False
    light = True

    def _read(self) -> list:
        self._window_read = True
        if any(link.rx_room < RX_BUDGET_BYTES for link in self.links):
            # a peer's backlog is (nearly) full: leave the datagrams in the kernel's queue (it drops
            # past SO_RCVBUF) rather than read them only to drop them, as TCP pushes back
            self._window_backlogged = self._flooding = True
            return []
        got, drained = _recv_datagrams(self.sock, self.read_budget, self.light)
        self._window_datagrams += len(got)
        self._window_backlogged |= not drained
        return got

    def housekeeping(self) -> None:
        if self._window_read:
            if self._window_datagrams > LIGHT_DATAGRAMS:
                self._flooding = True
            elif not self._window_backlogged:
                self._flooding = False
            self.light = self._window_datagrams <= LIGHT_DATAGRAMS and not self._window_backlogged
        else:
            self.light = not self._flooding
        self._window_datagrams, self._window_backlogged, self._window_read = 0, False, False


class UdpOut(_UdpEndpoint):
    kind = "udpout"

    def open(self) -> None:
        self.addr = resolve(self.host, self.port, self.spec)
        self.sock = _udp_socket()
        self.sock.setblocking(False)
        if self.host.endswith(".255"):
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        else:
            # connected: the kernel delivers only datagrams from the peer, so nobody else on
            # the machine or network can inject commands through our ephemeral port
            try:
                self.sock.connect(self.addr)
            except OSError as e:
                self.sock.close()
                raise InputError(self.spec, None, f"{self.host}:{self.port}", f"a reachable UDP address ({e.strerror})") from None
        self.link = self._new_link(self.spec, self.addr)

    def fds(self) -> list:
        return [self.sock.fileno()]

    def poll(self, ready=None) -> list:
        if ready is not None and self.sock.fileno() not in ready:
            return []
        return [(self.link, data) for data, _ in self._read()]

    def flush(self) -> None:
        for link in self.take_tx_links():
            _send_datagrams(self.sock, link, self.addr)

    def close(self) -> None:
        super().close()
        self.sock.close()


class UdpIn(_UdpEndpoint):
    kind = "udpin"
    listener = True

    def open(self) -> None:
        self.sock = _udp_socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((self.host, self.port))
        except OSError as e:
            self.sock.close()
            raise InputError(self.spec, None, f"{self.host}:{self.port}", f"a free UDP port ({e.strerror})") from None
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.peers: dict = {}
        self.peer_timeout_s = PEER_TIMEOUT_S
        self.expired_peers = 0
        self._heard: dict = {}          # addr -> wall time of its last datagram
        self._next_expiry = 0.0

    def fds(self) -> list:
        return [self.sock.fileno()]

    def poll(self, ready=None) -> list:
        if ready is not None and self.sock.fileno() not in ready:
            return []
        out = []
        now = time.monotonic()
        for data, addr in self._read():
            link = self.peers.get(addr)
            if link is None:
                if len(self.peers) >= MAX_UDP_PEERS:
                    self.refused_peers += 1
                    continue
                link = self.peers[addr] = self._new_link(f"{self.kind}:{self.host}:{self.port} <- {addr[0]}:{addr[1]}", addr)
            self._heard[addr] = now
            out.append((link, data))
        return out

    def housekeeping(self) -> None:
        """Forget peers that sent nothing for ``peer_timeout_s``: no more streams to them, room for new ones."""
        super().housekeeping()
        now = time.monotonic()
        if now < self._next_expiry:
            return
        self._next_expiry = now + min(1.0, self.peer_timeout_s / 4)
        for addr in [a for a, t in self._heard.items() if now - t > self.peer_timeout_s]:
            del self._heard[addr]
            self._close_link(self.peers.pop(addr))
            self.expired_peers += 1

    def flush(self) -> None:
        for link in self.take_tx_links():
            _send_datagrams(self.sock, link, link.peer)

    def close(self) -> None:
        super().close()
        self.peers.clear()
        self._heard.clear()
        self.sock.close()


KINDS = {"udpout": UdpOut, "udpin": UdpIn, "udp": UdpIn, "tcpin": TcpIn, "tcp": TcpOut, "serial": SerialPort}


def parse_endpoint(spec: str, default_kind: str = "udpout", bind_host: str | None = None):
    """(class, host, port) of one connection string; InputError naming it when malformed."""
    s = str(spec).strip()
    kind, rest = (s.split(":", 1) if ":" in s and s.split(":", 1)[0] in KINDS else (None, s))
    if kind is None and (s.startswith("/") or s.upper().startswith("COM")):
        kind, rest = "serial", s
    if kind == "serial":
        dev, _, baud = rest.replace(",", ":").partition(":")
        try:
            baud_i = int(baud) if baud else DEFAULT_BAUD
        except ValueError:
            raise InputError(spec, None, baud, "a baud rate (integer), e.g. /dev/ttyUSB0:57600") from None
        if not dev or baud_i <= 0:
            raise InputError(spec, None, spec, SPEC_HELP)
        return SerialPort, dev, baud_i
    kind = kind or default_kind
    host, sep, port = rest.rpartition(":")
    if not sep:
        host, port = "", rest
    try:
        port_i = int(port)
    except ValueError:
        raise InputError(spec, None, spec, SPEC_HELP) from None
    if not 0 <= port_i <= 65535 or (port_i == 0 and kind in ("udpout", "tcp")):
        raise InputError(spec, None, port_i, "a port number 1..65535")
    cls = KINDS[kind]
    if cls in (UdpIn, TcpIn):
        host = bind_host if bind_host is not None else (host or DEFAULT_LISTEN_HOST)
    elif not host:
        host = "127.0.0.1"
    return cls, host, port_i


def open_endpoint(spec: str, channel: int, on_link=None, on_close=None, default_kind: str = "udpout",
                  bind_host: str | None = None) -> Endpoint:
    cls, host, port = parse_endpoint(spec, default_kind, bind_host)
    ep = cls(spec, host, port, channel, on_link, on_close)
    ep.open()
    return ep
