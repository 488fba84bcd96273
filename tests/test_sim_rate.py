"""SIM_RATE_HZ: every value PARAM_SET accepts boots, after a MAVLink reboot and a fresh start."""

from __future__ import annotations

import pytest

from gcs_harness import M2, RunProcess, command, wait_msg
from quad_sitl.loop import Simulation
from quad_sitl.params.store import ParamStore


def test_rate_not_a_multiple_of_400_runs_the_steps_due():
    params = ParamStore()
    params.set("SIM_RATE_HZ", 1000)
    sim = Simulation(params=params, seed=1)
    steps = []
    for _ in range(8):
        steps.append(sim._steps_due())
        sim.tick()
    assert steps == [2, 3, 2, 3, 2, 3, 2, 3]          # 1000 Hz over 400 Hz ticks: 2.5 per tick
    sim.run_for(2.0)
    assert sim.plant.snap.pd == pytest.approx(0.0, abs=0.01)   # at rest on the ground, no blow-up
    sim.close()


def param_value(c, name, timeout=10.0):
    c.mav.param_request_read_send(1, 1, name.encode(), -1)
    m = wait_msg(c, "PARAM_VALUE", timeout, lambda m: m.param_id == name)
    return None if m is None else m.param_value


def boot_ms(c) -> int:
    ack = command(c, M2.MAV_CMD_REQUEST_MESSAGE, M2.MAVLINK_MSG_ID_SYSTEM_TIME)
    assert ack is not None and ack.result == M2.MAV_RESULT_ACCEPTED
    return wait_msg(c, "SYSTEM_TIME", 10).time_boot_ms


def test_sim_rate_set_reboot_and_restart(tmp_path):
    rate = 1000                                       # in 400..2000, not a multiple of the 400 Hz loop
    run = RunProcess("--no-log", state_dir=tmp_path, speedup="8")
    try:
        c = run.connect()
        c.mav.param_set_send(1, 1, b"SIM_RATE_HZ", rate, M2.MAV_PARAM_TYPE_INT16)
        assert wait_msg(c, "PARAM_VALUE", 10, lambda m: m.param_id == "SIM_RATE_HZ").param_value == rate
        before = boot_ms(c)
        while before < 3000:
            before = boot_ms(c)
        ack = command(c, M2.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
        assert ack is not None and ack.result == M2.MAV_RESULT_ACCEPTED
        after = boot_ms(c)                            # the rebuilt vehicle answers, its clock restarted
        assert run.proc.poll() is None and after < before, (before, after, "".join(run.lines))
        assert wait_msg(c, "HEARTBEAT", 5) is not None and boot_ms(c) > after
        assert param_value(c, "SIM_RATE_HZ") == rate
    finally:
        assert run.stop() == 0, run.proc.stderr.read()
    again = RunProcess("--no-log", state_dir=tmp_path, speedup="8")          # no --wipe needed
    try:
        c = again.connect()
        assert param_value(c, "SIM_RATE_HZ") == rate and boot_ms(c) > 0
    finally:
        assert again.stop() == 0
