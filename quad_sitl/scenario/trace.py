"""What the expectations judge, recorded every tick in one kernel call into a preallocated block.

The runner's per-tick cost is one ``Trace.record(sim)``: the truth the plant published (its
``out`` array: position, attitude quaternion, rates, ground contact) and the FC's desired
attitude, arming and last mission item become a row of ``COLUMNS`` (the fields of
expectations.Sample, same units and the same floats as Sample.from_sim, plus the tilt cosine
MaxTilt compares). Every ``BLOCK_ROWS`` rows, and at the end, the block goes to each
expectation's ``observe_block``.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from quad_sitl import jit
from quad_sitl.scenario.expectations import DEG, Sample
from quad_sitl.sim import plant_jit
from quad_sitl.sim.rigid_body import euler_from_quat

COLUMNS = tuple(f.name for f in fields(Sample)) + ("tilt_cos",)
(T_S, ALT_M, PN, PE, ROLL_DEG, PITCH_DEG, YAW_DEG, DES_ROLL_DEG, DES_PITCH_DEG, DES_YAW_DEG,
 P_DPS, Q_DPS, R_DPS, ARMED, ON_GROUND, MISSION_REACHED, TILT_COS) = range(len(COLUMNS))
BLOCK_ROWS = 4096
NEAR_DIVERGED_M = 4900.0        # a row this far out is checked against DIVERGED_M in Python

_euler_from_quat = jit.kernel(euler_from_quat)


def _record(buf, row, out, time_us, des_roll_deg, des_pitch_deg, des_yaw_deg, armed, mission_reached):
    """Row ``row`` of ``buf`` from the plant's published truth ``out`` (plant_jit layout) and the
    FC's values; True when the vehicle is far enough out to check for a divergence."""
    b, q = plant_jit.O_BODY, plant_jit.O_BODY + 6
    roll, pitch, yaw = _euler_from_quat(out[q], out[q + 1], out[q + 2], out[q + 3])
    buf[row, T_S] = time_us * 1e-6
    buf[row, ALT_M] = -out[b + 2]
    buf[row, PN], buf[row, PE] = out[b], out[b + 1]
    buf[row, ROLL_DEG], buf[row, PITCH_DEG], buf[row, YAW_DEG] = roll * DEG, pitch * DEG, yaw * DEG
    buf[row, DES_ROLL_DEG], buf[row, DES_PITCH_DEG], buf[row, DES_YAW_DEG] = des_roll_deg, des_pitch_deg, des_yaw_deg
    buf[row, P_DPS], buf[row, Q_DPS], buf[row, R_DPS] = out[b + 10] * DEG, out[b + 11] * DEG, out[b + 12] * DEG
    buf[row, ARMED] = 1.0 if armed else 0.0
    buf[row, ON_GROUND] = 1.0 if out[plant_jit.O_ON_GROUND] != 0.0 else 0.0
    buf[row, MISSION_REACHED] = mission_reached
    buf[row, TILT_COS] = math.cos(buf[row, ROLL_DEG] / DEG) * math.cos(buf[row, PITCH_DEG] / DEG)
    return (abs(out[b + 2]) >= NEAR_DIVERGED_M or abs(out[b]) >= NEAR_DIVERGED_M * 0.7
            or abs(out[b + 1]) >= NEAR_DIVERGED_M * 0.7)


record = jit.kernel(_record)


class Trace:
    """The rows of the current block, handed to the expectations when full and at ``flush``."""

    def __init__(self, expectations):
        self.expectations = expectations
        self.buf = np.zeros((BLOCK_ROWS, len(COLUMNS)))
        self.rows = 0

    def record(self, sim) -> bool:
        """One row of this tick; True when the vehicle may have diverged (see ``last``)."""
        fc = sim.fc
        tel = fc.telemetry
        far = record(self.buf, self.rows, sim.plant.truth, sim.time_us, tel.des_roll_deg, tel.des_pitch_deg,
                     tel.des_yaw_deg, fc.armed, fc.mission.last_reached)
        self.rows += 1
        if self.rows == BLOCK_ROWS:
            self.flush()
        return far

    def last(self) -> Sample:
        """The last recorded row as a Sample."""
        row = self.buf[(self.rows or BLOCK_ROWS) - 1]
        return Sample.from_row(row.tolist())

    def flush(self) -> None:
        n = self.rows
        if n:
            cols = {name: self.buf[:n, i] for i, name in enumerate(COLUMNS)}
            for e in self.expectations:
                e.observe_block(cols, n)
        self.rows = 0

