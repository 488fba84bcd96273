"""MAV_CMD_DO_MOTOR_TEST's run, as ArduCopter 4.5.7's motor_test.cpp runs it.

One test spins ``count`` motors in test order, one after another, each for ``seconds``
(motor_test_output), on a landed vehicle armed or not (mavlink_motor_test_check has no armed
check; the 4.5.7 binary ACCEPTs a test on an armed, landed vehicle). When the last one ends,
motor_test_stop says "finished motor test" and turns the motors off: a vehicle that was armed
is left disarmed, without AP_Arming's "Disarming motors" (4.5.7 binary, instance 3).
"""

from __future__ import annotations

MOTOR_TEST_TIMEOUT_S = 600.0            # MOTOR_TEST_TIMEOUT_SEC


class MotorTest:
    def __init__(self, num_motors: int):
        self.num_motors = num_motors
        self._run = None        # [seq, pct, seconds, motors left after this one, end_s, armed at start]

    @property
    def active(self) -> bool:
        return self._run is not None

    def start(self, seq: int, throttle_pct: float, seconds: float, count: int, armed: bool, now_s: float) -> None:
        seconds = min(float(seconds), MOTOR_TEST_TIMEOUT_S)
        left = min(max(int(count), 1), self.num_motors) - 1
        self._run = [int(seq), float(throttle_pct), seconds, left, now_s + seconds, bool(armed)]

    def stop(self) -> None:
        self._run = None

    def step(self, now_s: float, armed: bool):
        """The (test seq, percent) to output this tick; None when no test runs. ``ended`` (a bool)
        says whether the test has just finished (and the motors must be turned off)."""
        r = self._run
        if r is None:
            return None, False
        if armed != r[5]:                     # armed or disarmed by someone else: the test stops
            self._run = None
            return None, False
        while now_s >= r[4]:
            if r[3] == 0:
                self._run = None
                return None, True
            r[0] = r[0] % self.num_motors + 1
            r[3] -= 1
            r[4] += r[2]
        return (r[0], r[1]), False
