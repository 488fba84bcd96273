"""Flight-log data layer for the model tools: a DataFlash .bin on one common time grid.

    ld = load_log("00000001.BIN")           # LogData, arrays on a grid at the IMU rate
    ld.require("accel")                     # InputError naming what is missing for a level
    ld.rate_warnings("accel", ["motor_lag"])

Reading: pymavlink's DFReader_binary does all the framing, FMT/FMTU parsing, bad-byte
skipping and indexing (its ``offsets`` per message type). The records of each type we
need are then unpacked in one numpy view per type with DFReader's own ``DFFormat``
(its struct string and format-char multipliers), so the values are exactly what
DFReader's message objects give (tests/test_analysis_compare.py checks this against
``_parse_next``), at ~1/15 of the cost: a 5-minute 400 Hz log has ~1e6 records.
``decode="dfreader"`` uses DFReader's per-message path instead.

Only standard ArduPilot messages are read; the emulator's SIM/SIM2/SIMX truth never is.
Times are log times in seconds (TimeUS / 1e6). Units: SI, body FRD, world NED.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
import sys
from pathlib import Path

import numpy as np

from quad_sitl.errors import InputError
from quad_sitl.geo import ne_from_latlon

# What we read (never SIM/SIM2/SIMX): message -> instance column to keep at 0, or None.
STANDARD = {"IMU": "I", "ATT": None, "RATE": None, "RCOU": None, "RCIN": None, "BARO": "I",
            "GPS": "I", "BAT": "Inst", "XKF1": "C", "NKF1": None, "POS": None, "CTUN": None,
            "RFND": "Instance", "ESC": None, "MOTB": None, "VIBE": "IMU", "PIDR": None,
            "PIDP": None, "PIDY": None, "PIDA": None, "MODE": None, "EV": None, "ARM": None,
            "CURR": None}
# ArduCopter 3.1-3.3 names of the same fields
RENAME = {"RCOU": {f"Chan{i}": f"C{i}" for i in range(1, 15)}, "RFND": {"Dist1": "Dist", "Stat1": "Stat"}}
LOG_BITS = {"RCOU": (10, "RCOUT"), "IMU": (2, "IMU"), "ATT": (0, "ATTITUDE_FAST")}   # LOG_BITMASK bits
# What each comparison level needs, and what it works without (with a warning).
LEVEL_NEEDS = {"accel": ("IMU", "RCOU", "ATT"), "kstep": ("IMU", "RCOU", "ATT"),
               "replay": ("RCIN", "ATT", "RCOU")}
LEVEL_WANTS = {"accel": ("BAT|CURR", "XKF1|NKF1|POS|GPS"), "kstep": ("BAT|CURR", "XKF1|NKF1|GPS"),
               "replay": ("RATE", "PARM", "MODE")}
# Effects and the log signals they read (for rate warnings).
EFFECT_NEEDS = {"motor_lag": ("RCOU", "IMU"), "battery_sag": ("BAT",), "ground_effect": ("height",),
                "rotor_drag": ("velocity",), "parasitic_drag": ("velocity",), "wind": ("velocity",),
                "tether": ("velocity", "position"), "gyroscopic": ("RCOU", "IMU")}
CMD_RESOLVE_HZ = 50.0   # motor commands slower than this cannot resolve the angular accelerations
RFND_LOW, RFND_GOOD = 2, 4     # RFND.Stat: OutOfRangeLow, Good (AP_RangeFinder::Status)
FAST_HZ = 50.0          # "well above 50 Hz": lag/gyroscopic need RCOU and IMU faster than this
MAX_GRID_HZ = 400.0
SG_WINDOW_S = 0.025     # Savitzky-Golay window for the gyro derivative (~25 ms)
SG_POLYORDER = 2

_NP = {"b": "i1", "B": "u1", "h": "i2", "H": "u2", "i": "i4", "I": "u4", "q": "i8", "Q": "u8",
       "f": "f4", "d": "f8", "e": "f2"}


def _dtype(fmt) -> np.dtype:
    """numpy dtype of one record body from DFReader's DFFormat.msg_struct ('<' packed)."""
    codes = re.findall(r"(\d*)([a-zA-Z])", fmt.msg_struct.lstrip("<"))
    names, types = [], []
    for i, (count, code) in enumerate(codes):
        col = fmt.columns[i] if i < len(fmt.columns) else f"_{i}"
        names.append(col if col not in names else f"{col}_{i}")
        types.append(f"S{count}" if code == "s" else "<" + _NP[code])
    return np.dtype({"names": names, "formats": types})


def _decode_bulk(dfr, mtype: int, offsets: np.ndarray) -> dict[str, np.ndarray]:
    fmt = dfr.formats[mtype]
    dt = _dtype(fmt)
    body = fmt.len - 3
    if dt.itemsize != body:
        return _decode_dfreader(dfr, mtype, offsets)
    buf = np.frombuffer(dfr.data_map, dtype=np.uint8)
    out: dict[str, list] = {}
    for lo in range(0, len(offsets), 65536):   # chunked: the byte index is 8x the data
        idx = (offsets[lo:lo + 65536] + 3)[:, None] + np.arange(body)
        rec = np.ascontiguousarray(buf[idx]).view(dt).ravel()
        for i, name in enumerate(dt.names):
            if i >= len(fmt.columns) or dt[name].kind == "S":
                continue
            v = rec[name].astype(np.float64)
            mult = fmt.msg_mults[i]
            if mult is not None:        # as DFMessage.__getattr__: divide for mult < 1
                v = v / (1.0 / mult) if 0.0 < mult < 1.0 else v * mult
            out.setdefault(fmt.columns[i], []).append(v)
    return {k: np.concatenate(v) for k, v in out.items()}


def _decode_dfreader(dfr, mtype: int, offsets: np.ndarray) -> dict[str, np.ndarray]:
    fmt = dfr.formats[mtype]
    rows = []
    for ofs in offsets:
        dfr.offset = int(ofs)
        m = dfr._parse_next()
        if m is not None:
            rows.append([getattr(m, c) for c in fmt.columns])
    cols = {}
    for i, c in enumerate(fmt.columns):
        if fmt.msg_fmts[i] in "nNZa":
            continue
        cols[c] = np.array([r[i] for r in rows], dtype=np.float64)
    return cols


@contextlib.contextmanager
def _quiet():
    """Silence DFReader: it prints every bad byte (C level, fd 2) and parse errors on stdout.
    We report the stop point ourselves, and --json needs a clean stdout."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = []
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        for fd in (1, 2):
            saved.append((fd, os.dup(fd)))
            os.dup2(null, fd)
        os.close(null)
    except OSError:     # no real fds (embedded): just redirect Python's streams
        pass
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def _read(path: Path, decode: str):
    from pymavlink.DFReader import DFReader_binary

    try:
        with _quiet():
            dfr = DFReader_binary(str(path), zero_time_base=True)
    except FileNotFoundError:
        raise InputError(path, None, str(path), "an existing DataFlash .bin log") from None
    except Exception as exc:  # DFReader raises bare Exceptions on garbage
        raise InputError(path, None, f"{type(exc).__name__}: {exc}", "a readable DataFlash .bin log") from None
    size = dfr.data_len
    raw: dict[str, dict[str, np.ndarray]] = {}
    ends = []      # (start, end) byte ranges of every complete record, for the stop point
    for name, inst in STANDARD.items():
        mtype = dfr.name_to_id.get(name)
        if mtype is None or mtype not in dfr.formats:
            continue
        offs = np.asarray(dfr.offsets[mtype], dtype=np.int64)
        flen = dfr.formats[mtype].len
        offs = offs[offs + flen <= size]        # a record cut by the end of the file is dropped
        if len(offs) == 0:
            continue
        ends.append((offs, offs + flen))
        with _quiet():
            cols = (_decode_bulk if decode == "bulk" else _decode_dfreader)(dfr, mtype, offs)
        cols["_ofs"] = offs
        if name == "ESC" and "Instance" in cols and "TimeUS" in cols:   # one per motor: ESC1..ESC4
            for motor in range(1, 5):
                sel = cols["Instance"] == motor - 1
                if sel.any():
                    raw[f"ESC{motor}"] = {k: v[sel] for k, v in cols.items()} | {"t_s": cols["TimeUS"][sel] * 1e-6}
        if inst is not None and inst in cols:
            cols = {k: v[cols[inst] == 0] for k, v in cols.items()}
        for old, new in RENAME.get(name, {}).items():
            if old in cols and new not in cols:
                cols[new] = cols.pop(old)
        if name == "CURR":
            cols = _curr_units(dfr.formats[mtype], cols)
        t_s = _log_time(name, cols)
        if t_s is not None and len(t_s):
            cols["t_s"] = t_s
            raw[name] = cols
    params, history = _params(dfr, size)
    batch = _batch_sampler(dfr, size)
    truncated = _stop_point(dfr, raw, size)
    dfr.close()
    return raw, params, history, batch, truncated, size


def _records(dfr, name: str, size: int):
    """All complete records of one type as a numpy structured array (DFFormat layout), with
    their file offsets; (None, None) when the log has none."""
    mtype = dfr.name_to_id.get(name)
    if mtype is None or mtype not in dfr.formats:
        return None, None
    fmt = dfr.formats[mtype]
    offs = np.asarray(dfr.offsets[mtype], dtype=np.int64)
    offs = offs[offs + fmt.len <= size]
    dt = _dtype(fmt)
    if not len(offs) or dt.itemsize != fmt.len - 3:
        return None, None
    buf = np.frombuffer(dfr.data_map, dtype=np.uint8)
    return np.ascontiguousarray(buf[(offs + 3)[:, None] + np.arange(fmt.len - 3)]).view(dt).ravel(), offs


BATCH_KINDS = {0: "acc", 1: "gyr"}     # ISBH.type (AP_InertialSensor::IMU_SENSOR_TYPE)


def _batch_sampler(dfr, size) -> dict[str, list[dict]]:
    """The IMU batch sampler (INS_LOG_BAT_MASK): ISBH heads a batch of smp_cnt samples of one
    sensor (type 0 accel, 1 gyro) from SampleUS at smp_rate; its ISBD records carry 32 samples
    each (seqno), int16 times 1/mul (m/s^2, rad/s). Returns {"acc"|"gyr": [segment]}, a segment
    {"t_s", "xyz" (n, 3), "rate_hz"} per batch of IMU instance 0; records lost (logger drops)
    leave gaps that the sample times keep."""
    head, head_ofs = _records(dfr, "ISBH", size)
    data, data_ofs = _records(dfr, "ISBD", size)
    out: dict[str, list[dict]] = {"acc": [], "gyr": []}
    if head is None or data is None:
        return out
    xyz = np.stack([np.frombuffer(np.ascontiguousarray(data[c]).tobytes(), "<i2").reshape(len(data), -1)
                    for c in ("x", "y", "z")], axis=-1)
    order = np.argsort(data_ofs, kind="stable")
    for k, h in enumerate(head):
        kind = BATCH_KINDS.get(int(h["type"]))
        if kind is None or int(h["instance"]) != 0 or not (h["smp_rate"] > 0 and h["mul"] > 0):
            continue
        end = head_ofs[k + 1] if k + 1 < len(head) else np.inf      # this batch's ISBD follow its ISBH
        sel = order[(data_ofs[order] > head_ofs[k]) & (data_ofs[order] < end)]
        sel = sel[data["N"][sel] == h["N"]]
        if not len(sel):
            continue
        per = xyz.shape[1]
        idx = (data["seqno"][sel].astype(np.int64)[:, None] * per + np.arange(per)).ravel()
        t = h["SampleUS"] * 1e-6 + idx / float(h["smp_rate"])
        vals = xyz[sel].reshape(-1, 3) / float(h["mul"])
        keep = idx < int(h["smp_cnt"])
        out[kind].append({"t_s": t[keep], "xyz": vals[keep], "rate_hz": float(h["smp_rate"])})
    return out


def _log_time(name: str, cols: dict):
    """Log time in s: TimeUS (3.3 on), TimeMS (3.1/3.2; their GPS TimeMS is the GPS time of
    week, its boot time is T). None for the records without a time stamp (3.1's EV, MODE)."""
    if "TimeUS" in cols:
        return cols["TimeUS"] * 1e-6
    if name == "GPS" and "T" in cols:
        return cols["T"] * 1e-3
    if "TimeMS" in cols:
        return cols["TimeMS"] * 1e-3
    return None


def _curr_units(fmt, cols: dict) -> dict:
    """3.x CURR (before BAT): Volt and Curr as int16 centivolts / centiamps unless FMTU scaled them."""
    for i, col in enumerate(fmt.columns):
        if col in ("Volt", "Curr") and col in cols and fmt.msg_fmts[i] in "hHiI" and fmt.msg_mults[i] is None:
            cols[col] = cols[col] * 0.01
    return cols


def _params(dfr, size) -> tuple[dict[str, float], dict[str, list]]:
    """Every PARM record, in file order: the last value of each name, and the (time s, value)
    changes of the names logged more than once (a learnt MOT_THST_HOVER, a GCS change).
    Not DFReader's ``params``: it stops collecting at the first GPS record with a valid week
    (on a 4.6 log 329 of 1077 names)."""
    rec, _ = _records(dfr, "PARM", size)
    if rec is None or "Name" not in rec.dtype.names or "Value" not in rec.dtype.names:
        return {}, {}
    t_s = rec["TimeUS"] * 1e-6 if "TimeUS" in rec.dtype.names else np.full(len(rec), np.nan)
    params: dict[str, float] = {}
    seen: dict[str, list] = {}
    for raw_name, value, t in zip(rec["Name"], rec["Value"].astype(np.float64), t_s):
        name = raw_name.split(b"\0", 1)[0].decode("ascii", "replace")
        if not name:
            continue
        params[name] = float(value)
        seen.setdefault(name, []).append((float(t), float(value)))
    history = {k: v for k, v in seen.items() if len({x for _, x in v}) > 1}
    return params, history


def _stop_point(dfr, raw, size) -> dict | None:
    """Where reading stopped: the first byte not covered by a complete record (None: whole file)."""
    starts, ends = [], []
    for mtype, offs in enumerate(dfr.offsets):
        if offs and mtype in dfr.formats:
            o = np.asarray(offs, dtype=np.int64)
            o = o[o + dfr.formats[mtype].len <= size]
            starts.append(o)
            ends.append(o + dfr.formats[mtype].len)
    if not starts:
        return {"offset_bytes": 0, "file_bytes": int(size), "lost_bytes": int(size), "time_s": None,
                "text": f"no complete record in {size} bytes"}
    starts, ends = np.concatenate(starts), np.concatenate(ends)
    order = np.argsort(starts, kind="stable")
    starts, ends = starts[order], ends[order]
    reach = np.maximum.accumulate(ends)
    gaps = np.nonzero(starts[1:] > reach[:-1])[0]
    stop = int(reach[gaps[0]]) if len(gaps) else int(reach[-1])
    if stop >= size and not len(gaps):
        return None
    lost = int(starts[gaps[0] + 1] - stop) if len(gaps) else int(size - stop)
    t_stop = None
    for cols in raw.values():       # last log time before the stop point
        t = cols["t_s"][cols["_ofs"] < stop] if "_ofs" in cols else cols["t_s"]
        if len(t):
            t_stop = float(t[-1]) if t_stop is None else max(t_stop, float(t[-1]))
    text = (f"reading stopped at byte {stop} of {size} (log time {t_stop or 0.0:.2f} s): "
            + (f"{lost} unreadable bytes skipped there, reading went on after them" if len(gaps)
               else f"the last {lost} bytes are not a complete record"))
    return {"offset_bytes": stop, "file_bytes": int(size), "lost_bytes": lost, "time_s": t_stop,
            "resumed": bool(len(gaps)), "text": text}


def _rate(t: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    d = np.diff(t)
    d = d[d > 0]
    return float(1.0 / np.median(d)) if len(d) else 0.0


def _odd(n: int) -> int:
    n = max(int(n), 5)
    return n if n % 2 else n + 1


def _pwm_range(params: dict):
    """The motor output range the log's flight controller used (fc.motors.pwm_output_range) and
    where it came from; (None, None) without motor parameters in the log."""
    from quad_sitl.fc.motors import pwm_output_range

    if "MOT_PWM_MIN" not in params and "MOT_PWM_MAX" not in params:
        return None, None
    lo, hi = pwm_output_range(params.get)
    if params.get("MOT_PWM_MIN", 0.0) > 0.0 and lo == params.get("MOT_PWM_MIN"):
        return (lo, hi), f"MOT_PWM_MIN/MAX {lo:g}..{hi:g} us"
    ch = int(params.get("RCMAP_THROTTLE", 3))
    return (lo, hi), (f"RC{ch}_MIN/MAX {lo:g}..{hi:g} us (MOT_PWM_MIN/MAX = {params.get('MOT_PWM_MIN', 0):g}/"
                      f"{params.get('MOT_PWM_MAX', 0):g} means the throttle channel's range)")


class LogData:
    """A log on a common grid. Arrays are (N,) or (N, k); None when the log lacks the message."""

    def __init__(self, path, raw, params, truncated, file_bytes, rate_hz=None, param_history=None,
                 imu_batch=None, pwm_info=None):
        self.path = str(path)
        self.raw = raw
        self.params = params
        self.param_history = param_history or {}    # {name: [(t_s, value), ...]} if it changed
        self.imu_batch = imu_batch or {"acc": [], "gyr": []}   # ISBH/ISBD segments, see _batch_sampler
        self.pwm_info = pwm_info or {"source": "RCOU" if "RCOU" in raw else None}   # motor_rebuild
        self.pwm_source = self.pwm_info        # (the same, by the name model init reads)
        self.truncated_at = truncated
        self.file_bytes = file_bytes
        self._derived: dict = {}
        self.messages_present = tuple(sorted(raw) + (["PARM"] if params else []))
        self.pwm_range_us, self.pwm_range_source = _pwm_range(params)
        self.rates = {k: round(_rate(v["t_s"]), 2) for k, v in raw.items()}
        base = next((m for m in ("IMU", "ATT", "RATE", "RCOU") if m in raw), None)
        if base is None:
            raise InputError(path, None, "messages " + ", ".join(self.messages_present) or "none",
                             "a log with IMU (or ATT) messages")
        hz = rate_hz or min(self.rates[base] or MAX_GRID_HZ, MAX_GRID_HZ)
        if not (hz > 0 and math.isfinite(hz)):
            raise InputError(path, "rate_hz", rate_hz, "a positive grid rate in Hz")
        t0 = max(raw[m]["t_s"][0] for m in ("IMU", "ATT", "RCOU") if m in raw)
        t1 = min(raw[m]["t_s"][-1] for m in ("IMU", "ATT", "RCOU") if m in raw)
        self.rate_hz = float(hz)
        self.dt_s = 1.0 / self.rate_hz
        self.t_s = t0 + np.arange(max(int(math.floor((t1 - t0) * hz)) + 1, 1)) * self.dt_s
        tb = raw[base]["t_s"]
        tb = tb[(tb >= t0) & (tb <= t1)]
        if rate_hz is None and len(tb) > 2 and np.all(np.abs(np.diff(tb) * hz - 1.0) < 0.05):
            self.t_s = tb.copy()     # regular IMU timing: use its own stamps (exact samples)
        self.sg_window = _odd(round(SG_WINDOW_S * self.rate_hz))
        if len(self.t_s) <= self.sg_window:     # too short for the derivative (a log cut early)
            span = float(t1 - t0) if t1 > t0 else 0.0
            lack = [m for m in ("IMU", "ATT", "RCOU") if m not in raw]
            raise InputError(path, None, f"{len(self.t_s)} samples ({span:.2f} s) where "
                             + ", ".join(m for m in ("IMU", "ATT", "RCOU") if m in raw) + " overlap"
                             + (f", no {' or '.join(lack)} records" if lack else ""),
                             f"a log with more than {self.sg_window} samples of IMU, ATT and RCOU at {hz:g} Hz")
        self._fill()

    def derived(self, key: tuple, make):
        """``make()`` once per ``key`` for this log: what the model tools derive from it again
        and again (a resampled copy, the ground mask). A LogData is not changed once loaded,
        so the value is shared; arrays come back read-only."""
        if key not in self._derived:
            value = make()
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            self._derived[key] = value
        return self._derived[key]

    # --- resampling ---------------------------------------------------------------------
    def has(self, name: str) -> bool:
        return name in self.raw and len(self.raw[name]["t_s"]) > 0

    def grid(self, msg: str, field: str, hold: bool = False, unwrap_deg: bool = False):
        """One logged field on the grid: linear interpolation, or the last value (hold)."""
        if not self.has(msg) or field not in self.raw[msg]:
            return None
        t, v = self.raw[msg]["t_s"], self.raw[msg][field]
        if unwrap_deg:
            v = np.degrees(np.unwrap(np.radians(v)))
        if hold:
            # a command acts AFTER it is logged: take the last value logged strictly before
            # each grid time (TimeUS is whole microseconds; 0.1 us tolerance)
            i = np.clip(np.searchsorted(t, self.t_s - 1e-7, side="right") - 1, 0, len(t) - 1)
            return v[i]
        return np.interp(self.t_s, t, v)

    def _stack(self, msg, fields, hold=False):
        cols = [self.grid(msg, f, hold) for f in fields]
        return None if any(c is None for c in cols) else np.column_stack(cols)

    def _fill(self):
        from scipy.signal import savgol_filter

        self.gyro = self._stack("IMU", ("GyrX", "GyrY", "GyrZ"))
        self.acc = self._stack("IMU", ("AccX", "AccY", "AccZ"))
        self.gyro_dot = None
        if self.gyro is not None and len(self.t_s) > self.sg_window:
            self.gyro_dot = savgol_filter(self.gyro, self.sg_window, SG_POLYORDER, deriv=1,
                                          delta=self.dt_s, axis=0, mode="interp")
        self.roll = self.pitch = self.yaw = self.rot = None
        if self.has("ATT"):
            self.roll = np.radians(self.grid("ATT", "Roll"))
            self.pitch = np.radians(self.grid("ATT", "Pitch"))
            self.yaw = np.radians(self.grid("ATT", "Yaw", unwrap_deg=True))
            self.rot = rotation_matrices(self.roll, self.pitch, self.yaw)
        self.pwm = self._stack("RCOU", ("C1", "C2", "C3", "C4"), hold=True)
        self.rcin = None
        if self.has("RCIN"):
            chans = [c for c in (f"C{i}" for i in range(1, 17)) if c in self.raw["RCIN"]]
            self.rcin = self._stack("RCIN", chans, hold=True)
        self.battery_source = next((m for m in ("BAT", "CURR") if self.has(m)), None)   # CURR: 3.x
        self.voltage_v = self.grid(self.battery_source, "Volt") if self.battery_source else None
        self.current_a = self.grid(self.battery_source, "Curr") if self.battery_source else None
        self.esc_rpm, self.esc_rpm_note = self._esc_rpm()
        self.vel_ned, self.pos_ned, self.state_source = self._nav()
        self.height_agl_m, self.height_source = self._height()

    def _esc_rpm(self):
        """ESC telemetry RPM per motor (ESC records, ~100 Hz in 4.x) on the grid, (N, 4); None with
        the reason when the log lacks it for a motor or reports no RPM while the motors run."""
        have = [m for m in range(1, 5) if self.has(f"ESC{m}") and "RPM" in self.raw[f"ESC{m}"]]
        if not have:
            return None, "no ESC telemetry"
        if len(have) < 4:
            return None, f"ESC telemetry for motors {have} only"
        rpm = np.column_stack([self.grid(f"ESC{m}", "RPM") for m in range(1, 5)])
        spinning = self.pwm is not None and self.pwm_range_us is not None and np.any(
            self.pwm.min(axis=1) > self.pwm_range_us[0] + 0.2 * (self.pwm_range_us[1] - self.pwm_range_us[0]))
        if spinning and not np.any(rpm > 0):
            return None, "ESC telemetry reports 0 RPM while the motors run (no RPM sensing, e.g. SITL's JSON frame)"
        hz = min(self.rates.get(f"ESC{m}", 0.0) for m in range(1, 5))
        return rpm, f"ESC telemetry RPM at {hz:g} Hz"

    def _nav(self):
        for ekf in ("XKF1", "NKF1"):
            if self.has(ekf):
                return (self._stack(ekf, ("VN", "VE", "VD")), self._stack(ekf, ("PN", "PE", "PD")), ekf)
        vel = pos = None
        src = None
        if self.has("GPS"):
            spd, crs = self.grid("GPS", "Spd"), np.radians(self.grid("GPS", "GCrs"))
            vel = np.column_stack([spd * np.cos(crs), spd * np.sin(crs), self.grid("GPS", "VZ")])
            src = "GPS"
        for msg, alt in (("POS", "Alt"), ("GPS", "Alt")):
            if self.has(msg):
                lat, lon, h = self.grid(msg, "Lat"), self.grid(msg, "Lng"), self.grid(msg, alt)
                pos = np.column_stack([*ne_from_latlon(lat[0], lon[0], lat, lon), -(h - h[0])])
                src = msg if src is None else src + "+" + msg
                break
        return vel, pos, src

    def arm_time_s(self) -> float:
        for msg, field in (("ARM", "ArmState"), ("EV", "Id")):
            if self.has(msg):
                sel = self.raw[msg][field] == (1 if msg == "ARM" else 10)
                if sel.any():
                    return float(self.raw[msg]["t_s"][sel][0])
        return float(self.t_s[0])

    def _height(self):
        """Height above the take-off point (m, up), from _height_samples, fused with the
        vertical acceleration (analysis.height: a noisy height biases the fits of effects
        nonlinear in it); ``height_logged_m`` is the logged one on the grid, ``height_fusion``
        the noise and crossover found."""
        from quad_sitl.analysis.height import fuse_height

        self.height_logged_m, self.height_fusion = None, None
        got = self._height_samples()
        if got is None:
            return None, None
        t, h, src = got
        self.height_logged_m = np.interp(self.t_s, t, h)
        if self.acc is None or self.rot is None:
            return self.height_logged_m, src
        fused, self.height_fusion = fuse_height(self.t_s, self.acc, self.rot, t, h)
        return fused, src

    def _height_samples(self):
        """The logged height at its own times (t_s, m up, source): RFND (its raw range minus the
        resting reading or RNGFND1_GNDCLEAR) when present, else XKF1 PD, else baro."""
        t_arm = self.arm_time_s()
        self.rfnd_offset_m = self.rfnd_offset_source = None
        if self.has("RFND") and "Dist" in self.raw["RFND"] and self.rot is not None:
            r = self.raw["RFND"]
            stat = r.get("Stat")
            good = np.ones(len(r["t_s"]), bool) if stat is None else stat == RFND_GOOD
            if good.sum() > 2:
                rest, self.rfnd_offset_source = self._rfnd_rest(r["t_s"][good], r["Dist"][good], t_arm)
                # below its minimum range (on the ground) the sensor reads the rest distance
                d = np.where(good | (stat == RFND_LOW if stat is not None else False), r["Dist"], np.nan)
                d = np.where(~good & np.isfinite(d), rest, d)
                keep = np.isfinite(d)
                t = r["t_s"][keep]
                self.rfnd_offset_m = rest
                tilt = np.clip(np.interp(t, self.t_s, self.rot[:, 2, 2]), 0.3, 1.0)
                return t, d[keep] * tilt - rest, "RFND"
        before = self.t_s <= t_arm
        if self.state_source in ("XKF1", "NKF1"):
            t, h, src = self.raw[self.state_source]["t_s"], -np.asarray(self.raw[self.state_source]["PD"], float), \
                self.state_source
        elif self.pos_ned is not None:      # GPS/POS: only on the grid
            t, h, src = self.t_s, -self.pos_ned[:, 2], self.state_source
        elif self.has("BARO") and "Alt" in self.raw["BARO"]:
            t, h, src = self.raw["BARO"]["t_s"], np.asarray(self.raw["BARO"]["Alt"], float), "BARO"
        else:
            return None
        on_grid = np.interp(self.t_s, t, h)     # the reference: the last 400 grid samples before arming
        ref = float(np.median(on_grid[before][-400:])) if before.any() else float(on_grid[0])
        return t, h - ref, src

    def _rfnd_rest(self, t, dist, t_arm):
        """What RFND.Dist reads at rest (the sensor's height above the ground when landed): the
        median before arming, else RNGFND1_GNDCLEAR (cm; RNGFND_GNDCLEAR in 3.x), else 0."""
        before = dist[t <= t_arm]
        if len(before) >= 5:
            return float(np.median(before)), f"resting reading {float(np.median(before)):.3f} m before arming"
        for name in ("RNGFND1_GNDCLEAR", "RNGFND_GNDCLEAR"):
            if name in self.params:
                return 0.01 * self.params[name], f"{name} {self.params[name]:g} cm"
        return 0.0, "no resting reading and no RNGFND1_GNDCLEAR: RFND.Dist taken as the height"

    # --- checks ----------------------------------------------------------------------------
    def missing(self, level: str) -> list[str]:
        need = LEVEL_NEEDS.get(level)
        if need is None:
            raise InputError("--level", None, level, "one of " + ", ".join(LEVEL_NEEDS))
        return [m for m in need if not self.has(m)]

    def require(self, level: str) -> None:
        miss = self.missing(level)
        if miss:
            raise InputError(self.path, None, "messages " + ", ".join(self.messages_present),
                             f"level {level} needs {' and '.join(LEVEL_NEEDS[level])}; missing "
                             + ", ".join(self.why_missing(m) for m in miss))

    def why_missing(self, msg: str) -> str:
        """``msg`` and, from LOG_BITMASK, why the log has none of it."""
        bits = self.params.get("LOG_BITMASK")
        if msg not in LOG_BITS or bits is None:
            return msg
        bit, name = LOG_BITS[msg]
        if not int(bits) & (1 << bit):
            return f"{msg} (LOG_BITMASK {int(bits)} has no {name} bit, {1 << bit}: this vehicle never logged it)"
        return f"{msg} (LOG_BITMASK {int(bits)} asks for it, but the log holds no {msg} record)"

    def rate_warnings(self, level: str, effects=()) -> list[str]:
        out = []
        if self.truncated_at:
            out.append(self.truncated_at["text"])
        for want in LEVEL_WANTS.get(level, ()):
            if not any(self.has(w) or (w == "PARM" and self.params) for w in want.split("|")):
                out.append(f"level {level} works better with {want.replace('|', ' or ')}; this log has none")
        for name in effects:
            for sig in EFFECT_NEEDS.get(name, ()):
                if sig in ("RCOU", "IMU") and name in ("motor_lag", "gyroscopic"):
                    hz = self.rates.get(sig, 0.0)
                    if hz < 2 * FAST_HZ:
                        out.append(f"{name} needs RCOU and IMU well above {FAST_HZ:g} Hz; "
                                   f"this log has {sig} at {hz:g} Hz")
                elif sig == "height" and self.height_source in (None, "BARO"):
                    out.append(f"{name} needs a reliable height above ground (RFND or EKF); "
                               f"this log has {self.height_source or 'none'}")
                elif sig in ("velocity", "position") and self.vel_ned is None:
                    out.append(f"{name} needs the {sig} (XKF1, NKF1 or GPS); this log has none")
                elif sig == "BAT" and self.voltage_v is None:
                    out.append(f"{name} needs the battery voltage (BAT, or CURR in 3.x); this log has none")
        return list(dict.fromkeys(out))

    # --- what the log's rates can resolve -------------------------------------------------------
    def _commands(self) -> str:
        info = self.pwm_info or {}
        hz = self.rates.get("RCOU", 0.0)
        if info.get("source") == "RATE":
            return f"motor commands at {hz:g} Hz (rebuilt from RATE)"
        return info.get("why") or f"motor commands at {hz:g} Hz (RCOU)"

    def channel_limits(self) -> dict[str, str]:
        """Channels the log cannot resolve, with why: the angular accelerations follow the motor
        commands within tens of ms, which commands logged slower than CMD_RESOLVE_HZ alias."""
        hz = self.rates.get("RCOU", 0.0)
        if hz >= CMD_RESOLVE_HZ:
            return {}
        why = f"{self._commands()}; slower than {CMD_RESOLVE_HZ:g} Hz they cannot resolve the angular accelerations"
        return {ch: why for ch in ("gyr_dot_x", "gyr_dot_y", "gyr_dot_z")}

    def effect_limit(self, name: str, channels=()) -> str | None:
        """Why effect ``name`` (acting on ``channels``) cannot be identified from this log, or None."""
        if name in ("motor_lag", "gyroscopic"):
            cmd, imu = self.rates.get("RCOU", 0.0), self.rates.get("IMU", 0.0)
            if min(cmd, imu) < 2 * FAST_HZ:
                batch = self.batch_summary().get("acc")
                also = (f"; its IMU batch sampler (ISBH/ISBD, {batch['seconds']:g} s at {batch['rate_hz']:g} Hz in "
                        f"{batch['batches']} bursts) serves the vibration fit only: {name} is fitted on the "
                        "continuous IMU") if batch else ""
                return (f"{name} needs motor commands and IMU well above {FAST_HZ:g} Hz; this log has "
                        f"{self._commands()} and IMU at {imu:g} Hz{also}")
        if name == "battery_sag" and self.voltage_v is None:
            return "needs the battery voltage (BAT, or CURR in 3.x); this log has none"
        if "height" in EFFECT_NEEDS.get(name, ()) and self.height_source in (None, "BARO"):
            return f"needs a reliable height above ground (RFND or EKF); this log has {self.height_source or 'none'}"
        if any(x in EFFECT_NEEDS.get(name, ()) for x in ("velocity", "position")) and self.vel_ned is None:
            return "needs the velocity (XKF1, NKF1 or GPS); this log has none"
        limits = self.channel_limits()
        if channels and all(c in limits for c in channels):
            return f"acts only on {', '.join(channels)}: " + limits[channels[0]]
        return None

    def identifiability(self, effects: dict) -> dict:
        """Per effect ({name: channels}): identifiable or not and why, and the channels used."""
        limits = self.channel_limits()
        out = {}
        for name, channels in effects.items():
            why = self.effect_limit(name, channels)
            used = [c for c in channels if c not in limits]
            out[name] = {"identifiable": why is None, "why": why or "", "channels_used": used,
                         "channels_unresolved": [c for c in channels if c in limits]}
        return out

    # --- helpers for the model code --------------------------------------------------------
    def deriv(self, x: np.ndarray) -> np.ndarray:
        """The same Savitzky-Golay derivative as gyro_dot (apply it to model outputs too)."""
        from scipy.signal import savgol_filter
        return savgol_filter(x, self.sg_window, SG_POLYORDER, deriv=1, delta=self.dt_s, axis=0, mode="interp")

    def body_velocity(self):
        if self.vel_ned is None or self.rot is None:
            return None
        return np.einsum("nji,nj->ni", self.rot, self.vel_ned)   # R^T v

    def __len__(self):
        return len(self.t_s)

    def batch_summary(self) -> dict:
        """Per sensor of the IMU batch sampler: batches, seconds covered, sample rate (Hz)."""
        return {k: {"batches": len(v), "seconds": round(float(sum(g["t_s"][-1] - g["t_s"][0] for g in v)), 2),
                    "rate_hz": round(float(np.median([g["rate_hz"] for g in v])), 1)}
                for k, v in self.imu_batch.items() if v}

    def summary(self) -> dict:
        return {"path": self.path, "samples": len(self), "rate_hz": self.rate_hz,
                "t0_s": float(self.t_s[0]), "t1_s": float(self.t_s[-1]), "rates": self.rates,
                "messages_present": list(self.messages_present), "truncated_at": self.truncated_at,
                "height_source": self.height_source, "state_source": self.state_source,
                "rfnd_offset_m": self.rfnd_offset_m, "imu_batch": self.batch_summary(),
                "motor_commands": self.pwm_info, "esc_rpm": self.esc_rpm_note,
                "pwm_range_us": list(self.pwm_range_us) if self.pwm_range_us else None,
                "pwm_range_source": self.pwm_range_source}


def esc_rpm(ld) -> np.ndarray | None:
    """(N, 4) ESC telemetry RPM per motor on the grid (ESC records, all four instances), or
    None when the log has no ESC telemetry with turning motors in flight."""
    if not ld.has("ESC") or "RPM" not in ld.raw["ESC"] or "Instance" not in ld.raw["ESC"]:
        return None
    esc = ld.raw["ESC"]
    cols = []
    for i in range(4):
        sel = esc["Instance"] == i
        if sel.sum() < 2:
            return None
        cols.append(np.interp(ld.t_s, esc["t_s"][sel], esc["RPM"][sel]))
    rpm = np.column_stack(cols)
    return rpm if np.mean(rpm.min(axis=1) > 100.0) > 0.2 else None


def imu_gaps(ld) -> np.ndarray:
    """(N,) True where the grid sample lies in a gap of the logged IMU (no IMU record within
    1.5 grid steps: the logger dropped records, DSF.Dp): spectra must not span these."""
    if not ld.has("IMU"):
        return np.ones(len(ld), bool)
    t = ld.raw["IMU"]["t_s"]
    i = np.clip(np.searchsorted(t, ld.t_s), 1, len(t) - 1)
    near = np.minimum(np.abs(t[i] - ld.t_s), np.abs(ld.t_s - t[i - 1]))
    return near > 1.5 * ld.dt_s


def rotation_matrices(roll, pitch, yaw) -> np.ndarray:
    """(N, 3, 3) body(FRD) -> NED rotations from ZYX Euler angles (rad), as ArduPilot."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    r = np.empty((len(roll), 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -sp, sr * cp, cr * cp
    return r


def load_log(path, rate_hz: float | None = None, decode: str = "bulk") -> LogData:
    """Read a DataFlash .bin with DFReader and put the standard messages on one grid."""
    p = Path(path)
    if not p.is_file():
        raise InputError(str(path), None, str(path), "an existing DataFlash .bin log")
    if decode not in ("bulk", "dfreader"):
        raise InputError("decode", None, decode, "'bulk' or 'dfreader'")
    raw, params, history, batch, truncated, size = _read(p, decode)
    if not raw:
        raise InputError(str(path), None, f"{size} bytes", "a DataFlash log with standard messages "
                         "(IMU, ATT, RCOU, ...)")
    raw, pwm_info = _motor_commands(p, raw, params)
    return LogData(p, raw, params, truncated, size, rate_hz, param_history=history, imu_batch=batch,
                   pwm_info=pwm_info)


def _motor_commands(path, raw, params):
    """RCOU at 10 Hz rebuilt at the RATE rate through the mixer (analysis.motor_rebuild)."""
    from quad_sitl.analysis.model import log_frame
    from quad_sitl.analysis.motor_rebuild import rebuild_rcou

    class _Log:         # log_frame's view of a log before it is a LogData
        pass

    view = _Log()
    view.params, view.path = params, str(path)
    try:
        frame = log_frame(view)[0]
    except InputError:  # a frame the model tools refuse: check_log says so later
        frame = None
    return rebuild_rcou(raw, params, frame)
