"""SMART_RTL and its path (quad_sitl/fc/smart_rtl_path.py), flown on the real Simulation."""

from __future__ import annotations

import math

from flight_helpers import boot, takeoff, truth
from mavlink_defs import modes as M
from quad_sitl.fc.smart_rtl_path import prune_loops, simplify


def seg_dist(p, a, b):
    (px, py), (ax, ay), (bx, by) = p, a, b
    dx, dy = bx - ax, by - ay
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def test_simplify_and_prune_loops():
    line = [(float(i), 0.02 * (i % 2), 0.0) for i in range(21)]          # 2 cm zig-zag on 20 m
    assert simplify(line, 1.0) == [line[0], line[-1]]
    # out 20 m north, a 10 m square loop to the east and back onto the track, on 10 m further
    path = [(0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 10.0, 0.0), (10.0, 10.0, 0.0), (10.0, -1.0, 0.0),
            (30.0, -1.0, 0.0)]
    pruned = prune_loops(path, 1.98)
    assert len(pruned) < len(path) and pruned[0] == path[0] and pruned[-1] == path[-1]
    assert all(abs(p[1]) <= 1.0 for p in pruned)                         # the loop is gone


def test_smart_rtl_returns_along_the_path_and_lands_at_home():
    s, rec = boot()
    takeoff(s, 10.0)
    fc = s.fc
    start = fc.srtl_path.points[0]
    for n, e, d in ((30, 0, -10), (30, 20, -15)):                        # an L, climbing on the second leg
        assert fc.guided_goto_ned(n, e, d) == (True, "")
        assert s.run_until(lambda sim: fc.wpnav.reached_wp_destination(), 60.0)
    recorded = len(fc.srtl_path.points)
    assert recorded >= 15                                                # 2 m apart (SRTL_ACCURACY)
    assert s.set_mode("SMART_RTL") == (True, "")
    track = []
    while fc.armed and s.time_s < 200.0:
        s.run_for(0.1)
        track.append(truth(s))
    leg = [(0.0, 0.0), (30.0, 0.0), (30.0, 20.0)]
    dev = max(min(seg_dist((n, e), leg[0], leg[1]), seg_dist((n, e), leg[1], leg[2])) for n, e, *_ in track)
    n, e, up, _, _ = track[-1]
    print(f"FIG smart_rtl: {recorded} points recorded, max {dev:.2f} m off the outbound path, "
          f"landed {math.hypot(n - start[0], e - start[1]):.2f} m from the arming point")
    assert not fc.armed and up < 0.2
    assert dev < 1.5                                                     # came back along the L
    assert math.hypot(n - start[0], e - start[1]) < 1.0                  # landed where it armed
    # it went over the corner (30, 20) -> (30, 0), not straight home
    assert any(n > 28.0 and e < 2.0 for n, e, *_ in track)


def test_smart_rtl_unavailable_falls_back():
    s, rec = boot(SRTL_POINTS=0, FS_THR_ENABLE=4)                       # radio failsafe: SmartRTL or RTL
    takeoff(s, 10.0)
    fc = s.fc
    assert not fc.srtl_path.active
    assert s.set_mode("SMART_RTL") == (False, "Mode change to SMARTRTL failed: init failed")
    assert fc.mode_num == M.GUIDED
    s.set_rc(3, 900)                                                     # the receiver's failsafe throttle
    assert s.run_until(lambda sim: sim.fc.mode_num != M.GUIDED, 5.0)
    texts = [t for _, _, t in rec.messages]
    assert fc.mode_num == M.RTL
    assert "SmartRTL Unavailable, Trying RTL Mode" in texts


def test_smart_rtl_needs_a_home_first():
    """As the 4.5.7 binary: refused before the first position fix ("init failed"), accepted on
    the ground once home is known."""
    from quad_sitl.loop import Simulation
    s = Simulation(seed=3)
    s.params.set("SIM_GPS_DISABLE", 1)                 # no fix yet
    s.run_for(2.0)
    assert s.fc.home is None
    assert s.set_mode("SMART_RTL") == (False, "Mode change to SMARTRTL failed: init failed")
    s.params.set("SIM_GPS_DISABLE", 0)
    assert s.run_until(lambda sim: sim.fc.home is not None, 15.0)
    s.run_for(0.5)                                     # the 3 Hz path update sees the new home
    assert s.set_mode("SMART_RTL") == (True, "")
