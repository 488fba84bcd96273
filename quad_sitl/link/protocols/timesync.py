"""TIMESYNC (GCS_Common.cpp handle_timesync): a request (tc1 == 0) is answered with
tc1 = our time in ns (sim time since boot, as SITL's micros64) and ts1 echoed. A message with
tc1 != 0 is a reply to a request of ours; we keep its round trip per link (``rtt_us``).

Note: ArduPilot adds its sysid to the ts1 of its *own* requests (timesync_timestamp_ns) so it
recognises the replies; replies to a GCS carry the plain receive time, as here.
"""

from __future__ import annotations

from quad_sitl.link.protocols.base import Protocol


class Timesync(Protocol):
    name = "timesync"
    handles = ("TIMESYNC",)

    def __init__(self, server):
        super().__init__(server)
        self.replies = 0
        self.rtt_us: dict = {}        # link name -> last round trip (sim us)
        self._sent: dict = {}         # link name -> ts1 of our last request

    def handle(self, link, msg) -> None:
        now_ns = self.server.time_us * 1000
        if msg.tc1 == 0:
            self.server.send(link, link.mav.timesync_encode(now_ns, msg.ts1))
            self.replies += 1
        elif self._sent.get(link.name) == msg.ts1:
            self.rtt_us[link.name] = (now_ns - msg.ts1) // 1000

    def request(self, link) -> None:
        """Send our own TIMESYNC request (ts1 = now ns + sysid, as ArduPilot)."""
        ts1 = self.server.time_us * 1000 + self.server.sysid
        self._sent[link.name] = ts1
        self.server.send(link, link.mav.timesync_encode(0, ts1))
