"""ArduCopter 4.5.7 SITL and ``quad-sitl run`` side by side, under the same pymavlink client code.

Runs ``../shared/ardupilot-sitl/arducopter`` (instance 5, TCP 5810, a private temp dir) and
``quad-sitl run`` concurrently, each driven by its own thread through the same script, and
compares:
1. params: every name we publish that 4.5.7 also publishes, with its value after boot (4.5.7 with
   copter.parm, as sim_vehicle.py boots it); differences must be rows of
   mavlink_defs/params/ardupilot_457.py;
2. streams: each SRn_ group requested alone at the same rate (REQUEST_DATA_STREAM): the message
   types each vehicle sends; what differs must be in STREAM_DIFFERENCES;
3. commands: the COMMAND_ACK result of the same 30 commands in the same states (disarmed in
   STABILIZE, armed, disarmed in GUIDED); what differs must be in COMMAND_DIFFERENCES;
4. calibration: a 6-position accel calibration on the level vehicle (prompt, position requests,
   ACKs, "Calibration FAILED" when the second position is the first again, the FAILED position
   report, the pre-arm text) and the start / progress / cancel of a compass calibration.
docs/ardupilot_differences.md gives the reasons of both tables (a test checks it names each).
Skips with the reason when the binary is absent.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import pytest

from gcs_harness import M2, REPO, RunProcess, client, drain, wait_msg
from mavlink_defs.params import PARAMS
from mavlink_defs.params.ardupilot_457 import difference_for
from mavlink_defs.streams import BY_NAME
from quad_sitl.params.store import float32

AP_DIR = REPO.parent / "shared" / "ardupilot-sitl"
AP_BIN = AP_DIR / "arducopter"
AP_INSTANCE = 5                              # our instance: TCP 5760 + 10 * 5
AP_PORT = 5760 + 10 * AP_INSTANCE
SPEEDUP = 5
STREAM_HZ = 4
GROUPS = ("RAW_SENSORS", "EXTENDED_STATUS", "RC_CHANNELS", "RAW_CONTROLLER", "POSITION", "EXTRA1", "EXTRA2",
          "EXTRA3")
NOT_STREAMED = {"HEARTBEAT", "TIMESYNC", "STATUSTEXT", "PARAM_VALUE", "COMMAND_ACK", "COMMAND_LONG", "BAD_DATA",
                "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION", "MESSAGE_INTERVAL"}

# What 4.5.7 streams in a group and quad_sitl does not (why: docs/ardupilot_differences.md)
STREAM_DIFFERENCES = {
    "RAW_SENSORS": {"SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE2"},
    "EXTRA3": {"WIND", "TERRAIN_REPORT", "TERRAIN_REQUEST"},
}

C = M2
ACCEPTED, DENIED, UNSUPPORTED, FAILED = (C.MAV_RESULT_ACCEPTED, C.MAV_RESULT_DENIED, C.MAV_RESULT_UNSUPPORTED,
                                         C.MAV_RESULT_FAILED)
MODE = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
# (label, command, params, pause_s after): the same 30 commands in the same order and states
SCRIPT = (
    # disarmed, STABILIZE, pre-arm checks passing
    ("capabilities", C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,), 0),
    ("request AUTOPILOT_VERSION", C.MAV_CMD_REQUEST_MESSAGE, (148,), 0),
    ("request HOME_POSITION", C.MAV_CMD_REQUEST_MESSAGE, (242,), 0),
    ("request unknown message", C.MAV_CMD_REQUEST_MESSAGE, (60000,), 0),
    ("interval ATTITUDE 2 Hz", C.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 500000), 0),
    ("interval ATTITUDE off", C.MAV_CMD_SET_MESSAGE_INTERVAL, (30, -1), 0),
    ("interval ATTITUDE default", C.MAV_CMD_SET_MESSAGE_INTERVAL, (30, 0), 0),
    ("interval unknown message", C.MAV_CMD_SET_MESSAGE_INTERVAL, (60000, 100000), 0),
    ("get interval ATTITUDE", C.MAV_CMD_GET_MESSAGE_INTERVAL, (30,), 0),
    ("banner", C.MAV_CMD_DO_SEND_BANNER, (), 0),
    ("set home here", C.MAV_CMD_DO_SET_HOME, (1,), 0),
    ("mode ALT_HOLD", C.MAV_CMD_DO_SET_MODE, (MODE, 2), 0),
    ("mode STABILIZE", C.MAV_CMD_DO_SET_MODE, (MODE, 0), 0),
    ("mode 99", C.MAV_CMD_DO_SET_MODE, (MODE, 99), 0),
    ("takeoff disarmed", C.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 10), 0),
    ("disarm disarmed", C.MAV_CMD_COMPONENT_ARM_DISARM, (0,), 0),
    ("motor test 1 at 5 %", C.MAV_CMD_DO_MOTOR_TEST, (1, C.MOTOR_TEST_THROTTLE_PERCENT, 5, 0.5, 1), 1.5),
    ("calibrate gyro", C.MAV_CMD_PREFLIGHT_CALIBRATION, (1,), 0.5),
    ("calibrate baro", C.MAV_CMD_PREFLIGHT_CALIBRATION, (0, 0, 1), 0.5),
    ("calibrate level", C.MAV_CMD_PREFLIGHT_CALIBRATION, (0, 0, 0, 0, 2), 0.5),
    ("calibrate ESC", C.MAV_CMD_PREFLIGHT_CALIBRATION, (0, 0, 0, 0, 0, 0, 1), 0),
    ("calibrate nothing", C.MAV_CMD_PREFLIGHT_CALIBRATION, (), 0),
    ("unknown command", 31999, (), 0),
    ("change speed in STABILIZE", C.MAV_CMD_DO_CHANGE_SPEED, (1, 5, -1), 0),
    # armed, STABILIZE, landed
    ("arm", C.MAV_CMD_COMPONENT_ARM_DISARM, (1,), 0.5),
    ("calibrate gyro armed", C.MAV_CMD_PREFLIGHT_CALIBRATION, (1,), 0),
    ("motor test armed", C.MAV_CMD_DO_MOTOR_TEST, (1, C.MOTOR_TEST_THROTTLE_PERCENT, 5, 0.5, 1), 0),
    ("disarm", C.MAV_CMD_COMPONENT_ARM_DISARM, (0,), 0.5),
    # disarmed, GUIDED
    ("mode GUIDED", C.MAV_CMD_DO_SET_MODE, (MODE, 4), 0),
    ("takeoff disarmed in GUIDED", C.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 10), 0),
)
# label -> (4.5.7 result, quad_sitl result) where they differ (why: docs/ardupilot_differences.md)
COMMAND_DIFFERENCES: dict[str, tuple[int, int]] = {}


class Vehicle(threading.Thread):
    """Runs the whole script against one vehicle; the results land in attributes."""

    def __init__(self, name: str, spec: str):
        super().__init__(daemon=True, name=name)
        self.spec = spec
        self.params: dict[str, float] = {}
        self.streams: dict[str, set[str]] = {}
        self.acks: list[int | None] = []
        self.calibration: list = []
        self.error: BaseException | None = None

    def run(self):
        try:
            c = self.c = client(self.spec)
            assert wait_msg(c, "HEARTBEAT", 60) is not None, f"{self.name}: no HEARTBEAT"
            self._prearm_ok(90.0)
            self.params = self._params()
            for group in GROUPS:
                self.streams[group] = self._stream(group)
            self.acks = [self._command(cmd, p, pause) for _, cmd, p, pause in SCRIPT]
            self.calibration = self._calibrations()
        except BaseException as e:          # re-raised by the test thread
            self.error = e

    def _heartbeats(self, n: int, timeout: float = 30.0) -> list:
        """Everything received until n vehicle heartbeats (1 Hz of its sim time) went by."""
        out, seen, deadline = [], 0, time.monotonic() + timeout
        while seen < n and time.monotonic() < deadline:
            m = self.c.recv_match(blocking=True, timeout=0.1)
            if m is None:
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.type != C.MAV_TYPE_GCS:
                seen += 1
            out.append(m)
        return out

    def _prearm_ok(self, timeout: float) -> None:
        c = self.c
        c.mav.request_data_stream_send(1, 1, BY_NAME["EXTENDED_STATUS"].stream_id, 2, 1)
        ok = wait_msg(c, "SYS_STATUS", timeout,
                      lambda m: m.onboard_control_sensors_health & C.MAV_SYS_STATUS_PREARM_CHECK)
        assert ok is not None, f"{self.name}: pre-arm checks never passed"
        c.mav.request_data_stream_send(1, 1, 0, 0, 0)

    def _params(self) -> dict[str, float]:
        c = self.c
        drain(c)
        c.mav.param_request_list_send(1, 1)
        got, total, deadline, last = {}, None, time.monotonic() + 60, time.monotonic()
        while time.monotonic() < deadline and (total is None or len(got) < total):
            m = c.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
            if m is None:
                if time.monotonic() - last > 3.0:
                    break
                continue
            last = time.monotonic()
            if m.param_index != 65535:
                got[m.param_id] = m.param_value
                total = m.param_count
        return got

    def _stream(self, group: str) -> set[str]:
        c = self.c
        c.mav.request_data_stream_send(1, 1, 0, 0, 0)
        c.mav.request_data_stream_send(1, 1, BY_NAME[group].stream_id, STREAM_HZ, 1)
        self._heartbeats(1)                 # settle; what is queued before belongs to the last group
        msgs = self._heartbeats(3)
        c.mav.request_data_stream_send(1, 1, 0, 0, 0)
        counts: dict[str, int] = {}
        for m in msgs:
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
        # a group's message comes at the group rate: at least 2 in 3 s (one-off replies do not count)
        return {t for t, n in counts.items() if t not in NOT_STREAMED and n >= 2}

    def _calibrations(self) -> list:
        """What a ground station sees of the accel and compass calibrations, as comparable items."""
        c, out = self.c, []
        pos_req = lambda p: lambda m: m.command == C.MAV_CMD_ACCELCAL_VEHICLE_POS and m.param1 == p  # noqa: E731
        drain(c)
        out.append(("accel start", self._command(C.MAV_CMD_PREFLIGHT_CALIBRATION, (0, 0, 0, 0, 1), 0)))
        text = wait_msg(c, "STATUSTEXT", 10, lambda m: m.text.startswith("Place vehicle"))
        out.append(("prompt", None if text is None else (text.severity, text.text)))
        for pos in (1, 2):
            req = wait_msg(c, "COMMAND_LONG", 10, pos_req(pos))
            out.append((f"request {pos}", None if req is None else (req.target_system, req.target_component)))
            out.append((f"answer {pos}", self._command(C.MAV_CMD_ACCELCAL_VEHICLE_POS, (pos,), 0)))
        text = wait_msg(c, "STATUSTEXT", 10, lambda m: m.text.startswith("Calibration"))
        out.append(("result", None if text is None else (text.severity, text.text)))
        out.append(("failed report", wait_msg(c, "COMMAND_LONG", 10, pos_req(C.ACCELCAL_VEHICLE_POS_FAILED))
                    is not None))
        out.append(("answer after failure", self._command(C.MAV_CMD_ACCELCAL_VEHICLE_POS, (3,), 0)))
        drain(c)
        out.append(("arm uncalibrated", self._command(C.MAV_CMD_COMPONENT_ARM_DISARM, (1,), 0)))
        text = wait_msg(c, "STATUSTEXT", 5, lambda m: "Accel" in m.text)
        out.append(("arm refusal", None if text is None else text.text.split(": ", 1)[-1]))
        c.mav.request_data_stream_send(1, 1, BY_NAME["EXTRA3"].stream_id, STREAM_HZ, 1)
        out.append(("mag start", self._command(C.MAV_CMD_DO_START_MAG_CAL, (0, 1, 0, 0, 0), 0)))
        prog = wait_msg(c, "MAG_CAL_PROGRESS", 10, lambda m: m.compass_id == 0)   # 4.5.7 SITL has 3 compasses
        out.append(("mag progress", None if prog is None else prog.cal_status))
        out.append(("mag cancel", self._command(C.MAV_CMD_DO_CANCEL_MAG_CAL, (0,), 0)))
        c.mav.request_data_stream_send(1, 1, 0, 0, 0)
        return out

    def _command(self, cmd: int, params: tuple, pause: float) -> int | None:
        c = self.c
        p = list(params) + [0] * (7 - len(params))
        c.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = wait_msg(c, "COMMAND_ACK", 10, lambda m: m.command == cmd)
        while ack is not None and ack.result == C.MAV_RESULT_IN_PROGRESS:     # ArduPilot's baro calibration
            ack = wait_msg(c, "COMMAND_ACK", 10, lambda m: m.command == cmd)
        if pause:
            self._heartbeats(max(1, round(pause)))
        return None if ack is None else ack.result


@pytest.fixture(scope="module")
def side_by_side():
    if not AP_BIN.exists():
        pytest.skip(f"{AP_BIN} not found: the ArduPilot 4.5.7 SITL binary is a reference outside the repo")
    work = Path(tempfile.mkdtemp(prefix="qs_apconf_"))
    shutil.copy(AP_DIR / "thesis_f450.json", work / "frame.json")
    (work / "extra.parm").write_text("FRAME_TYPE 1\n")
    ap = subprocess.Popen(
        [str(AP_BIN), "--model", "x:frame.json", "--speedup", str(SPEEDUP), f"-I{AP_INSTANCE}",
         "--home", "-35.363261,149.165230,584,353", "--defaults", f"{AP_DIR / 'copter.parm'},extra.parm", "-w"],
        cwd=work, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    qs = None
    try:
        qs = RunProcess("--no-log", state_dir=work / "qs_state", speedup=str(SPEEDUP))
        vehicles = {"ardupilot": Vehicle("ardupilot", f"tcp:127.0.0.1:{AP_PORT}"),
                    "quad_sitl": Vehicle("quad_sitl", f"tcp:127.0.0.1:{qs.port}")}
        time.sleep(1.0)                     # the binary opens its port
        for v in vehicles.values():
            v.start()
        for v in vehicles.values():
            v.join(150)
            assert not v.is_alive(), f"{v.name}: the script did not finish"
            if v.error is not None:
                raise v.error
        yield vehicles
    finally:
        if qs is not None:
            qs.stop()
        ap.terminate()
        try:
            ap.wait(10)
        except subprocess.TimeoutExpired:
            ap.kill()
        shutil.rmtree(work, ignore_errors=True)


def test_params_of_our_groups_match(side_by_side):
    ap, qs = side_by_side["ardupilot"].params, side_by_side["quad_sitl"].params
    published = [p for p in PARAMS if not p.enabled_by]      # every ENABLE group is off at boot
    assert len(qs) == len(published)
    assert len(ap) > 1300
    assert not [p.name for p in PARAMS if p.enabled_by and p.name in ap]    # hidden in both
    ours_in_ap = [p for p in published if p.name in ap]
    bad = [(p.name, qs[p.name], ap[p.name]) for p in ours_in_ap
           if float32(qs[p.name]) != float32(ap[p.name]) and difference_for(p.name, "default", "live") is None]
    assert bad == []
    absent = [p.name for p in published if p.name not in ap and difference_for(p.name, "absent") is None]
    assert absent == []
    print(f"\nparams: ArduPilot {len(ap)}, quad_sitl {len(qs)}, shared {len(ours_in_ap)}")


@pytest.mark.parametrize("group", GROUPS)
def test_stream_groups_match(side_by_side, group):
    ap, qs = side_by_side["ardupilot"].streams[group], side_by_side["quad_sitl"].streams[group]
    assert qs <= ap, f"{group}: quad_sitl streams {sorted(qs - ap)} that 4.5.7 does not"
    documented = STREAM_DIFFERENCES.get(group, set())
    assert ap - qs <= documented           # TERRAIN_REQUEST comes only while blocks are pending
    assert not documented & qs


def test_command_acks_match(side_by_side):
    ap, qs = side_by_side["ardupilot"].acks, side_by_side["quad_sitl"].acks
    assert len(SCRIPT) == 30 and len(ap) == len(qs) == 30
    assert None not in qs, [label for (label, *_), r in zip(SCRIPT, qs) if r is None]
    differ = {label: (a, q) for (label, *_), a, q in zip(SCRIPT, ap, qs) if a != q}
    assert differ == COMMAND_DIFFERENCES


def test_calibration_flows_match(side_by_side):
    ap, qs = side_by_side["ardupilot"].calibration, side_by_side["quad_sitl"].calibration
    assert [k for k, _ in qs] == [k for k, _ in ap]
    differ = {k: (a, q) for (k, a), (_, q) in zip(ap, qs) if a != q}
    assert differ == {}, differ
    assert dict(qs)["prompt"] == (C.MAV_SEVERITY_CRITICAL, "Place vehicle level and press any key.")


def test_differences_are_documented():
    doc = (REPO / "docs" / "ardupilot_differences.md").read_text()
    for group, names in STREAM_DIFFERENCES.items():
        for n in names:
            assert n in doc, f"{n} ({group}) not in docs/ardupilot_differences.md"
    for label in COMMAND_DIFFERENCES:
        assert label in doc, f"command {label!r} not in docs/ardupilot_differences.md"
