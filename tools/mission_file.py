"""Missions between QGC WPL 110 files (Mission Planner / MAVProxy ``wp save``) and a vehicle.

  python tools/mission_file.py upload FILE   [--master tcp:127.0.0.1:5760]
  python tools/mission_file.py download FILE [--master ...]
  python tools/mission_file.py show [FILE]   [--master ...]   (FILE, else the vehicle's mission)

Talks plain MAVLink 2 (pymavlink) to any vehicle, quad-sitl run or ArduPilot SITL: upload sends
MISSION_COUNT and answers MISSION_REQUEST(_INT) with MISSION_ITEM_INT (item 0 = home, as the
file's first line) and prints the MISSION_ACK; download asks MISSION_REQUEST_LIST and
MISSION_REQUEST_INT and writes the file. Exit 0 on success, 1 when the vehicle refuses or does
not answer, 2 on a bad file or argument.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as C  # noqa: E402

from quad_sitl.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError  # noqa: E402
from quad_sitl.fc import mission_file  # noqa: E402

TIMEOUT_S = 5.0
RESULTS = {v: k for k, v in vars(C).items() if k.startswith("MAV_MISSION_") and isinstance(v, int)
           and k not in ("MAV_MISSION_TYPE_MISSION", "MAV_MISSION_TYPE_FENCE", "MAV_MISSION_TYPE_RALLY",
                         "MAV_MISSION_TYPE_ALL")}


def connect(master: str):
    c = mavutil.mavlink_connection(master, source_system=255, source_component=190)
    c.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = c.wait_heartbeat(timeout=10)
    if hb is None:
        raise TimeoutError(f"no HEARTBEAT from {master}")
    return c


def recv(c, types, cond=None, timeout=TIMEOUT_S):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = c.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    raise TimeoutError(f"no {types} within {timeout:g} s")


def upload(c, items: list[dict]) -> int:
    home = dict(frame=0, command=16, current=0, autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                x=0, y=0, z=0.0)
    allitems = [home] + items
    ts, tc = c.target_system, c.target_component or 1
    c.mav.mission_count_send(ts, tc, len(allitems), 0)
    while True:
        m = recv(c, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"])
        if m.get_type() == "MISSION_ACK":
            print(f"MISSION_ACK {RESULTS.get(m.type, m.type)}")
            return m.type
        it = allitems[m.seq]
        c.mav.mission_item_int_send(ts, tc, m.seq, it["frame"], it["command"], 0, it["autocontinue"], it["param1"],
                                    it["param2"], it["param3"], it["param4"], it["x"], it["y"], it["z"], 0)


def download(c):
    """(home (lat, lon, alt), items 1..) of the vehicle's mission."""
    ts, tc = c.target_system, c.target_component or 1
    c.mav.mission_request_list_send(ts, tc, 0)
    n = recv(c, "MISSION_COUNT", lambda m: m.mission_type == 0).count
    items = []
    for seq in range(n):
        c.mav.mission_request_int_send(ts, tc, seq, 0)
        m = recv(c, "MISSION_ITEM_INT", lambda m, s=seq: m.seq == s)
        items.append(dict(frame=m.frame, command=m.command, current=m.current, autocontinue=m.autocontinue,
                          param1=m.param1, param2=m.param2, param3=m.param3, param4=m.param4, x=m.x, y=m.y, z=m.z))
    c.mav.mission_ack_send(ts, tc, C.MAV_MISSION_ACCEPTED, 0)
    if not items:
        return (0.0, 0.0, 0.0), []
    h = items[0]
    return (h["x"] * 1e-7, h["y"] * 1e-7, h["z"]), items[1:]


def show(items: list[dict]) -> None:
    for i, it in enumerate(items, start=1):
        name = C.enums["MAV_CMD"][it["command"]].name if it["command"] in C.enums["MAV_CMD"] else it["command"]
        print(f"{i:3d} {name:<32} p1={it['param1']:g} p2={it['param2']:g} p3={it['param3']:g} "
              f"p4={it['param4']:g} x={it['x']} y={it['y']} z={it['z']:g} frame={it['frame']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("upload", "download", "show"))
    ap.add_argument("file", nargs="?")
    ap.add_argument("--master", default="tcp:127.0.0.1:5760", help="MAVLink endpoint of the vehicle")
    a = ap.parse_args(argv)
    try:
        if a.action in ("upload", "download") and not a.file:
            raise InputError(a.action, None, None, "a FILE argument")
        if a.action == "show" and a.file:
            show(mission_file.read(a.file))
            return EXIT_OK
        items = mission_file.read(a.file) if a.action == "upload" else None
        c = connect(a.master)
        if a.action == "upload":
            return EXIT_OK if upload(c, items) == C.MAV_MISSION_ACCEPTED else EXIT_FAILED
        home, got = download(c)
        if a.action == "download":
            mission_file.write(a.file, home, got)
            print(f"{len(got)} items written to {a.file}")
        else:
            show(got)
        return EXIT_OK
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (TimeoutError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
