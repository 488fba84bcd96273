"""RC_CHANNELS_OVERRIDE and MANUAL_CONTROL drive the sticks (ArduPilot RC_Channel overrides).

Only the ground station whose sysid is SYSID_MYGCS may override (GCS_MAVLINK
handle_rc_channels_override / handle_manual_control); others are counted and ignored.

RC_CHANNELS_OVERRIDE (MAVLink common.xml): channels 1-8: UINT16_MAX = ignore this field, 0 =
release it back to the radio, else the PWM; channels 9-18: 0 or UINT16_MAX = ignore,
UINT16_MAX-1 = release. MANUAL_CONTROL: x (pitch, forward +), y (roll), r (yaw) -1000..1000
and z (throttle) 0..1000 are scaled onto RCn_MIN..RCn_MAX of the RCMAP channels; INT16_MAX =
release that axis.

An override holds for RC_OVERRIDE_TIME seconds (sim time) after the last message that set it
(-1 = forever, 0 = overrides disabled), then the radio value comes back. The "radio" is the
Simulation's ``rc_channels`` list: an override writes the list, and remembers the value it
replaced to put it back on release or timeout (unless someone else has written the channel
meanwhile, e.g. a scenario timeline).
"""

from __future__ import annotations

from quad_sitl.link.protocols.base import Protocol

UINT16_MAX = 65535
INT16_MAX = 32767
NUM_CHANNELS = 16


class RcOverride(Protocol):
    name = "rc_override"
    handles = ("RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL")

    def __init__(self, server):
        super().__init__(server)
        self.active: dict[int, list] = {}   # channel index 0.. -> [pwm, radio value replaced, last sim us]
        self.stats = {"overrides": 0, "manual_control": 0, "ignored_sysid": 0, "timeouts": 0}

    # --- input ------------------------------------------------------------------------------------
    def _allowed(self, msg) -> bool:
        try:
            mygcs = int(self.server.params.get("SYSID_MYGCS"))
        except Exception:
            mygcs = 255
        if msg.get_srcSystem() != mygcs:
            self.stats["ignored_sysid"] += 1
            return False
        return self._timeout_us() != 0

    def handle(self, link, msg) -> None:
        if not self._allowed(msg):
            return
        now = self.server.time_us
        if msg.get_type() == "MANUAL_CONTROL":
            if msg.target not in (0, self.server.sysid):      # MANUAL_CONTROL has no target_system
                return
            self.stats["manual_control"] += 1
            self._manual(msg, now)
            return
        self.stats["overrides"] += 1
        for i in range(18):
            v = getattr(msg, f"chan{i + 1}_raw", UINT16_MAX)
            if i < 8:
                if v == UINT16_MAX:
                    continue
            else:
                if v in (0, UINT16_MAX):
                    continue
                if v == UINT16_MAX - 1:
                    v = 0
            if i < NUM_CHANNELS:
                self.set(i, v, now)

    def _manual(self, msg, now: int) -> None:
        """handle_manual_control: each axis onto RCn_MIN..RCn_MAX of its RCMAP channel."""
        p = self.server.params
        axes = ((p.get("RCMAP_ROLL"), msg.y, 1000, 2000), (p.get("RCMAP_PITCH"), -msg.x, 1000, 2000),
                (p.get("RCMAP_THROTTLE"), msg.z, 0, 1000), (p.get("RCMAP_YAW"), msg.r, 1000, 2000))
        for ch, v, offset, span in axes:
            ch = int(ch)
            if abs(v) == INT16_MAX:
                self.set(ch - 1, 0, now)        # INT16_MAX: release the axis
                continue
            v = min(max(v, -offset), span - offset)
            lo, hi = float(p.get(f"RC{ch}_MIN")), float(p.get(f"RC{ch}_MAX"))
            self.set(ch - 1, int(lo + (hi - lo) * (v + offset) / span), now)

    def set(self, index: int, pwm: int, now: int) -> None:
        """Override channel ``index`` (0-based) with ``pwm``; 0 releases it."""
        if not 0 <= index < NUM_CHANNELS:
            return
        rc = self.server.sim.rc_channels
        pwm = int(pwm)
        cur = self.active.get(index)
        if pwm <= 0:
            if cur is not None:
                self._release(index)
            return
        if cur is None:
            self.active[index] = [pwm, rc[index], now]
        else:
            cur[0], cur[2] = pwm, now
        rc[index] = pwm

    def _release(self, index: int) -> None:
        pwm, radio, _ = self.active.pop(index)
        rc = self.server.sim.rc_channels
        if rc[index] == pwm:                    # untouched since: the radio value comes back
            rc[index] = radio

    def release_all(self) -> None:
        for i in list(self.active):
            self._release(i)

    def _timeout_us(self) -> int:
        """-1 = never, 0 = overrides disabled, else microseconds."""
        try:
            t = float(self.server.params.get("RC_OVERRIDE_TIME"))
        except Exception:
            t = 3.0
        if t < 0:
            return -1
        return int(t * 1e6)

    def has_override(self) -> bool:
        return bool(self.active)

    # --- per tick ---------------------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        if not self.active:
            return
        timeout = self._timeout_us()
        rc = self.server.sim.rc_channels
        for i, (pwm, _radio, last) in list(self.active.items()):
            if rc[i] != pwm:                    # someone else took the channel: forget ours
                del self.active[i]
            elif timeout == 0 or (timeout > 0 and now_us - last > timeout):
                self.stats["timeouts"] += 1
                self._release(i)

    def close(self) -> None:
        self.release_all()
