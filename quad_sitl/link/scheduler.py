"""The per-link message scheduler (a mixin of MavlinkServer), in sim time.

Protocol units register a builder per message id (``builder(link) -> msg | None``) with an
optional default interval (HEARTBEAT: 1 s). Each link then holds ``intervals`` (msg id -> us)
and ``next_due``; ``_run_schedule(now)`` sends what is due. The links wait in one heap keyed by
their earliest due time (``link.next_wake``), so a tick costs one comparison plus the work of
the links that have something due, however many peers are connected; a link with nothing
scheduled is not in it at all. The same builders serve REQUEST_MESSAGE
(``send_now``) and SET_MESSAGE_INTERVAL (``set_interval``); the stream logic is in
protocols/streams.py.
"""

from __future__ import annotations

import heapq
import itertools
import logging

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

log = logging.getLogger("quad_sitl.link")

TICK_US = 2500              # the 400 Hz loop: no message can be scheduled faster
NEVER_US = 1 << 62          # ``link.next_wake`` of a link with nothing scheduled
_HEARTBEAT = 0
# Periodic messages per second of sim time, all links together (HEARTBEAT not counted). Beyond
# it the links asking most are slowed to a fair share, so peers that ask 400 Hz of everything
# cannot slow the simulation (MAVProxy's default, every stream at 4 Hz, asks 92). A link whose
# input was mostly errors lately, or that sent bytes but no valid packet yet (``stats.muted``),
# gets HEARTBEAT only.
STREAM_BUDGET_MSGS_S = 1200


def fair_share(rates, budget: float) -> float:
    """The cap c with sum(min(r, c)) == budget (water-filling); inf when everything fits."""
    remaining, ordered = float(budget), sorted(rates)
    for i, r in enumerate(ordered):
        fair = remaining / (len(ordered) - i)
        if r > fair:
            return fair
        remaining -= r
    return float("inf")


def msg_id(name_or_id) -> int | None:
    """MAVLink message id from a name ("ATTITUDE") or an id; None when the dialect lacks it."""
    if isinstance(name_or_id, int):
        return name_or_id if name_or_id in mavlink2.mavlink_map else None
    return getattr(mavlink2, "MAVLINK_MSG_ID_" + str(name_or_id).upper(), None)


def msg_name(mid: int) -> str:
    cls = mavlink2.mavlink_map.get(mid)
    return cls.msgname if cls is not None else f"UNKNOWN_{mid}"


class Scheduler:
    """Needs ``self.sim`` (time_us), ``self.endpoints``, ``self.links``, ``self.send(link, msg)``,
    ``self.internal_errors`` and ``self._builders`` / ``self._defaults`` dicts; ``_reset_wakes()``
    is called before the first link is set up."""

    stream_budget_msgs_s = STREAM_BUDGET_MSGS_S
    _work_at = 0                    # the server's next tick with work (a wake sooner brings it forward)
    _streams_dirty = True

    def streams_changed(self) -> None:
        """A link came, went, was muted or changed an interval: share the stream budget again."""
        self._streams_dirty = True

    def _share_budget(self) -> None:
        self._streams_dirty = False
        links = [link for ep in self.endpoints for link in ep.links if not link.stats.muted]
        asked = [sum(1e6 / iv for mid, iv in link.intervals.items() if mid != _HEARTBEAT) for link in links]
        cap = fair_share(asked, self.stream_budget_msgs_s)
        for link, rate in zip(links, asked):
            link.stream_stretch = rate / cap if rate > cap else 1.0

    # --- the wake heap: (time us, tie-break, link), one valid entry per link ------------------
    def _reset_wakes(self) -> None:
        self._wakes: list = []
        self._wake_seq = itertools.count()

    def wake(self, link, at_us: int | None = None) -> None:
        """Run ``link``'s schedule at ``at_us`` (default: now) unless it is due sooner. The entry
        it replaces stays in the heap and is skipped when popped (its time is no longer the link's)."""
        at = self.sim.time_us if at_us is None else at_us
        if at >= link.next_wake:
            return
        link.next_wake = at
        if at < self._work_at:
            self._work_at = at              # the server works at that tick
        heap = self._wakes
        if len(heap) > 4 * len(self.links) + 64:     # mostly superseded entries (rates changed often): rebuild
            heap[:] = [(l.next_wake, next(self._wake_seq), l) for l in self.links if l.next_wake < NEVER_US]
            heapq.heapify(heap)
        else:
            heapq.heappush(heap, (at, next(self._wake_seq), link))

    def register_message(self, name_or_id, builder, default_interval_us: int = 0) -> int:
        """``builder(link) -> msg | None`` serves REQUEST_MESSAGE and periodic sending of that id."""
        mid = msg_id(name_or_id)
        if mid is None:
            raise ValueError(f"{name_or_id!r} is not a message of the ardupilotmega dialect")
        self._builders[mid] = builder
        if default_interval_us > 0:
            self._defaults[mid] = int(default_interval_us)
        return mid

    def has_message(self, mid: int) -> bool:
        return mid in self._builders

    def default_interval(self, mid: int) -> int:
        return self._defaults.get(mid, 0)

    def interval(self, link, mid: int) -> int:
        """Current interval (us) of a message on a link; 0 when it is not sent periodically."""
        return link.intervals.get(mid, 0)

    def set_interval(self, link, mid: int, interval_us: int) -> None:
        """Send ``mid`` every ``interval_us`` on ``link`` (<= 0 stops it); first one at the next tick."""
        if interval_us <= 0:
            if link.intervals.pop(mid, None) is not None:
                self._streams_dirty = True
            link.next_due.pop(mid, None)
            return
        interval_us = max(int(interval_us), TICK_US)
        if link.intervals.get(mid) != interval_us:
            link.intervals[mid] = interval_us
            link.next_due[mid] = self.sim.time_us
            self.wake(link)
            self._streams_dirty = True

    def build(self, link, mid: int):
        builder = self._builders.get(mid)
        if builder is None:
            return None
        try:
            return builder(link)
        except Exception:
            self.internal_errors += 1
            link.stats.errors["builder"] = link.stats.errors.get("builder", 0) + 1
            log.exception("building %s", msg_name(mid))
            return None

    def send_now(self, link, mid: int) -> bool:
        msg = self.build(link, mid)
        return msg is not None and self.send(link, msg)

    def _run_schedule(self, now: int) -> None:
        if self._streams_dirty:
            self._share_budget()
        heap = self._wakes
        while heap and heap[0][0] <= now:
            at, _, link = heapq.heappop(heap)
            if at != link.next_wake or link.closed:
                continue                            # superseded by an earlier wake, or gone
            # a link sending garbage gets heartbeats only
            nxt = self._heartbeat_only(link, now) if link.stats.muted else self._send_due(link, now)
            link.next_wake = nxt
            if nxt < NEVER_US:
                heapq.heappush(heap, (nxt, next(self._wake_seq), link))

    def _send_due(self, link, now: int) -> int:
        """Send the link's due messages; its next due time (NEVER_US: nothing scheduled)."""
        nxt = NEVER_US
        due_map, intervals, stretch = link.next_due, link.intervals, link.stream_stretch
        for mid, due in due_map.items():
            if due <= now:
                self.send_now(link, mid)
                iv = intervals[mid]
                if stretch != 1.0 and mid != _HEARTBEAT:
                    iv = int(iv * stretch)
                due += iv
                if due <= now:       # fell behind (slow sim start, reboot): no burst
                    due = now + iv
                due_map[mid] = due
            if due < nxt:
                nxt = due
        return nxt

    def _heartbeat_only(self, link, now: int) -> int:
        """Send HEARTBEAT when due (the other messages wait and restart without a burst); next wake."""
        iv = link.intervals.get(_HEARTBEAT)
        if iv is None:
            return now + 1_000_000
        due = link.next_due.get(_HEARTBEAT, now)
        if due <= now:
            self.send_now(link, _HEARTBEAT)
            due = max(due + iv, now + 1)
            link.next_due[_HEARTBEAT] = due
        return due
