"""Parameters reach the flight controller's components by group (ParamStore.subscribe_group,
groups built from the mavlink_defs declaration): each component's refresh reads only names of
its own group, runs when one of them changes, and not for any other change."""

from __future__ import annotations

import pytest

from mavlink_defs.params import group
from quad_sitl.fc.controller import FlightController
from quad_sitl.params.store import ParamStore


class RecordingStore(ParamStore):
    """A real ParamStore that records which names each group callback reads."""

    def __init__(self):
        super().__init__()
        self.reading = None
        self.groups = []              # (names, callback qualname, wrapped callback)
        self.ran = []                 # qualnames of the callbacks run, in order

    def get(self, name, *default):
        if self.reading is not None:
            self.reading.add(name)
        return super().get(name, *default)

    def subscribe_group(self, names, callback):
        def wrapped():
            outer, self.reading = self.reading, set()
            try:
                callback()
                return self.reading
            finally:
                self.ran.append(callback.__qualname__)
                self.reading = outer
        self.groups.append((frozenset(names), callback.__qualname__, wrapped))
        return super().subscribe_group(names, wrapped)


@pytest.fixture
def fc_store():
    p = RecordingStore()
    return FlightController(p), p


def test_every_component_reads_only_its_own_group(fc_store):
    _, p = fc_store
    owners = {q.split(".")[0] for _, q, _ in p.groups}
    assert owners >= {"FlightController", "Estimator", "RcInput", "MotorsMatrix", "AttitudeControl",
                      "PosControlZ", "Arming"}
    for names, qualname, wrapped in p.groups:
        read = {n for n in wrapped() if n in p}    # (PID gains the table does not declare keep theirs)
        assert read, qualname
        assert read <= names, (qualname, sorted(read - names))


def test_a_change_runs_only_the_refresh_of_its_group_and_takes_effect(fc_store):
    fc, p = fc_store
    p.ran.clear()
    p.set("SR0_POSITION", 7)                       # a stream rate: no FC component cares
    p.set("SIM_WIND_SPD", 3.0)
    assert p.ran == []
    p.set("ATC_RAT_PIT_P", 0.2)
    assert p.ran == ["AttitudeControl._refresh"]
    assert fc.attitude.pid_pitch.kp == 0.2
    p.ran.clear()
    p.set_many([("MOT_SPIN_MIN", 0.12), ("MOT_SPIN_MAX", 0.9)])     # one batch: one refresh
    assert p.ran == ["MotorsMatrix._refresh"]
    assert fc.motors.thrust_to_actuator(0.0) == pytest.approx(0.12)
    p.ran.clear()
    p.set("BATT_LOW_VOLT", 10.2)
    p.set("DISARM_DELAY", 4)
    assert p.ran == ["FlightController._load_cfg", "Arming._load_disarm_params"]


def test_group_is_built_from_the_declaration():
    names = group("ATC_RAT_RLL_", "ANGLE_MAX")
    assert "ATC_RAT_RLL_P" in names and "ANGLE_MAX" in names and len(names) == 12
    with pytest.raises(ValueError, match="ATC_NOPE_"):
        group("ATC_NOPE_")
