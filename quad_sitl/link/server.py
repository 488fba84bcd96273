"""MavlinkServer: endpoints + parsing + routing + protocol units + a per-link message scheduler.

Installed as a tick hook (``sim.tick_hooks.append(server.tick)``); each 400 Hz tick it
1. polls every endpoint (bounded bytes per link; at most every POLL_MAX_TICKS ticks, and every
   tick when the ticks are POLL_PERIOD_S of wall time apart, as paced runs are) into the links'
   backlogs, parses them with each link's own pymavlink instance (robust parsing) within one
   CPU-time budget for all input (a share of the sim's own time: hostile bytes cannot slow the
   sim), counts bad data / CRC / unknown ids / signature rejects;
2. routes messages addressed to us (target_system 0 or SYSID_THISMAV; target_component 0 or
   ours) to the protocol units listing their type; others are only counted;
3. sends the flight controller's new STATUSTEXTs, runs every unit's ``update(now_us)`` and the
   scheduler (HEARTBEAT 1 Hz, stream rates, SET_MESSAGE_INTERVAL), then flushes the queues.
Nothing here blocks, reads the wall clock for sim purposes, or lets an exception escape.
"""

from __future__ import annotations

import logging
import select
import time
import traceback
from collections import deque

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from quad_sitl.link import wire
from quad_sitl.link.endpoints import open_endpoint
from quad_sitl.link.fc_messages import FcMessages
from quad_sitl.link.links import IDLE_SHARE, InputClock, ParseBudget
from quad_sitl.link.scheduler import NEVER_US, TICK_US, Scheduler, msg_id, msg_name

__all__ = ["MavlinkServer", "TICK_US", "msg_id", "msg_name"]

log = logging.getLogger("quad_sitl.link")

MAX_CHANNEL = 6             # SR0_..SR6_
STATUSTEXT_LEN = 50
STATUSTEXT_MAX = 200        # longer texts are cut (4 chunks)
PARSE_CHUNK_BYTES = 1024    # input parsed per step (~0.5-1.3 ms at most) between budget checks
INPUT_SHARE = 0.03          # of the sim's CPU time all input handling together may use (reading datagrams,
                            # parsing, the handlers of links that are not light) ...
INPUT_BURST_S = 0.01        # ... with bursts of this much (a 349-param upload is ~6 ms of parsing)
INPUT_PHASE_S = 0.001       # busy input waits until the budget holds this much (about one parse chunk), so
                            # a phase's fixed cost (poll, clocks, bookkeeping) is paid rarely, not every poll
POLL_MAX_TICKS = 4          # the sockets are polled at least every 4 ticks (10 ms of sim time, lockstep; 8 while
                            # the input budget is short: only the light endpoints are polled then) ...
POLL_PERIOD_S = 0.0005      # ... and on any tick this much wall time after the last poll (--speedup 1-5: every tick)


def _classify(reason: str) -> str:
    r = reason.lower()
    if "signature" in r:
        return "signature"
    if "crc" in r:
        return "bad_crc"
    if "prefix" in r:
        return "garbage"
    return "bad_data"


class MavlinkServer(Scheduler, FcMessages):
    def __init__(self, sim, endpoints, signing_key=None, require_signing: bool = False,
                 bind_host: str | None = None, protocols=None, state_dir=None):
        from quad_sitl.link.signing import Signing

        self.sim = None
        self.state_dir = state_dir
        self.endpoints = []
        self.compid = 1
        self.encoder = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)   # for *_encode only
        self.handler_errors = deque(maxlen=20)    # (link name, message type, traceback)
        self.internal_errors = 0
        self.unhandled: dict[str, int] = {}
        self.reboot_requested = False
        self._protocol_classes = protocols
        self.protocols: list = []
        self._by_name: dict = {}
        self._dispatch: dict = {}
        self._builders: dict = {}
        self._defaults: dict = {}
        self._statustext_id = 0
        self._ticks = 0
        self._unsubscribe = None
        self._fd_versions = None
        self._poller = self._light_poller = None
        self._links = None
        self._updaters = []
        self.signing = Signing(self, signing_key, require_signing)
        self.input_clock = InputClock()
        self.input_budget = ParseBudget(self.input_clock, INPUT_SHARE, IDLE_SHARE, INPUT_BURST_S)
        self.polls = 0                  # input phases run (ticks with something to read or parse)
        self.input_cpu_s = 0.0          # sim-thread CPU time they took, all of it (the budget's share is checked on this)
        self._light_handlers_s = 0.0    # of the current phase: light links' handlers (not charged)
        self._starved_until = 0.0       # while set, the budget is short of a phase: wall time it may have refilled
        self._since_poll = POLL_MAX_TICKS
        self._polled_at = 0.0
        self._backlogged: dict = {}     # links with input read but not parsed yet (an ordered set)
        self._reset_wakes()
        self.attach(sim)
        try:
            for i, spec in enumerate(endpoints):
                ep = open_endpoint(spec, min(i, MAX_CHANNEL), self._on_link, self._on_link_closed,
                                   bind_host=bind_host)
                ep.read_budget = self.input_budget
                self.endpoints.append(ep)
                self._links = None
        except Exception:
            self.close()
            raise

    # --- vehicle binding (construction and reboot) ---------------------------------------
    def attach(self, sim) -> None:
        """Bind to a (new) Simulation: fresh protocol units, schedules and FC message index."""
        if self.sim is not None:
            self._close_protocols()
            self._detach_sim()
            if self._unsubscribe:
                self._unsubscribe()
        self.sim = sim
        self.reboot_requested = False
        self._msg_list, self._msg_seen, self._msg_last = None, 0, None
        self._builders, self._defaults = {}, {}
        self._unsubscribe = sim.params.subscribe(self._on_param) if hasattr(sim.params, "subscribe") else None
        self.sysid = self._read_sysid()
        self.encoder.srcSystem = self.sysid
        self._install_fc_sink()
        if self._protocol_classes is None:
            from quad_sitl.link.protocols import REGISTRY
            classes = list(REGISTRY)
        else:
            classes = list(self._protocol_classes)
        self.protocols, self._by_name, self._dispatch = [], {}, {}
        for cls in classes:
            try:
                unit = cls(self)
            except Exception:             # a broken unit is left out, the others still run
                self.internal_errors += 1
                self.handler_errors.append(("-", getattr(cls, "name", cls.__name__) + ".__init__",
                                            traceback.format_exc()))
                log.exception("protocol unit %s failed to start", cls.__name__)
                continue
            self.protocols.append(unit)
            self._by_name[unit.name] = unit
            for t in unit.handles:
                self._dispatch.setdefault(t, []).append(unit)
        from quad_sitl.link.protocols.base import Protocol   # here: the registry imports this module
        self._updaters = [(u.name, u.update) for u in self.protocols if type(u).update is not Protocol.update]
        sim.tick_hooks.append(self.tick)
        self._reset_wakes()
        for link in self.links:
            link.intervals.clear()
            link.next_due.clear()
            link.next_wake = NEVER_US
            link.last_heartbeat_us = link.last_rx_us = link.heartbeat_sent_us = None
            link.data.clear()
            self._setup_link(link)

    def request_reboot(self) -> None:
        """Ask the run loop to rebuild the vehicle from the saved params (MAV_CMD_PREFLIGHT_REBOOT)."""
        self.reboot_requested = True

    def _read_sysid(self) -> int:
        try:
            return int(self.sim.params.get("SYSID_THISMAV"))
        except Exception:
            return 1

    def _on_param(self, name, value) -> None:
        if name == "SYSID_THISMAV":
            self.sysid = int(value)
            self.encoder.srcSystem = self.sysid
            for link in self.links:
                link.mav.srcSystem = self.sysid

    # --- API for protocol units -------------------------------------------------------------
    @property
    def params(self):
        return self.sim.params

    @property
    def fc(self):
        return self.sim.fc

    @property
    def time_us(self) -> int:
        return self.sim.time_us

    def boot_time_ms(self) -> int:
        return (self.sim.time_us // 1000) & 0xFFFFFFFF

    @property
    def links(self) -> list:
        """Every live link (a cached list: do not mutate)."""
        if self._links is None:
            self._links = [link for ep in self.endpoints for link in ep.links]
        return self._links

    def protocol(self, name: str):
        return self._by_name.get(name)

    def send(self, link, msg) -> bool:
        """Pack ``msg`` for this link (its seq, v1/v2, signing) and queue it; False if impossible."""
        if link.closed or (link.mavlink1 and msg.id > 255):
            return False
        try:
            wire.send(link.mav, msg, link.mavlink1)
        except Exception:
            link.stats.tx_errors += 1
            self.internal_errors += 1
            log.exception("packing %s for %s", msg.get_type(), link.name)
            return False
        return True

    def broadcast(self, msg) -> None:
        for link in self.links:
            self.send(link, msg)

    def statustext(self, severity: int, text: str, link=None) -> None:
        """STATUSTEXT to one link or all; > 50 chars are chunked with id/chunk_seq as ArduPilot."""
        raw = str(text).encode("ascii", "replace")[:STATUSTEXT_MAX]
        if len(raw) <= STATUSTEXT_LEN:
            pieces, sid = [raw], 0
        else:
            pieces = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
            if len(raw) % STATUSTEXT_LEN == 0:
                pieces.append(b"")          # MAVLink: a chunked text ends with a short chunk
            self._statustext_id = self._statustext_id % 0xFFFF + 1
            sid = self._statustext_id
        targets = [link] if link is not None else self.links
        for seq, piece in enumerate(pieces):
            msg = self.encoder.statustext_encode(int(severity), piece, sid, seq)
            for target in targets:
                self.send(target, msg)

    # --- the tick -------------------------------------------------------------------------
    def _ready_fds(self, light_only: bool = False) -> set:
        """One poll(2) over every endpoint fd, re-registered when an endpoint's fds change;
        ``light_only``: over the light endpoints' fds, re-registered with them and ten times a
        sim second (when ``light`` is re-evaluated), so a starved tick costs one syscall."""
        if light_only:
            if self._light_poller is None:
                self._light_poller = self._make_poller(ep for ep in self.endpoints if ep.light)
            poller = self._light_poller
        else:
            versions = [ep.fds_version for ep in self.endpoints]
            if versions != self._fd_versions:
                self._poller = self._make_poller(self.endpoints)
                self._light_poller = None
                self._fd_versions = versions
            poller = self._poller
        try:
            return {fd for fd, _ in poller.poll(0)}
        except (OSError, ValueError):
            self._fd_versions = self._light_poller = None
            return set()

    @staticmethod
    def _make_poller(endpoints):
        poller = select.poll()
        for ep in endpoints:
            for fd in ep.fds():
                poller.register(fd, select.POLLIN | select.POLLPRI)
        return poller

    def _input_due(self) -> bool:
        """Poll now? Every POLL_MAX_TICKS ticks, or sooner when POLL_PERIOD_S of wall time has
        passed: a paced run answers within the tick, a flat-out one within 4 ticks (well under
        a millisecond of the ground station's time), and a quiet tick costs no syscall."""
        self._since_poll += 1
        wall = time.perf_counter()
        every = POLL_MAX_TICKS * 2 if self._starved_until else POLL_MAX_TICKS
        if self._since_poll < every and wall - self._polled_at < POLL_PERIOD_S:
            return False
        self._since_poll, self._polled_at = 0, wall
        return True

    def tick(self, sim=None) -> None:
        now = self.sim.time_us
        if self._input_due():
            self._take_input(now)
        if not self._fc_sink:
            self._drain_fc_messages()
        self._run_updaters(now)
        self._run_schedule(now)
        self._ticks += 1
        if self._ticks % 40 == 0:
            self._refresh_links(now)
        self._flush()

    def _run_updaters(self, now: int) -> None:
        for name, update in self._updaters:
            try:
                update(now)
            except Exception:
                self.internal_errors += 1
                self.handler_errors.append(("-", name + ".update", traceback.format_exc()))
                log.exception("%s.update", name)

    def _refresh_links(self, now: int) -> None:
        """Ten times a sim second: endpoint housekeeping (expiry), rates, noise and signing state."""
        self._light_poller = None               # which endpoints are light may have changed
        signing = self.signing.key is not None
        for ep in self.endpoints:
            ep.housekeeping()
            for link in ep.links:
                if link.stats.refresh(now):
                    self.streams_changed()      # muted or no longer: its streams stop or restart now
                    self.wake(link)
                if signing:
                    self.signing.refresh(link)

    def _flush(self) -> None:
        """Send what was queued, endpoint by endpoint; a quiet endpoint costs one test."""
        for ep in self.endpoints:
            if not ep.tx_links:
                continue
            try:
                ep.flush()
            except Exception:
                self.internal_errors += 1
                log.exception("flushing %s", ep.spec)

    def _take_input(self, now: int) -> None:
        """Read the quiet endpoints, parse what waits, then read the busy ones (parsed at the
        next poll): hostile datagrams are read no faster than they can be parsed, the kernel
        drops the rest. The clock is read and the budget refilled only when there is input, and
        while the budget is spent only a quiet endpoint's input or a light link's backlog opens
        a phase (the budget cannot refill faster than the wall clock runs)."""
        if self._starved_until and time.perf_counter() >= self._starved_until:
            self.input_clock.refresh()         # the earliest time it could have refilled: has it?
            self.input_budget.refill()
            self._starved_until = self._budget_wait()
        if self._starved_until:
            # the budget is short: only a light endpoint's input (one poll over its fds) or a light
            # link's backlog opens a phase, so an attacker's readable sockets cost nothing meanwhile
            ready = self._ready_fds(light_only=True)
            eps = [ep for ep in self.endpoints if ep.always_poll or (ready and ep.light)]
            if not eps and not any(link.light for link in self._backlogged):
                return
        else:
            ready = self._ready_fds()
            eps = [ep for ep in self.endpoints if ep.always_poll or ready]
            if not eps and not self._backlogged:
                return
        self.polls += 1
        cpu0 = self.input_clock.refresh()
        budget = self.input_budget
        budget.refill()
        charged0, self._light_handlers_s = budget.spent_s, 0.0
        light = [ep for ep in eps if ep.light]
        self._read(light, ready)
        self._parse_input(now)
        if len(light) < len(eps):             # busy sockets: only with what parsing left of the budget
            self._read([ep for ep in eps if not ep.light], ready)
        took = time.thread_time() - cpu0
        self.input_cpu_s += took
        # what the reads and parses did not charge (stream reads, bookkeeping) is charged too, so
        # the budget bounds the whole phase (a ground station's replies excepted)
        budget.spend(max(0.0, took - self._light_handlers_s - (budget.spent_s - charged0)))
        self._starved_until = self._budget_wait()

    def _budget_wait(self) -> float:
        """0.0 when the input budget holds a phase's worth (INPUT_PHASE_S), else the earliest wall
        time it can (it fills no faster than its share of the wall clock)."""
        budget = self.input_budget
        short = INPUT_PHASE_S - budget.tokens_s
        return time.perf_counter() + short / budget.share if short > 0 else 0.0

    def _read(self, endpoints, ready: set) -> None:
        """Poll ``endpoints`` into their links' backlogs."""
        for ep in endpoints:
            try:
                items = ep.poll(ready)
            except Exception:
                self.internal_errors += 1
                log.exception("polling %s", ep.spec)
                continue
            for link, data in items:
                link.stats.rx_bytes += len(data)
                link.feed(data)
                if link.rx_backlog:
                    self._backlogged[link] = None

    def _parse_input(self, now: int) -> None:
        """Parse the links' backlogs from the one input budget: light links first (a ground
        station: clean, little waiting; they may run the budget into a bounded debt and their
        handlers are not charged, a MAVFTP burst read's reply is the GCS's due), then the rest,
        the one that has spent least first, each chunk parsed and handled while tokens last. So
        hostile input, on however many links, costs at most the budget's share of the sim."""
        if not self._backlogged:
            return
        pending = list(self._backlogged)
        clock = time.thread_time          # CPU time: a busy machine's preemption is not charged
        budget = self.input_budget
        pending.sort(key=lambda link: (not link.light, link.stats.rx_parse_s))
        for link in pending:
            light = link.light
            while link.rx_backlog and not link.closed and budget.allows(light):
                chunk = link.take_input(PARSE_CHUNK_BYTES)
                t0 = clock()
                msgs = self._parse(link, chunk)
                parsed = clock()
                for msg in msgs:
                    self._on_message(link, msg, now)
                done = clock()
                if light:
                    self._light_handlers_s += done - parsed
                spent = (parsed if light else done) - t0
                budget.spend(spent)
                link.stats.rx_parse_s += spent
            if not link.rx_backlog or link.closed:
                self._backlogged.pop(link, None)

    @staticmethod
    def _parse(link, data: bytes) -> list:
        try:
            return link.mav.parse_buffer(data) or []
        except Exception:
            link.stats.error("parse_exception")
            link.reset_parser()
            return []

    def _on_message(self, link, msg, now: int) -> None:
        t = msg.get_type()
        stats = link.stats
        if t == "BAD_DATA":
            kind = _classify(str(getattr(msg, "reason", "")))
            stats.error(kind)
            if kind == "signature":
                self.signing.rejected += 1
            return
        if t.startswith("UNKNOWN_"):
            stats.error("unknown_msg")
            return
        stats.rx_packets += 1
        if stats.rx_packets == 1:
            self.wake(link)                     # no longer muted: its streams start now
            self.streams_changed()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if src == self.sysid and comp == self.compid:
            stats.rx_other_target += 1          # our own packets looped back by a router
            return
        link.last_rx_us = now
        buf = msg.get_msgbuf()
        if buf and buf[0] == 0xFE:
            if not link.seen_v2:
                link.mavlink1 = True
        else:
            link.seen_v2 = True
            link.mavlink1 = False
        if t == "HEARTBEAT":
            link.sysid, link.compid, link.peer_type = src, comp, msg.type
            link.last_heartbeat_us = now
        elif link.sysid is None:
            link.sysid, link.compid = src, comp
        ts = getattr(msg, "target_system", None)
        if ts is not None and ts != 0:
            tc = getattr(msg, "target_component", 0)
            if ts != self.sysid or (tc not in (0, self.compid)):
                stats.rx_other_target += 1
                return
        units = self._dispatch.get(t)
        if not units:
            self.unhandled[t] = self.unhandled.get(t, 0) + 1
            return
        for unit in units:
            try:
                unit.handle(link, msg)
            except Exception:
                stats.error("handler")
                self.handler_errors.append((link.name, t, traceback.format_exc()))
                log.debug("handler %s failed on %s", unit.name, t, exc_info=True)

    # --- links ----------------------------------------------------------------------------
    def _setup_link(self, link) -> None:
        link.mav.srcSystem, link.mav.srcComponent = self.sysid, self.compid
        self.signing.setup_link(link)
        for mid, iv in self._defaults.items():
            self.set_interval(link, mid, iv)
        for unit in self.protocols:
            try:
                unit.on_link(link)
            except Exception:
                self.internal_errors += 1
                log.exception("%s.on_link", unit.name)

    def _on_link(self, link) -> None:
        log.info("new link %s", link.name)
        self._links = None
        self.streams_changed()
        self._setup_link(link)

    def _on_link_closed(self, link) -> None:
        log.info("link closed %s", link.name)
        self._links = None
        self._backlogged.pop(link, None)
        self.streams_changed()
        for unit in self.protocols:
            try:
                unit.on_link_closed(link)
            except Exception:
                self.internal_errors += 1

    def _close_protocols(self) -> None:
        for unit in self.protocols:
            try:
                unit.close()
            except Exception:
                self.internal_errors += 1

    def close(self) -> None:
        """Flush what is queued, close the units and every endpoint, unhook from the sim."""
        self._close_protocols()
        for ep in self.endpoints:
            try:
                ep.flush()
                ep.close()
            except Exception:
                pass
        self.endpoints = []
        self._links = None
        if self.sim is not None:
            self._detach_sim()

    def _detach_sim(self) -> None:
        if self.tick in self.sim.tick_hooks:
            self.sim.tick_hooks.remove(self.tick)
        sinks = getattr(self.sim, "fc_sinks", None)
        if isinstance(sinks, list) and self._on_fc_queues in sinks:
            sinks.remove(self._on_fc_queues)

    def stats(self) -> list[dict]:
        return [{"name": link.name, "channel": link.channel, "mavlink": 1 if link.mavlink1 else 2,
                 "peer_sysid": link.sysid, **link.stats.as_dict()} for link in self.links]
