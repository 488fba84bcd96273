"""Helpers of the headless flight tests (fence, modes): the real Simulation, nothing mocked."""

from __future__ import annotations

import math

from quad_sitl.loop import Simulation


class Recorder:
    def __init__(self, sim):
        self.messages, self.errors, self.modes = [], [], []
        sim.add_fc_sink(self)

    def __call__(self, fc, time_us):
        t = time_us * 1e-6
        self.messages += [(t, sev, text) for sev, text in fc.messages]
        self.errors += [(t, sub, code) for sub, code in fc.errors]
        self.modes += [(t, num, why) for num, why in fc.mode_changes]


def boot(**params) -> tuple[Simulation, Recorder]:
    s = Simulation(seed=11)
    for k, v in params.items():
        s.params.set(k, v)
    rec = Recorder(s)
    s.run_for(3.0)
    assert s.run_until(lambda sim: sim.fc.est.gps_ok, 10.0), "no position estimate"
    return s, rec


def takeoff(s, alt_m=10.0):
    fc = s.fc
    assert s.set_mode("GUIDED") == (True, "")
    assert s.arm() == (True, "")
    assert fc.guided_takeoff(alt_m) == (True, "")
    assert s.run_until(lambda sim: fc.mode.takeoff_complete, 30.0)


def horizontal(s) -> float:
    st = s.plant.body.state
    return math.hypot(st[0], st[1])


def unwrap(angles):
    out = [angles[0]]
    for a in angles[1:]:
        out.append(out[-1] + (a - out[-1] + math.pi) % (2.0 * math.pi) - math.pi)
    return out


def truth(s):
    """(north, east, up) m and (vn, ve) m/s of the plant."""
    st = s.plant.body.state
    return st[0], st[1], -st[2], st[3], st[4]


def hover_in(mode: str, alt_m: float = 10.0, **params):
    """Boot, GUIDED take-off to alt_m, throttle stick at mid, then ``mode``."""
    s, rec = boot(**params)
    takeoff(s, alt_m)
    s.set_rc(3, 1500)
    assert s.set_mode(mode) == (True, ""), mode
    return s, rec
