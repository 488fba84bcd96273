"""The stored mission and its executor, as ArduPilot's AP_Mission.

Items are kept as MISSION_ITEM_INT fields (``frame, command, current, autocontinue, param1..4,
x, y, z``; x/y degE7 in global frames); item 0 (home) is not stored, so command ``index`` N is
``items[N - 1]`` and ``num_commands`` counts home as ArduPilot does.

Execution (``update``, every tick while AUTO runs it) follows AP_Mission: one navigation
command (id <= MAV_CMD_NAV_LAST) is active at a time; after it, the "do"/condition commands up
to the next navigation command run one after another, each until its verify says done.
DO_JUMP is resolved while searching (target, repeat count; -1 = forever) and never started.
Starting a command sends "Mission: <index> <type>" (INFO) and records it for the CMD log; a
navigation command that verifies queues its index for MISSION_ITEM_REACHED. When no
navigation command is left the mission is COMPLETE and the handler's ``mission_complete`` runs.

The handler (ModeAuto) implements ``start_command(cmd) -> bool``, ``verify_command(cmd) ->
bool`` and ``mission_complete()``.
"""

from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

C = mavlink2
SEV_INFO, SEV_WARNING = C.MAV_SEVERITY_INFO, C.MAV_SEVERITY_WARNING
MAX_COMMANDS = 650          # 4.5.7 SITL: "Only 650 items are supported" (count with home)
JUMP_FOREVER = -1           # AP_MISSION_JUMP_REPEAT_FOREVER
MAX_JUMP_LOOPS = 64         # get_next_cmd: jumps followed in one search
STOPPED, RUNNING, COMPLETE = "stopped", "running", "complete"
GLOBAL_FRAMES = {C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_INT,
                 C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
AMSL_FRAMES = {C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT}

# the commands this emulator executes, with AP_Mission::Mission_Command::type()'s names (4.5.7
# SITL answers UNSUPPORTED to DO_SET_ROI_LOCATION and DO_SET_ROI_NONE in a mission: so do we)
TYPE_NAMES = {
    C.MAV_CMD_NAV_WAYPOINT: "WP", C.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL", C.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    C.MAV_CMD_NAV_LOITER_TIME: "LoitTime", C.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    C.MAV_CMD_NAV_TAKEOFF: "Takeoff", C.MAV_CMD_NAV_LAND: "Land",
    C.MAV_CMD_CONDITION_DELAY: "CondDelay", C.MAV_CMD_CONDITION_YAW: "CondYaw",
    C.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed", C.MAV_CMD_DO_SET_ROI: "SetROI",
    C.MAV_CMD_DO_DIGICAM_CONTROL: "DigiCamCtrl", C.MAV_CMD_DO_SET_CAM_TRIGG_DIST: "SetCamTrigDst",
    C.MAV_CMD_DO_LAND_START: "LandStart", C.MAV_CMD_DO_JUMP: "Jump",
}
SUPPORTED = frozenset(TYPE_NAMES)
# commands whose x/y are a location (checked on upload: lat +-90, lon +-180)
LOCATION_CMDS = frozenset(c for c in SUPPORTED if c <= C.MAV_CMD_NAV_LAST) | {
    C.MAV_CMD_DO_SET_ROI, C.MAV_CMD_DO_LAND_START}


class MissionCommand(NamedTuple):
    index: int
    id: int
    p1: float
    p2: float
    p3: float
    p4: float
    x: int            # degE7 (global frames)
    y: int
    z: float          # m
    frame: int

    @property
    def type_name(self) -> str:
        return TYPE_NAMES.get(self.id, "?")

    @property
    def has_latlon(self) -> bool:
        return self.frame in GLOBAL_FRAMES and not (self.x == 0 and self.y == 0)


def xy_scale(frame: int, command: int) -> float:
    """MISSION_ITEM (float) x/y -> MISSION_ITEM_INT x/y: degE7 for a location in a global frame,
    m x 1e4 in a local one, param5/6 unscaled for commands without a location (as ArduPilot's
    AP_Mission::mission_item_to_mission_item_int)."""
    if command not in LOCATION_CMDS and command in SUPPORTED:
        return 1.0
    return 1e7 if frame in GLOBAL_FRAMES else 1e4


def is_nav(cmd_id: int) -> bool:
    return cmd_id <= C.MAV_CMD_NAV_LAST


def check_item(item: dict) -> int:
    """MAV_MISSION_RESULT of one uploaded mission item (ACCEPTED, UNSUPPORTED, INVALID_PARAM5_X
    for a latitude outside +-90 deg, INVALID_PARAM6_Y for a longitude outside +-180 deg), as
    AP_Mission::mavlink_int_to_mission_cmd answers."""
    cmd = int(item["command"])
    if cmd not in SUPPORTED:
        return C.MAV_MISSION_UNSUPPORTED
    if cmd in LOCATION_CMDS and int(item["frame"]) in GLOBAL_FRAMES:
        if abs(int(item["x"])) > 900000000:
            return C.MAV_MISSION_INVALID_PARAM5_X
        if abs(int(item["y"])) > 1800000000:
            return C.MAV_MISSION_INVALID_PARAM6_Y
    return C.MAV_MISSION_ACCEPTED


class Mission:
    def __init__(self, messages: list):
        self.messages = messages          # the FC's STATUSTEXT queue
        self.items: list[dict] = []
        self.state = STOPPED
        self.nav: MissionCommand | None = None
        self.nav_loaded = False
        self.do: MissionCommand | None = None
        self.do_loaded = False
        self.do_all_done = False
        self.jumps: dict[int, int] = {}   # DO_JUMP index -> times run
        self.version = 0                  # bumped by every change of the stored list
        self.reached: deque[int] = deque(maxlen=64)   # MISSION_ITEM_REACHED to send (link drains)
        self.started: list[tuple[int, MissionCommand]] = []   # (time_us, cmd): CMD log records
        self.last_reached = 0
        self.now_us = 0

    # --- the stored list ----------------------------------------------------------------------
    @property
    def num_commands(self) -> int:
        return len(self.items) + 1

    @property
    def present(self) -> bool:
        return self.num_commands > 1

    def replace(self, items: list[dict]) -> None:
        """New list (a finished upload or a loaded file); a running mission restarts its
        current navigation command from the new list."""
        self.items = [dict(i) for i in items[:MAX_COMMANDS - 1]]
        self.version += 1
        self.jumps.clear()
        if self.nav is not None and self.nav.index >= self.num_commands:
            self.nav = None
        self.nav_loaded = self.do_loaded = False
        self.do = None
        if not self.present and self.state == RUNNING:
            self.state = STOPPED

    def clear(self) -> None:
        self.replace([])
        self.nav = None
        self.state = STOPPED

    def cmd(self, index: int) -> MissionCommand | None:
        if not 1 <= index < self.num_commands:
            return None
        it = self.items[index - 1]
        return MissionCommand(index, int(it["command"]), float(it["param1"]), float(it["param2"]),
                              float(it["param3"]), float(it["param4"]), int(it["x"]), int(it["y"]),
                              float(it["z"]), int(it["frame"]))

    def has_nav_after(self, index: int) -> bool:
        """A navigation command follows index (jumps not followed)."""
        return any(is_nav(int(it["command"])) for it in self.items[index:])

    @property
    def current_seq(self) -> int:
        """MISSION_CURRENT seq: the current navigation command (0 before any)."""
        return self.nav.index if self.nav is not None else 0

    # --- control ---------------------------------------------------------------------------------
    def start(self) -> None:
        """From the first command (AP_Mission::start)."""
        self.state = RUNNING
        self.nav, self.nav_loaded = None, False
        self.do, self.do_loaded, self.do_all_done = None, False, False
        self.jumps.clear()

    def stop(self) -> None:
        self.state = STOPPED

    def resume(self) -> None:
        """Continue with the current navigation command, restarted (AP_Mission::resume)."""
        if self.state == COMPLETE or self.nav is None:
            self.start()
            return
        self.state = RUNNING
        self.nav_loaded = False
        self._restart_at = self.nav.index

    def start_or_resume(self, restart: bool) -> None:
        """MIS_RESTART: 1 always from the start, 0 resume."""
        if restart:
            self.start()
        else:
            self.resume()

    def reset(self) -> None:
        """After a disarm (AP_Mission::reset): the next update starts from the first command."""
        self.nav, self.nav_loaded = None, False
        self.do, self.do_loaded, self.do_all_done = None, False, False
        self.jumps.clear()

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: the navigation command at or after
        seq becomes current (started now when running, else on the next start)."""
        if not 1 <= seq < self.num_commands:
            return False
        c = self._next_cmd(seq, count_jumps=False)
        while c is not None and not is_nav(c.id):
            c = self._next_cmd(c.index + 1, count_jumps=False)
        if c is None:
            return False
        if self.state != RUNNING:
            self.nav, self.nav_loaded = c, False
            self.state = STOPPED
            self._restart_at = c.index
            return True
        self.nav_loaded = False
        self._advance_nav(seq)
        return True

    def landing_sequence_start(self, here_ne_m, location_ne_m) -> int:
        """Index of the DO_LAND_START nearest to here (0 when there is none)."""
        best, best_d = 0, math.inf
        for i in range(1, self.num_commands):
            c = self.cmd(i)
            if c.id != C.MAV_CMD_DO_LAND_START:
                continue
            loc = c if c.has_latlon else self._next_nav_with_location(i)
            if loc is None:
                continue
            n, e = location_ne_m(loc)
            d = math.hypot(n - here_ne_m[0], e - here_ne_m[1])
            if d < best_d:
                best, best_d = i, d
        return best

    def _next_nav_with_location(self, index: int):
        for i in range(index + 1, self.num_commands):
            c = self.cmd(i)
            if is_nav(c.id):
                return c if c.has_latlon else None
        return None

    # --- the executor ------------------------------------------------------------------------------
    _restart_at = 0

    def update(self, handler, now_us: int) -> None:
        if self.state != RUNNING:
            return
        self.now_us, self._handler = now_us, handler
        if not self.nav_loaded:
            start, self._restart_at = self._restart_at, 0
            if not self._advance_nav(start):
                self._complete(handler)
                return
        elif handler.verify_command(self.nav):
            self._mark_reached(self.nav.index)
            self.nav_loaded = False
            if not self._advance_nav(0):
                self._complete(handler)
                return
        if not self.do_loaded:
            self._advance_do()
        elif handler.verify_command(self.do):
            self.do_loaded = False

    def _mark_reached(self, index: int) -> None:
        self.reached.append(index)
        self.last_reached = index

    def _complete(self, handler) -> None:
        self.state = COMPLETE
        handler.mission_complete()

    def _start(self, cmd: MissionCommand) -> bool:
        self.messages.append((SEV_INFO, f"Mission: {cmd.index} {cmd.type_name}"))
        self.started.append((self.now_us, cmd))
        return self._handler_start(cmd)

    _handler = None     # the handler of the running update (ModeAuto)

    def _handler_start(self, cmd) -> bool:
        return self._handler.start_command(cmd) if self._handler is not None else False

    def _advance_nav(self, starting_index: int) -> bool:
        """AP_Mission::advance_current_nav_cmd: the next navigation command, started; the first
        "do" command met on the way is started too."""
        if self.nav_loaded:
            return False
        self.do, self.do_loaded, self.do_all_done = None, False, False
        if starting_index > 0:
            index = starting_index
        else:
            index = 1 if self.nav is None else self.nav.index + 1
        loops = 255
        while not self.nav_loaded:
            c = self._next_cmd(index, count_jumps=True)
            if c is None:
                return False
            if is_nav(c.id):
                self.nav = c
                if self._start(c):
                    self.nav_loaded = True
            elif not self.do_loaded:
                self.do, self.do_loaded = c, True
                self._start(c)
            else:
                loops -= 1
                if loops == 0:
                    return False
            index = c.index + 1
        if not self.do_loaded:
            self.do_all_done = True
        return True

    def _advance_do(self) -> None:
        if self.state != RUNNING or self.do_all_done:
            return
        index = 1 if self.do is None else self.do.index + 1
        c = self._next_cmd(index, count_jumps=False) if index < self.num_commands else None
        if c is None or is_nav(c.id):
            self.do_all_done = True
            return
        self.do, self.do_loaded = c, True
        self._start(c)

    def _next_cmd(self, index: int, count_jumps: bool) -> MissionCommand | None:
        """AP_Mission::get_next_cmd: the first non-jump command at or after index."""
        loops = MAX_JUMP_LOOPS
        first_jump = None
        while index < self.num_commands:
            c = self.cmd(index)
            if c.id != C.MAV_CMD_DO_JUMP:
                return c
            loops -= 1
            if loops < 0:
                return None
            target, times = int(c.p1), int(c.p2)
            if not 1 <= target < self.num_commands:
                return None
            if not count_jumps and first_jump == index:
                return None                       # a loop that can never finish
            if first_jump is None:
                first_jump = index
            if times == JUMP_FOREVER:
                index = target
                continue
            run = self.jumps.get(index, 0)
            if run < times:
                if count_jumps:
                    self.jumps[index] = run + 1
                    self.messages.append((SEV_INFO, f"Mission: {index} Jump {run + 1}/{times}"))
                index = target
            else:
                index += 1
        return None
