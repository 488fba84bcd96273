"""Live status panel for ``quad-sitl run`` (rich), refreshed at 4 Hz wall time from the run loop.

It only reads: the flight controller's state and estimate, the sensor frame and the link stats.
The run loop calls ``maybe_refresh()`` often; it redraws at most every 0.25 s of wall time.
"""

from __future__ import annotations

import math
import time

REFRESH_S = 0.25


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):7.1f}"


class StatusPanel:
    def __init__(self, runner, console=None):
        from rich.console import Console
        from rich.live import Live

        self.runner = runner
        self.console = console or Console()
        self.live = Live(self.render(), console=self.console, auto_refresh=False, transient=False)
        self._next = 0.0
        self._started = False

    def start(self) -> None:
        self.live.start()
        self._started = True

    def stop(self) -> None:
        if self._started:
            self.live.update(self.render(), refresh=True)
            self.live.stop()
            self._started = False

    def maybe_refresh(self) -> None:
        now = time.monotonic()
        if now >= self._next:
            self._next = now + REFRESH_S
            self.live.update(self.render(), refresh=True)

    def render(self):
        from rich.console import Group
        from rich.panel import Panel
        from rich.table import Table

        r = self.runner
        sim, server = r.sim, r.server
        fc, est, f = sim.fc, sim.fc.est, sim.frame
        target = "max" if r.speedup is None else f"{r.speedup:g}x"
        head = Table.grid(padding=(0, 2))
        for _ in range(4):
            head.add_column()
        armed = "[bold red]ARMED[/]" if getattr(fc, "armed", False) else "[green]disarmed[/]"
        head.add_row("mode", f"[bold]{getattr(fc, 'mode_name', '?')}[/] {armed}",
                     "sim time", f"{sim.time_s:9.2f} s  speed {r.pacer.achieved(sim.time_us):5.1f}x / {target}")
        head.add_row("attitude", f"roll {_deg(est.roll)}  pitch {_deg(est.pitch)}  yaw {_deg(est.yaw)}",
                     "altitude", f"{est.alt_m:7.2f} m  climb {-est.vd:5.2f} m/s")
        if f is not None:
            head.add_row("battery", f"{f.batt_voltage_v:5.2f} V {f.batt_current_a:5.1f} A {f.batt_consumed_mah:6.0f} mAh",
                         "GPS", f"fix {f.gps_fix}  sats {f.gps_num_sats}  hdop {f.gps_hdop:.1f}")
        links = Table(show_edge=False, box=None, header_style="bold")
        for col in ("link", "v", "peer", "rx/s", "tx/s", "rx err", "drops"):
            links.add_column(col, justify="left" if col == "link" else "right")
        for link in server.links:
            st = link.stats
            links.add_row(link.name, "1" if link.mavlink1 else "2", "-" if link.sysid is None else str(link.sysid),
                          f"{st.rx_rate:.0f}", f"{st.tx_rate:.0f}", str(st.rx_errors), str(st.tx_drops))
        if not server.links:
            links.add_row("(no peers yet: " + ", ".join(ep.describe() for ep in server.endpoints) + ")",
                          "", "", "", "", "", "")
        return Panel(Group(head, links), title=f"quad-sitl: {sim.vehicle.name}", subtitle="Ctrl-C to stop")
