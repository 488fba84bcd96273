"""The flight controller's STATUSTEXTs to every link (a mixin of MavlinkServer).

loop.Simulation publishes the FC queues to sinks (``sim.add_fc_sink``) after ``fc.update`` and
after every tick hook, then empties them: the server registers one and sends each message it
sees. For an FC with ``add_message_sink(callback)`` that is used instead; with neither, the
server looks at ``fc.messages`` every tick and sends what was appended (the list is shared with
the logger and never cleared here).
"""

from __future__ import annotations

import logging

log = logging.getLogger("quad_sitl.link")


class FcMessages:
    """Needs ``self.sim``, ``self.statustext`` and ``self.internal_errors``."""

    def _install_fc_sink(self) -> None:
        """FC STATUSTEXTs: the Simulation's FC-queue sinks (called before the queues are emptied),
        else an FC message sink, else ``_drain_fc_messages`` each tick."""
        add_sim = getattr(self.sim, "add_fc_sink", None)
        add_fc = getattr(self.sim.fc, "add_message_sink", None)
        self._fc_sink = callable(add_sim) or callable(add_fc)
        if callable(add_sim):
            add_sim(self._on_fc_queues)
        elif callable(add_fc):
            add_fc(lambda severity, text: self.statustext(severity, text))

    def _on_fc_queues(self, fc, time_us) -> None:
        try:
            self._send_fc(fc.messages)
        except Exception:
            self.internal_errors += 1
            log.exception("sending FC messages")

    def _drain_fc_messages(self) -> None:
        """Without FC sinks: send what was appended to ``fc.messages`` since the last look (by
        index, with an identity check in case the list was cleared and refilled meanwhile)."""
        msgs = getattr(self.sim.fc, "messages", None)
        if not msgs:
            self._msg_list, self._msg_seen, self._msg_last = msgs, 0, None
            return
        i = self._msg_seen
        if msgs is not self._msg_list or i > len(msgs) or (i and msgs[i - 1] is not self._msg_last):
            self._msg_list, i = msgs, 0       # list replaced or cleared and refilled
            for j in range(len(msgs) - 1, -1, -1):
                if msgs[j] is self._msg_last:
                    i = j + 1
                    break
        self._send_fc(msgs[i:])
        self._msg_seen, self._msg_last = len(msgs), msgs[-1]

    def _send_fc(self, items) -> None:
        for item in items:
            try:
                severity, text = item
            except (TypeError, ValueError):
                continue
            self.statustext(severity, text)
