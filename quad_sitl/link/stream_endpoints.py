"""Byte-stream transports: ``tcpin:`` (listen, one link per client), ``tcp:`` (connect out,
reconnect every RECONNECT_S), serial devices and ptys (pyserial opens and configures the port;
reads and writes go straight to its non-blocking fd). See endpoints.py for the common rules.
"""

from __future__ import annotations

import errno
import os
import socket
import time

from quad_sitl.errors import InputError
from quad_sitl.link.links import RX_BUDGET_BYTES, Endpoint, Link, resolve

RECONNECT_S = 1.0            # tcp: out, wall seconds between attempts
_SOFT_ERRNOS = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR)


def _write_some(write, data: bytes):
    """Bytes written by ``write(data)`` (0 when it would block); None when the peer is gone."""
    try:
        n = write(data)
    except (BlockingIOError, InterruptedError):
        return 0
    except OSError as e:
        return 0 if e.errno in _SOFT_ERRNOS else None
    return n or 0


def _stream_flush(link: Link, write) -> bool:
    """Write the queue through ``write(bytes) -> n``; False when the peer is gone.

    A half-written buffer is finished first; until it is, new packets wait in the (capped)
    queue, so a peer that stops reading costs dropped packets, never memory or time.
    """
    data = link.take_unsent()
    if data:
        n = _write_some(write, data)
        if n is None:
            return False
        if n < len(data):
            link.keep_unsent(data[n:])
            return True
    if not link.has_queued:
        return True
    data = b"".join(link.take_queue())
    n = _write_some(write, data)
    if n is None:
        return False
    if n < len(data):
        link.keep_unsent(data[n:])
    return True


def _stream_read(read, budget: int = RX_BUDGET_BYTES):
    """(data, alive) from ``read(n)`` until empty or the budget is spent."""
    chunks, got = [], 0
    while got < budget:
        try:
            data = read(min(65536, budget - got))
        except (BlockingIOError, InterruptedError):
            break
        except OSError as e:
            if e.errno in _SOFT_ERRNOS:
                break
            return b"".join(chunks), False
        if not data:
            return b"".join(chunks), False
        chunks.append(data)
        got += len(data)
    return b"".join(chunks), True


class TcpIn(Endpoint):
    kind = "tcpin"
    listener = True

    def open(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((self.host, self.port))
        except OSError as e:
            self.sock.close()
            raise InputError(self.spec, None, f"{self.host}:{self.port}", f"a free TCP port ({e.strerror})") from None
        self.sock.listen(8)
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.clients: dict = {}   # link -> socket

    @property
    def light(self) -> bool:
        """No client with input waiting that is not light (a hostile client's full backlog)."""
        return not any(link.rx_backlog and not link.light for link in self.clients)

    def _accept(self) -> None:
        for _ in range(8):
            try:
                conn, addr = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            link = self._new_link(f"{self.kind}:{self.host}:{self.port} <- {addr[0]}:{addr[1]}", addr)
            self.clients[link] = conn
            self.fds_version += 1

    def fds(self) -> list:
        return [self.sock.fileno()] + [c.fileno() for c in self.clients.values()]

    def poll(self, ready=None) -> list:
        if ready is None or self.sock.fileno() in ready:
            self._accept()
        out = []
        for link, conn in list(self.clients.items()):
            if ready is not None and conn.fileno() not in ready:
                continue
            data, alive = _stream_read(conn.recv, min(RX_BUDGET_BYTES, link.rx_room))
            if data:
                out.append((link, data))
            if not alive:
                self._drop(link)
        return out

    def _drop(self, link: Link) -> None:
        conn = self.clients.pop(link, None)
        if conn is not None:
            conn.close()
            self.fds_version += 1
        self._close_link(link)

    def flush(self) -> None:
        for link in self.take_tx_links():
            conn = self.clients.get(link)
            if conn is None:
                continue
            if not _stream_flush(link, conn.send):
                self._drop(link)
            elif link.queued_bytes:
                self.tx_ready(link)             # the socket took only part: the rest next tick

    def close(self) -> None:
        for link in list(self.clients):
            self._drop(link)
        super().close()
        self.sock.close()


class TcpOut(Endpoint):
    """``tcp:HOST:PORT``: connect out; one link that survives reconnects (its stats are kept)."""

    kind = "tcp"

    def open(self) -> None:
        self.addr = resolve(self.host, self.port, self.spec)
        self.sock = None
        self.connected = False
        self._next_try = 0.0
        self.link = self._new_link(self.spec, self.addr)

    def _try_connect(self) -> None:
        now = time.monotonic()
        if self.sock is None:
            if now < self._next_try:
                return
            self._next_try = now + RECONNECT_S
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.sock.setblocking(False)
            self.sock.connect_ex(self.addr)
            return
        err = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if err not in (0, errno.EINPROGRESS, errno.EALREADY):
            self._disconnect()
            return
        try:
            self.sock.getpeername()
        except OSError:
            if now > self._next_try:   # still not connected after RECONNECT_S: start over
                self._disconnect()
            return
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.connected = True
        self.fds_version += 1
        self.link.reset_parser()

    def _disconnect(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None
        if self.connected:
            self.fds_version += 1
        self.connected = False
        self.link.drop_queue()

    @property
    def always_poll(self) -> bool:
        return not self.connected

    def fds(self) -> list:
        return [self.sock.fileno()] if self.connected else []

    def poll(self, ready=None) -> list:
        if not self.connected:
            self._try_connect()
            if not self.connected:
                return []
        data, alive = _stream_read(self.sock.recv, min(RX_BUDGET_BYTES, self.link.rx_room))
        if not alive:
            self._disconnect()
        return [(self.link, data)] if data else []

    def flush(self) -> None:
        self.take_tx_links()
        if not self.connected:
            self.link.drop_queue()
            return
        if not _stream_flush(self.link, self.sock.send):
            self._disconnect()
        elif self.link.queued_bytes:
            self.tx_ready(self.link)

    def close(self) -> None:
        self._disconnect()
        super().close()


class SerialPort(Endpoint):
    """A serial device (or a pty) opened with pyserial, read and written without blocking."""

    kind = "serial"

    def open(self) -> None:
        import serial

        try:
            self.ser = serial.Serial(self.host, baudrate=self.port, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as e:
            raise InputError(self.spec, None, self.host, f"a serial device that can be opened ({e})") from None
        self.fd = self.ser.fileno()
        self.link = self._new_link(self.spec, self.host)

    def _read(self, n: int) -> bytes:
        try:
            return os.read(self.fd, n)
        except OSError as e:
            if e.errno == errno.EIO:   # pty with no master side open yet: nothing to read
                raise BlockingIOError from None
            raise

    def fds(self) -> list:
        return [self.fd]

    def poll(self, ready=None) -> list:
        if ready is not None and self.fd not in ready:
            return []
        data, _alive = _stream_read(self._read, min(RX_BUDGET_BYTES, self.link.rx_room))   # a serial port is never "closed" by the peer
        return [(self.link, data)] if data else []

    def flush(self) -> None:
        self.take_tx_links()
        if not _stream_flush(self.link, lambda b: os.write(self.fd, b)):
            self.link.drop_queue()
            self.link.stats.tx_errors += 1
        elif self.link.queued_bytes:
            self.tx_ready(self.link)

    def close(self) -> None:
        super().close()
        self.ser.close()
