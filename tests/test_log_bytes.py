"""The DataFlash log of a seeded flight, byte for byte: guards "no behaviour change" of the
sensors, the plant and the flight logger while they are optimised (tests/test_fc_golden.py
guards the flight controller's outputs, this the bytes a user gets).

One fixed-seed flight (Simulation(seed=11), logger on, default LOG_BITMASK): boot, ALT_HOLD,
arm, climb, roll and pitch doublets, a wind switched on in flight (the plant leaves its compiled
substeps for the Python hooks), a parameter set (a PARM record), LAND to disarm. The reference
(tests/data/log_bytes.json) keeps the sha256 of the whole .BIN and of every 64 KiB block, so a
failure says where the bytes first moved and which records are there (DFReader). Regenerate only
after a deliberate behaviour change of the sensors, plant or logger:
    python tests/test_log_bytes.py --regen
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

from quad_sitl.logs.flight_logger import FlightLogger
from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore
from quad_sitl.vehicle import load_vehicle

REF_PATH = Path(__file__).parent / "data" / "log_bytes.json"
BLOCK = 64 * 1024
SEED = 11


def fly(log_dir: Path) -> bytes:
    params, vehicle = ParamStore(), load_vehicle(None)
    sim = Simulation(vehicle, params, seed=SEED, logger=FlightLogger(log_dir, params, vehicle, seed=SEED))
    sim.run_for(2.0)
    assert sim.set_mode("ALT_HOLD")[0]
    ok, why = sim.arm()
    assert ok, why
    sim.set_rc(3, 1800)                       # take off and climb
    sim.run_for(2.5)
    sim.set_rc(3, 1500)
    for ch, a, b in ((1, 1700, 1300), (2, 1300, 1700)):
        sim.set_rc(ch, a)
        sim.run_for(0.5)
        sim.set_rc(ch, b)
        sim.run_for(0.5)
        sim.set_rc(ch, 1500)
    params.set("SIM_WIND_SPD", 3.0)           # a wind effect joins: Python substeps from here
    params.set("SIM_WIND_TURB", 0.5)
    sim.run_for(1.0)
    assert sim.plant.effect("wind") is not None
    params.set("ATC_RAT_RLL_P", 0.14)
    assert sim.set_mode("LAND")[0]
    assert sim.run_until(lambda s: not s.fc.armed, 20.0)
    sim.run_for(0.25)
    sim.close()
    return sim.logger.path.read_bytes()


def digest(data: bytes) -> dict:
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(),
            "block_sha256": [hashlib.sha256(data[i:i + BLOCK]).hexdigest()[:16]
                             for i in range(0, len(data), BLOCK)]}


def _records_near(path: Path, offset: int) -> str:
    from pymavlink import DFReader
    log = DFReader.DFReader_binary(str(path))
    names, seen = [], None
    while True:
        m = log.recv_msg()
        if m is None:
            break
        if log.offset >= offset and seen is None:
            seen = f"{m.get_type()} at TimeUS {getattr(m, 'TimeUS', '?')}"
        names.append(m.get_type())
    return f"first moved block starts near {seen}; {len(names)} records"


def test_seeded_flight_log_is_byte_identical(tmp_path):
    data = fly(tmp_path)
    got = digest(data)
    ref = json.loads(REF_PATH.read_text())
    assert got["bytes"] > 1_000_000                        # 10+ s at 400 Hz: the fast records are there
    if got != ref:
        first = next((i for i, (a, b) in enumerate(zip(got["block_sha256"], ref["block_sha256"])) if a != b),
                     min(len(got["block_sha256"]), len(ref["block_sha256"])))
        where = _records_near(next(tmp_path.glob("*.BIN")), first * BLOCK)
        raise AssertionError(f"log bytes moved: {got['bytes']} bytes vs {ref['bytes']}, first different "
                             f"64 KiB block {first} ({where})")


if __name__ == "__main__":
    if "--regen" not in sys.argv:
        sys.exit("usage: python tests/test_log_bytes.py --regen")
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        REF_PATH.write_text(json.dumps(digest(fly(Path(tmp))), indent=1) + "\n")
    print(f"wrote {REF_PATH}")
