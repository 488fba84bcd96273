"""A survey-like AUTO mission flown headless, as fast as the machine allows; prints sim s, wall s
and their ratio, and the CPU time
(on a shared machine the wall time depends on the load; the CPU time is what one core needs).

The mission (made here): take off to 30 m, DO_CHANGE_SPEED 5 m/s, DO_SET_CAM_TRIGG_DIST 10 m,
a lawnmower of LANES lanes LANE_M long and SPACING_M apart, trigger distance 0 at the end, RTL
(lands at home). About 10 minutes of flight. The kernels are compiled/loaded before the clock
starts (quad_sitl.warm_up). ``--log DIR`` also writes the DataFlash log.

  python tools/bench_mission.py [--log DIR] [--seed N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink.dialects.v20 import ardupilotmega as C  # noqa: E402

from mavlink_defs import modes as M  # noqa: E402
from quad_sitl.geo import latlon_from_ne  # noqa: E402

LANES, LANE_M, SPACING_M = 10, 200.0, 20.0
ALT_M, SPEED_M_S, TRIGGER_M = 30.0, 5.0, 10.0
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def item(cmd, lat_lon=(0, 0), alt=0.0, p1=0.0, p2=0.0, p3=0.0):
    return dict(frame=REL, command=cmd, current=0, autocontinue=1, param1=p1, param2=p2, param3=p3, param4=0.0,
                x=lat_lon[0], y=lat_lon[1], z=alt)


def survey(home_lat: float, home_lon: float) -> list[dict]:
    def at(n, e):
        lat, lon = latlon_from_ne(home_lat, home_lon, n, e)
        return int(round(lat * 1e7)), int(round(lon * 1e7))
    items = [item(C.MAV_CMD_NAV_TAKEOFF, alt=ALT_M), item(C.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=SPEED_M_S),
             item(C.MAV_CMD_NAV_WAYPOINT, at(10.0, 0.0), ALT_M),
             item(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p1=TRIGGER_M, p3=1)]
    for lane in range(LANES):
        e = lane * SPACING_M
        ends = (10.0, 10.0 + LANE_M) if lane % 2 == 0 else (10.0 + LANE_M, 10.0)
        if lane:
            items.append(item(C.MAV_CMD_NAV_WAYPOINT, at(ends[0], e), ALT_M))
        items.append(item(C.MAV_CMD_NAV_WAYPOINT, at(ends[1], e), ALT_M))
    items += [item(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p1=0.0), item(C.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    return items


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", metavar="DIR", default=None, help="also write a DataFlash log there")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    from quad_sitl.warm_up import warm_up
    from quad_sitl.loop import Simulation
    from quad_sitl.params.store import ParamStore
    from quad_sitl.vehicle import load_vehicle

    warm_up()
    params = ParamStore()
    params.set("CAM1_TYPE", 1)
    vehicle = load_vehicle(None)
    logger = None
    if a.log:
        from quad_sitl.logs.flight_logger import FlightLogger
        logger = FlightLogger(Path(a.log), params, vehicle, seed=a.seed)
    sim = Simulation(vehicle, params, seed=a.seed, logger=logger)
    fc = sim.fc
    fc.mission.replace(survey(vehicle.home_lat_deg, vehicle.home_lon_deg))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    sim.run_until(lambda s: s.fc.est.gps_ok and s.fc.est.healthy, 60.0)
    sim.run_for(15.0)                                   # the estimator settles, as before a real arm
    assert fc.set_mode(M.GUIDED)[0] and fc.arm()[0], "could not arm"
    t_arm = sim.time_s
    assert fc.modes[M.AUTO].mission_start(fc)[0]
    sim.run_until(lambda s: not s.fc.armed, 1500.0)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    flight = sim.time_s - t_arm
    if logger is not None:
        sim.close()
    print(f"mission: {fc.mission.num_commands - 1} items, last reached {fc.mission.last_reached}, "
          f"state {fc.mission.state}, {len(fc.camera.shots)} camera shots, armed {fc.armed}")
    print(f"flight {flight:.1f} sim-s (from arming); total sim {sim.time_s:.1f} s, wall {wall:.2f} s, "
          f"ratio {sim.time_s / wall:.1f}x real time; CPU {cpu:.2f} s ({sim.time_s / cpu:.1f} sim-s per CPU-s)")
    return 0 if not fc.armed and fc.mission.last_reached > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
