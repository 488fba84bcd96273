"""The protocol-unit interface: one small class per MAVLink sub-protocol.

A unit declares the message types it handles; the server routes every message addressed to us
(target_system 0 or ours) to the units listing its type, in registry order, then calls every
unit's ``update(now_us)`` once per tick. A unit never blocks and never raises into the sim: the
server catches, counts (``link.stats.errors["handler"]``) and logs any exception.

Per-link state goes in ``link.data[self.name]``; per-vehicle state in the instance (a reboot
builds fresh units). Units are built in registry order: look other units up with
``server.protocol(name)`` when handling, not in ``__init__`` (a later one may not exist yet). Periodic messages are best registered with the server's scheduler
(``server.register_message``), which then also serves SET_MESSAGE_INTERVAL / REQUEST_MESSAGE.

Template::

    class Example(Protocol):
        name = "example"
        handles = ("PING",)

        def handle(self, link, msg):
            self.server.send(link, link.mav.ping_encode(...))
"""

from __future__ import annotations


class Protocol:
    name: str = "base"
    handles: tuple[str, ...] = ()

    def __init__(self, server):
        self.server = server

    def handle(self, link, msg) -> None:
        """One decoded message addressed to us, of a type in ``handles``."""

    def update(self, now_us: int) -> None:
        """Once per 400 Hz tick, after all input of this tick was handled."""

    def on_link(self, link) -> None:
        """A new link (new UDP peer, accepted TCP client, opened port)."""

    def on_link_closed(self, link) -> None:
        """A link went away (TCP client closed); drop its state."""

    def close(self) -> None:
        """The server is shutting down or the vehicle reboots."""
