"""Parameters reach the flight controller's components by group (ParamStore.subscribe_group,
groups built from the mavlink_defs declaration): each component's refresh reads only names of
its own group, runs when one of them changes, and not for any other change."""

from __future__ import annotations

import pytest

from mavlink_defs import modes as M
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


class VersionWatchingStore(RecordingStore):
    """Also counts the reads of ``version``: a consumer that polls it."""

    version_reads = 0

    @property
    def version(self):
        self.version_reads += 1
        return self._changes

    @version.setter
    def version(self, v):
        self._changes = v


@pytest.fixture(scope="module")
def sim_store():
    from quad_sitl.loop import Simulation
    p = VersionWatchingStore()
    sim = Simulation(params=p, seed=3)
    sim.fc.wpnav                                   # made on first use, with pos_xy
    yield sim, p
    sim.close()


def test_the_simulation_components_subscribe_to_their_own_group(sim_store):
    _, p = sim_store
    owners = {q.split(".")[0] for _, q, _ in p.groups}
    assert owners >= {"SensorSuite", "SimFaults", "PosControlXY", "WPNav", "ServoOutputs", "Stabilize",
                      "AltHold", "Land"}
    for names, qualname, wrapped in p.groups:
        read = {n for n in wrapped() if n in p}
        assert read and read <= names, (qualname, sorted(read - names))


def test_a_stream_rate_set_refreshes_nothing_and_no_tick_polls_the_version(sim_store):
    sim, p = sim_store
    sim.run_for(0.05)
    p.ran.clear()
    p.set("SR0_POSITION", 9)
    p.set_volatile("SR1_EXTRA1", 3)
    p.version_reads = 0
    sim.run_for(0.05)                              # 20 ticks
    assert p.ran == []
    assert p.version_reads == 0


def _gyro_std(sim, ticks=400):
    xs = []
    for _ in range(ticks):
        sim.tick()
        xs.append(sim.frame.gyro_x)
    m = sum(xs) / len(xs)
    return (sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) ** 0.5


@pytest.mark.parametrize("name, value, refreshes", [
    ("PSC_POSXY_P", 1.6, ["PosControlXY._refresh"]),
    ("WPNAV_RADIUS", 150.0, ["WPNav._refresh"]),
    ("PILOT_THR_FILT", 2.5, ["Stabilize.load_run_params"]),
    ("LAND_ALT_LOW", 500.0, ["Land.load_run_params"]),
    ("PILOT_TKOFF_ALT", 250.0, ["AltHold.load_run_params", "Loiter.load_run_params",    # ALT_HOLD, LOITER,
                                "AltHold.load_run_params", "PosHold.load_run_params"]),  # AUTOTUNE, POSHOLD
    ("LOIT_SPEED", 800.0, ["Loiter.load_run_params", "PosHold.load_run_params"]),
    ("PHLD_BRAKE_RATE", 10.0, ["PosHold.load_run_params"]),
    ("SIM_RC_FAIL", 2, ["SimFaults.refresh"]),
    ("SERVO5_FUNCTION", 51, ["ServoOutputs._load"]),
    ("SIM_BARO_RND", 0.3, ["SensorSuite._load_params"]),
])
def test_a_set_runs_exactly_the_refresh_of_its_group(sim_store, name, value, refreshes):
    _, p = sim_store
    p.ran.clear()
    p.set(name, value)
    assert p.ran == refreshes
    p.ran.clear()
    p.set(name, p.defaults_for(name))
    assert p.ran == refreshes


def test_the_refreshed_values_change_what_the_components_do(sim_store):
    sim, p = sim_store
    fc = sim.fc
    p.set("PSC_POSXY_P", 2.0)
    p.set("WPNAV_SPEED", 750.0)
    p.set("WPNAV_RADIUS", 150.0)
    p.set("PILOT_THR_FILT", 2.5)
    p.set("LAND_SPEED", 80)
    p.set("PILOT_TKOFF_ALT", 250.0)
    assert fc.pos_xy.kp_pos == 2.0
    assert (fc.wpnav.speed_xy_cms, fc.wpnav.radius) == (750.0, 150.0)
    assert fc.modes[M.STABILIZE].p_thr_filt == 2.5
    assert fc.modes[M.LAND].p_speed == 80.0
    assert fc.modes[M.ALT_HOLD].p_tkoff_alt == fc.modes[M.AUTOTUNE].p_tkoff_alt == 250.0
    p.set("LOIT_SPEED", 800.0)
    p.set("PHLD_BRAKE_RATE", 10.0)
    p.set("WP_YAW_BEHAVIOR", 0)
    assert fc.modes[M.LOITER].loit_params[0] == fc.modes[M.POSHOLD].loit_params[0] == 800.0
    assert fc.modes[M.POSHOLD].brake_rate_dps == 10.0
    assert {fc.modes[n].wp_yaw_behavior for n in (M.GUIDED, M.AUTO, M.RTL, M.LOITER)} == {0}
    # the sensors: 4x the gyro noise gives 4x its spread (the INS filter is linear)
    quiet = _gyro_std(sim)
    p.set("SIM_GYR1_RND", 4 * p["SIM_GYR1_RND"])
    assert _gyro_std(sim) / quiet == pytest.approx(4.0, rel=0.15)
    # an output set to RCIN1 carries the roll stick; SIM_RC_FAIL 2 puts the FC's RC at 1500 us
    p.set("SERVO5_FUNCTION", 51)
    sim.set_rc(1, 1700)
    sim.tick()
    assert fc.servo.outputs_us()[4] == 1700
    p.set("SIM_RC_FAIL", 2)
    sim.tick()
    assert fc.servo.outputs_us()[4] == 1500

