"""FlightLogger: the 400 Hz records the pack kernel writes give the bytes of the record-by-record path."""

from __future__ import annotations

from quad_sitl import jit
from quad_sitl.logs import pack_kernel
from quad_sitl.logs.flight_logger import EVERY_TICK, FlightLogger
from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore


def test_grouped_records_match_record_by_record(tmp_path):
    params = ParamStore()
    sim = Simulation(params=params, seed=5)
    grouped = FlightLogger(tmp_path / "a", params, sim.vehicle, seed=5)
    single = FlightLogger(tmp_path / "b", params, sim.vehicle, seed=5)
    assert grouped._all_every_tick                   # the default LOG_BITMASK logs all at 400 Hz
    single._all_every_tick = False                   # force the per-record path
    sim.tick_hooks.append(lambda s: (grouped.tick(s), single.tick(s)))
    sim.run_for(1.0)
    sim.set_mode("ALT_HOLD")
    sim.arm()
    sim.set_rc(3, 1700)
    sim.set_rc(1, 1600)
    sim.run_for(2.0)
    grouped.close()
    single.close()
    a, b = grouped.path.read_bytes(), single.path.read_bytes()
    assert len(a) > 1200 * 400 and a == b
    # every record of the group is in the log once per tick
    hdr = grouped.writer._specs
    for name in EVERY_TICK:
        assert a.count(hdr[name].header) >= 1200
    if jit.available():                              # one signature: one compile on a first run
        assert len(pack_kernel.pack_every_tick.signatures) == 1
