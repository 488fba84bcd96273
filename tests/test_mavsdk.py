"""MAVSDK-Python (the native ``mavsdk`` 4.x binding, its C++ core in-process) against the emulator.

MAVSDK 4 has no gRPC server: ``mavsdk.asyncio.Mavsdk`` runs the C++ library in this process.
The emulator (Simulation + MavlinkServer) runs on a thread; MAVSDK connects over loopback,
either ``udpin://`` with the emulator sending ``udpout:`` to it, or ``tcpout://`` to our tcpin.
Every await is bounded by ``asyncio.wait_for``.
"""

from __future__ import annotations

import asyncio
import socket
import time

import pytest

from gcs_harness import SimThread
from mavlink_defs import modes as M

pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.log_files import LogFilesAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

T = 20.0   # seconds: every single MAVSDK call


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


async def first(gen, timeout=T):
    async def one():
        async for x in gen:
            return x
    return await asyncio.wait_for(one(), timeout)


async def until(predicate, timeout, step=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        await asyncio.sleep(step)
    return predicate()


async def connect(url):
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await asyncio.wait_for(m.add_any_connection(url), T)
    system = await asyncio.wait_for(m.first_autopilot(T), T + 1)
    assert system is not None, "MAVSDK found no autopilot"
    return m, system


def test_udp_connect_telemetry_and_params():
    port = free_udp_port()
    st = SimThread([f"udpout:127.0.0.1:{port}"], speedup=4.0)

    async def session():
        m, system = await connect(f"udpin://127.0.0.1:{port}")
        try:
            assert await system.get_system_id() == 1
            tel, par = TelemetryAsync(system), ParamAsync(system)
            await asyncio.wait_for(tel.set_rate_position(10.0), T)           # SET_MESSAGE_INTERVAL
            await asyncio.wait_for(tel.set_rate_attitude_euler(10.0), T)
            await asyncio.wait_for(tel.set_rate_battery(2.0), T)
            assert await until(lambda: st.sim.fc.est.gps_ok, 20)
            pos = await first(tel.subscribe_position())
            home = st.sim.vehicle
            assert abs(pos.latitude_deg - home.home_lat_deg) < 1e-3 and abs(pos.longitude_deg - home.home_lon_deg) < 1e-3
            att = await first(tel.subscribe_attitude_euler())
            assert abs(att.roll_deg) < 5 and abs(att.pitch_deg) < 5
            bat = await first(tel.subscribe_battery())
            assert 10.0 < bat.voltage_v < 13.0 and 0 < bat.remaining_percent <= 100
            assert await asyncio.wait_for(par.get_param_float("ATC_RAT_RLL_P"), T) == pytest.approx(0.135)
            await asyncio.wait_for(par.set_param_float("ATC_RAT_RLL_P", 0.142), T)
            assert st.params.get("ATC_RAT_RLL_P") == pytest.approx(0.142)
            assert await asyncio.wait_for(par.get_param_float("ATC_RAT_RLL_P"), T) == pytest.approx(0.142)
            await asyncio.wait_for(par.set_param_int("FLTMODE2", M.ALT_HOLD), T)
            assert await asyncio.wait_for(par.get_param_int("FLTMODE2"), T) == M.ALT_HOLD
            with pytest.raises(ParamError):                                   # out of range: refused
                await asyncio.wait_for(par.set_param_float("ATC_RAT_RLL_P", 50.0), T)
            assert st.params.get("ATC_RAT_RLL_P") == pytest.approx(0.142)
            allp = await asyncio.wait_for(par.get_all_params(), 60)
            assert len(allp.float_params) + len(allp.int_params) == st.params.count
        finally:
            m.destroy()

    try:
        asyncio.run(asyncio.wait_for(session(), 180))
    finally:
        st.close()


def test_tcp_arm_takeoff_land_and_log_download(tmp_path):
    st = SimThread(["tcpin:127.0.0.1:0"], speedup=4.0, log_dir=tmp_path / "logs")

    async def session():
        m, system = await connect(f"tcpout://127.0.0.1:{st.port()}")
        try:
            act, lf = ActionAsync(system), LogFilesAsync(system)
            assert await until(lambda: st.sim.fc.est.gps_ok and st.sim.fc.est.healthy, 30)
            await asyncio.wait_for(act.set_takeoff_altitude(5.0), T)
            for attempt in range(10):                                        # estimator settling
                try:
                    await asyncio.wait_for(act.arm(), T)
                    break
                except Exception:
                    await asyncio.sleep(0.5)
            assert st.sim.fc.armed
            await asyncio.wait_for(act.takeoff(), T)
            assert await until(lambda: st.sim.altitude_m() > 4.5, 40), st.sim.altitude_m()
            assert st.sim.fc.mode_num == M.GUIDED
            await asyncio.wait_for(act.land(), T)
            assert await until(lambda: not st.sim.fc.armed, 90), st.sim.altitude_m()
            assert st.sim.altitude_m() < 0.3
            entries = await asyncio.wait_for(lf.get_entries(), T)
            assert entries and entries[-1].size_bytes > 10_000
            out = tmp_path / "mavsdk.bin"
            result = None
            async for result, progress in lf.download_log_file(entries[-1], str(out)):
                pass
            assert result is not None and out.stat().st_size >= entries[-1].size_bytes
        finally:
            m.destroy()

    try:
        asyncio.run(asyncio.wait_for(session(), 300))
    finally:
        st.close()
    from pymavlink import DFReader
    log = DFReader.DFReader_binary(str(tmp_path / "mavsdk.bin"))
    types = set()
    while len(types) < 50:
        rec = log.recv_msg()
        if rec is None:
            break
        types.add(rec.get_type())
    assert {"ATT", "IMU"} <= types
