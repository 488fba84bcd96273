"""DataFlash records packed by a compiled kernel straight into the log writer's buffer.

``GroupLayout(names)`` derives, from the one declaration of each format in
``mavlink_defs.log_formats``, where every field of records written back to back lands (one
float64 ``plan`` array, so a kernel takes it as one argument): the record headers, and per
field its byte offset, kind (float32, float64, integer), size, integer range and scale
(c/C/e/E/L), beside the value to write. ``put_fields`` writes each field's float64 value with ``struct``'s semantics as ``DataFlashWriter.write`` applies them: float32 by C cast
(round to nearest even), integers as ``round()`` (half to even) of value x scale, NaN as 0 and
clamped to the C type (the writer's coercing path). Bytes are little-endian.

``pack_every_tick`` is the default LOG_BITMASK's 400 Hz group (flight_logger.EVERY_TICK: ATT,
RATE, PIDR/P/Y/A, IMU, RCOU) in one call: it reads the FC's telemetry array
(fc/telemetry.py), the estimator's state (its outputs at ``estimator_kernel.OUT_*``), the PID
info blocks where the PID kernels wrote them, and the sensor frame's IMU values and the PWM
(Python floats) as arguments. It fills the fields in each format's declared
order (``EVERY_TICK_LABELS``; the logger checks the declaration against it at start).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from mavlink_defs.log_formats import (
    FORMAT_CHARS, FORMAT_SCALE, FORMATS_BY_NAME, HEAD_BYTE1, HEAD_BYTE2, HEADER_LEN,
)
from quad_sitl import jit
from quad_sitl.fc import estimator_kernel as ek
from quad_sitl.fc import pid_kernel as pk
from quad_sitl.fc import pos_z_kernel as zk
from quad_sitl.fc import telemetry as T

F32, F64, INT, HEAD = 0.0, 1.0, 2.0, 3.0     # KIND of a plan row; HEAD: a record header
OFFSET, KIND, SIZE, LO, HI, SCALE, VALUE = range(7)     # GroupLayout.plan columns
RAD2DEG = 180.0 / math.pi
# where the PIDs' info blocks are: roll, pitch, yaw in the attitude controller's rate state,
# the accel PID's in the Z controller's state (the logger checks its PIDs against these)
RATE_PID_INFOS = (pk.RATE_INFO, pk.RATE_INFO + pk.INFO_SIZE, pk.RATE_INFO + 2 * pk.INFO_SIZE)

# the fields pack_every_tick fills, per record, in order
EVERY_TICK_LABELS = {
    "ATT": "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF",
    "RATE": "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut,AOutSlew",
    "PIDR": "TimeUS,Tar,Act,Err,P,I,D,FF,DFF,Dmod,SRate,Flags",
    "PIDP": "TimeUS,Tar,Act,Err,P,I,D,FF,DFF,Dmod,SRate,Flags",
    "PIDY": "TimeUS,Tar,Act,Err,P,I,D,FF,DFF,Dmod,SRate,Flags",
    "PIDA": "TimeUS,Tar,Act,Err,P,I,D,FF,DFF,Dmod,SRate,Flags",
    "IMU": "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
    "RCOU": "TimeUS," + ",".join(f"C{i}" for i in range(1, 15)),
}


def _int_bounds(code: str) -> tuple[float, float]:
    bits = 8 * struct.calcsize("<" + code)
    if code.isupper():
        return 0.0, float((1 << bits) - 1)
    return float(-(1 << (bits - 1))), float((1 << (bits - 1)) - 1)


class GroupLayout:
    """Records ``names`` back to back, ``length`` bytes, as ``plan``: a float64 row per field
    (columns OFFSET in the group, KIND, SIZE in bytes, the integer range LO..HI, SCALE, and
    VALUE, the field's value for the next pack), then one per record header (OFFSET, HEAD, and
    its msg id as SIZE). ``values`` is the VALUE column of the field rows (a view)."""

    def __init__(self, names):
        length, rows, heads, labels = 0, [], [], []
        for name in names:
            f = FORMATS_BY_NAME[name]
            heads.append((length, HEAD, f.msg_id, 0.0, 0.0, 0.0, 0.0))
            length += HEADER_LEN
            for ch, label in zip(f.fmt, f.labels.split(",")):
                code = FORMAT_CHARS[ch][0]
                if code not in "fdbBhHiIqQ":
                    raise ValueError(f"{name}.{label}: format char {ch!r} cannot be packed by a kernel")
                size = struct.calcsize("<" + code)
                kind = F32 if code == "f" else F64 if code == "d" else INT
                lo, hi = (0.0, 0.0) if kind != INT else _int_bounds(code)
                rows.append((length, kind, size, lo, hi, FORMAT_SCALE.get(ch, 1.0), 0.0))
                labels.append((name, label))
                length += size
        self.names = tuple(names)
        self.plan = np.array(rows + heads, np.float64)
        self.values = self.plan[:len(rows), VALUE]
        self.labels = tuple(labels)
        self.length = length


def every_tick_layout() -> GroupLayout:
    """The layout of EVERY_TICK_LABELS' records; raises when a declaration no longer has the
    fields pack_every_tick fills."""
    for name, labels in EVERY_TICK_LABELS.items():
        declared = FORMATS_BY_NAME[name].labels
        if declared != labels:
            raise ValueError(f"log format {name}: fields {declared!r}, pack_every_tick fills {labels!r}")
    return GroupLayout(EVERY_TICK_LABELS)


@jit.helper
def put_int(mem, at, size, b):
    """The low ``size`` bytes of the integer b, little-endian (two's complement)."""
    for k in range(size):
        mem[at + k] = (b >> (8 * k)) & 0xFF


@jit.helper
def put_fields(mem, n, plan):
    """The group at mem[n:]: every field's value, and the record headers; returns the end."""
    end = n
    for i in range(plan.shape[0]):
        at, kind, size = n + np.int64(plan[i, OFFSET]), plan[i, KIND], np.int64(plan[i, SIZE])
        if kind == HEAD:
            mem[at], mem[at + 1], mem[at + 2] = HEAD_BYTE1, HEAD_BYTE2, size
            continue
        v = plan[i, VALUE]
        if kind == F32:
            put_int(mem, at, 4, np.float32(v).view(np.uint32))   # C cast, as struct's 'f'
        elif kind == F64:
            put_int(mem, at, 8, np.float64(v).view(np.int64))
        else:
            x = v * plan[i, SCALE]
            if x != x:
                x = 0.0
            x = float(round(x)) if abs(x) < 4.0e18 else x     # round() half to even, as the writer
            lo, hi = plan[i, LO], plan[i, HI]
            put_int(mem, at, size, np.int64(lo if x < lo else hi if x > hi else x))
        end = max(end, at + size)
    return end


@jit.helper
def _put_pid(v, k, t, s, b):
    v[k] = t
    for j in range(pk.INFO_SIZE):
        v[k + 1 + j] = s[b + j]
    return k + 1 + pk.INFO_SIZE


def _pack_every_tick(mem, n, plan, t, tel, est, rate_s, accz_s, gyr_x, gyr_y, gyr_z, acc_x, acc_y, acc_z,
                     imu_temp_c, pwm1, pwm2, pwm3, pwm4):
    v = plan[:, VALUE]
    e, g = ek.OUT_EULER, ek.OUT_GYRO
    tf = float(t)
    v[0], v[1], v[2] = tf, tel[T.DES_ROLL_DEG], est[e] * RAD2DEG
    v[3], v[4] = tel[T.DES_PITCH_DEG], est[e + 1] * RAD2DEG
    v[5], v[6], v[7] = tel[T.DES_YAW_DEG] % 360.0, (est[e + 2] * RAD2DEG) % 360.0, 3.0
    v[8], v[9], v[10], v[11] = tf, tel[T.RATE_TAR_X] * RAD2DEG, est[g] * RAD2DEG, tel[T.RATE_OUT_X]
    v[12], v[13], v[14] = tel[T.RATE_TAR_Y] * RAD2DEG, est[g + 1] * RAD2DEG, tel[T.RATE_OUT_Y]
    v[15], v[16], v[17] = tel[T.RATE_TAR_Z] * RAD2DEG, est[g + 2] * RAD2DEG, tel[T.RATE_OUT_Z]
    v[18], v[19] = tel[T.ACC_Z_DES] * 100.0, -est[ek.OUT_ACC_D] * 100.0
    v[20] = v[21] = tel[T.THR_OUT]
    k = 22
    for b in RATE_PID_INFOS:
        k = _put_pid(v, k, tf, rate_s, b)
    k = _put_pid(v, k, tf, accz_s, zk.A_INFO)
    v[k], v[k + 1], v[k + 2], v[k + 3], v[k + 4] = tf, 0.0, gyr_x, gyr_y, gyr_z
    v[k + 5], v[k + 6], v[k + 7], v[k + 8], v[k + 9] = acc_x, acc_y, acc_z, 0.0, 0.0
    v[k + 10], v[k + 11], v[k + 12], v[k + 13], v[k + 14] = imu_temp_c, 1.0, 1.0, 400.0, 400.0
    k += 15
    v[k], v[k + 1], v[k + 2], v[k + 3], v[k + 4] = tf, pwm1, pwm2, pwm3, pwm4
    for j in range(k + 5, k + 15):
        v[j] = 0.0
    return put_fields(mem, n, plan)


pack_every_tick = jit.kernel(_pack_every_tick)
